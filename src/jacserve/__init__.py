"""jacserve: velocity and static-force analysis of URDF arms, on Pinocchio, cross-checked natively.

Conventions (forms, orderings, frames, pairings) are in :mod:`jacserve.conventions`.

Example:
    >>> import jacserve
    >>> robot = jacserve.load("ur5")
    >>> J = robot.jacobian([0.1, -1.0, 1.2, -0.3, 0.8, 0.2], frame="tool0", form="screw")
    >>> J.matrix.shape, J.rows[:3]
    ((6, 6), ('wx', 'wy', 'wz'))
"""

from __future__ import annotations

from .conventions import ANGULAR_FIRST, LINEAR_FIRST, Form, Order
from .errors import (
    ConfigurationError,
    FrameError,
    InputError,
    JacserveError,
    ModelNotFoundError,
    SingularError,
    UnsupportedModelError,
    URDFError,
)
from .results import JacobianResult, LinkForce, LinkVelocity, StaticsResult, VelocityResult
from .robot import JointInfo, Robot, load, load_urdf
from .spatial import Pose, twist_transform, wrench_transform

__version__ = "0.1.0"

__all__ = [
    "ANGULAR_FIRST",
    "LINEAR_FIRST",
    "ConfigurationError",
    "Form",
    "FrameError",
    "InputError",
    "JacobianResult",
    "JacserveError",
    "JointInfo",
    "LinkForce",
    "LinkVelocity",
    "ModelNotFoundError",
    "Order",
    "Pose",
    "Robot",
    "SingularError",
    "StaticsResult",
    "URDFError",
    "UnsupportedModelError",
    "VelocityResult",
    "__version__",
    "load",
    "load_urdf",
    "twist_transform",
    "wrench_transform",
]
