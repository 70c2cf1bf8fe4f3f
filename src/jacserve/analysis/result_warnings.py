r"""The warnings every result carries: q outside the joint limits, near a singularity, damping applied.

:func:`annotate` reads what a result says about itself — its configuration ``q``, its ``frame``,
its task ``rows`` (when they are rows of the conventional form), ``damping`` — and adds one line
per concern to its ``warnings`` (:class:`jacserve.core.results` gives every result the field):

* **q outside the joint limits**: each joint whose value is beyond its URDF limits (by more than
  :data:`~jacserve.core.numerics.LIMIT_SLACK`), with the value and the range;
* **near a singularity**: the smallest singular value of the scaled, dimensionless conventional
  Jacobian ``J_s`` of the frame (its task rows; the model's default rows when the result has none
  of the conventional form) below the damping threshold ``DAMPING_RTOL · max(1, σ_max)`` of
  :mod:`jacserve.core.numerics` — the threshold where inverse velocity switches to damping;
  at a singularity (rank below min(m, n)) it says so;
* **damping applied**: a result solved by damped least squares (``damping`` > 0), with λ.

Only the result's own fields are read, so any result type gets the same treatment, including
ones added later. A result without ``q`` and ``frame`` (a sweep's summary, a transform) is
returned as it is.

:class:`DeferredWarnings` is the same for the conventional Jacobians of one request, as a recipe
that a result keeps until its ``warnings`` are first read (:class:`jacserve.core.result_base._Warnings`):
the single Jacobian calls (:mod:`jacserve.kinematics.single`) leave their warnings so. It holds the
joint limits and the scaling of the request, not the model: a result never keeps its robot alive.
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core import numerics
from ..core.conventions import Form, row_labels, select_rows
from ..core.errors import JacserveError
from ..core.results import JacobianResult
from ..kinematics.jacobian import jacobian_matrix

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.model import KinematicModel

__all__ = [
    "DeferredWarnings",
    "annotate",
    "damping_warning",
    "deferred_warnings",
    "limits_warning",
    "singularity_line",
    "singularity_warning",
]

_CONVENTIONAL_ROWS = frozenset(row_labels(Form.CONVENTIONAL))
_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # model -> {key: value}


def _cached(model: KinematicModel, key, make):
    """A value computed once per model (limits, row selections, scalings: fixed once it is loaded)."""
    per_model = _CACHE.get(model)
    if per_model is None:
        per_model = _CACHE[model] = {}
    if key not in per_model:
        per_model[key] = make()
    return per_model[key]


class _JointLimits:
    """A model's joint limits as the limits warning reads them: ranges, names, units."""

    __slots__ = ("hi", "lo", "names", "units")

    def __init__(self, model: KinematicModel) -> None:
        self.lo, self.hi = model.limits()
        self.names = model.joint_names
        self.units = tuple("m" if j.type == "prismatic" else "rad" for j in model.joints)

    def line(self, q: np.ndarray) -> str:
        """:func:`limits_warning`'s line for ``q``."""
        lo, hi, slack = self.lo, self.hi, numerics.LIMIT_SLACK
        outside = np.flatnonzero((q < lo - slack) | (q > hi + slack))
        if not outside.size:
            return ""
        parts = [
            f"{self.names[i]} = {q[i]:.6g} not in [{lo[i]:.6g}, {hi[i]:.6g}] {self.units[i]}" for i in outside
        ]
        return "q outside the joint limits: " + "; ".join(parts)


def limits_warning(model: KinematicModel, q: np.ndarray) -> str:
    """``q outside the joint limits: …`` naming each joint, its value and range; ``""`` when within."""
    return _cached(model, "joint limits", lambda: _JointLimits(model)).line(q)


def singularity_warning(
    model: KinematicModel,
    q: np.ndarray,
    frame: str,
    rows=None,
    expressed_in: str | None = None,
    J: np.ndarray | None = None,
) -> str:
    """``near a singularity: …`` when the scaled σ_min of the task Jacobian is below the threshold.

    ``J``: that task Jacobian when the caller has it already (conventional form, these rows).
    """
    key = rows if rows is None or isinstance(rows, (str, tuple)) else tuple(rows)
    idx, labels = _cached(model, ("rows", key), lambda: select_rows(rows, Form.CONVENTIONAL))
    if J is None:
        J = jacobian_matrix(model.state(q), frame, Form.CONVENTIONAL, expressed_in)[list(idx)]
    scale = _cached(model, ("scaling", labels, frame), lambda: model.scaling(labels, frame))
    return singularity_line(np.linalg.svd(scale.matrix(J), compute_uv=False), labels, frame)


