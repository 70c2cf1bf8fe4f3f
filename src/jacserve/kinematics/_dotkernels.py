r"""numba kernels of the batched second order (:mod:`jacserve.kinematics.fast_dot`; this imports numba).

One kernel, :func:`dot_kernel`, gives either ``J̇`` ``(N, m, n)`` in a form or the accelerations
``[a; α] = J q̈ + J̇ q̇`` ``(N, m)`` of N configurations and joint rates. Chunks of :data:`B`
configurations go through the forward kinematics of :mod:`jacserve.kinematics._fastkernels`
(vectorized over the chunk: every moving joint's ``z_j``, ``o_j`` in {0}, and the frame's pose);
then, over the chunk (each inner loop runs over its B configurations with unit stride, so that
the compiler can turn it into SIMD instructions; scratch rows per component: column c, row r of
configuration b at ``[(6c + r) B + b]``):

1. the joint screws ``S_j = [z_j; o_j x z_j]`` (revolute) or ``[0; z_j]`` (prismatic), angular
   first, in {0}, and their rates ``Ṡ_j = V_j x S_j``: the spatial motion cross product
   ``[ω; v_o] x [w; m] = [ω x w; v_o x w + ω x m]`` with ``V_j = Σ_{i<j} q̇_i S_i`` the twist of
   the body carrying joint j (a mimic joint's rate is ``multiplier × q̇`` of its primary, and it
   adds ``multiplier ×`` its screw to its primary's column). That is the screw form's ``J`` and ``J̇``;
2. the conventional form at the point P (the frame's origin, or a point fixed on it):
   ``J_0 = [J_m - [p]x J_w; J_w]``, ``J̇_0 = [J̇_m - [p]x J̇_w - [ṗ]x J_w; J̇_w]``, with
   ``ṗ = v_o + ω x p`` from the end body's twist ``V = [ω; v_o]`` [m/s];
3. in the axes of a frame {k} (the body form: k = n, blocks swapped):
   ``J̇_k = R_k_0 (J̇_0 - [ω_k]x J_0)`` blockwise, ``ω_k`` the angular velocity of {k} [rad/s];
4. the acceleration ``J_0 q̈ + J̇_0 q̇`` [m/s², rad/s²], in {k}'s axes ``R_k_0`` times it.

The selected rows of each configuration are then copied into its block of the output. Compiled like
the first-order kernels (``parallel=True, cache=True, fastmath={"contract"}``): fused
multiply-adds, nothing else of fast-math, so a configuration's result does not depend on its
place in the batch.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ._fastkernels import B, forward_kinematics, launch, load_chunk, nonfinite

__all__ = ["ACCELERATION", "JACOBIAN_DOT", "dot_kernel", "launch"]

#: ``mode`` of :func:`dot_kernel`: ``J̇`` ``(N, m, n)``, or accelerations ``(N, m)``.
JACOBIAN_DOT, ACCELERATION = 0, 1


# Rows of the work block X (one quantity of the chunk's B configurations per row, at X[row B + b]).
# Every computing loop reads and writes X alone, at offsets that are compile-time constants, so that
# the compiler sees that its rows do not overlap and turns the loop over b into SIMD instructions
# (separate scratch arrays would make it give up: it cannot prove they do not alias); the rows
# are copied in from the chunk's scratch and out to it by loops of two arrays each.
_ZO, _V, _J, _D, _QD, _P, _W, _R, _O = 0, 6, 12, 18, 24, 25, 28, 31, 40
#: Rows of the work block.
X_ROWS = 46


@njit(cache=True, fastmath={"contract"})
def _copy(dst, src):
    """``dst[:] = src`` (same length)."""
    for k in range(src.shape[0]):
        dst[k] = src[k]


@njit(cache=True, fastmath={"contract"})
def _add(dst, src):
    """``dst[:] += src`` (same length)."""
    for k in range(src.shape[0]):
        dst[k] += src[k]


@njit(cache=True, fastmath={"contract"})
def _screw_rates(X, mul, rv, pv):
    """One joint over the chunk: its screw ``mul S`` into rows ``_J``, ``mul Ṡ`` into ``_D``; ``V += q̇ S``.

    ``z``, ``o`` in rows ``_ZO``, the twist ``V = [ω; v_o]`` of the body carrying the joint in
    ``_V``, the rate of its column in ``_QD``. Branch-free: a revolute joint (``rv`` 1, ``pv`` 0)
    has ``S = [z; o x z]``, a prismatic one (``rv`` 0, ``pv`` 1) ``[0; z]``; ``Ṡ = V x S =
    [ω x s; v_o x s + ω x u]``.
    """
    for b in range(B):
        zx, zy, zz = X[_ZO * B + b], X[(_ZO + 1) * B + b], X[(_ZO + 2) * B + b]
        ox, oy, oz = X[(_ZO + 3) * B + b], X[(_ZO + 4) * B + b], X[(_ZO + 5) * B + b]
        sx, sy, sz = rv * zx, rv * zy, rv * zz
        ux = rv * (oy * zz - oz * zy) + pv * zx
        uy = rv * (oz * zx - ox * zz) + pv * zy
        uz = rv * (ox * zy - oy * zx) + pv * zz
        wx, wy, wz = X[_V * B + b], X[(_V + 1) * B + b], X[(_V + 2) * B + b]
        mx, my, mz = X[(_V + 3) * B + b], X[(_V + 4) * B + b], X[(_V + 5) * B + b]
        X[_J * B + b] = mul * sx
        X[(_J + 1) * B + b] = mul * sy
        X[(_J + 2) * B + b] = mul * sz
        X[(_J + 3) * B + b] = mul * ux
        X[(_J + 4) * B + b] = mul * uy
        X[(_J + 5) * B + b] = mul * uz
        X[_D * B + b] = mul * (wy * sz - wz * sy)
        X[(_D + 1) * B + b] = mul * (wz * sx - wx * sz)
        X[(_D + 2) * B + b] = mul * (wx * sy - wy * sx)
        X[(_D + 3) * B + b] = mul * ((my * sz - mz * sy) + (wy * uz - wz * uy))
        X[(_D + 4) * B + b] = mul * ((mz * sx - mx * sz) + (wz * ux - wx * uz))
        X[(_D + 5) * B + b] = mul * ((mx * sy - my * sx) + (wx * uy - wy * ux))
        rate = mul * X[_QD * B + b]
        X[_V * B + b] = wx + rate * sx
        X[(_V + 1) * B + b] = wy + rate * sy
        X[(_V + 2) * B + b] = wz + rate * sz
        X[(_V + 3) * B + b] = mx + rate * ux
        X[(_V + 4) * B + b] = my + rate * uy
        X[(_V + 5) * B + b] = mz + rate * uz


@njit(cache=True, fastmath={"contract"})
def _screws(geom, ints, ZO, Qdt, X, JT, DT):
    """The chunk's screw-form ``J`` into ``JT`` and ``J̇`` into ``DT``; the end body's twist in rows ``_V``.

    Rows ``[w; m]``: angular, then the velocity of the body point at the origin of {0}; the twist
    ``[ω; v_o]`` [rad/s, m/s]. A mimic joint adds its ``multiplier ×`` screw to its primary's column.
    """
    n = JT.shape[0] // (6 * B)
    first = 0
    for j in range(geom.shape[0]):
        first += ints[j, 2]
    sparse = first < n  # some column has no joint on the chain: it stays zero
    if sparse:
        JT[:] = 0.0
        DT[:] = 0.0
    X[_V * B : (_V + 6) * B] = 0.0
    for j in range(geom.shape[0]):
        col = ints[j, 1]
        pv = 1.0 if ints[j, 0] == 1 else 0.0
        _copy(X[_ZO * B : (_ZO + 6) * B], ZO[6 * j * B : 6 * (j + 1) * B])
        _copy(X[_QD * B : (_QD + 1) * B], Qdt[col * B : (col + 1) * B])
        _screw_rates(X, geom[j, 12], 1.0 - pv, pv)
        Jc, Dc = JT[6 * col * B : 6 * (col + 1) * B], DT[6 * col * B : 6 * (col + 1) * B]
        if ints[j, 2] == 1 and not sparse:  # the column's first joint writes it, a mimic one adds
            _copy(Jc, X[_J * B : (_J + 6) * B])
            _copy(Dc, X[_D * B : (_D + 6) * B])
        else:
            _add(Jc, X[_J * B : (_J + 6) * B])
            _add(Dc, X[_D * B : (_D + 6) * B])


@njit(cache=True, fastmath={"contract"})
def _reference_point(W, point, X):
    """Rows ``_P`` := the point in {0} [m]: ``p_0_n + R_0_n r`` (where ``point[3]`` is set) or ``p_0_n``."""
    rx, ry, rz, flag = point[0], point[1], point[2], point[3]
    for i in range(3):
        Pi = X[(_P + i) * B : (_P + i + 1) * B]
        _copy(Pi, W[(9 + i) * B : (10 + i) * B])
        if flag != 0.0:
            R = W[3 * i * B : (3 * i + 3) * B]
            for b in range(B):
                Pi[b] += R[b] * rx + R[B + b] * ry + R[2 * B + b] * rz


@njit(cache=True, fastmath={"contract"})
def _conventional_rows(X):
    """Rows ``_J``, ``_D`` of one column from the screw form to the conventional ``[v_P; ω]``, in place.

    ``v = m - p x w``, ``v̇ = ṁ - p x ẇ - ṗ x w`` with ``ṗ = v_o + ω x p`` the velocity of P
    (rows ``_P``; the end twist in rows ``_V``).
    """
    for b in range(B):
        px, py, pz = X[_P * B + b], X[(_P + 1) * B + b], X[(_P + 2) * B + b]
        wx, wy, wz = X[_V * B + b], X[(_V + 1) * B + b], X[(_V + 2) * B + b]
        qx = X[(_V + 3) * B + b] + (wy * pz - wz * py)
        qy = X[(_V + 4) * B + b] + (wz * px - wx * pz)
        qz = X[(_V + 5) * B + b] + (wx * py - wy * px)
        jx, jy, jz = X[_J * B + b], X[(_J + 1) * B + b], X[(_J + 2) * B + b]
        dx, dy, dz = X[_D * B + b], X[(_D + 1) * B + b], X[(_D + 2) * B + b]
        vx = X[(_J + 3) * B + b] - (py * jz - pz * jy)
        vy = X[(_J + 4) * B + b] - (pz * jx - px * jz)
        vz = X[(_J + 5) * B + b] - (px * jy - py * jx)
        ex = X[(_D + 3) * B + b] - (py * dz - pz * dy) - (qy * jz - qz * jy)
        ey = X[(_D + 4) * B + b] - (pz * dx - px * dz) - (qz * jx - qx * jz)
        ez = X[(_D + 5) * B + b] - (px * dy - py * dx) - (qx * jy - qy * jx)
        X[_J * B + b], X[(_J + 1) * B + b], X[(_J + 2) * B + b] = vx, vy, vz
        X[(_J + 3) * B + b], X[(_J + 4) * B + b], X[(_J + 5) * B + b] = jx, jy, jz
        X[_D * B + b], X[(_D + 1) * B + b], X[(_D + 2) * B + b] = ex, ey, ez
        X[(_D + 3) * B + b], X[(_D + 4) * B + b], X[(_D + 5) * B + b] = dx, dy, dz


@njit(cache=True, fastmath={"contract"})
def _conventional(JT, DT, X, n):
    """``JT``, ``DT`` from the screw form to the conventional form at P (rows ``_P``), column by column."""
    for c in range(n):
        Jc, Dc = JT[6 * c * B : 6 * (c + 1) * B], DT[6 * c * B : 6 * (c + 1) * B]
        _copy(X[_J * B : (_J + 6) * B], Jc)
        _copy(X[_D * B : (_D + 6) * B], Dc)
        _conventional_rows(X)
        _copy(Jc, X[_J * B : (_J + 6) * B])
        _copy(Dc, X[_D * B : (_D + 6) * B])


@njit(cache=True, fastmath={"contract"})
def _angular_velocity(kgeom, kints, ZOk, Qdt, X):
    """Rows ``_W`` := ω of the chain's last body [rad/s] in {0}: ``Σ q̇_j z_j`` over its revolute joints."""
    w = X[_W * B : (_W + 3) * B]
    w[:] = 0.0
    for j in range(kgeom.shape[0]):
        if kints[j, 0] == 0:
            mul = kgeom[j, 12]
            qd = Qdt[kints[j, 1] * B : (kints[j, 1] + 1) * B]
            z = ZOk[6 * j * B : (6 * j + 3) * B]
            for b in range(B):
                rate = mul * qd[b]
                w[b] += rate * z[b]
                w[B + b] += rate * z[B + b]
                w[2 * B + b] += rate * z[2 * B + b]


