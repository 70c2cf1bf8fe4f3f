r"""numba kernels of the batched second order (:mod:`jacserve.kinematics.fast_dot`; this imports numba).

One kernel, :func:`dot_kernel`, gives either ``J̇`` ``(N, m, n)`` in a form or the accelerations
``[a; α] = J q̈ + J̇ q̇`` ``(N, m)`` of N configurations and joint rates. Chunks of :data:`B`
configurations go through the forward kinematics of :mod:`jacserve.kinematics._fastkernels`
(vectorized over the chunk: every moving joint's ``z_j``, ``o_j`` in {0}, and the frame's pose);
then, one configuration at a time:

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

The selected rows of each configuration go straight into its block of the output. Compiled like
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


@njit(cache=True, fastmath={"contract"})
def _screws(geom, ints, ZO, Qdt, b, n, T, D, V):
    """Configuration b's screw-form ``J`` into ``T`` and ``J̇`` into ``D`` (6n each, row-major).

    ``V`` gets the end body's twist ``[ω; v_o]`` (6). Rows ``[w; m]``: angular, then the linear
    velocity of the body point at the origin of {0}.
    """
    T[:] = 0.0
    D[:] = 0.0
    wx = wy = wz = mx = my = mz = 0.0  # the twist of the body carrying the current joint
    for j in range(geom.shape[0]):
        mul = geom[j, 12]
        col = ints[j, 1]
        zo = 6 * j * B + b
        zx, zy, zz = ZO[zo], ZO[zo + B], ZO[zo + 2 * B]
        if ints[j, 0] == 1:  # prismatic: [0; z]
            sx = sy = sz = 0.0
            ux, uy, uz = zx, zy, zz
        else:  # revolute: [z; o x z]
            ox, oy, oz = ZO[zo + 3 * B], ZO[zo + 4 * B], ZO[zo + 5 * B]
            sx, sy, sz = zx, zy, zz
            ux, uy, uz = oy * zz - oz * zy, oz * zx - ox * zz, ox * zy - oy * zx
        # Ṡ = V x S = [ω x s; v_o x s + ω x u].
        ax, ay, az = wy * sz - wz * sy, wz * sx - wx * sz, wx * sy - wy * sx
        bx = (my * sz - mz * sy) + (wy * uz - wz * uy)
        by = (mz * sx - mx * sz) + (wz * ux - wx * uz)
        bz = (mx * sy - my * sx) + (wx * uy - wy * ux)
        T[col] += mul * sx
        T[n + col] += mul * sy
        T[2 * n + col] += mul * sz
        T[3 * n + col] += mul * ux
        T[4 * n + col] += mul * uy
        T[5 * n + col] += mul * uz
        D[col] += mul * ax
        D[n + col] += mul * ay
        D[2 * n + col] += mul * az
        D[3 * n + col] += mul * bx
        D[4 * n + col] += mul * by
        D[5 * n + col] += mul * bz
        rate = mul * Qdt[col * B + b]
        wx, wy, wz = wx + rate * sx, wy + rate * sy, wz + rate * sz
        mx, my, mz = mx + rate * ux, my + rate * uy, mz + rate * uz
    V[0], V[1], V[2], V[3], V[4], V[5] = wx, wy, wz, mx, my, mz


@njit(cache=True, fastmath={"contract"})
def _conventional(T, D, V, px, py, pz, n):
    """``T``, ``D`` from the screw form to the conventional ``[v_P; ω]`` at P = (px, py, pz) [m] in {0}."""
    wx, wy, wz = V[0], V[1], V[2]
    # ṗ = v_o + ω x p: the velocity of P.
    qx = V[3] + (wy * pz - wz * py)
    qy = V[4] + (wz * px - wx * pz)
    qz = V[5] + (wx * py - wy * px)
    for c in range(n):
        jx, jy, jz = T[c], T[n + c], T[2 * n + c]
        dx, dy, dz = D[c], D[n + c], D[2 * n + c]
        # v = m - p x w; v̇ = ṁ - p x ẇ - ṗ x w; angular rows below the linear ones.
        vx = T[3 * n + c] - (py * jz - pz * jy)
        vy = T[4 * n + c] - (pz * jx - px * jz)
        vz = T[5 * n + c] - (px * jy - py * jx)
        ex = D[3 * n + c] - (py * dz - pz * dy) - (qy * jz - qz * jy)
        ey = D[4 * n + c] - (pz * dx - px * dz) - (qz * jx - qx * jz)
        ez = D[5 * n + c] - (px * dy - py * dx) - (qx * jy - qy * jx)
        T[c], T[n + c], T[2 * n + c] = vx, vy, vz
        T[3 * n + c], T[4 * n + c], T[5 * n + c] = jx, jy, jz
        D[c], D[n + c], D[2 * n + c] = ex, ey, ez
        D[3 * n + c], D[4 * n + c], D[5 * n + c] = dx, dy, dz


@njit(cache=True, fastmath={"contract"})
def _in_frame(T, D, S, b, w, n, swap):
    """``D`` := ``R_k_0 (J̇_0 - [ω_k]x J_0)`` blockwise (``S``: ``R_0_k`` rows of the chunk; ``w``: ω_k).

    ``swap``: angular block first (the body form).
    """
    r00, r01, r02 = S[b], S[B + b], S[2 * B + b]
    r10, r11, r12 = S[3 * B + b], S[4 * B + b], S[5 * B + b]
    r20, r21, r22 = S[6 * B + b], S[7 * B + b], S[8 * B + b]
    wx, wy, wz = w[0], w[1], w[2]
    top, bottom = (3, 0) if swap else (0, 3)
    for blk in range(2):
        src = 3 * blk
        dst = bottom if blk == 1 else top
        for c in range(n):
            jx, jy, jz = T[src * n + c], T[(src + 1) * n + c], T[(src + 2) * n + c]
            ex = D[src * n + c] - (wy * jz - wz * jy)
            ey = D[(src + 1) * n + c] - (wz * jx - wx * jz)
            ez = D[(src + 2) * n + c] - (wx * jy - wy * jx)
            T[(6 + dst) * n + c] = r00 * ex + r10 * ey + r20 * ez
            T[(7 + dst) * n + c] = r01 * ex + r11 * ey + r21 * ez
            T[(8 + dst) * n + c] = r02 * ex + r12 * ey + r22 * ez
    for r in range(6 * n):
        D[r] = T[6 * n + r]


@njit(cache=True, fastmath={"contract"})
def _angular_velocity(kgeom, kints, ZOk, Qdt, b, w):
    """``w`` := ω of the chain's last body [rad/s] in {0}: ``Σ q̇_j z_j`` over its revolute joints."""
    wx = wy = wz = 0.0
    for j in range(kgeom.shape[0]):
        if kints[j, 0] == 0:
            rate = kgeom[j, 12] * Qdt[kints[j, 1] * B + b]
            zo = 6 * j * B + b
            wx, wy, wz = wx + rate * ZOk[zo], wy + rate * ZOk[zo + B], wz + rate * ZOk[zo + 2 * B]
    w[0], w[1], w[2] = wx, wy, wz


