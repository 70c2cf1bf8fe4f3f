r"""Batched singular values and determinants of small matrices, on a compiled kernel.

:func:`singular_values` gives, for a batch ``A`` ``(N, m, n)``, the singular values ``(N, min(m, n))``
in descending order of ``diag(row_scale) A[:, rows] diag(col_scale)``: the Jacobian itself, its
dimensionless ``J_s = S_r J S_c`` (:mod:`jacserve.core.numerics`) or a block of its rows, without
forming a copy. :func:`determinants` gives ``det A`` of square matrices.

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

__all__ = ["backend", "determinants", "singular_values", "volumes"]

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