@njit(cache=True, fastmath={"contract"})
def _rotated_rows(X, swap):
    """Rows ``_O`` := ``R_k_0 (J̇_0 - [ω_k]x J_0)`` of one column, blockwise; angular first if ``swap``.

    ``J_0``, ``J̇_0`` in rows ``_J``, ``_D``; ``ω_k`` in ``_W``; ``R_0_k`` (row-major) in ``_R``.
    """
    for blk in range(2):
        src = 3 * blk
        dst = _O + (3 * (1 - blk) if swap else 3 * blk)
        for b in range(B):
            wx, wy, wz = X[_W * B + b], X[(_W + 1) * B + b], X[(_W + 2) * B + b]
            jx, jy, jz = X[(_J + src) * B + b], X[(_J + src + 1) * B + b], X[(_J + src + 2) * B + b]
            ex = X[(_D + src) * B + b] - (wy * jz - wz * jy)
            ey = X[(_D + src + 1) * B + b] - (wz * jx - wx * jz)
            ez = X[(_D + src + 2) * B + b] - (wx * jy - wy * jx)
            for i in range(3):
                X[(dst + i) * B + b] = (
                    X[(_R + i) * B + b] * ex + X[(_R + 3 + i) * B + b] * ey + X[(_R + 6 + i) * B + b] * ez
                )


