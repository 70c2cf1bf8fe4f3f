r"""The warnings of a batch of conventional Jacobians, as :func:`result_warnings.annotate` gives each.

:func:`jacobian_warnings` answers, for ``N`` configurations and their conventional Jacobians, the
``warnings`` that :func:`jacserve.analysis.result_warnings.annotate` adds to each one's
:class:`~jacserve.core.results.JacobianResult`, line for line, without building a result per
configuration:

* **q outside the joint limits**: one vectorised comparison with the limits widened by
  :data:`~jacserve.core.numerics.LIMIT_SLACK` (the test :func:`~result_warnings.limits_warning`
  makes per configuration, element for element); the line itself comes from
  :func:`~result_warnings.limits_warning` for the configurations outside;
* **near a singularity**: the singular values of the scaled, dimensionless ``J_s`` (the
  characteristic-length scaling of :mod:`jacserve.core.numerics`) in one batched SVD — LAPACK's
  routine on each matrix, as the single call runs it on its one matrix: the same values to the
  bit — of every configuration that :func:`clearly_regular` does not prove far from the threshold
  (a batched Cholesky test, a fraction of an SVD's cost: those need no line),
  then, for each configuration whose ``σ_min`` is below the damping threshold
  ``DAMPING_RTOL · max(1, σ_max)``, the line from :func:`~result_warnings.singularity_line`, the
  function the single call words it with. Above the threshold no line is due: the rank is full
  there too, since the rank tolerance ``RANK_RTOL · max(1, σ_max)`` is smaller.

No result carries a damping line (a Jacobian has no damping).
"""

from __future__ import annotations

import numpy as np

from ..core import numerics
from ..core.conventions import Form, select_rows
from ..core.errors import JacserveError
from ..kinematics import svd
from . import result_warnings

__all__ = [
    "AGREEMENT",
    "clearly_regular",
    "jacobian_warnings",
    "singularity_lines",
    "warm_up",
    "warnings_by_index",
]

#: How far above the threshold :func:`clearly_regular` proves σ_min to be (a factor on it): 5 %,
#: against rounding errors of the order of 1e-14 relative to ||J||_F (see there).
_SCREEN_MARGIN = 1.05


def clearly_regular(Js: np.ndarray, rtol: float) -> np.ndarray:
    r"""Which of the matrices ``Js`` ``(N, m, n)`` certainly have ``σ_min > rtol · max(1, σ_max)``.

    ``True`` where a Cholesky factorisation of ``G - c² I`` succeeds, ``G = Js Jsᵀ`` (``m ≤ n``) or
    ``Jsᵀ Js``, ``c = 1.05 · rtol · max(1, ||Js||_F)``, done for the whole batch at once (one
    NumPy step per column, not per matrix). Its success proves ``σ_min² ≥ c² - δ`` with ``δ``, the
    rounding of ``G`` and of the factorisation, below ``1e-14 ||Js||_F²`` (Higham, *Accuracy and
    Stability of Numerical Algorithms*, thm. 10.5); and ``σ_max ≤ ||Js||_F``. So a ``True`` is
    a matrix whose LAPACK singular values pass ``σ_min ≥ rtol · max(1, σ_max)`` with a margin of
    about 5 %, far beyond their own rounding. ``False`` (near the threshold, below it, or NaN)
    says nothing: the caller computes those singular values.
    """
    N, m, n = Js.shape
    G = Js @ np.swapaxes(Js, 1, 2) if m <= n else np.swapaxes(Js, 1, 2) @ Js
    frob2 = np.trace(G, axis1=1, axis2=2)  # ||Js||_F²
    c2 = (_SCREEN_MARGIN * rtol) ** 2 * np.maximum(1.0, frob2)
    ok = svd.shifted_cholesky(G, c2) if N else None  # compiled: the same steps, matrix by matrix
    if ok is None:
        ok = _shifted_cholesky(G, c2)
    return ok & np.isfinite(frob2)


