r"""numba kernels of :mod:`jacserve.kinematics.svd` (imported by it on first use; this imports numba).

Singular values by the one-sided Jacobi method (Hestenes): the columns of the working matrix ``X``
(``A`` itself, or ``Aᵀ`` when ``A`` is wide, so that there are ``P = min(m, n)`` columns of length
``L = max(m, n)``) are rotated pairwise until they are mutually orthogonal; the singular values
are then their norms. A pair ``(x_p, x_q)`` with ``α = |x_p|²``, ``β = |x_q|²``, ``γ = x_p · x_q`` is
rotated when ``γ² > (L ε)² αβ`` by the rotation that zeroes ``γ``::

    ζ = (β - α) / (2γ),  t = sign(ζ) / (|ζ| + √(1 + ζ²)),  c = 1 / √(1 + t²),  s = c t
    x_p <- c x_p - s x_q,   x_q <- s x_p + c x_q

computed as ``d = β - α``, ``r = √(d² + 4γ²)``, ``u = |d| + r``, ``w = 1 / (u r)``,
``t = sign(d) 2γ r w``, ``c = √(u² w / 2)`` (the same values: ``1 + t² = 2r / u``): two square
roots and one division per rotation, the costliest instructions of the sweep.

It works on ``X`` itself, never on ``XᵀX`` (whose small eigenvalues would carry an absolute error of
``ε σ_max²``, i.e. a relative error of ``ε (σ_max / σ_min)²`` in ``σ_min``): each singular value comes
out with an error of a few ``ε σ_max`` at most, and of a few ``ε σ_i`` for matrices whose ill
conditioning is in the scaling of their columns.

Layout: as in :mod:`jacserve.kinematics._fastkernels`, a task owns chunks of :data:`B` matrices held
component-major (entry i of column c of matrix b at ``X[(c L + i) B + b]``), so that every loop over
``b`` is straight-line SIMD code; a matrix that needs no more rotation is rotated by ``c = 1, s = 0``
(an exact no-op), so each matrix's result is the one it would have alone. A chunk sweeps until no
matrix of it rotates, or until a sweep whose rotations were all small (``|γ| <= δ √(αβ)``, ``δ =``
:data:`_SMALL` ``= 1e-8``): cyclic Jacobi converges quadratically, so the next sweep would meet
``|γ| ~ δ² √(αβ) = 1e-16 √(αβ)``, at or below the threshold, and rotate nothing or next to nothing
(a change below the values' rounding); that check sweep is skipped (6 sweeps instead of 7 for UR5
Jacobians; at most :data:`MAX_SWEEPS`). Columns of length ``L = 6`` (a 6-row Jacobian, or 6 joints:
the usual case) take a specialised branch that forms each dot product and applies each rotation in
one pass over the lanes, the sums held in registers and added in the same
order as the general loops (the same bits, ~20% less time: fewer loads and stores of the scratch).

Determinants and volumes (the product of the singular values, e.g. a manipulability): Householder
QR in the same layout, ``det = det Q Π r_kk`` and ``Π σ = Π |r_kk|``.

A sweep's measures (:func:`measures_kernel`): each chunk of matrices is loaded once into the
layout, its singular values, their product and the rank bounds are formed, then ``det`` and the
row-block volumes from the same chunk while it is in cache — one launch, the numbers of the
separate kernels bit for bit.

Every kernel is ``fastmath=False``: IEEE results.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = [
    "MAX_SWEEPS",
    "B",
    "measures_kernel",
    "product_kernel",
    "shifted_cholesky_kernel",
    "singular_values_kernel",
]

#: Matrices per chunk.
B = 64
#: Sweeps after which a chunk stops rotating (6×6 matrices converge in 5 to 8).
MAX_SWEEPS = 40
_EPS = 2.220446049250313e-16
#: A sweep whose rotations all have ``|γ| <= δ √(αβ)`` is the last one (see :func:`_jacobi`).
_SMALL = 1e-8
_LARGE_SHIFT = 20  # rotations per sweep (B lanes x P²/2 pairs) below 2**20; more only sweeps on


@njit(cache=True, fastmath=False, error_model="numpy")
def _load(A, i0, nb, rsel, rs, cs, wide, L, P, X):
    """Matrices ``i0 .. i0+nb-1`` (rows ``rsel``, scaled by ``rs`` and ``cs``) as columns of ``X``."""
    m = rsel.shape[0]
    n = cs.shape[0]
    for r in range(m):
        for c in range(n):
            k = (r * L + c) * B if wide else (c * L + r) * B  # X = Aᵀ: column r, entry c; X = A: c, r
            src = A[i0 : i0 + nb, rsel[r], c]
            for b in range(nb):  # stores in a row of X: one vector store per 4 or 8 matrices
                X[k + b] = src[b] * rs[r] * cs[c]
    for b in range(nb, B):
        for k in range(P * L):
            X[k * B + b] = 0.0


@njit(cache=True, fastmath=False, error_model="numpy")
def _norms(X, L, P, NRM, lanes) -> None:
    """``NRM[c B + b] = |x_c|²`` of every column c of every matrix b of the chunk."""
    for c in range(P):
        if L == 6:  # one pass, the sum in registers, in the same order
            x = X[c * L * B : (c + 1) * L * B]
            for b in range(lanes):
                acc = 0.0 + x[b] * x[b]
                acc += x[B + b] * x[B + b]
                acc += x[2 * B + b] * x[2 * B + b]
                acc += x[3 * B + b] * x[3 * B + b]
                acc += x[4 * B + b] * x[4 * B + b]
                NRM[c * B + b] = acc + x[5 * B + b] * x[5 * B + b]
            continue
        for b in range(lanes):
            NRM[c * B + b] = 0.0
        for i in range(L):
            x = X[(c * L + i) * B : (c * L + i + 1) * B]
            for b in range(lanes):
                NRM[c * B + b] += x[b] * x[b]


@njit(cache=True, fastmath=False, error_model="numpy")
def _rotate_pair(xp, xq, L, tol2, R, ap, aq, lanes) -> int:
    """One Jacobi rotation of columns ``xp``, ``xq`` of every matrix of the chunk.

    Returns how many matrices rotated plus, shifted by :data:`_LARGE_SHIFT` bits, how many of them
    by a large rotation (``|γ| > δ √(αβ)``, :data:`_SMALL`): one integer (a tuple costs ~10%).

    ``ap``, ``aq`` hold ``α = |x_p|²``, ``β = |x_q|²`` (from :func:`_norms` at the start of the
    sweep), updated here as ``α - t γ``, ``β + t γ``: they only choose the angle and the threshold;
    ``γ`` is always a fresh dot product. ``R`` is scratch, one row of ``B`` per quantity at constant
    offsets (so the loops vectorize): ``γ`` 0, ``c`` B, ``s`` 2B, ``t γ`` 3B. ``lanes`` is ``B``,
    passed at run time: a loop of a trip count known at compile time is unrolled instead, and its
    square roots and divisions stay scalar.
    """
    if L == 6:  # the usual case (6 task rows or joints): one pass, the sum in registers, same order
        for b in range(lanes):
            acc = 0.0 + xp[b] * xq[b]
            acc += xp[B + b] * xq[B + b]
            acc += xp[2 * B + b] * xq[2 * B + b]
            acc += xp[3 * B + b] * xq[3 * B + b]
            acc += xp[4 * B + b] * xq[4 * B + b]
            R[b] = acc + xp[5 * B + b] * xq[5 * B + b]
    else:
        for b in range(lanes):
            R[b] = 0.0
        for i in range(L):
            u = xp[i * B : (i + 1) * B]
            v = xq[i * B : (i + 1) * B]
            for b in range(lanes):
                R[b] += u[b] * v[b]
    count = 0  # integers: a float sum would not vectorize without reassociation
    large = 0
    for b in range(lanes):
        al, be, g = ap[b], aq[b], R[b]
        rot = g * g > tol2 * (al * be)  # |γ| > L ε √(αβ)
        large += 1 if g * g > _SMALL * _SMALL * (al * be) else 0  # |γ| > δ √(αβ)
        # t = sign(ζ) / (|ζ| + √(1 + ζ²)) with ζ = (β - α) / 2γ, written without forming ζ:
        # t = sign(d) 2γ / u with d = β - α, r = √(d² + 4γ²), u = |d| + r (the smaller root),
        # and c = 1 / √(1 + t²) = √(u / 2r) since 1 + t² = 2r / u: with w = 1 / (u r),
        # t = sign(d) 2γ r w and c = √(u² w / 2): two square roots and one division.
        d = be - al
        r = np.sqrt(d * d + 4.0 * (g * g))
        u = abs(d) + r
        w = 1.0 / (u * r)
        t = np.copysign(1.0, d) * (2.0 * g) * (r * w)
        c = np.sqrt(0.5 * (u * (u * w)))
        # Not rotated: c = 1, s = 0 exactly, an exact no-op (selects, never products with a NaN).
        R[B + b] = c if rot else 1.0
        R[2 * B + b] = c * t if rot else 0.0
        tg = t * g if rot else 0.0
        ap[b] = max(al - tg, 0.0)
        aq[b] = be + tg
        count += 1 if rot else 0
    if count == 0:
        return 0
    if L == 6:  # one pass over the lanes: c and s loaded once
        for b in range(lanes):
            c, s = R[B + b], R[2 * B + b]
            for i in range(6):
                x, y = xp[i * B + b], xq[i * B + b]
                xp[i * B + b] = c * x - s * y
                xq[i * B + b] = s * x + c * y
        return count + (large << _LARGE_SHIFT)
    for i in range(L):
        u = xp[i * B : (i + 1) * B]
        v = xq[i * B : (i + 1) * B]
        for b in range(lanes):
            x, y = u[b], v[b]
            u[b] = R[B + b] * x - R[2 * B + b] * y
            v[b] = R[2 * B + b] * x + R[B + b] * y
    return count + (large << _LARGE_SHIFT)


@njit(cache=True, fastmath=False, error_model="numpy")
def _jacobi(X, L, P, R, NRM, lanes) -> None:
    """One-sided Jacobi sweeps on the chunk ``X`` until it has converged (at most :data:`MAX_SWEEPS`)."""
    tol = L * _EPS
    for _ in range(MAX_SWEEPS):
        rotated = 0  # rotations + (large rotations << _LARGE_SHIFT): one integer, kept in a register
        _norms(X, L, P, NRM, lanes)
        for p in range(P - 1):
            xp = X[p * L * B : (p + 1) * L * B]
            for q in range(p + 1, P):
                xq = X[q * L * B : (q + 1) * L * B]
                rotated += _rotate_pair(
                    xp, xq, L, tol * tol, R, NRM[p * B : (p + 1) * B], NRM[q * B : (q + 1) * B], lanes
                )
        # Done when no matrix rotated, or when every rotation of this sweep was small (|γ| <= δ √(αβ)):
        # Jacobi converges quadratically, the next sweep would find |γ| ~ δ² √(αβ), below L ε √(αβ).
        if rotated >> _LARGE_SHIFT == 0:  # (no rotation at all included)
            break


@njit(cache=True, fastmath=False, error_model="numpy")
def _chunk_values(X, L, P, nb, out, i0, NRM, lanes):
    """The column norms of each matrix, sorted descending, into ``out[i0 + b]`` (``NRM``: scratch)."""
    _norms(X, L, P, NRM, lanes)  # |x_c|², summed over the entries in order
    for k in range(P * lanes):
        NRM[k] = np.sqrt(NRM[k])
    sv = np.empty(P)
    for b in range(nb):
        for c in range(P):
            sv[c] = NRM[c * B + b]
        for c in range(1, P):  # insertion sort, descending
            x = sv[c]
            k = c - 1
            while k >= 0 and sv[k] < x:
                sv[k + 1] = sv[k]
                k -= 1
            sv[k + 1] = x
        for c in range(P):
            out[i0 + b, c] = sv[c]


@njit(parallel=True, cache=True, fastmath=False, nogil=True, error_model="numpy")
def singular_values_kernel(A, rsel, rs, cs, out, lanes, ntasks):
    """``out[i] = σ(diag(rs) A[i][rsel] diag(cs))`` descending, for every ``i`` (``out`` ``(N, P)``).

    ``lanes`` must be :data:`B` (an argument, so that the compiler does not unroll the lane loops).
    """
    N = A.shape[0]
    m, n = rsel.shape[0], cs.shape[0]
    wide = m < n
    L, P = max(m, n), min(m, n)
    chunks = (N + B - 1) // B
    for t in prange(ntasks):
        X = np.empty(P * L * B)
        R = np.empty(3 * B)
        NRM = np.empty(P * B)
        for chunk in range(t * chunks // ntasks, (t + 1) * chunks // ntasks):
            i0 = chunk * B
            nb = min(B, N - i0)
            _load(A, i0, nb, rsel, rs, cs, wide, L, P, X)
            _jacobi(X, L, P, R, NRM, lanes)
            _chunk_values(X, L, P, nb, out, i0, NRM, lanes)


@njit(cache=True, fastmath=False, error_model="numpy")
def _householder_products(X, L, P, R, lanes) -> None:
    """Householder QR of every matrix of the chunk, in place: ``R[b] = Π r_kk``, ``R[B + b] = det Q``.

    Column k's reflector maps ``x = X[k, k:]`` to ``α e_k`` with ``α = -sign(x_k) |x|`` (no
    cancellation); it is a reflection (``det -1``) whenever ``|x| > 0``. Scratch rows at constant
    offsets of ``R``: product 0, sign B, ``v_k`` 2B, ``2 / vᵀv`` 3B, dot 4B.
    """
    for b in range(lanes):
        R[b] = 1.0
        R[B + b] = 1.0
    for k in range(P):
        xk = X[k * L * B : (k + 1) * L * B]
        for b in range(lanes):
            R[4 * B + b] = 0.0
        for i in range(k, L):
            u = xk[i * B : (i + 1) * B]
            for b in range(lanes):
                R[4 * B + b] += u[b] * u[b]
        d0 = xk[k * B : (k + 1) * B]
        for b in range(lanes):
            s2 = R[4 * B + b]
            nrm = np.sqrt(s2)
            x0 = d0[b]
            alpha = -np.copysign(nrm, x0)
            vtv = 2.0 * (s2 + abs(x0) * nrm)  # vᵀv for v = x - α e_k
            refl = vtv > 0.0
            R[b] *= alpha
            R[B + b] = -R[B + b] if refl else R[B + b]
            R[2 * B + b] = x0 - alpha
            R[3 * B + b] = 2.0 / vtv if refl else 0.0
        for d in range(k + 1, P):  # y <- y - v (2 vᵀy / vᵀv) for each later column y
            xd = X[d * L * B : (d + 1) * L * B]
            y0 = xd[k * B : (k + 1) * B]
            for b in range(lanes):
                R[4 * B + b] = R[2 * B + b] * y0[b]
            for i in range(k + 1, L):
                u = xk[i * B : (i + 1) * B]
                y = xd[i * B : (i + 1) * B]
                for b in range(lanes):
                    R[4 * B + b] += u[b] * y[b]
            for b in range(lanes):
                f = R[4 * B + b] * R[3 * B + b]
                y0[b] -= f * R[2 * B + b]
                R[4 * B + b] = f
            for i in range(k + 1, L):
                u = xk[i * B : (i + 1) * B]
                y = xd[i * B : (i + 1) * B]
                for b in range(lanes):
                    y[b] -= R[4 * B + b] * u[b]


@njit(parallel=True, cache=True, fastmath=False, nogil=True, error_model="numpy")
def product_kernel(A, rsel, rs, cs, signed, out, lanes, ntasks):
    """``out[i] = Π σ`` of ``diag(rs) A[i][rsel] diag(cs)``, or its ``det`` (square, ``signed``).

    By Householder QR of the working matrix ``X`` (``L x P``, as for the singular values):
    ``Π σ_i(X) = Π |r_kk|`` and, for a square matrix, ``det = det Q Π r_kk``. Backward stable: an
    error of a few ``ε σ_max Π_{j≠i} σ_j``. ``lanes`` must be :data:`B`.
    """
    N = A.shape[0]
    m, n = rsel.shape[0], cs.shape[0]
    wide = m < n
    L, P = max(m, n), min(m, n)
    chunks = (N + B - 1) // B
    for t in prange(ntasks):
        X = np.empty(P * L * B)
        R = np.empty(5 * B)
        for chunk in range(t * chunks // ntasks, (t + 1) * chunks // ntasks):
            i0 = chunk * B
            nb = min(B, N - i0)
            _load(A, i0, nb, rsel, rs, cs, wide, L, P, X)
            _householder_products(X, L, P, R, lanes)
            for b in range(nb):
                out[i0 + b] = R[B + b] * R[b] if signed else abs(R[b])


@njit(cache=True, fastmath=False, error_model="numpy")
def _rank_bounds(sv, P, d_lo, d_hi, rtol):
    """``(counted, unsure)`` of the rank of ``J_s`` from ``J``'s singular values ``sv`` (descending).

    ``σ_i(J) d_lo <= σ_i(J_s) <= σ_i(J) d_hi``: ``counted`` is how many are certainly above
    ``rtol max(1, σ_max(J_s))``; ``unsure`` whether any is neither certainly above nor certainly
    at or below it (written as NumPy's ``np.maximum``: a NaN propagates, then nothing is certain).
    """
    top_hi, top_lo = sv[0] * d_hi, sv[0] * d_lo
    ref_hi = top_hi if (top_hi > 1.0 or top_hi != top_hi) else 1.0
    ref_lo = top_lo if (top_lo > 1.0 or top_lo != top_lo) else 1.0
    counted, unsure = 0, False
    for c in range(P):
        above = sv[c] * d_lo > rtol * ref_hi
        below = sv[c] * d_hi <= rtol * ref_lo
        counted += 1 if above else 0
        unsure = unsure or not (above or below)
    return counted, unsure


@njit(cache=True, fastmath=False, error_model="numpy")
def _product(A, i0, nb, rsel, ones, X, R, lanes, signed, out):
    """``out[i0 + b]`` = ``det`` (``signed``) or ``Π σ`` of rows ``rsel`` of each matrix of the chunk."""
    m, n = rsel.shape[0], ones.shape[0]
    L, P = max(m, n), min(m, n)
    _load(A, i0, nb, rsel, ones[:m], ones, m < n, L, P, X)
    _householder_products(X, L, P, R, lanes)
    for b in range(nb):
        out[i0 + b] = R[B + b] * R[b] if signed else abs(R[b])


@njit(parallel=True, cache=True, fastmath=False, nogil=True, error_model="numpy")
def measures_kernel(A, d_lo, d_hi, rtol, det, trows, rrows, out, lanes, ntasks):
    """Every sweep measure of each ``A[i]`` ``(m, n)`` from one pass over the batch, into ``out`` ``(8, N)``.

    Rows of ``out``: 0 ``σ_max``, 1 ``σ_min``, 2 ``Π σ`` (in descending order, as ``np.prod``),
    3 and 4 the rank of ``J_s`` where the bounds ``d_lo``, ``d_hi`` decide it (see
    :func:`_rank_bounds`; 3 the count, 4 ``1.0`` where undecided), 5 ``det`` (when ``det``; square),
    6 and 7 ``Π σ`` of rows ``trows`` and of rows ``rrows`` (when not empty). The singular values
    are those of :func:`singular_values_kernel`, the products those of :func:`product_kernel`: the
    same operations in the same order, the same bits. ``lanes`` must be :data:`B`.
    """
    N, m, n = A.shape
    L, P = max(m, n), min(m, n)
    rsel = np.arange(m)
    ones = np.ones(max(m, n))
    chunks = (N + B - 1) // B
    for t in prange(ntasks):
        X = np.empty(P * L * B)
        R = np.empty(5 * B)
        NRM = np.empty(P * B)
        SV = np.empty((B, P))
        for chunk in range(t * chunks // ntasks, (t + 1) * chunks // ntasks):
            i0 = chunk * B
            nb = min(B, N - i0)
            _load(A, i0, nb, rsel, ones[:m], ones[:n], m < n, L, P, X)
            _jacobi(X, L, P, R, NRM, lanes)
            _chunk_values(X, L, P, nb, SV, 0, NRM, lanes)
            for b in range(nb):
                sv = SV[b]
                prod = sv[0]
                for c in range(1, P):
                    prod *= sv[c]
                counted, unsure = _rank_bounds(sv, P, d_lo, d_hi, rtol)
                out[0, i0 + b], out[1, i0 + b], out[2, i0 + b] = sv[0], sv[P - 1], prod
                out[3, i0 + b], out[4, i0 + b] = counted, 1.0 if unsure else 0.0
            if det:
                _product(A, i0, nb, rsel, ones[:n], X, R, lanes, True, out[5])
            if trows.shape[0]:
                _product(A, i0, nb, trows, ones[:n], X, R, lanes, False, out[6])
            if rrows.shape[0]:
                _product(A, i0, nb, rrows, ones[:n], X, R, lanes, False, out[7])


@njit(cache=True, fastmath=False, error_model="numpy")
def shifted_cholesky_kernel(G, c2, ok) -> None:
    """``ok[b]``: the Cholesky factorisation of ``G[b] - c2[b] I`` meets positive pivots only.

    The steps of :func:`jacserve.analysis.batch_warnings.clearly_regular`'s NumPy loop, matrix by
    matrix, with the same IEEE operations in the same order (each pivot ``d = a_jj - Σ l_ji²`` and
    each ``l_rj = (a_rj - Σ l_ri l_ji) / l_jj``, the sums from their first term on, in index order,
    as NumPy's reductions add them): the same verdicts, bit for bit. A pivot that is not positive
    (NaN included) ends its matrix: ``False``.
    """
    N, k, _ = G.shape
    L = np.empty((k, k))
    for b in range(N):
        good = True
        for j in range(k):
            d = G[b, j, j] - c2[b]
            if j > 0:
                s = L[j, 0] * L[j, 0]
                for i in range(1, j):
                    s += L[j, i] * L[j, i]
                d = d - s
            if not d > 0:
                good = False
                break
            ljj = np.sqrt(d)
            L[j, j] = ljj
            for r in range(j + 1, k):
                a = G[b, r, j]
                if j > 0:
                    s = L[r, 0] * L[j, 0]
                    for i in range(1, j):
                        s += L[r, i] * L[j, i]
                    a = a - s
                L[r, j] = a / ljj
        ok[b] = good