@njit(cache=True, fastmath={"contract"})
def _in_frame(JT, DT, S, n, swap, X, OT):
    """``OT`` := ``R_k_0 (J̇_0 - [ω_k]x J_0)`` blockwise (``S``: ``R_0_k`` rows; ω_k in rows ``_W``).

    ``swap``: the angular block first (the body form).
    """
    _copy(X[_R * B : (_R + 9) * B], S[0 : 9 * B])
    for c in range(n):
        _copy(X[_J * B : (_J + 6) * B], JT[6 * c * B : 6 * (c + 1) * B])
        _copy(X[_D * B : (_D + 6) * B], DT[6 * c * B : 6 * (c + 1) * B])
        _rotated_rows(X, swap)
        _copy(OT[6 * c * B : 6 * (c + 1) * B], X[_O * B : (_O + 6) * B])


@njit(cache=True, fastmath={"contract"})
def _acceleration(JT, DT, Qdt, Qddt, S, n, rotate, A):
    """``A`` := ``J_0 q̈ + J̇_0 q̇`` rows [m/s², rad/s²], in {k}'s axes (``S``: ``R_0_k``) if ``rotate``."""
    A[:] = 0.0
    for c in range(n):
        qd, qdd = Qdt[c * B : (c + 1) * B], Qddt[c * B : (c + 1) * B]
        for r in range(6):
            a = A[r * B : (r + 1) * B]
            j = JT[(6 * c + r) * B : (6 * c + r + 1) * B]
            d = DT[(6 * c + r) * B : (6 * c + r + 1) * B]
            for b in range(B):
                a[b] += j[b] * qdd[b] + d[b] * qd[b]
    if not rotate:
        return
    for blk in range(2):
        a0, a1, a2 = (
            A[3 * blk * B : (3 * blk + 1) * B],
            A[(3 * blk + 1) * B : (3 * blk + 2) * B],
            A[(3 * blk + 2) * B : (3 * blk + 3) * B],
        )
        for b in range(B):
            x, y, z = a0[b], a1[b], a2[b]
            a0[b] = S[b] * x + S[3 * B + b] * y + S[6 * B + b] * z
            a1[b] = S[B + b] * x + S[4 * B + b] * y + S[7 * B + b] * z
            a2[b] = S[2 * B + b] * x + S[5 * B + b] * y + S[8 * B + b] * z