@njit(cache=True, fastmath={"contract"})
def _acceleration(T, D, Qdt, Qddt, S, b, n, rotate, acc):
    """``acc`` := ``J_0 q̈ + J̇_0 q̇`` of configuration b, in {k}'s axes (``S``: ``R_0_k``) if ``rotate``."""
    for r in range(6):
        s = 0.0
        for c in range(n):
            s += T[r * n + c] * Qddt[c * B + b] + D[r * n + c] * Qdt[c * B + b]
        acc[r] = s
    if rotate:
        for blk in range(2):
            x, y, z = acc[3 * blk], acc[3 * blk + 1], acc[3 * blk + 2]
            for i in range(3):
                acc[3 * blk + i] = S[i * B + b] * x + S[(3 + i) * B + b] * y + S[(6 + i) * B + b] * z


@njit(cache=True, fastmath={"contract"})
def _one(geom, ints, kgeom, kints, W, Wk, ZO, ZOk, Qdt, Qddt, b, n, variant, point, mode, T, D, V, w):
    """Configuration b's ``J̇`` (``D``, 6n) or acceleration (``D[:6]``) in the variant's form."""
    _screws(geom, ints, ZO, Qdt, b, n, T, D, V)
    if variant == 1 and mode == JACOBIAN_DOT:
        return  # screw: [ω; v_o] rows as they are
    px, py, pz = W[9 * B + b], W[10 * B + b], W[11 * B + b]
    if point[3] != 0.0:  # P = p_0_n + R_0_n r
        rx, ry, rz = point[0], point[1], point[2]
        px += W[b] * rx + W[B + b] * ry + W[2 * B + b] * rz
        py += W[3 * B + b] * rx + W[4 * B + b] * ry + W[5 * B + b] * rz
        pz += W[6 * B + b] * rx + W[7 * B + b] * ry + W[8 * B + b] * rz
    _conventional(T, D, V, px, py, pz, n)
    if mode == ACCELERATION:
        _acceleration(T, D, Qdt, Qddt, Wk, b, n, variant == 3, V)
        for r in range(6):
            D[r] = V[r]
        return
    if variant == 2:  # body: {n}'s axes, ω_n of the end body, angular first
        w[0], w[1], w[2] = V[0], V[1], V[2]
        _in_frame(T, D, W, b, w, n, True)
    elif variant == 3:
        _angular_velocity(kgeom, kints, ZOk, Qdt, b, w)
        _in_frame(T, D, Wk, b, w, n, False)


