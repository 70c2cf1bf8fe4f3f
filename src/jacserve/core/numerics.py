r"""The numerical policy of jacserve, in one place: every tolerance with its units, and the helpers.

Units and scaling
    A Jacobian mixes units: its linear rows are [m/rad] (revolute columns) or [m/m] (prismatic),
    its angular rows [rad/rad] or [rad/m]. A threshold on its singular values would change with the
    choice of metres or millimetres. Every rank, singularity and damping decision is therefore
    taken on the *scaled* Jacobian

        ``J_s = S_r J S_c``,  ``S_r = diag(1/L on linear rows, 1 on angular rows)``,
        ``S_c = diag(L on prismatic columns, 1 on revolute and continuous columns)``

    where ``L`` [m] is the arm's characteristic length (:func:`characteristic_length`: its reach,
    the sum of the joint-to-joint distances along the chain). ``J_s`` is dimensionless, and since
    ``L`` scales with the unit of length, ``J_s`` — and every decision taken on it — does not
    depend on that unit. The measures reported for ``J`` itself (its singular values, det,
    manipulability, condition number) keep their units; the scaled singular values are reported
    beside them.

Tolerances (all on the scaled, dimensionless Jacobian unless stated)
    :data:`RANK_RTOL` — a singular value ``s`` counts as zero when ``s <= RANK_RTOL * max(1, s_max)``;
    :data:`DAMPING_RTOL` — inverse velocity switches to damped least squares when
    ``s_min < DAMPING_RTOL * max(1, s_max)``, with Nakamura's damping (:func:`nakamura_damping`);
    :data:`CURVATURE_RTOL` — an eigenvalue of the second-order form of the boundary/interior test
    below this counts as zero; :data:`HESSIAN_STEP` its finite-difference step [rad, or L·rad for a
    prismatic joint]; :data:`CROSSCHECK_RTOL` / :data:`FD_RTOL`, :data:`FD_STEP` — the cross-check's;
    :data:`LP_RTOL` — the force capacity against a linear program.

Scale-aware comparisons (``jacserve check``)
    A comparison folds ``|actual - reference|`` in against ``tol * scale``. Between Pinocchio and
    the native code ``scale = max(1, |reference|)``. A central difference ``(f(x+h) - f(x-h)) / 2h``
    also carries the round-off of the two evaluations, divided by the step: an evaluation errs by
    about ``eps (|x| |f'| + |f|)`` (the argument's own rounding, ``|x|`` large, times the slope,
    and the value's rounding), so :func:`fd_scale` widens the scale to cover
    ``FD_ROUNDOFF * eps (|x| |f'| + |f|) / h`` — a large but legal ``q`` (a continuous joint at
    1e4 rad, a long prismatic stroke) then cannot fail on round-off, while at ordinary ``q`` the
    scale stays ``max(1, |reference|)``. The caller passes the magnitudes in consistent units:
    ``|q|`` [rad or m], ``|J|`` and the value ``|p| + L`` [m] for the Jacobian of forward
    kinematics, and so on.

Placeholder limits
    A ``<limit>`` bound of magnitude ``>=`` :data:`PLACEHOLDER_LIMIT` (9999 rad or m) is how URDFs
    write "no limit" (``±9999``, ``±999999``, ``±1e16``): the joint is read as unlimited, and the
    model's notes (``jacserve info``) say so. 9999 rad is 1591 turns and 9999 m ten kilometres,
    beyond any arm; real multi-turn ranges (±200 rad) and long rails stay limits.

Sampling
    An unlimited revolute or continuous joint is sampled over ``[-pi, pi]`` rad, an unlimited
    prismatic joint over ``[-L, L]`` m (:func:`sampling_range`); a placeholder-limited one is
    unlimited, so it is sampled so too.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import InputError

__all__ = [
    "CROSSCHECK_RTOL",
    "CURVATURE_RTOL",
    "DAMPING_RTOL",
    "FD_ROUNDOFF",
    "FD_RTOL",
    "FD_STEP",
    "HESSIAN_STEP",
    "INVERSE_METHODS",
    "LIMIT_SLACK",
    "LP_RTOL",
    "PLACEHOLDER_LIMIT",
    "RANK_RTOL",
    "UNLIMITED_ANGLE",
    "Scaling",
    "case_of",
    "characteristic_length",
    "damped_solve",
    "fd_scale",
    "minimum_norm",
    "nakamura_damping",
    "null_space",
    "orthonormal",
    "pinv_solve",
    "rank_tolerance",
    "reciprocal",
    "sampling_range",
]

#: The methods of an inverse velocity or acceleration: ``auto`` (exact / minimum-norm /
#: least-squares by the m-vs-n case, damped near a singularity), ``exact``, ``pinv``, ``dls``.
INVERSE_METHODS = ("auto", "exact", "pinv", "dls")

#: Relative rank tolerance on the scaled singular values (dimensionless).
RANK_RTOL = 1e-8
#: Relative threshold on the smallest scaled singular value below which inverse velocity is damped.
DAMPING_RTOL = 1e-2
#: Eigenvalues of the scaled second-order form of the kind test below this count as zero (dimensionless).
CURVATURE_RTOL = 1e-5
#: Central-difference step of the kinematic Hessian [rad; L·rad for a prismatic joint].
HESSIAN_STEP = 1e-3
#: Pinocchio vs the native code: the largest error allowed, scaled by ``max(1, |reference|)``.
CROSSCHECK_RTOL = 1e-9
#: Pinocchio vs central finite differences of forward kinematics, scaled likewise.
FD_RTOL = 1e-6
#: Step of those finite differences [rad or m].
FD_STEP = 1e-6
#: The force capacity vs a linear program (``jacserve check``), scaled by ``max(1, |reference|)``.
LP_RTOL = 1e-7
#: A joint value beyond its limit by more than this [rad or m] is outside the limits.
LIMIT_SLACK = 1e-12
#: Half-range sampled for an unlimited revolute or continuous joint [rad].
UNLIMITED_ANGLE = np.pi
#: A ``<limit>`` bound of this magnitude or more [rad or m] is a placeholder for "no limit".
PLACEHOLDER_LIMIT = 9999.0
#: Safety factor on the round-off estimate of a central difference (:func:`fd_scale`): the few
#: rounded operations of each evaluation, and the margin of a bound that must never be tight.
FD_ROUNDOFF = 16.0
_EPS = float(np.finfo(float).eps)


def case_of(m: int, n: int) -> str:
    """The m-vs-n case: ``iso-constrained`` (m = n), ``redundant`` (n > m), ``deficient`` (n < m)."""
    return "iso-constrained" if m == n else ("redundant" if n > m else "deficient")


def rank_tolerance(s_max: float, tol: float | None = None) -> float:
    """The rank tolerance on scaled singular values: ``tol`` checked, or ``RANK_RTOL * max(1, s_max)``."""
    if tol is None:
        return RANK_RTOL * max(1.0, float(s_max))
    tol = float(tol)
    if not np.isfinite(tol) or tol <= 0:
        raise InputError(f"the rank tolerance must be a positive number, got {tol:g}", field="tol")
    return tol


def characteristic_length(offsets: Sequence[float], travels: Sequence[float] = ()) -> float:
    """The arm's characteristic length ``L`` [m]: the sum of its joint-to-joint distances.

    Args:
        offsets: the length [m] of each joint origin's offset along the chain (``|xyz|``).
        travels: the stroke [m] of each limited prismatic joint on the chain.

    Returns:
        ``sum(offsets) + sum(travels)``, or 1 m for a chain with no length at all (every axis
        through one point: then the linear rows are zero whatever their scale).
    """
    length = float(np.sum(offsets)) + float(np.sum(travels))
    return length if np.isfinite(length) and length > 0 else 1.0


@dataclass(frozen=True)
class Scaling:
    """``J_s = S_r J S_c`` (see the module docstring): the scale of each row and each column.

    Attributes:
        length: the characteristic length ``L`` [m].
        rows: ``(m,)`` diagonal of ``S_r``: ``1/L`` for linear rows, 1 for angular rows.
        cols: ``(n,)`` diagonal of ``S_c``: ``L`` for prismatic columns, 1 otherwise.
    """

    length: float
    rows: np.ndarray
    cols: np.ndarray

    @classmethod
    def of(cls, row_labels: Sequence[str], prismatic: Sequence[bool], length: float) -> Scaling:
        """The scaling of a Jacobian with these row labels (``v*`` linear) and prismatic columns."""
        rows = np.array([1.0 / length if r.startswith("v") else 1.0 for r in row_labels])
        cols = np.where(np.asarray(prismatic, dtype=bool), length, 1.0).astype(float)
        return cls(float(length), rows, cols)

    def matrix(self, J: np.ndarray) -> np.ndarray:
        """``J_s`` of ``J`` ``(m, n)`` or a batch ``(N, m, n)``."""
        return J * self.rows[:, None] * self.cols[None, :]

    def task_direction(self, u_s: np.ndarray) -> np.ndarray:
        """A task direction of ``J_s`` (left singular vector) as a unit direction of ``J``'s rows."""
        return _unit(self.rows * u_s)

    def joint_motion(self, v_s: np.ndarray) -> np.ndarray:
        """A joint motion of ``J_s`` (right singular vector) as a unit joint motion of ``J``'s columns."""
        return _unit(self.cols * v_s)