@njit(cache=True, fastmath={"contract"})
def _chunk(geom, ints, kgeom, kints, W, Wk, ZO, ZOk, Qdt, Qddt, variant, point, mode, S):
    """One chunk's ``J̇`` or accelerations in the scratch ``S`` (``JT, DT, OT, X, A``).

    Returns where the result is: 0 ``DT`` (column c, row r at ``[(6c + r) B]``), 1 ``OT`` (the
    same layout) or 2 ``A`` (row r at ``[r B]``).
    """
    JT, DT, OT, X, A = S
    n = JT.shape[0] // (6 * B)
    _screws(geom, ints, ZO, Qdt, X, JT, DT)
    if variant == 1 and mode == JACOBIAN_DOT:
        return 0  # screw: [ω; v_o] rows as they are
    _reference_point(W, point, X)
    _conventional(JT, DT, X, n)
    if mode == ACCELERATION:
        _acceleration(JT, DT, Qdt, Qddt, Wk, n, variant == 3, A)
        return 2
    if variant == 0:
        return 0
    if variant == 2:  # body: {n}'s axes, ω_n of the end body, angular first
        _copy(X[_W * B : (_W + 3) * B], X[_V * B : (_V + 3) * B])
        _in_frame(JT, DT, W, n, True, X, OT)
    else:
        _angular_velocity(kgeom, kints, ZOk, Qdt, X)
        _in_frame(JT, DT, Wk, n, False, X, OT)
    return 1


