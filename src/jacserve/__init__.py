"""jacserve: velocity and static-force analysis of URDF arms, on Pinocchio, cross-checked natively.

Conventions (forms, orderings, frames, pairings) are in :mod:`jacserve.core.conventions`.

The Pinocchio-facing names (``load``, ``Robot``, …) are imported on first use, so that
``import jacserve.native`` never pulls in Pinocchio and ``jacserve --help`` starts fast.

Example:
    >>> import jacserve
    >>> robot = jacserve.load("ur5")
    >>> J = robot.jacobian([0.1, -1.0, 1.2, -0.3, 0.8, 0.2], frame="tool0", form="screw")
    >>> J.matrix.shape, J.rows[:3]
    ((6, 6), ('wx', 'wy', 'wz'))
"""

from __future__ import annotations

import importlib
from typing import Any

from . import _compat
from .core.conventions import ANGULAR_FIRST, LINEAR_FIRST, Form, Order
from .core.errors import (
    ConfigurationError,
    FrameError,
    InputError,
    JacserveError,
    ModelNotFoundError,
    SingularError,
    UnsupportedModelError,
    URDFError,
)
from .core.spatial import Pose, twist_transform, wrench_transform

__version__ = "0.1.0"

_compat.install()

#: Subpackages reachable as attributes after a bare ``import jacserve`` (imported on first access).
_SUBPACKAGES = frozenset(
    {"analysis", "cli", "core", "kinematics", "model", "native", "present", "service", "usecases", "verify"}
)

_LAZY = {
    "JointInfo": "robot",
    "Robot": "robot",
    "load": "robot",
    "load_urdf": "robot",
    "JacobianResult": "core.results",
    "LinkForce": "core.results",
    "LinkVelocity": "core.results",
    "StaticsResult": "core.results",
    "VelocityResult": "core.results",
}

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


def __getattr__(name: str) -> Any:
    """Import the Pinocchio-facing names, and the old module names, on first access (PEP 562)."""
    if f"{__name__}.{name}" in _compat.MOVED or name in _SUBPACKAGES:  # e.g. jacserve.crosscheck
        value = importlib.import_module(f"{__name__}.{name}")
        globals()[name] = value
        return value
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'jacserve' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