def _unit(v: np.ndarray) -> np.ndarray:
    norm = float(np.linalg.norm(v))
    return v / norm if norm > 0 else v


def reciprocal(s: np.ndarray, tol: float) -> np.ndarray:
    """``1/s`` where ``s > tol``, 0 elsewhere (the pseudo-inverse of a diagonal)."""
    s = np.asarray(s, dtype=float)
    return np.where(s > tol, 1.0 / np.where(s > tol, s, 1.0), 0.0)


def pinv_solve(U: np.ndarray, s: np.ndarray, Vt: np.ndarray, b: np.ndarray, tol: float) -> np.ndarray:
    """``A^+ b`` from the SVD ``A = U diag(s) V^T`` (singular values at or below ``tol`` dropped).

    The minimum-norm least-squares solution of ``A x = b``.
    """
    k = s.size
    return Vt[:k].T @ (reciprocal(s, tol) * (U[:, :k].T @ b))


def minimum_norm(x: np.ndarray, null: np.ndarray) -> np.ndarray:
    """``x`` less its part in the null space spanned by the orthonormal rows ``null`` ``(d, n)``.

    Of the solutions ``x + N a`` of a linear problem, the one of least Euclidean norm.
    """
    return x - null.T @ (null @ x) if null.size else x


def damped_solve(U: np.ndarray, s: np.ndarray, Vt: np.ndarray, b: np.ndarray, lam: float) -> np.ndarray:
    """Damped least squares ``A^T (A A^T + lam^2 I)^-1 b = V diag(s / (s^2 + lam^2)) U^T b``."""
    k = s.size
    return Vt[:k].T @ (s / (s**2 + lam**2) * (U[:, :k].T @ b))