@njit(parallel=True, cache=True, fastmath={"contract"}, nogil=True)
def dot_kernel(Q, Qd, Qdd, geom, ints, tip, kgeom, kints, ktip, variant, point, rowsel, mode, flat, ntasks):
    """``J̇`` (``mode`` 0) or accelerations (``mode`` 1) of every configuration, into ``flat``.

    ``flat``: the C-order ``(N, m, n)`` (``J̇``) or ``(N, m)`` output, flattened. ``variant`` 0:
    conventional in {0}, 1: screw, 2: body, 3: conventional in {k} (the chain ``kgeom, kints, ktip``);
    accelerations take 0 or 3. ``point``: ``(x, y, z, flag)``, the point [m] in the frame's
    coordinates, used where ``flag`` is non-zero. Returns 0.0 when ``Q``, ``Qd`` and ``Qdd`` are all
    finite, else NaN (the output then holds garbage).
    """
    N, n = Q.shape
    m = rowsel.shape[0]
    width = m * n if mode == JACOBIAN_DOT else m
    chunks = (N + B - 1) // B
    nzo, nzok = 6 * max(geom.shape[0], 1) * B, 6 * max(kgeom.shape[0], 1) * B
    rotation = variant == 2 or point[3] != 0.0
    nonfinite_sum = 0.0
    for t in prange(ntasks):
        bad = 0.0
        W, Wk, ZO, ZOk = np.empty(12 * B), np.empty(12 * B), np.empty(nzo), np.empty(nzok)
        Qt, Qdt, Qddt = np.empty(n * B), np.empty(n * B), np.empty(n * B)
        S = (
            np.empty(6 * n * B),
            np.empty(6 * n * B),
            np.empty(6 * n * B),
            np.empty(X_ROWS * B),
            np.empty(6 * B),
        )
        for chunk in range(t * chunks // ntasks, (t + 1) * chunks // ntasks):
            i0 = chunk * B
            nb = min(B, N - i0)
            load_chunk(Q, i0, nb, Qt)
            load_chunk(Qd, i0, nb, Qdt)
            bad += nonfinite(Qt) + nonfinite(Qdt)
            if mode == ACCELERATION:
                load_chunk(Qdd, i0, nb, Qddt)
                bad += nonfinite(Qddt)
            if variant == 3:
                forward_kinematics(Qt, kgeom, kints, ktip, Wk, ZOk, True)
            forward_kinematics(Qt, geom, ints, tip, W, ZO, rotation)
            where = _chunk(geom, ints, kgeom, kints, W, Wk, ZO, ZOk, Qdt, Qddt, variant, point, mode, S)
            _copy_out(
                S[1] if where == 0 else (S[2] if where == 1 else S[4]),
                where == 2,
                rowsel,
                n,
                nb,
                i0 * width,
                flat,
            )
        nonfinite_sum += bad
    return nonfinite_sum


@njit(cache=True, fastmath={"contract"})
def _copy_out(src, vector, rowsel, n, nb, start, flat):
    """The selected rows of the chunk's first ``nb`` configurations into ``flat`` from ``start``."""
    m = rowsel.shape[0]
    if vector:  # accelerations: row r of configuration b at src[r B + b]
        for b in range(nb):
            for r in range(m):
                flat[start + b * m + r] = src[rowsel[r] * B + b]
        return
    for b in range(nb):
        base = start + b * m * n
        for r in range(m):
            row = rowsel[r]
            for c in range(n):
                flat[base + r * n + c] = src[(6 * c + row) * B + b]
