r"""Static forces through Pinocchio: ``tau = J^T F`` and the inward link-by-link trace.

Pairings (CONVENTIONS.md):

* conventional: ``F = [f; n]`` is the wrench the end effector exerts on its environment, the
  moment taken about the origin of {n}, both in {0} axes; ``tau = J_conv^T F``.
* screw: ``[m_o; f]``, the moment about the origin of {0}; ``tau = J_screw^T [m_o; f]`` gives the
  same tau for the same physical wrench (``m_o = n + p_0_n x f``).

The trace is Craig's inward iteration as Pinocchio's RNEA computes it with the reaction
``-F`` applied to the end-effector body as an external force, at rest and with gravity off:
``data.f[i]`` is then the wrench link i-1 exerts on link i, in frame i, moment about its origin.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .conventions import Form, parse_form, wrench_labels
from .errors import InputError
from .forms import jacobian_matrix
from .results import LinkForce, StaticsResult

if TYPE_CHECKING:  # pragma: no cover
    from .state import KinematicState

__all__ = ["as_wrench", "conventional_wrench", "joint_torques", "link_forces", "rnea_torques"]


def as_wrench(wrench) -> np.ndarray:
    """Six finite numbers, or :class:`InputError`."""
    try:
        w = np.array(wrench, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError("a wrench is 6 numbers") from None
    if w.shape != (6,) or not np.all(np.isfinite(w)):
        raise InputError(f"a wrench is 6 finite numbers, got {w.size}")
    return w


def conventional_wrench(state: KinematicState, wrench: np.ndarray, frame: str, pairing: Form) -> np.ndarray:
    """``[f; n]`` about the origin of ``frame`` (base axes) from a wrench given in ``pairing``."""
    if pairing is Form.CONVENTIONAL:
        return wrench
    m_o, f = wrench[:3], wrench[3:]
    p_0_n = state.pose(frame).p
    return np.concatenate((f, m_o - np.cross(p_0_n, f)))  # moment re-taken about the origin of {n}


def _external_forces(state: KinematicState, F: np.ndarray, frame: str) -> list[pin.Force]:
    """Pinocchio external forces: the reaction ``-F`` on the body carrying ``frame``, in its joint frame."""
    robot = state.robot
    fid = robot.frame_id(frame)
    fr = robot.model.frames[fid]
    R_0_n = state.pose(frame).R
    # Rotate [f; n] from base axes into {n}'s axes (same point: the origin of {n}) ...
    F_n = pin.Force(R_0_n.T @ F[:3], R_0_n.T @ F[3:])
    # ... then move it to the parent joint's frame (dual action of jMf).
    F_j = fr.placement.act(F_n)
    fext = [pin.Force.Zero() for _ in range(robot.model.njoints)]
    fext[fr.parentJoint] = -F_j  # the environment pushes back on the end effector with -F
    return fext


def rnea_torques(state: KinematicState, F: np.ndarray, frame: str) -> np.ndarray:
    """``tau`` from Pinocchio's RNEA at rest, gravity off, with ``-F`` on the end effector."""
    robot = state.robot
    model = robot._model_no_gravity
    zero = np.zeros(robot.n)
    return pin.rnea(model, state.data, state.q_pin, zero, zero, _external_forces(state, F, frame)).copy()


def link_forces(state: KinematicState, F: np.ndarray, frame: str) -> tuple[LinkForce, ...]:
    """Craig's ``f_i``, ``n_i`` for every moving joint from the base to ``frame``."""
    robot = state.robot
    rnea_torques(state, F, frame)  # fills state.data.f
    chain = set(robot.chain(frame))
    out = []
    for j in robot.urdf.joints:
        if not j.moving or j.child not in chain:
            continue
        jid = robot.model.getJointId(j.name)
        wrench = state.data.f[jid]  # exerted on link i by link i-1, frame i, about its origin
        R_0_i = state.data.oMi[jid].rotation
        axis = np.asarray(j.axis)
        f, n = wrench.linear.copy(), wrench.angular.copy()
        tau = float(f @ axis) if j.type == "prismatic" else float(n @ axis)
        out.append(LinkForce(j.child, j.name, f, n, R_0_i @ f, R_0_i @ n, tau))
    return tuple(out)


def joint_torques(
    state: KinematicState, wrench, frame: str, pairing=Form.CONVENTIONAL, gravity: bool = False
) -> StaticsResult:
    """``tau = J^T F`` in the given pairing, the inward trace, and optionally gravity torques apart."""
    pairing = parse_form(pairing)
    if pairing is Form.BODY:
        raise InputError("statics pairings are conventional ([f; n]) and screw ([m_o; f])")
    robot = state.robot
    w = as_wrench(wrench)
    J = jacobian_matrix(state, frame, pairing)
    tau = J.T @ w
    F = conventional_wrench(state, w, frame, pairing)
    gravity_tau = None
    if gravity:
        gravity_tau = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), state.q_pin).copy()
    return StaticsResult(
        tau=tau,
        joints=robot.joint_names,
        wrench=w,
        wrench_labels=wrench_labels(pairing),
        pairing=pairing.value,
        frame=frame,
        expressed_in=robot.base_frame,
        moment_about=f"origin of {frame}"
        if pairing is Form.CONVENTIONAL
        else f"origin of {robot.base_frame}",
        q=state.q.copy(),
        links=link_forces(state, F, frame),
        gravity_tau=gravity_tau,
        model=robot.name,
    )
