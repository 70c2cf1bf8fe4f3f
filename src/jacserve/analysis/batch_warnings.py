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
from . import result_warnings

__all__ = ["clearly_regular", "jacobian_warnings", "singularity_lines"]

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
    k = G.shape[1]
    frob2 = np.trace(G, axis1=1, axis2=2)  # ||Js||_F²
    c2 = (_SCREEN_MARGIN * rtol) ** 2 * np.maximum(1.0, frob2)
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
    return ok & np.isfinite(frob2)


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
    lo, hi = model.limits()
    slack = numerics.LIMIT_SLACK
    outside = ((Q < lo - slack) | (Q > hi + slack)).any(axis=1)
    _, labels = select_rows(rows, Form.CONVENTIONAL)
    N = Q.shape[0]
    try:
        scale = model.scaling(labels, frame)
        Js = scale.matrix(J)
        # LAPACK's SVD only where σ_min may be below the threshold: elsewhere no line is due.
        maybe = np.flatnonzero(~clearly_regular(Js, numerics.DAMPING_RTOL))
        if exact is not None and maybe.size:
            for k in maybe.tolist():
                J[k] = exact(k)
            Js_maybe = scale.matrix(J[maybe])
        else:
            Js_maybe = Js[maybe]
        s_maybe = np.linalg.svd(Js_maybe, compute_uv=False)  # (K, min(m, n)), descending
    except (JacserveError, ValueError, np.linalg.LinAlgError):
        s_maybe = None  # the single call decides, one configuration at a time
    near = np.zeros(N, dtype=bool)
    line_of: dict[int, str] = {}
    if s_maybe is not None:
        smax, smin = s_maybe[:, 0], s_maybe[:, -1]
        below = ~(smin >= numerics.DAMPING_RTOL * np.maximum(1.0, smax))  # NaN included
        near[maybe[below]] = True
        line_of = dict(zip(maybe[below].tolist(), singularity_lines(s_maybe[below], labels, frame)))
    else:
        near[:] = True
    out: list[list[str]] = [[] for _ in range(N)]
    for k in np.flatnonzero(outside | near).tolist():
        lines = []
        if outside[k]:
            lines.append(result_warnings.limits_warning(model, Q[k]))
        if near[k] and s_maybe is not None:
            lines.append(line_of[k])
        elif near[k]:
            try:
                line = result_warnings.singularity_warning(model, Q[k], frame, rows, expressed_in, J[k])
                lines.append(line)
            except JacserveError:  # as annotate: no verdict rather than a failure
                pass
        out[k] = [line for i, line in enumerate(lines) if line and line not in lines[:i]]  # unique, in order
    return out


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