def _shifted_cholesky(G: np.ndarray, c2: np.ndarray) -> np.ndarray:
    """Whether the Cholesky factorisation of each ``G[b] - c2[b] I`` succeeds: NumPy, a step per column."""
    N, k = G.shape[0], G.shape[1]
    A = np.ascontiguousarray(G.transpose(1, 2, 0))  # (k, k, N): each step on whole rows of N values
    A[range(k), range(k)] -= c2
    L = np.zeros_like(A)
    ok = np.ones(N, dtype=bool)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        for j in range(k):
            d = A[j, j] - (L[j, :j] ** 2).sum(axis=0)
            ok &= d > 0  # NaN: not ok
            ljj = np.sqrt(np.where(ok, d, 1.0))
            L[j, j] = ljj
            if j + 1 < k:
                L[j + 1 :, j] = (A[j + 1 :, j] - (L[j + 1 :, :j] * L[j, :j]).sum(axis=1)) / ljj
    return ok


def jacobian_warnings(
    model,
    Q: np.ndarray,
    J: np.ndarray,
    frame: str,
    rows: tuple[str, ...],
    expressed_in: str | None,
    exact=None,
) -> list[list[str]]:
    """The ``warnings`` of each conventional Jacobian result of a batch.

    Args:
        model: the kinematic model (a :class:`~jacserve.robot.Robot`).
        Q: ``(N, n)`` configurations [rad or m], checked.
        J: ``(N, m, n)`` their conventional Jacobians of ``frame``, task rows ``rows`` (labels), rows
            expressed in ``expressed_in``'s axes (``None``: the base).
        frame: the end-effector frame {n}.
        rows: the results' row labels (``vx`` … ``wz``), in ``J``'s row order.
        expressed_in: as the results name it when it is a frame of the model, else ``None``
            (as :func:`~result_warnings.annotate` passes it on).
        exact: optional ``k -> (m, n)`` matrix: configuration ``k``'s Jacobian as the single call
            computes it, where ``J`` holds the batched kernel's (equal to rounding). The screen
            decides on ``J`` (its 5 % margin dwarfs any rounding); every configuration it leaves
            undecided gets ``exact(k)``, written into ``J``, before its singular values are taken.

    Returns:
        One list of lines per configuration, in :func:`~result_warnings.annotate`'s order.
    """
    lines = warnings_by_index(model, Q, J, frame, rows, expressed_in, exact)
    return [list(lines.get(k, ())) for k in range(Q.shape[0])]


def warnings_by_index(
    model,
    Q: np.ndarray,
    J: np.ndarray,
    frame: str,
    rows: tuple[str, ...],
    expressed_in: str | None,
    exact=None,
) -> dict[int, list[str]]:
    """:func:`jacobian_warnings` as ``{k: lines}`` for the configurations that have lines (same arguments).

    The singular values of the configurations the screen leaves undecided are the compiled one-sided
    Jacobi kernel's (:func:`jacserve.kinematics.svd.singular_values`, a fraction of LAPACK's time);
    where a verdict or a printed digit could differ from LAPACK's (:func:`_settled`), LAPACK's
    values, the single call's, decide. Without the kernel (no numba), LAPACK's values throughout.
    """
    lo, hi = model.limits()
    slack = numerics.LIMIT_SLACK
    outside = np.flatnonzero(((Q < lo - slack) | (Q > hi + slack)).any(axis=1)).tolist()
    _, labels = select_rows(rows, Form.CONVENTIONAL)
    near: dict[int, str] | None
    try:
        scale = model.scaling(labels, frame)
        Js = scale.matrix(J)
        # Singular values only where σ_min may be below the threshold: elsewhere no line is due.
        maybe = np.flatnonzero(~clearly_regular(Js, numerics.DAMPING_RTOL))
        if exact is not None and maybe.size:
            J[maybe] = [exact(k) for k in maybe.tolist()]
            Js_maybe = scale.matrix(J[maybe])
        else:
            Js_maybe = Js[maybe]
        near = _near_lines(maybe, Js_maybe, labels, frame)
    except (JacserveError, ValueError, np.linalg.LinAlgError):
        near = None  # the single call decides, one configuration at a time
    out: dict[int, list[str]] = {}
    if near is not None:
        for k, line in near.items():
            out[k] = [line]
    for k in outside:
        lines = [result_warnings.limits_warning(model, Q[k])]
        if near is None:
            try:
                lines.append(_singularity_warning(model, Q, k, frame, rows, expressed_in, J))
            except JacserveError:  # as annotate: no verdict rather than a failure
                pass
        elif k in out:
            lines += out[k]
        out[k] = lines
    if near is None:
        for k in range(Q.shape[0]):
            if k in out:
                continue
            try:
                out[k] = [_singularity_warning(model, Q, k, frame, rows, expressed_in, J)]
            except JacserveError:
                pass
    for k, lines in list(out.items()):
        if len(lines) == 1:
            kept = lines if lines[0] else None
        else:
            kept = [line for i, line in enumerate(lines) if line and line not in lines[:i]]  # unique
        if kept:
            out[k] = kept
        else:
            del out[k]
    return out


