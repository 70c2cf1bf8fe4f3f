r"""Batched singular values and determinants of small matrices, on a compiled kernel.

:func:`singular_values` gives, for a batch ``A`` ``(N, m, n)``, the singular values ``(N, min(m, n))``
in descending order of ``diag(row_scale) A[:, rows] diag(col_scale)``: the Jacobian itself, its
dimensionless ``J_s = S_r J S_c`` (:mod:`jacserve.core.numerics`) or a block of its rows, without
forming a copy. :func:`determinants` gives ``det A`` of square matrices. :func:`measures` gives what
a sweep chunk needs (σ_max, σ_min, Π σ, the bounds on the scaled rank, det, the volumes of row
blocks) from one pass over the batch.

The kernels (:mod:`jacserve.kinematics._svdkernels`: one-sided Jacobi on the matrix itself, so
``σ_min`` keeps an error of a few ``ε σ_max`` rather than the ``ε σ_max² / σ_min`` of an eigen
decomposition of ``J Jᵀ``; Householder QR for ``det`` and for the product of the singular values)
run on the batched fast path's numba threads. Where numba is not available or
``JACSERVE_DISABLE_NUMBA=1`` is set (see :func:`jacserve.kinematics.fast.backend`), the same calls
run ``np.linalg.svd(..., compute_uv=False)`` and ``np.linalg.det``.
"""

from __future__ import annotations

import numpy as np

from . import fast

__all__ = ["backend", "determinants", "measures", "shifted_cholesky", "singular_values", "volumes"]

_kernels: dict = {}


def _load():
    """The compiled kernels, or ``None`` where the fast path runs on NumPy."""
    if fast.backend() != "numba":
        return None
    if "module" not in _kernels:
        try:
            from . import _svdkernels
        except Exception:  # numba broken for this kernel: NumPy from now on
            _svdkernels = None
        _kernels["module"] = _svdkernels
    return _kernels["module"]


def backend() -> str:
    """``"numba"`` when the compiled kernels run, ``"numpy"`` when LAPACK stands in."""
    return "numba" if _load() is not None else "numpy"


def _launch(kernel, args: tuple, N: int, chunk: int) -> None:
    """``kernel(*args, ntasks)`` on the fast path's threads, load-balanced like its own kernels."""
    from . import _fastkernels

    with fast.kernel_lock():
        _fastkernels.launch(kernel, args, N, chunk)


def singular_values(
    A: np.ndarray, rows=None, row_scale=None, col_scale=None, native: bool = False
) -> np.ndarray:
    """Singular values ``(N, min(m', n))``, descending, of ``diag(row_scale) A[:, rows] diag(col_scale)``.

    Args:
        A: ``(N, m, n)`` matrices (float64; any units: the values carry the entries' units).
        rows: indices of the rows to keep, in order (default all ``m``).
        row_scale: ``(m',)`` factors of the kept rows (default 1).
        col_scale: ``(n,)`` factors of the columns (default 1).
        native: use ``np.linalg.svd`` even where the compiled kernel is available.
    """
    A = np.ascontiguousarray(A, dtype=np.float64)
    N, m, n = A.shape
    rsel = np.arange(m, dtype=np.int64) if rows is None else np.asarray(rows, dtype=np.int64)
    rs = np.ones(rsel.size) if row_scale is None else np.asarray(row_scale, dtype=np.float64)
    cs = np.ones(n) if col_scale is None else np.asarray(col_scale, dtype=np.float64)
    P = min(rsel.size, n)
    kernels = None if native else _load()
    if kernels is None or N == 0 or P == 0:
        M = A[:, rsel] * rs[:, None] * cs[None, :]
        return np.linalg.svd(M, compute_uv=False) if N else np.empty((0, P))
    out = np.empty((N, P))
    _launch(kernels.singular_values_kernel, (A, rsel, rs, cs, out, kernels.B), N, kernels.B)
    return out


def shifted_cholesky(G: np.ndarray, c2: np.ndarray) -> np.ndarray | None:
    """Whether the Cholesky factorisation of each ``G[b] - c2[b] I`` succeeds, or ``None`` without the kernel.

    ``G`` ``(N, k, k)`` symmetric float64, ``c2`` ``(N,)``: the compiled steps of
    :func:`jacserve.analysis.batch_warnings.clearly_regular`'s screen (its NumPy loop is the
    reference, and what runs where this answers ``None``), the same verdicts to the bit.
    """
    kernels = _load()
    if kernels is None:
        return None
    ok = np.empty(G.shape[0], dtype=np.bool_)
    kernels.shifted_cholesky_kernel(
        np.ascontiguousarray(G, dtype=np.float64), np.ascontiguousarray(c2, dtype=np.float64), ok
    )
    return ok


def determinants(A: np.ndarray, native: bool = False) -> np.ndarray:
    """``det A[i]`` ``(N,)`` of square matrices ``A`` ``(N, n, n)`` (Householder QR)."""
    A = np.ascontiguousarray(A, dtype=np.float64)
    kernels = None if native else _load()
    if kernels is None or A.shape[0] == 0:
        return np.linalg.det(A)
    N, n = A.shape[0], A.shape[1]
    if A.shape[2] != n:
        raise ValueError(f"determinants of square matrices only, got {A.shape[1:]}")
    out = np.empty(N)
    rsel, ones = np.arange(n, dtype=np.int64), np.ones(n)
    _launch(kernels.product_kernel, (A, rsel, ones, ones, True, out, kernels.B), N, kernels.B)
    return out


