r"""Static forces through Pinocchio: ``tau = J^T F`` and the inward link-by-link trace.

Pairings (docs/conventions.md):

* conventional: ``F = [f; n]`` is the wrench the end effector exerts on its environment, the
  moment taken about the origin of {n}, both in {0} axes; ``tau = J_conv^T F``.
* screw: ``[m_o; f]``, the moment about the origin of {0}; ``tau = J_screw^T [m_o; f]`` gives the
  same tau for the same physical wrench (``m_o = n + p_0_n x f``).

A wrench may also be given at another frame {k} on the end-effector body (``[f; n]`` in {k}'s
axes, moment about its origin) or with the force applied at a point ``r`` given in {n}; it is
converted to the conventional wrench at {n} with the wrench transform before ``tau = J^T F``.

Inverse statics answers which tip wrench a torque vector balances: the least-squares (minimum
norm) solution of ``J^T F = tau``, with the torques no wrench can balance reported apart.

The trace is Craig's inward iteration as Pinocchio's RNEA computes it with the reaction
``-F`` applied to the end-effector body as an external force, at rest and with gravity off
(:func:`jacserve.kinematics.dynamics.rest_wrenches`): the wrench link i-1 exerts on link i, in
frame i, moment about its origin. The gravity torques are
:func:`jacserve.kinematics.dynamics.gravity_torques`'s.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..core import numerics
from ..core.conventions import Form, parse_pairing, select_rows, wrench_labels
from ..core.errors import FrameError, InputError
from ..core.numerics import case_of
from ..core.results import InverseStaticsResult, LinkForce, StaticsResult
from ..core.spatial import wrench_transform
from ..kinematics import dynamics
from ..kinematics.jacobian import jacobian_matrix

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.state import KinematicState

__all__ = [
    "STANDARD_GRAVITY",
    "as_wrench",
    "conventional_wrench",
    "gravity_torques",
    "inverse_statics",
    "joint_torques",
    "link_forces",
    "relocate_wrench",
    "rnea_torques",
]


#: The default gravity vector [m/s²], base axes: 9.81 m/s² along -z of the base (Pinocchio's default).
STANDARD_GRAVITY = (0.0, 0.0, -9.81)


def gravity_torques(state: KinematicState, gravity_vector=None) -> tuple[np.ndarray, np.ndarray]:
    """The generalized gravity torques at q for a gravity vector, and that vector.

    Args:
        state: kinematics at q.
        gravity_vector: ``(gx, gy, gz)`` [m/s²] in base axes (default :data:`STANDARD_GRAVITY`).

    Returns:
        ``(tau_g, g)``: ``tau_g`` [N·m | N] from Pinocchio's ``computeGeneralizedGravity`` (the
        torques the joints must supply to hold the links against gravity), and ``g`` as used.
    """
    g = np.array(STANDARD_GRAVITY if gravity_vector is None else gravity_vector, dtype=float).reshape(-1)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise InputError("the gravity vector is 3 finite numbers gx,gy,gz [m/s²]", field="gravity_vector")
    return dynamics.gravity_torques(state, g), g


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


def relocate_wrench(
    state: KinematicState, wrench: np.ndarray, frame: str, wrench_frame: str | None = None, point=None
) -> np.ndarray:
    """The conventional wrench at {n} (base axes, moment about its origin) from one given elsewhere.

    Args:
        state: kinematics at q.
        wrench: ``[f; n]``. With ``wrench_frame`` {k}: in {k}'s axes, moment about {k}'s origin.
            With ``point``: in base axes, the force applied at ``point``.
        frame: the end-effector frame {n}.
        wrench_frame: a frame rigidly attached to the end-effector body.
        point: the application point in {n} coordinates [m].
    """
    model = state.model
    if wrench_frame is not None and point is not None:
        raise InputError("give the wrench at a frame or at a point, not both")
    T_0_n = state.pose(frame)
    if wrench_frame is not None:
        if not model.rigidly_attached(wrench_frame, frame):
            raise FrameError(
                f"frame {wrench_frame!r} is not on the same body as {frame!r}; a wrench can only be "
                "moved between rigidly attached frames"
            )
        T_n_k = T_0_n.inverse() @ state.pose(wrench_frame)
        F_n = wrench_transform(T_n_k) @ wrench  # [f; n] at {n}, in {n}'s axes
        return np.r_[T_0_n.R @ F_n[:3], T_0_n.R @ F_n[3:]]  # re-expressed in base axes
    if point is not None:
        r = np.array(point, dtype=float).reshape(-1)
        if r.shape != (3,) or not np.all(np.isfinite(r)):
            raise InputError("the application point is 3 finite numbers x,y,z [m] in the frame")
        arm = T_0_n.R @ r  # lever arm from the origin of {n}, in base axes
        return np.r_[wrench[:3], wrench[3:] + np.cross(arm, wrench[:3])]
    return wrench


def rnea_torques(state: KinematicState, F: np.ndarray, frame: str) -> np.ndarray:
    """``tau`` from Pinocchio's RNEA at rest, gravity off, with ``-F`` on the end effector."""
    return dynamics.rest_wrenches(state, F, frame)[0]