def _singularity_warning(model, Q, k, frame, rows, expressed_in, J) -> str:
    """:func:`~result_warnings.singularity_warning` of configuration ``k``, the single call's way."""
    return result_warnings.singularity_warning(model, Q[k], frame, rows, expressed_in, J[k])


#: How far the Jacobi kernel's singular values may be from LAPACK's, at most, as a fraction of
#: ``max(1, σ_max)``: both are backward stable (each value within a small multiple of
#: ``ε σ_max`` of the exact one, by Weyl's inequality; measured apart by ~1e-15 on Jacobians),
#: so ``1e-12`` leaves a margin of three orders of magnitude.
AGREEMENT = 1e-12


def _near_lines(maybe: np.ndarray, Js: np.ndarray, labels, frame: str) -> dict[int, str]:
    """``{k: singularity line}`` of the configurations ``maybe`` (scaled ``Js``) below the threshold."""
    S = svd.singular_values(Js) if maybe.size and svd.backend() == "numba" else None
    if S is None:  # LAPACK's values, the single call's
        S = np.linalg.svd(Js, compute_uv=False)
        settled = np.ones(maybe.size, dtype=bool)
    else:
        settled = _settled(S)
        if not settled.all():  # a verdict or a digit in doubt: LAPACK's values decide
            S[~settled] = np.linalg.svd(Js[~settled], compute_uv=False)
    smax, smin = S[:, 0], S[:, -1]
    below = np.flatnonzero(~(smin >= numerics.DAMPING_RTOL * np.maximum(1.0, smax)))  # NaN included
    return dict(zip(maybe[below].tolist(), singularity_lines(S[below], labels, frame)))


def _settled(S: np.ndarray) -> np.ndarray:
    """Which rows of Jacobi singular values ``S`` ``(K, r)`` give LAPACK's line whatever LAPACK's values are.

    LAPACK's values lie within ``d = AGREEMENT · max(1, σ_max)`` of these. A row is settled when
    every decision of :func:`~result_warnings.singularity_line` and of the threshold test comes
    out the same anywhere in those intervals: each value is farther than the thresholds' own
    movement from the rank tolerance, ``σ_min`` is clear of the damping threshold, and for a
    ``near a singularity`` line, ``σ_min`` and the threshold print the same 3 digits at both ends
    (rounding to 3 digits is monotonic, so the ends decide). Non-finite rows are never settled.
    """
    K = S.shape[0]
    if K == 0:
        return np.ones(0, dtype=bool)
    smax, smin = S[:, 0], S[:, -1]
    d = AGREEMENT * np.maximum(1.0, np.abs(smax))
    floor_lo, floor_hi = np.maximum(1.0, smax - d), np.maximum(1.0, smax + d)
    with np.errstate(invalid="ignore"):
        rank_lo = numerics.RANK_RTOL * floor_lo
        rank_hi = numerics.RANK_RTOL * floor_hi
        above_rank = S - d[:, None] > rank_hi[:, None]
        clear_of_rank = (above_rank | (S + d[:, None] <= rank_lo[:, None])).all(axis=1)
        thr_lo = numerics.DAMPING_RTOL * floor_lo
        thr_hi = numerics.DAMPING_RTOL * floor_hi
        surely_below = smin + d < thr_lo
        surely_above = smin - d >= thr_hi
        full_rank = above_rank.all(axis=1)
    ok = np.isfinite(S).all(axis=1) & clear_of_rank & (surely_below | surely_above)
    # A "near a singularity" line prints σ_min and the threshold: the same digits at both ends.
    printed = np.flatnonzero(ok & surely_below & full_rank)
    a, b = smin[printed] - d[printed], smin[printed] + d[printed]
    doubt = ~(_same_digits(a, b) & _same_digits(thr_lo[printed], thr_hi[printed]))
    for i in np.flatnonzero(doubt).tolist():  # near a rounding boundary (rare): as the lines print them
        k = printed[i]
        if f"{a[i]:.3g}" != f"{b[i]:.3g}" or f"{thr_lo[k]:.3g}" != f"{thr_hi[k]:.3g}":
            ok[k] = False
    return ok