def volumes(A: np.ndarray, rows=None, row_scale=None, col_scale=None, native: bool = False) -> np.ndarray:
    """``Π σ_i`` ``(N,)`` of ``diag(row_scale) A[:, rows] diag(col_scale)`` (as :func:`singular_values`).

    The product of the singular values (``√det(M Mᵀ)`` for a wide ``M``), by a thin QR: what the
    manipulability of a block of rows costs without its SVD.
    """
    A = np.ascontiguousarray(A, dtype=np.float64)
    N, m, n = A.shape
    rsel = np.arange(m, dtype=np.int64) if rows is None else np.asarray(rows, dtype=np.int64)
    rs = np.ones(rsel.size) if row_scale is None else np.asarray(row_scale, dtype=np.float64)
    cs = np.ones(n) if col_scale is None else np.asarray(col_scale, dtype=np.float64)
    kernels = None if native else _load()
    if kernels is None or N == 0 or rsel.size == 0:
        M = A[:, rsel] * rs[:, None] * cs[None, :]
        return np.prod(np.linalg.svd(M, compute_uv=False), axis=1) if N else np.empty(0)
    out = np.empty(N)
    _launch(kernels.product_kernel, (A, rsel, rs, cs, False, out, kernels.B), N, kernels.B)
    return out


def measures(
    A: np.ndarray,
    bounds: tuple[float, float],
    rtol: float,
    det: bool = False,
    translation_rows=(),
    rotation_rows=(),
    native: bool = False,
) -> dict[str, np.ndarray]:
    """The measures of a sweep chunk from one pass over ``A`` ``(N, m, n)``: σ, products, rank bounds.

    Returns ``sigma_max``, ``sigma_min``, ``manipulability`` (``Π σ``, the product in descending
    order), ``counted`` and ``unsure`` (the rank of the scaled ``J_s`` where the bounds
    ``(d_lo, d_hi)`` with ``σ_i(J) d_lo <= σ_i(J_s) <= σ_i(J) d_hi`` decide it: the singular values
    certainly above ``rtol max(1, σ_max(J_s))``, and where that count may be wrong), ``det`` (with
    ``det``; square ``A``), ``translation`` and ``rotation`` (``Π σ`` of those rows; absent when no
    rows are given). Each equals :func:`singular_values`, :func:`determinants` and :func:`volumes`
    bit for bit: the same kernels, run in one launch on each chunk of matrices while it is in cache.
    """
    A = np.ascontiguousarray(A, dtype=np.float64)
    N, m, n = A.shape
    trows = np.asarray(translation_rows, dtype=np.int64)
    rrows = np.asarray(rotation_rows, dtype=np.int64)
    kernels = None if native else _load()
    if kernels is None or N == 0 or min(m, n) == 0:
        return _measures_numpy(A, bounds, rtol, det, trows, rrows, native)
    if det and m != n:
        raise ValueError(f"determinants of square matrices only, got {A.shape[1:]}")
    out = np.empty((8, N))
    d_lo, d_hi = float(bounds[0]), float(bounds[1])
    args = (A, d_lo, d_hi, float(rtol), bool(det), trows, rrows, out, kernels.B)
    _launch(kernels.measures_kernel, args, N, kernels.B)
    names = (
        "sigma_max",
        "sigma_min",
        "manipulability",
        "counted",
        "unsure",
        "det",
        "translation",
        "rotation",
    )
    res = {k: v for k, v in zip(names, out, strict=True)}
    res["counted"], res["unsure"] = res["counted"].astype(np.int64), res["unsure"] != 0.0
    return _drop_absent(res, det, trows, rrows)


def _measures_numpy(A, bounds, rtol, det, trows, rrows, native) -> dict[str, np.ndarray]:
    """:func:`measures` from the separate calls (LAPACK where the kernels do not run)."""
    S = singular_values(A, native=native)
    d_lo, d_hi = bounds
    lo, hi = S * d_lo, S * d_hi
    above = lo > rtol * np.maximum(1.0, hi[:, :1])  # certainly counted
    below = hi <= rtol * np.maximum(1.0, lo[:, :1])  # certainly not counted
    res = {
        "sigma_max": S[:, 0] if S.shape[1] else np.full(len(A), np.nan),
        "sigma_min": S[:, -1] if S.shape[1] else np.full(len(A), np.nan),
        "manipulability": np.prod(S, axis=1),
        "counted": np.sum(above, axis=1).astype(np.int64),
        "unsure": ~np.all(above | below, axis=1),
    }
    if det:
        res["det"] = determinants(A, native=native)
    if trows.size:
        res["translation"] = volumes(A, rows=trows, native=native)
    if rrows.size:
        res["rotation"] = volumes(A, rows=rrows, native=native)
    return _drop_absent(res, det, trows, rrows)


def _drop_absent(res: dict, det: bool, trows: np.ndarray, rrows: np.ndarray) -> dict[str, np.ndarray]:
    for key, present in (("det", det), ("translation", trows.size), ("rotation", rrows.size)):
        if not present:
            res.pop(key, None)
    return res
