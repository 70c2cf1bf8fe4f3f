"""The direct and inverse velocity problems through Pinocchio.

Direct: end-effector twist and every link's velocity.

``twist = J(q) q̇`` in the chosen form (:mod:`jacserve.forms`). Each link on the chain from
the base to the end-effector frame also gets its own velocity, as Craig's outward iteration
gives it: ``^i v_i`` (linear velocity of the link frame's origin) and ``^i w_i``, expressed in the
link's frame, and the same vectors in base axes. Pinocchio computes them by
``forwardKinematics(q, q̇)`` and ``getFrameVelocity`` (``LOCAL`` and ``LOCAL_WORLD_ALIGNED``).

Inverse: joint rates for a commanded twist, by the m-vs-n case (m task rows, n joints), from the
SVD ``J = U diag(sigma) V^T`` with rank tolerance ``tol`` (default ``1e-8 max(1, sigma_max)``):

* iso-constrained (m = n), well conditioned: the exact solve ``q̇ = J^-1 ẋ``;
* redundant (n > m): the minimum-norm solution ``q̇ = J^+ ẋ``, a null-space basis, and an optional
  secondary motion projected into the null space: ``+ (I - J^+ J) q̇_0``;
* deficient (n < m): the least-squares solution ``J^+ ẋ``, its residual, and the part of ``ẋ``
  outside the range of J;
* near a singularity (``sigma_min`` below ``threshold``, default ``1e-2 max(1, sigma_max)``) or
  when a damping is given: damped least squares ``q̇ = J^T (J J^T + lambda^2 I)^-1 ẋ`` with
  ``lambda = threshold sqrt(1 - (sigma_min / threshold)^2)`` unless given (Nakamura's rule).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..core.conventions import parse_form, reference_point, row_labels, select_rows
from ..core.errors import InputError, SingularError
from ..core.results import InverseVelocityResult, LinkVelocity, VelocityResult
from ..kinematics.jacobian import jacobian_matrix, natural_frame

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.state import KinematicState

__all__ = ["METHODS", "direct", "inverse", "link_velocities"]

#: Inverse-velocity methods: ``auto`` picks by case and switches to ``dls`` near a singularity.
METHODS = ("auto", "exact", "pinv", "dls")


def link_velocities(state: KinematicState, qdot: np.ndarray, frame: str) -> tuple[LinkVelocity, ...]:
    """Velocity of every link from the base to ``frame`` (and of ``frame`` itself if it is not a link)."""
    robot = state.robot
    model, data = robot.model, state.data
    pin.forwardKinematics(model, data, state.q_pin, qdot)  # same q: placements unchanged, data.v set
    names = list(robot.chain(frame))
    if frame not in names:
        names.append(frame)
    out = []
    for name in names:
        fid = robot.frame_id(name)
        local = pin.getFrameVelocity(model, data, fid, pin.LOCAL)  # [v; w] in the link's own frame
        aligned = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED)  # same, base axes
        out.append(
            LinkVelocity(
                name=name,
                v=local.linear.copy(),
                w=local.angular.copy(),
                v_base=aligned.linear.copy(),
                w_base=aligned.angular.copy(),
                expressed_in=name,
            )
        )
    return tuple(out)


def direct(state: KinematicState, qdot: np.ndarray, frame: str, form) -> VelocityResult:
    """End-effector twist ``J q̇`` in ``form`` and the link-by-link velocities."""
    form = parse_form(form)
    robot = state.robot
    J = jacobian_matrix(state, frame, form)
    return VelocityResult(
        twist=J @ qdot,
        rows=row_labels(form),
        form=form.value,
        frame=frame,
        expressed_in=natural_frame(form, frame, robot.base_frame, None),
        reference_point=reference_point(form, frame, robot.base_frame),
        q=state.q.copy(),
        qdot=np.array(qdot, dtype=float),
        joints=robot.joint_names,
        links=link_velocities(state, qdot, frame),
        model=robot.name,
    )


def inverse(
    state: KinematicState,
    twist,
    frame: str,
    form="conventional",
    rows=None,
    expressed_in: str | None = None,
    method: str = "auto",
    damping: float | None = None,
    secondary=None,
    tol: float | None = None,
    threshold: float | None = None,
) -> InverseVelocityResult:
    """Joint rates for a commanded twist (see the module docstring for the rule per case)."""
    from .singularity import case_of

    form = parse_form(form)
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; valid methods: {', '.join(METHODS)}")
    robot = state.robot
    natural = natural_frame(form, frame, robot.base_frame, expressed_in)
    idx, labels = select_rows(rows, form)
    J = jacobian_matrix(state, frame, form, expressed_in)[list(idx)]
    m, n = J.shape
    xd = np.array(twist, dtype=float).reshape(-1)
    if xd.shape != (m,) or not np.all(np.isfinite(xd)):
        raise InputError(f"the twist needs {m} finite values for rows {','.join(labels)}")
    if damping is not None and (not np.isfinite(damping) or damping < 0):
        raise InputError("--damping must be a non-negative number")
    U, s_full, Vt = np.linalg.svd(J)
    k = min(m, n)
    s = s_full[:k]
    smax, smin = float(s[0]), float(s[-1])
    tol = 1e-8 * max(1.0, smax) if tol is None else float(tol)
    threshold = 1e-2 * max(1.0, smax) if threshold is None else float(threshold)
    rank = int(np.sum(s > tol))
    case = case_of(m, n)
    notes: list[str] = []

    if method == "auto":
        if damping is not None:
            method = "dls"
        elif smin < threshold:
            method = "dls"
            notes.append(f"sigma_min = {smin:.3g} below {threshold:.3g}: near a singularity, damped")
        else:
            method = "exact" if case == "iso-constrained" else "pinv"
    lam = 0.0
    if method == "exact":
        if case != "iso-constrained":
            raise InputError(
                f"an exact solve needs a square J; this one is {m}×{n} ({case}); use pinv or dls"
            )
        if rank < n:
            raise SingularError(
                f"J is singular (rank {rank} < {n}, sigma_min = {smin:.3g}): no exact solution; "
                "use --method dls (optionally --damping λ) or --method pinv"
            )
        qd = np.linalg.solve(J, xd)
        label = "exact solve J^-1 ẋ"
    elif method == "pinv":
        inv_s = np.where(s > tol, 1.0 / np.where(s > tol, s, 1.0), 0.0)
        qd = Vt[:k].T @ (inv_s * (U[:, :k].T @ xd))
        label = (
            "minimum-norm J^+ ẋ"
            if case == "redundant"
            else ("least-squares J^+ ẋ" if case == "deficient" else "pseudo-inverse J^+ ẋ")
        )
    else:
        if damping is None:
            lam = threshold * np.sqrt(max(0.0, 1.0 - (smin / threshold) ** 2)) if smin < threshold else 0.0
            how = f"chosen from sigma_min = {smin:.3g}"
        else:
            lam = float(damping)
            how = "given"
        # q̇ = J^T (J J^T + λ² I)^-1 ẋ = V diag(σ / (σ² + λ²)) U^T ẋ
        gain = s / (s**2 + lam**2) if lam > 0 else np.where(s > tol, 1.0 / np.where(s > tol, s, 1.0), 0.0)
        qd = Vt[:k].T @ (gain * (U[:, :k].T @ xd))
        label = f"damped least squares, λ = {lam:.4g} ({how})"

    null = np.vstack([Vt[i] for i in range(n) if i >= k or s[i] <= tol]) if (rank < n) else np.zeros((0, n))
    sec = None
    if secondary is not None:
        q0 = robot.configuration(secondary, what="secondary")
        sec = null.T @ (null @ q0) if null.size else np.zeros(n)  # (I - J^+ J) q̇_0
        qd = qd + sec
        if not null.size:
            notes.append("no null space here: the secondary motion is not applied")
        else:
            label += " + (I - J^+ J) q̇_0 (secondary motion projected into the null space)"
            if np.linalg.norm(sec) < 1e-12 * max(1.0, float(np.linalg.norm(q0))):
                notes.append("the secondary motion is orthogonal to the null space: it adds nothing here")
    residual = xd - J @ qd
    Ur = U[:, :rank]
    unreachable = xd - Ur @ (Ur.T @ xd)
    xnorm = float(np.linalg.norm(xd))
    return InverseVelocityResult(
        qdot=qd,
        joints=robot.joint_names,
        twist=xd,
        rows=labels,
        residual=residual,
        residual_norm=float(np.linalg.norm(residual)),
        unreachable=unreachable,
        method=label,
        case=case,
        condition_number=float(np.inf if smin <= 0 else smax / smin),
        singular_values=s,
        rank=rank,
        damping=lam,
        amplification=float(np.linalg.norm(qd) / xnorm) if xnorm > 0 else 0.0,
        max_amplification=float(np.inf if smin <= 0 else 1.0 / smin),
        null_space=null,
        secondary=sec,
        form=form.value,
        frame=frame,
        expressed_in=natural,
        reference_point=reference_point(form, frame, robot.base_frame),
        q=state.q.copy(),
        notes=tuple(notes),
        model=robot.name,
    )