#: How far from a rounding boundary (a tie between two 3-digit values) :func:`_same_digits` wants
#: both ends, in units of the third digit: far beyond the rounding of its own arithmetic (~1e-13).
_DIGIT_MARGIN = 1e-6


def _same_digits(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Where positive ``a <= b`` certainly print the same ``.3g`` digits; ``False`` says nothing.

    Both are scaled to ``[100, 1000)`` by the same power of ten (from ``b``); rounded to an integer
    they give the three digits. ``True`` where they round to the same integer, each at least
    :data:`_DIGIT_MARGIN` from a tie, both inside the decade: then every number between them
    prints those digits with that exponent.
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        f = 10.0 ** (2.0 - np.floor(np.log10(b)))
        sa, sb = a * f, b * f
        ka, kb = np.floor(sa + 0.5), np.floor(sb + 0.5)
        return (
            (ka == kb)
            & (sa + 0.5 - ka > _DIGIT_MARGIN)
            & (ka + 0.5 - sb > _DIGIT_MARGIN)
            & (sa > 100.0 + _DIGIT_MARGIN)
            & (sb < 999.5 - _DIGIT_MARGIN)
            & (a > 0)
        )


def warm_up() -> None:
    """Compile or load (numba's disk cache) the kernels :func:`warnings_by_index` uses, now."""
    svd.singular_values(np.eye(6)[None])
    clearly_regular(np.eye(6)[None], numerics.DAMPING_RTOL)


def singularity_lines(S: np.ndarray, labels, frame: str) -> list[str]:
    """:func:`~result_warnings.singularity_line` of each row of ``S`` ``(K, r)`` (descending), batched.

    The rank and the damping threshold are found for all rows at once, with the same IEEE
    operations as the single function (``RANK_RTOL · max(1, σ_max)``, ``DAMPING_RTOL · max(1,
    σ_max)``); only the wording is one f-string per line. A row with a non-finite value goes to
    :func:`~result_warnings.singularity_line` itself (Python's ``max`` and NumPy's differ on NaN).
    """
    K, r = S.shape
    if K == 0:
        return []
    smax = S[:, 0]
    floor = np.maximum(1.0, smax)
    ranks = (S > (numerics.RANK_RTOL * floor)[:, None]).sum(axis=1).tolist()
    thresholds = (numerics.DAMPING_RTOL * floor).tolist()
    smins = S[:, -1].tolist()
    finite = np.isfinite(S).all(axis=1).tolist()
    where = f"rows {','.join(labels)} of {frame}"
    out = []
    for k in range(K):
        rank, smin, threshold = ranks[k], smins[k], thresholds[k]
        if not finite[k]:
            out.append(result_warnings.singularity_line(S[k], labels, frame))
        elif rank < r:
            out.append(
                f"at a singularity: rank {rank} < {r} ({where}); some task velocities cannot be "
                "produced and some tip forces need no torque"
            )
        elif smin < threshold:
            out.append(
                f"near a singularity: scaled σ_min = {smin:.3g} below {threshold:.3g} ({where}); joint "
                "rates for some task velocities are large there"
            )
        else:
            out.append("")
    return out