def link_forces(state: KinematicState, F: np.ndarray, frame: str) -> tuple[LinkForce, ...]:
    """Craig's ``f_i``, ``n_i`` for every moving joint from the base to ``frame``."""
    model = state.model
    _, wrenches = dynamics.rest_wrenches(state, F, frame)
    chain = set(model.chain(frame))
    out = []
    for j in model.urdf.joints:
        if not j.moving or j.child not in chain:
            continue
        f, n, R_0_i = wrenches[j.name]  # exerted on link i by link i-1, frame i, about its origin
        axis = np.asarray(j.axis)
        tau = float(f @ axis) if j.type == "prismatic" else float(n @ axis)
        out.append(LinkForce(j.child, j.name, f, n, R_0_i @ f, R_0_i @ n, tau))
    return tuple(out)


def joint_torques(
    state: KinematicState,
    wrench,
    frame: str,
    pairing=Form.CONVENTIONAL,
    gravity: bool = False,
    wrench_frame: str | None = None,
    point=None,
    gravity_vector=None,
) -> StaticsResult:
    """``tau = J^T F`` in the given pairing, the inward trace, and optionally gravity torques apart.

    ``gravity_vector`` [m/s², base axes] sets the gravity of ``gravity`` (and implies it).
    """
    pairing = parse_pairing(pairing)
    model = state.model
    w = as_wrench(wrench)
    if wrench_frame is not None or point is not None:
        if pairing is not Form.CONVENTIONAL:
            raise InputError("a wrench at another frame or point uses the conventional pairing [f; n]")
        w = relocate_wrench(state, w, frame, wrench_frame, point)
    J = jacobian_matrix(state, frame, pairing)
    tau = J.T @ w
    F = conventional_wrench(state, w, frame, pairing)
    gravity_tau = g = None
    if gravity or gravity_vector is not None:
        gravity_tau, g = gravity_torques(state, gravity_vector)
    return StaticsResult(
        tau=tau,
        joints=model.joint_names,
        wrench=w,
        wrench_labels=wrench_labels(pairing),
        pairing=pairing.value,
        frame=frame,
        expressed_in=model.base_frame,
        moment_about=f"origin of {frame}"
        if pairing is Form.CONVENTIONAL
        else f"origin of {model.base_frame}",
        q=state.q.copy(),
        links=link_forces(state, F, frame),
        gravity_tau=gravity_tau,
        model=model.name,
        gravity_vector=g,
    )


def inverse_statics(state: KinematicState, tau, frame: str, rows=None, tol: float | None = None):
    """The tip wrench ``F`` (conventional pairing) that ``tau`` balances: least squares ``J^T F = tau``.

    Args:
        state: kinematics at q.
        tau: joint torques [N·m] / forces [N], one per joint.
        frame: the end-effector frame.
        rows: restrict the wrench to these components, named by the twist rows they pair with
            (``vx`` <-> ``fx``, ``wz`` <-> ``nz``); default all six.
        tol: rank tolerance on the scaled singular values (default ``1e-8 max(1, sigma_max)``).

    The least squares run on the dimensionless problem of :mod:`jacserve.core.numerics`:
    ``J_s^T F_s = tau_s`` with ``J_s = S_r J S_c``, ``F = S_r F_s`` (force times L, moment as is:
    both in N·m) and ``tau_s = S_c tau``, so that the answer does not depend on the unit of length.
    """
    model = state.model
    t = model.configuration(tau, what="tau")
    idx, labels = select_rows(rows, Form.CONVENTIONAL)
    J = jacobian_matrix(state, frame, Form.CONVENTIONAL)[list(idx)]
    scale = model.scaling(labels, frame)
    U, s_full, Vt = np.linalg.svd(scale.matrix(J).T)  # J_s^T is n×m
    s = s_full[: min(J.shape)]
    tol = numerics.rank_tolerance(float(s[0]), tol)
    F = scale.rows * numerics.pinv_solve(U, s, Vt, scale.cols * t, tol)  # minimum-norm least squares
    unbalanced = t - J.T @ F
    rank = int(np.sum(s > tol))
    m = J.shape[0]
    structural = numerics.orthonormal(
        np.array([scale.task_direction(v) for v in numerics.null_space(s, Vt, tol)]).reshape(-1, m)
    )
    names = dict(zip(("vx", "vy", "vz", "wx", "wy", "wz"), wrench_labels(Form.CONVENTIONAL)))
    return InverseStaticsResult(
        wrench=F,
        wrench_labels=tuple(names[r] for r in labels),
        tau=t,
        joints=model.joint_names,
        unbalanced_tau=unbalanced,
        unbalanced_norm=float(np.linalg.norm(unbalanced)),
        rank=rank,
        case=case_of(m, len(model.moving_columns(frame)) or model.n),  # n: the joints that move the frame
        structural_wrenches=structural,
        frame=frame,
        expressed_in=model.base_frame,
        moment_about=f"origin of {frame}",
        q=state.q.copy(),
        model=model.name,
    )
