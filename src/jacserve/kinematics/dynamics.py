r"""Pinocchio's dynamics algorithms, at rest: the gravity torques and the RNEA with a tip wrench.

Both run on the calling thread's scratch ``pin.Data`` (:meth:`KinematicModel.data
<jacserve.kinematics.model.KinematicModel.data>`), never on a :class:`~.state.KinematicState`'s
own, which keeps the kinematics at q and nothing else:

* :func:`gravity_torques`: ``computeGeneralizedGravity`` for a gravity vector in base axes;
* :func:`rest_wrenches`: ``rnea(q, q̇ = 0, q̈ = 0)`` with gravity off and the reaction ``-F`` of the
  tip wrench applied to the end-effector body as an external force. Its ``tau`` is ``J^T F``; its
  ``data.f[i]`` is the wrench link i-1 exerts on link i through joint i (Craig's inward iteration),
  in frame i, moment about the origin of frame i.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:  # pragma: no cover
    from .state import KinematicState

__all__ = ["JointWrench", "gravity_torques", "rest_wrenches"]


class JointWrench(NamedTuple):
    """The wrench link i-1 exerts on link i through joint i, in frame i, moment about its origin.

    Attributes:
        f: force [N], frame i's axes.
        n: moment [N·m] about the origin of frame i, frame i's axes.
        R_0_i: orientation of frame i in {0} (``f`` in base axes is ``R_0_i f``).
    """

    f: np.ndarray
    n: np.ndarray
    R_0_i: np.ndarray


def gravity_torques(state: KinematicState, g: np.ndarray) -> np.ndarray:
    """``tau_g`` [N·m | N]: the joint torques that hold the links at the state's q against gravity ``g``.

    Args:
        state: kinematics at q.
        g: gravity acceleration of the base [m/s²], 3 finite values in base axes.
    """
    model = state.model
    pm = model.model.copy()  # the loaded model stays as it is
    pm.gravity = pin.Motion(np.asarray(g, dtype=float), np.zeros(3))  # base acceleration, base axes
    # A Data of the loaded model fits its copy (same joints), so the scratch Data serves.
    return pin.computeGeneralizedGravity(pm, model.data(), state.q_pin).copy()


def _external_forces(state: KinematicState, F: np.ndarray, frame: str) -> list[pin.Force]:
    """Pinocchio external forces: the reaction ``-F`` on the body carrying ``frame``, in its joint frame."""
    model = state.model
    fr = model.model.frames[model.frame_id(frame)]
    R_0_n = state.pose(frame).R
    # Rotate [f; n] from base axes into {n}'s axes (same point: the origin of {n}) ...
    F_n = pin.Force(R_0_n.T @ F[:3], R_0_n.T @ F[3:])
    # ... then move it to the parent joint's frame (dual action of jMf).
    F_j = fr.placement.act(F_n)
    fext = [pin.Force.Zero() for _ in range(model.model.njoints)]
    fext[fr.parentJoint] = -F_j  # the environment pushes back on the end effector with -F
    return fext


def rest_wrenches(
    state: KinematicState, F: np.ndarray, frame: str
) -> tuple[np.ndarray, dict[str, JointWrench]]:
    """``tau`` and every joint's wrench from the RNEA at rest, gravity off, with ``-F`` on the end effector.

    Args:
        state: kinematics at q.
        F: the wrench ``[f; n]`` the end effector exerts on its environment, base axes, moment about
            the origin of ``frame`` [N, N·m].
        frame: the end-effector frame {n}.

    Returns:
        ``(tau, wrenches)``: ``tau`` [N·m | N] (``J^T F``), and by Pinocchio joint name (every joint
        with a variable, mimic joints included) the :class:`JointWrench` through it.
    """
    model = state.model
    pm, data = model.gravity_free, model.data()
    zero = np.zeros(model.model.nv)
    tau = pin.rnea(pm, data, state.q_pin, zero, zero, _external_forces(state, F, frame)).copy()
    # The RNEA updates the scratch Data's joint forces f and local placements liMi, not oMi: the
    # joints' orientations in {0} are the state's (the kinematics at q).
    wrenches = {
        pm.names[i]: JointWrench(
            data.f[i].linear.copy(), data.f[i].angular.copy(), state.data.oMi[i].rotation.copy()
        )
        for i in range(1, pm.njoints)
    }
    return tau, wrenches