def nakamura_damping(s_min: float, threshold: float) -> float:
    """Nakamura's damping ``lam = threshold sqrt(1 - (s_min / threshold)^2)`` below the threshold, else 0."""
    if s_min >= threshold:
        return 0.0
    return float(threshold * np.sqrt(max(0.0, 1.0 - (s_min / threshold) ** 2)))


def null_space(s: np.ndarray, Vt: np.ndarray, tol: float) -> np.ndarray:
    """Rows: an orthonormal basis of the null space of ``A`` (``(d, n)``) from its SVD."""
    n = Vt.shape[0]
    keep = [i for i in range(n) if i >= s.size or s[i] <= tol]
    return Vt[keep] if keep else np.zeros((0, n))


def orthonormal(rows: np.ndarray) -> np.ndarray:
    """An orthonormal basis (rows) of the span of ``rows`` ``(d, n)``."""
    if rows.size == 0:
        return rows
    Q, R = np.linalg.qr(rows.T)
    keep = np.abs(np.diag(R)) > 1e-12 * max(1.0, float(np.max(np.abs(R))))
    return Q[:, keep].T


def fd_scale(
    reference: float, argument: float, slope: float, value: float, h: float, tol: float = FD_RTOL
) -> float:
    """The scale of a finite-difference comparison: ``max(1, |reference|, round-off / tol)``.

    Args:
        reference: the largest entry of the derivative compared [units of f per unit x].
        argument: ``|x|``, the largest entry of the point differenced at [rad or m]: an
            evaluation rounds it (a mimic's ``multiplier q + offset``) by about ``eps |x|``.
        slope: how much that rounding moves f: the largest ``|∂f/∂x|`` it goes through.
        value: ``|f|``, the magnitude an evaluation of f errs relative to [units of f].
        h: the step [rad or m].
        tol: the comparison's tolerance (dimensionless).

    Returns:
        The factor the tolerance is multiplied by: ``max(1, |reference|)``, widened where the
        round-off ``FD_ROUNDOFF * eps (|x| |∂f/∂x| + |f|) / h`` would not fit in it.
    """
    roundoff = FD_ROUNDOFF * _EPS * (abs(argument) * abs(slope) + abs(value)) / h
    return max(1.0, abs(reference), roundoff / tol)


def sampling_range(
    lower: np.ndarray, upper: np.ndarray, prismatic: np.ndarray, length: float
) -> tuple[np.ndarray, np.ndarray]:
    """Finite bounds to sample each joint in: its limits, or ``±pi`` rad / ``±L`` m when unlimited."""
    span = np.where(np.asarray(prismatic, dtype=bool), float(length), UNLIMITED_ANGLE)
    lo = np.where(np.isfinite(lower), lower, -span)
    hi = np.where(np.isfinite(upper), upper, span)
    return lo, hi
