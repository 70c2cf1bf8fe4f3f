"""The direct and inverse velocity problems through Pinocchio.

Direct: end-effector twist and every link's velocity.

``twist = J(q) q̇`` in the chosen form (:mod:`jacserve.kinematics.jacobian`). Each link on the chain from
the base to the end-effector frame also gets its own velocity, as Craig's outward iteration
gives it: ``^i v_i`` (linear velocity of the link frame's origin) and ``^i w_i``, expressed in the
link's frame, and the same vectors in base axes. Pinocchio computes them by
``forwardKinematics(q, q̇)`` and ``getFrameVelocity`` (``LOCAL`` and ``LOCAL_WORLD_ALIGNED``):
:func:`jacserve.kinematics.frame_velocity.frame_velocities`.

Inverse: joint rates for a commanded twist, by the m-vs-n case (m task rows, n the joints that can
move the frame: on a tree, its branch only), from the SVD of the scaled, dimensionless
``J_s = S_r J S_c`` (:mod:`jacserve.core.numerics`: linear rows over the arm's characteristic
length, prismatic columns times it), with rank tolerance ``tol``
(default ``1e-8 max(1, sigma_max)`` of ``J_s``), so that no decision depends on the unit of length:

* iso-constrained (m = n), well conditioned: the exact solve ``q̇ = J^-1 ẋ``;
* redundant (n > m): the minimum-norm solution ``q̇ = J^+ ẋ`` — the plain one, least
  ``Σ q̇_i²`` in SI units (rad/s, m/s), ``numpy.linalg.pinv(J) @ ẋ``, not the minimum in the scaled
  metric — a null-space basis, and an optional secondary motion projected into the null space:
  ``+ (I - J^+ J) q̇_0``; the secondary ``manipulability`` is ``q̇_0 = gain · ∂w/∂q``
  (:mod:`jacserve.analysis.manipulability`), which climbs the manipulability w of the task rows
  without changing ``J q̇``;
* deficient (n < m): the least-squares solution, its residual, and the part of ``ẋ`` outside the
  range of J. The residual is weighed in the scaled rows (``|S_r (ẋ - J q̇)|``, linear rows over
  L): ``(S_r J)^+ S_r ẋ``, which is ``J^+ ẋ`` when the rows are all linear or all angular;
* rank deficient, with ``pinv``: the least-squares solutions as above, and of them the one of least
  plain norm;
* near a singularity (scaled ``sigma_min`` below ``threshold``, default ``1e-2 max(1, sigma_max)``) or
  when a damping is given: damped least squares on the scaled matrix,
  ``q̇ = S_c J_s^T (J_s J_s^T + lambda^2 I)^-1 S_r ẋ`` with
  ``lambda = threshold sqrt(1 - (sigma_min / threshold)^2)`` unless given (Nakamura's rule).

The result's ``method`` says which of these was computed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..core import numerics
from ..core.conventions import Form, parse_form, reference_point, row_labels, select_rows
from ..core.errors import InputError, SingularError
from ..core.results import InverseVelocityResult, LinkVelocity, VelocityResult
from ..kinematics.frame_velocity import frame_velocities
from ..kinematics.jacobian import jacobian_matrix, natural_frame
from ..kinematics.point import point_matrix, point_words

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.state import KinematicState

__all__ = ["METHODS", "direct", "inverse", "link_velocities"]

#: Inverse-velocity methods: ``auto`` picks by case and switches to ``dls`` near a singularity.
METHODS = numerics.INVERSE_METHODS  # (core/numerics.py: the front ends list them too)


def link_velocities(state: KinematicState, qdot: np.ndarray, frame: str) -> tuple[LinkVelocity, ...]:
    """Velocity of every link from the base to ``frame`` (and of ``frame`` itself if it is not a link)."""
    names = list(state.model.chain(frame))
    if frame not in names:
        names.append(frame)
    return tuple(
        LinkVelocity(name=name, v=fv.v, w=fv.w, v_base=fv.v_base, w_base=fv.w_base, expressed_in=name)
        for name, fv in zip(names, frame_velocities(state, qdot, names), strict=True)
    )


def direct(state: KinematicState, qdot: np.ndarray, frame: str, form) -> VelocityResult:
    """End-effector twist ``J q̇`` in ``form`` and the link-by-link velocities."""
    form = parse_form(form)
    model = state.model
    J = jacobian_matrix(state, frame, form)
    return VelocityResult(
        twist=J @ qdot,
        rows=row_labels(form),
        form=form.value,
        frame=frame,
        expressed_in=natural_frame(form, frame, model.base_frame, None),
        reference_point=reference_point(form, frame, model.base_frame),
        q=state.q.copy(),
        qdot=np.array(qdot, dtype=float),
        joints=model.joint_names,
        links=link_velocities(state, qdot, frame),
        model=model.name,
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
    gain: float | None = None,
    point: np.ndarray | None = None,
) -> InverseVelocityResult:
    """Joint rates for a commanded twist (see the module docstring for the rule per case).

    ``secondary`` is a joint motion ``q̇_0`` or ``"manipulability"`` (``q̇_0 = gain · ∂w/∂q``, gain
    default 1); either is projected into the null space. ``point`` (3 coordinates [m] in ``frame``,
    parsed) solves for the twist of that point fixed on the frame instead of the frame's origin.
    """
    form = parse_form(form)
    model = state.model
    natural = natural_frame(form, frame, model.base_frame, expressed_in)
    idx, labels = select_rows(rows, form)
    if point is not None and (secondary is not None or gain is not None):
        raise InputError("a secondary motion needs the frame origin's task, not a point", field="point")
    J = _task_matrix(state, frame, form, expressed_in, point)[list(idx)]
    m, n = J.shape
    xd = _checked_inputs(twist, labels, method, damping)
    scale = model.scaling(labels, frame)
    svd = _Solver(scale.matrix(J), tol, threshold)  # every decision on the dimensionless J_s
    moving = model.moving_columns(frame) or tuple(range(n))  # the case counts the joints that move it
    case = numerics.case_of(m, len(moving))
    uniform = bool(np.all(scale.rows == scale.rows[0]))  # S_r ∝ I: the scaled residual is the plain one
    method, lam, label, notes = _choose(svd, method, damping, case, len(moving), uniform)
    qd, null = _solution(svd, scale, xd, method, lam, n)
    sec, objective = None, None
    if secondary is not None or gain is not None:
        task = (frame, form, labels, natural, tol)
        sec, objective, label, more = _secondary_motion(state, secondary, gain, task, null, label)
        qd, notes = qd + sec, notes + more
    residual = xd - J @ qd
    # The part of ẋ outside the range of J: orthogonal to it in the scaled rows, mapped back.
    Ur, xs = svd.U[:, : svd.rank], scale.rows * xd
    unreachable = (xs - Ur @ (Ur.T @ xs)) / scale.rows
    xnorm = float(np.linalg.norm(xd))
    s = np.linalg.svd(J, compute_uv=False)[: min(m, n)]  # J's own singular values, in its units
    smin = float(s[-1])
    return InverseVelocityResult(
        qdot=qd,
        joints=model.joint_names,
        twist=xd,
        rows=labels,
        residual=residual,
        residual_norm=float(np.linalg.norm(residual)),
        unreachable=unreachable,
        method=label,
        case=case,
        condition_number=float(np.inf if smin <= 0 or svd.rank < svd.s.size else s[0] / smin),
        singular_values=s,
        rank=svd.rank,
        damping=lam,
        amplification=float(np.linalg.norm(qd) / xnorm) if xnorm > 0 else 0.0,
        # Rank deficient: σ_min is round-off, the worst-case amplification infinite (as the condition).
        max_amplification=float(np.inf if smin <= 0 or svd.rank < svd.s.size else 1.0 / smin),
        null_space=null,
        secondary=sec,
        form=form.value,
        frame=frame,
        expressed_in=natural,
        reference_point=_reference_words(form, frame, model.base_frame, point),
        q=state.q.copy(),
        notes=tuple(notes),
        model=model.name,
        secondary_objective=objective,
        moving_joints=tuple(model.joint_names[i] for i in moving),
    )


def _solution(svd: _Solver, scale, xd: np.ndarray, method: str, lam: float, n: int):
    """``q̇`` by ``method`` and an orthonormal basis (rows) of the null space of J, both unscaled."""
    # J q̇ = ẋ  <=>  J_s q̇_s = ẋ_s with ẋ_s = S_r ẋ and q̇ = S_c q̇_s.
    qd = scale.cols * svd.solve(scale.rows * xd, method, lam)
    # null(J) = S_c null(J_s), orthonormalised in the plain (unscaled) joint space.
    null = numerics.orthonormal(scale.cols * svd.null) if svd.null.size else np.zeros((0, n))
    if method != "dls":  # every solution is qd plus a null motion; the least plain |q̇| has none
        qd = numerics.minimum_norm(qd, null)
    return qd, null


def _task_matrix(state: KinematicState, frame: str, form: Form, expressed_in, point) -> np.ndarray:
    """The 6×n Jacobian of the frame origin, or of the point P fixed on the frame (same form, axes)."""
    if point is None:
        return jacobian_matrix(state, frame, form, expressed_in)
    return point_matrix(state, frame, point, form, expressed_in)


def _reference_words(form: Form, frame: str, base: str, point) -> str:
    """The reference point in words: the form's, or P's (the screw form's is the same for every P)."""
    if point is None or form is Form.SCREW:
        return reference_point(form, frame, base)
    return point_words(frame, point)


def _checked_inputs(twist, labels: tuple[str, ...], method: str, damping: float | None) -> np.ndarray:
    """The commanded twist as an array of ``len(labels)`` finite values, the method and damping checked."""
    if method not in METHODS:
        raise InputError(
            f"unknown inverse-velocity method {method!r}; valid methods: {', '.join(METHODS)}", field="method"
        )
    m = len(labels)
    xd = np.array(twist, dtype=float).reshape(-1)
    if xd.shape != (m,) or not np.all(np.isfinite(xd)):
        raise InputError(f"the twist needs {m} finite values for rows {','.join(labels)}", field="twist")
    if damping is not None and (not np.isfinite(damping) or damping < 0):
        raise InputError("the damping must be a non-negative number", field="damping")
    return xd


def _secondary_motion(state, secondary, gain, task, null: np.ndarray, label: str):
    """The projected secondary motion (a joint motion, or an objective's), its objective, label and notes."""
    objective, notes = None, []
    if isinstance(secondary, str):
        secondary, objective, notes = _objective(state, secondary, gain, *task)
    elif gain is not None:
        raise InputError("gain scales the secondary objective manipulability; give secondary", field="gain")
    sec, label, more = _secondary(state.model, secondary, null, label)
    return sec, objective, label, notes + more


def _objective(state, secondary: str, gain, frame, form, labels, natural, tol):
    """``q̇_0 = gain · ∂w/∂q`` for the secondary objective ``manipulability``, its name and notes."""
    from .manipulability import SINGULAR_NOTE, manipulability_gradient

    if secondary.strip().lower() != "manipulability":
        raise InputError(
            f"unknown secondary objective {secondary!r}; valid: manipulability, or a joint motion",
            field="secondary",
        )
    k = 1.0 if gain is None else float(gain)
    if not np.isfinite(k) or k <= 0:
        raise InputError("the gain is a positive number", field="gain")
    if form is Form.SCREW and len(labels) < 6:
        raise InputError(
            "secondary manipulability climbs w of the conventional (or body) rows; with the screw form "
            "select all six rows",
            field="secondary",
        )
    # The body rows are the conventional ones in {n}, reordered (w does not see the order).
    expressed_in = frame if form is Form.BODY else natural if form is Form.CONVENTIONAL else None
    _, grad, singular = manipulability_gradient(state, frame, labels, expressed_in, tol)
    if singular:
        return np.zeros(state.model.n), "manipulability", [SINGULAR_NOTE + ": no secondary motion"]
    return k * grad, "manipulability", []


class _Solver:
    """The SVD of a (scaled) Jacobian with its rank tolerance and damping threshold."""

    def __init__(self, J: np.ndarray, tol: float | None, threshold: float | None) -> None:
        self.U, s_full, self.Vt = np.linalg.svd(J)
        self.s = s_full[: min(J.shape)]
        self.smax, self.smin = float(self.s[0]), float(self.s[-1])
        self.tol = numerics.rank_tolerance(self.smax, tol)
        rel = numerics.DAMPING_RTOL * max(1.0, self.smax)
        self.threshold = rel if threshold is None else float(threshold)
        self.rank = int(np.sum(self.s > self.tol))
        self.null = numerics.null_space(self.s, self.Vt, self.tol)
        self.square = J.shape[0] == J.shape[1]

    def solve(self, b: np.ndarray, method: str, lam: float) -> np.ndarray:
        if method == "exact" and self.square:
            return self.Vt.T @ ((self.U.T @ b) / self.s)  # J^-1 b by the SVD (J square, full rank)
        if method == "exact":  # square in the joints that move the frame (a tree): J^+ is their J^-1
            return numerics.pinv_solve(self.U, self.s, self.Vt, b, self.tol)
        if method == "pinv" or lam == 0.0:
            return numerics.pinv_solve(self.U, self.s, self.Vt, b, self.tol)
        return numerics.damped_solve(self.U, self.s, self.Vt, b, lam)


def _choose(
    svd: _Solver, method: str, damping: float | None, case: str, moving: int, uniform: bool
) -> tuple[str, float, str, list[str]]:
    """The method ``auto`` stands for, the damping, the method's label and notes.

    ``moving``: how many joints move the frame; ``uniform``: the row scales are all equal.
    """
    notes: list[str] = []
    if method == "auto":
        if damping is not None:
            method = "dls"
        elif svd.smin < svd.threshold:
            method = "dls"
            notes.append(f"sigma_min = {svd.smin:.3g} below {svd.threshold:.3g}: near a singularity, damped")
        else:
            method = "exact" if case == "iso-constrained" else "pinv"
    if method == "exact":
        if case != "iso-constrained":
            raise InputError(
                f"an exact solve needs a square J; this one is {case}; use pinv or dls", field="method"
            )
        if svd.rank < svd.s.size:
            raise SingularError(
                f"J is singular (rank {svd.rank} < {svd.s.size}, scaled sigma_min = {svd.smin:.3g}): "
                "no exact solution; use the damped (dls) or pseudo-inverse (pinv) method",
                field="method",
            )
        return method, 0.0, "exact solve J^-1 ẋ", notes
    if method == "pinv":
        return method, 0.0, _pinv_label(svd, moving, uniform), notes
    if damping is None:
        lam = numerics.nakamura_damping(svd.smin, svd.threshold)
        how = f"chosen from scaled sigma_min = {svd.smin:.3g}"
    else:
        lam, how = float(damping), "given"
    return method, lam, f"damped least squares on the scaled J_s, λ = {lam:.4g} ({how})", notes


def _pinv_label(svd: _Solver, moving: int, uniform: bool) -> str:
    """What ``pinv`` computes here: plain minimum norm, least squares (weighted by ``S_r`` unless uniform)."""
    minimum = svd.rank < moving  # a null space of the joints that move the frame: the least |q̇| of many
    if svd.rank == svd.U.shape[0]:  # every task row reachable: no residual to weigh
        return "minimum-norm J^+ ẋ" if minimum else "pseudo-inverse J^+ ẋ"
    words = "minimum-norm least-squares" if minimum else "least-squares"
    if uniform:
        return f"{words} J^+ ẋ"
    return f"{words} (S_r J)^+ S_r ẋ (residual weighted by S_r: linear rows over L, angular rows 1)"


def _secondary(model, secondary, null: np.ndarray, label: str) -> tuple[np.ndarray, str, list[str]]:
    """``(I - J^+ J) q̇_0``: the secondary motion projected into the null space, its label and notes."""
    q0 = model.configuration(secondary, what="secondary")
    if not null.size:
        return np.zeros(model.n), label, ["no null space here: the secondary motion is not applied"]
    sec = null.T @ (null @ q0)
    notes = []
    if np.linalg.norm(sec) < 1e-12 * max(1.0, float(np.linalg.norm(q0))):
        notes.append("the secondary motion is orthogonal to the null space: it adds nothing here")
    return sec, label + " + (I - J^+ J) q̇_0 (secondary motion projected into the null space)", notes