def singularity_line(s: np.ndarray, labels, frame: str) -> str:
    """:func:`singularity_warning`'s line from the scaled singular values ``s`` (descending) of ``J_s``."""
    values = s.tolist()  # Python floats: a few comparisons without a NumPy call each
    smax, smin = values[0], values[-1]
    tol = numerics.rank_tolerance(smax)
    rank = sum(1 for v in values if v > tol)
    where = f"rows {','.join(labels)} of {frame}"
    if rank < s.size:
        return (
            f"at a singularity: rank {rank} < {s.size} ({where}); some task velocities cannot be "
            "produced and some tip forces need no torque"
        )
    threshold = numerics.DAMPING_RTOL * max(1.0, smax)
    if smin < threshold:
        return (
            f"near a singularity: scaled σ_min = {smin:.3g} below {threshold:.3g} ({where}); joint rates "
            "for some task velocities are large there"
        )
    return ""


def damping_warning(damping: float) -> str:
    """``damping applied: …`` for a damped least-squares solution (λ > 0); ``""`` otherwise."""
    if not damping or not np.isfinite(damping) or damping <= 0:
        return ""
    return (
        f"damping applied: damped least squares with λ = {damping:.4g}, so the solution trades "
        "accuracy (see residual) for bounded joint rates"
    )


def _task_rows(model: KinematicModel, result: Any):
    """The result's rows when they are conventional-form rows of the conventional form, else the model's.

    A result of selected wrench or force components (inverse statics, force capacity) says its
    rows as ``task_rows``: the twist rows they pair with.
    """
    rows = getattr(result, "task_rows", None) or getattr(result, "rows", None)  # a wrench's: its twist rows
    form = getattr(result, "form", "conventional")
    if form in ("screw", "body") and rows and set(rows) == _CONVENTIONAL_ROWS:
        # All six rows of another twist form: an invertible 6×6 transform of the conventional six
        # (Ad of a pose, a block swap), so their rank and singular directions are the same.
        return row_labels(Form.CONVENTIONAL), None
    if form == "conventional" and rows and set(rows) <= _CONVENTIONAL_ROWS:
        expressed_in = getattr(result, "expressed_in", None)
        return rows, expressed_in if expressed_in in model.frames else None
    return model.default_rows, None


def annotate(model: KinematicModel, result: Any):
    """``result`` with its warnings (see the module docstring) added; itself when it has no q and frame."""
    q, frame = getattr(result, "q", None), getattr(result, "frame", None)
    if not hasattr(result, "with_warnings"):
        return result
    lines = []
    damping = getattr(result, "damping", None)
    if isinstance(damping, (int, float)):
        lines.append(damping_warning(float(damping)))
    if isinstance(q, np.ndarray) and q.shape == (model.n,) and isinstance(frame, str):
        lines.insert(0, limits_warning(model, q))
        rows, expressed_in = _task_rows(model, result)
        # A conventional Jacobian result is its own task J (a J̇ result's matrix is not J).
        matrix = result.matrix if isinstance(result, JacobianResult) else None
        own = matrix if rows is getattr(result, "rows", None) and isinstance(matrix, np.ndarray) else None
        try:
            lines.insert(1, singularity_warning(model, q, frame, rows, expressed_in, own))
        except JacserveError:  # rows the frame's Jacobian cannot take: no verdict rather than a failure
            pass
    return result.with_warnings(*lines)


class DeferredWarnings:
    """The warnings of a conventional Jacobian result of one request, computed from the result alone.

    Called with a :class:`~jacserve.core.results.JacobianResult` of the request (its ``q``, its
    ``matrix``: the conventional task Jacobian itself), it gives the lines :func:`annotate` adds to
    that result, in the same order: q outside the joint limits, near or at a singularity.
    """

    __slots__ = ("_frame", "_labels", "_limits", "_scale")

    def __init__(self, model: KinematicModel, frame: str, labels: tuple[str, ...]) -> None:
        self._limits = _cached(model, "joint limits", lambda: _JointLimits(model))
        self._scale = _cached(model, ("scaling", labels, frame), lambda: model.scaling(labels, frame))
        self._frame, self._labels = frame, labels

    def __call__(self, result: JacobianResult) -> tuple[str, ...]:
        """The result's warning lines (none: ``()``)."""
        s = np.linalg.svd(self._scale.matrix(result.matrix), compute_uv=False)
        lines = (self._limits.line(result.q), singularity_line(s, self._labels, self._frame))
        return tuple(dict.fromkeys(line for line in lines if line))


def deferred_warnings(model: KinematicModel, frame: str, form: str, rows: tuple[str, ...]):
    """The :class:`DeferredWarnings` of a Jacobian request; ``None`` unless its form is conventional.

    (Another form's warnings read the conventional Jacobian at q, which the result does not hold:
    :func:`annotate` computes them.)
    """
    if form != Form.CONVENTIONAL.value or not set(rows) <= _CONVENTIONAL_ROWS:
        return None
    return DeferredWarnings(model, frame, tuple(rows))
