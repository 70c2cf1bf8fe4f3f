"""The kinematic state: an object whose existence guarantees the kinematics at q are computed.

Creating a :class:`KinematicState` runs Pinocchio's ``computeJointJacobians`` (which includes
forward kinematics) and ``updateFramePlacements`` once, on a ``pin.Data`` owned by the state.
``q`` is held read-only; everything configuration-dependent hangs off the state.

Nothing writes the state's Data after that: it holds the kinematics at q and nothing a
rate-dependent call wrote. Whatever depends on the joint rates or on a wrench (``J̇``, frame
velocities, the RNEA, the gravity torques) runs on the thread's scratch Data
(:meth:`KinematicModel.data <jacserve.kinematics.model.KinematicModel.data>`), so two analyses at
one state give what each gives at a fresh one.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..core.spatial import Pose

if TYPE_CHECKING:  # pragma: no cover
    from .model import KinematicModel

__all__ = ["KinematicState"]


class KinematicState:
    """Kinematics of ``model`` at configuration ``q`` (public q: one value per joint, [rad or m]).

    Attributes:
        model: the :class:`~jacserve.kinematics.model.KinematicModel`.
        q: the configuration, read-only.
        q_pin: Pinocchio's configuration vector (continuous joints as cos, sin).
        data: the ``pin.Data`` holding joint placements ``oMi``, frame placements ``oMf`` and
            the joint Jacobians, all expressed in {0}; read it, never write it.
    """

    __slots__ = ("data", "model", "q", "q_pin")

    def __init__(self, model: KinematicModel, q: np.ndarray) -> None:
        self.model = model
        self.q = np.array(q, dtype=float)
        self.q.setflags(write=False)
        self.q_pin = model.to_pinocchio(self.q)
        self.data = model.model.createData()
        pin.computeJointJacobians(model.model, self.data, self.q_pin)
        pin.updateFramePlacements(model.model, self.data)

    def pose(self, frame: str) -> Pose:
        """``T_0_frame`` = Pinocchio's ``data.oMf[frame]``."""
        oMf = self.data.oMf[self.model.frame_id(frame)]
        return Pose(oMf.rotation.copy(), oMf.translation.copy())

    def pinocchio_jacobian(self, frame: str, reference: pin.ReferenceFrame) -> np.ndarray:
        """Pinocchio's 6×n frame Jacobian, linear rows first, in Pinocchio's ``reference`` frame."""
        J = pin.getFrameJacobian(self.model.model, self.data, self.model.frame_id(frame), reference)
        return J.reshape(6, -1)  # Eigen's 6×1 comes back as a vector for one-joint models