@njit(parallel=True, cache=True, fastmath={"contract"}, nogil=True)
def dot_kernel(Q, Qd, Qdd, geom, ints, tip, kgeom, kints, ktip, variant, point, rowsel, mode, flat, ntasks):
    """``J̇`` (``mode`` 0) or accelerations (``mode`` 1) of every configuration, into ``flat``.

    ``flat``: the C-order ``(N, m, n)`` (``J̇``) or ``(N, m)`` output, flattened. ``variant`` 0:
    conventional in {0}, 1: screw, 2: body, 3: conventional in {k} (the chain ``kgeom, kints, ktip``);
    accelerations take 0 or 3. ``point``: ``(x, y, z, flag)``, the point [m] in the frame's
    coordinates, used where ``flag`` is non-zero. Returns 0.0 when ``Q``, ``Qd`` and ``Qdd`` are all
    finite, else NaN (the output then holds garbage).
    """
    N, nq = Q.shape
    n = nq
    m = rowsel.shape[0]
    width = m * n if mode == JACOBIAN_DOT else m
    chunks = (N + B - 1) // B
    nzo = 6 * max(geom.shape[0], 1) * B
    nzok = 6 * max(kgeom.shape[0], 1) * B
    rotation = variant == 2 or point[3] != 0.0
    nonfinite_sum = 0.0
    for t in prange(ntasks):
        bad = 0.0
        W, Wk = np.empty(12 * B), np.empty(12 * B)
        ZO, ZOk = np.empty(nzo), np.empty(nzok)
        Qt, Qdt, Qddt = np.empty(nq * B), np.empty(nq * B), np.empty(nq * B)
        T, D = np.empty(12 * n), np.empty(6 * n)
        V, w = np.empty(6), np.empty(3)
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
            for b in range(nb):
                frames = (W, Wk, ZO, ZOk)
                _one(geom, ints, kgeom, kints, *frames, Qdt, Qddt, b, n, variant, point, mode, T, D, V, w)
                base = (i0 + b) * width
                if mode == ACCELERATION:
                    for r in range(m):
                        flat[base + r] = D[rowsel[r]]
                else:
                    for r in range(m):
                        src = rowsel[r] * n
                        for c in range(n):
                            flat[base + r * n + c] = D[src + c]
        nonfinite_sum += bad
    return nonfinite_sum
