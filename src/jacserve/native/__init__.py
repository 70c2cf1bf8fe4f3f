"""jacserve.native: an independent NumPy reimplementation of jacserve's kinematics and statics.

It parses the canonical URDF with yourdfpy into its own tree (:mod:`.chain`) and computes, batched
over configurations, forward kinematics and the Jacobian in the three forms by the column formulas
of docs/conventions.md (:mod:`.kinematics`), Craig's outward velocity and inward force iterations
(:mod:`.propagation`). It never imports Pinocchio nor the Pinocchio-facing modules of jacserve, so
that comparing the two paths (:mod:`jacserve.verify.crosscheck`) checks one against the other.
"""

from __future__ import annotations

import numpy as np

from .chain import NativeJoint, NativeTree, parse
from .jacobian_dot import jacobian_dot
from .kinematics import jacobian, poses
from .propagation import inward_forces, joint_torques, outward_velocities

__all__ = [
    "NativeJoint",
    "NativeModel",
    "NativeTree",
    "inward_forces",
    "jacobian",
    "jacobian_dot",
    "joint_torques",
    "outward_velocities",
    "parse",
    "poses",
]


class NativeModel:
    """The native model of one canonical URDF: the functions of this package bound to its tree.

    Every method takes ``Q`` as ``(n,)`` or ``(N, n)`` and returns unbatched or batched results.
    """

    def __init__(self, xml: str) -> None:
        self.tree = parse(xml)

    @property
    def n(self) -> int:
        """Number of joint variables."""
        return self.tree.n

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Column labels."""
        return self.tree.columns

    def pose(self, Q, frame: str) -> tuple[np.ndarray, np.ndarray]:
        """``(R_0_frame, p_0_frame)``."""
        return poses(self.tree, Q, [frame])[self.tree.link_of(frame)]

    def poses(self, Q) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """``T_0_link`` of every link."""
        return poses(self.tree, Q)

    def jacobian(
        self, Q, frame: str, form: str = "conventional", expressed_in: str | None = None
    ) -> np.ndarray:
        """``(6, n)`` or ``(N, 6, n)`` Jacobian (see :func:`.kinematics.jacobian`)."""
        return jacobian(self.tree, Q, frame, form, expressed_in)

    def jacobian_dot(
        self, Q, Qd, frame: str, form: str = "conventional", expressed_in: str | None = None
    ) -> np.ndarray:
        """``J̇`` along the rates ``Qd``, ``(6, n)`` or ``(N, 6, n)`` (:func:`.jacobian_dot.jacobian_dot`)."""
        return jacobian_dot(self.tree, Q, Qd, frame, form, expressed_in)

    def link_velocities(self, Q, Qd, frame: str):
        """Each link's ``(v, w)`` in its own frame on the chain to ``frame``."""
        return outward_velocities(self.tree, Q, Qd, frame)

    def inward_forces(self, Q, F, frame: str):
        """Craig's inward force iteration records (see :func:`.propagation.inward_forces`)."""
        return inward_forces(self.tree, Q, F, frame)

    def joint_torques(self, Q, F, frame: str) -> np.ndarray:
        """``tau`` balancing the wrench ``F`` exerted at ``frame``, by the inward iteration."""
        return joint_torques(self.tree, Q, F, frame)
