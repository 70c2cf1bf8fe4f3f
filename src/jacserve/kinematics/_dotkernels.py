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


@njit(cache=True, fastmath={"contract"})
def _screws(geom, ints, ZO, Qdt, V, JT, DT):
    """The chunk's screw-form ``J`` into ``JT`` and ``J̇`` into ``DT``; the end body's twist into ``V``.

    Rows ``[w; m]``: angular, then the velocity of the body point at the origin of {0}. ``V`` rows
    ``[ω; v_o]`` [rad/s, m/s]. Branch-free over the chunk: a prismatic joint's screw is
    ``[0; z]``, a revolute one's ``[z; o x z]``, by the weights ``rv``, ``pv``.
    """
    JT[:] = 0.0
    DT[:] = 0.0
    V[:] = 0.0
    w0, w1, w2 = V[0:B], V[B : 2 * B], V[2 * B : 3 * B]
    m0, m1, m2 = V[3 * B : 4 * B], V[4 * B : 5 * B], V[5 * B : 6 * B]
    for j in range(geom.shape[0]):
        mul = geom[j, 12]
        col = ints[j, 1]
        pv = 1.0 if ints[j, 0] == 1 else 0.0
        rv = 1.0 - pv
        z0, z1, z2 = (
            ZO[6 * j * B : (6 * j + 1) * B],
            ZO[(6 * j + 1) * B : (6 * j + 2) * B],
            ZO[(6 * j + 2) * B : (6 * j + 3) * B],
        )
        o0, o1, o2 = (
            ZO[(6 * j + 3) * B : (6 * j + 4) * B],
            ZO[(6 * j + 4) * B : (6 * j + 5) * B],
            ZO[(6 * j + 5) * B : (6 * j + 6) * B],
        )
        qd = Qdt[col * B : (col + 1) * B]
        c0 = 6 * col * B
        J0, J1, J2 = JT[c0 : c0 + B], JT[c0 + B : c0 + 2 * B], JT[c0 + 2 * B : c0 + 3 * B]
        J3, J4, J5 = JT[c0 + 3 * B : c0 + 4 * B], JT[c0 + 4 * B : c0 + 5 * B], JT[c0 + 5 * B : c0 + 6 * B]
        D0, D1, D2 = DT[c0 : c0 + B], DT[c0 + B : c0 + 2 * B], DT[c0 + 2 * B : c0 + 3 * B]
        D3, D4, D5 = DT[c0 + 3 * B : c0 + 4 * B], DT[c0 + 4 * B : c0 + 5 * B], DT[c0 + 5 * B : c0 + 6 * B]
        for b in range(B):
            zx, zy, zz, ox, oy, oz = z0[b], z1[b], z2[b], o0[b], o1[b], o2[b]
            sx, sy, sz = rv * zx, rv * zy, rv * zz
            ux = rv * (oy * zz - oz * zy) + pv * zx
            uy = rv * (oz * zx - ox * zz) + pv * zy
            uz = rv * (ox * zy - oy * zx) + pv * zz
            wx, wy, wz, mx, my, mz = w0[b], w1[b], w2[b], m0[b], m1[b], m2[b]
            # Ṡ = V x S = [ω x s; v_o x s + ω x u].
            J0[b] += mul * sx
            J1[b] += mul * sy
            J2[b] += mul * sz
            J3[b] += mul * ux
            J4[b] += mul * uy
            J5[b] += mul * uz
            D0[b] += mul * (wy * sz - wz * sy)
            D1[b] += mul * (wz * sx - wx * sz)
            D2[b] += mul * (wx * sy - wy * sx)
            D3[b] += mul * ((my * sz - mz * sy) + (wy * uz - wz * uy))
            D4[b] += mul * ((mz * sx - mx * sz) + (wz * ux - wx * uz))
            D5[b] += mul * ((mx * sy - my * sx) + (wx * uy - wy * ux))
            rate = mul * qd[b]
            w0[b], w1[b], w2[b] = wx + rate * sx, wy + rate * sy, wz + rate * sz
            m0[b], m1[b], m2[b] = mx + rate * ux, my + rate * uy, mz + rate * uz


@njit(cache=True, fastmath={"contract"})
def _reference_point(W, point, P):
    """``P`` := the point in {0} [m]: ``p_0_n + R_0_n r`` (where ``point[3]`` is set) or ``p_0_n``."""
    rx, ry, rz, flag = point[0], point[1], point[2], point[3]
    for i in range(3):
        Pi = P[i * B : (i + 1) * B]
        pi = W[(9 + i) * B : (10 + i) * B]
        ra, rb, rc = (
            W[3 * i * B : (3 * i + 1) * B],
            W[(3 * i + 1) * B : (3 * i + 2) * B],
            W[(3 * i + 2) * B : (3 * i + 3) * B],
        )
        if flag != 0.0:
            for b in range(B):
                Pi[b] = pi[b] + (ra[b] * rx + rb[b] * ry + rc[b] * rz)
        else:
            for b in range(B):
                Pi[b] = pi[b]


@njit(cache=True, fastmath={"contract"})
def _conventional(JT, DT, V, P, n):
    """``JT``, ``DT`` from the screw form to the conventional ``[v_P; ω]`` at ``P`` [m] in {0}, in place.

    ``v = m - p x w``, ``v̇ = ṁ - p x ẇ - ṗ x w`` with ``ṗ = v_o + ω x p`` the velocity of P.
    """
    w0, w1, w2, m0, m1, m2 = (
        V[0:B],
        V[B : 2 * B],
        V[2 * B : 3 * B],
        V[3 * B : 4 * B],
        V[4 * B : 5 * B],
        V[5 * B : 6 * B],
    )
    p0, p1, p2 = P[0:B], P[B : 2 * B], P[2 * B : 3 * B]
    for c in range(n):
        c0 = 6 * c * B
        J0, J1, J2 = JT[c0 : c0 + B], JT[c0 + B : c0 + 2 * B], JT[c0 + 2 * B : c0 + 3 * B]
        J3, J4, J5 = JT[c0 + 3 * B : c0 + 4 * B], JT[c0 + 4 * B : c0 + 5 * B], JT[c0 + 5 * B : c0 + 6 * B]
        D0, D1, D2 = DT[c0 : c0 + B], DT[c0 + B : c0 + 2 * B], DT[c0 + 2 * B : c0 + 3 * B]
        D3, D4, D5 = DT[c0 + 3 * B : c0 + 4 * B], DT[c0 + 4 * B : c0 + 5 * B], DT[c0 + 5 * B : c0 + 6 * B]
        for b in range(B):
            px, py, pz = p0[b], p1[b], p2[b]
            wx, wy, wz = w0[b], w1[b], w2[b]
            qx = m0[b] + (wy * pz - wz * py)
            qy = m1[b] + (wz * px - wx * pz)
            qz = m2[b] + (wx * py - wy * px)
            jx, jy, jz = J0[b], J1[b], J2[b]
            dx, dy, dz = D0[b], D1[b], D2[b]
            vx = J3[b] - (py * jz - pz * jy)
            vy = J4[b] - (pz * jx - px * jz)
            vz = J5[b] - (px * jy - py * jx)
            ex = D3[b] - (py * dz - pz * dy) - (qy * jz - qz * jy)
            ey = D4[b] - (pz * dx - px * dz) - (qz * jx - qx * jz)
            ez = D5[b] - (px * dy - py * dx) - (qx * jy - qy * jx)
            J0[b], J1[b], J2[b], J3[b], J4[b], J5[b] = vx, vy, vz, jx, jy, jz
            D0[b], D1[b], D2[b], D3[b], D4[b], D5[b] = ex, ey, ez, dx, dy, dz


@njit(cache=True, fastmath={"contract"})
def _angular_velocity(kgeom, kints, ZOk, Qdt, w):
    """``w`` := ω of the chain's last body [rad/s] in {0}: ``Σ q̇_j z_j`` over its revolute joints."""
    w[:] = 0.0
    w0, w1, w2 = w[0:B], w[B : 2 * B], w[2 * B : 3 * B]
    for j in range(kgeom.shape[0]):
        if kints[j, 0] == 0:
            mul = kgeom[j, 12]
            qd = Qdt[kints[j, 1] * B : (kints[j, 1] + 1) * B]
            z0, z1, z2 = (
                ZOk[6 * j * B : (6 * j + 1) * B],
                ZOk[(6 * j + 1) * B : (6 * j + 2) * B],
                ZOk[(6 * j + 2) * B : (6 * j + 3) * B],
            )
            for b in range(B):
                rate = mul * qd[b]
                w0[b] += rate * z0[b]
                w1[b] += rate * z1[b]
                w2[b] += rate * z2[b]


@njit(cache=True, fastmath={"contract"})
def _in_frame(JT, DT, S, w, n, swap, OT):
    """``OT`` := ``R_k_0 (J̇_0 - [ω_k]x J_0)`` blockwise (``S``: ``R_0_k`` rows; ``w``: ω_k rows [rad/s]).

    ``swap``: the angular block first (the body form).
    """
    w0, w1, w2 = w[0:B], w[B : 2 * B], w[2 * B : 3 * B]
    r00, r01, r02 = S[0:B], S[B : 2 * B], S[2 * B : 3 * B]
    r10, r11, r12 = S[3 * B : 4 * B], S[4 * B : 5 * B], S[5 * B : 6 * B]
    r20, r21, r22 = S[6 * B : 7 * B], S[7 * B : 8 * B], S[8 * B : 9 * B]
    for c in range(n):
        for blk in range(2):
            src = (6 * c + 3 * blk) * B
            dst = (6 * c + 3 * (1 - blk if swap else blk)) * B
            Ja, Jb, Jc = JT[src : src + B], JT[src + B : src + 2 * B], JT[src + 2 * B : src + 3 * B]
            Da, Db, Dc = DT[src : src + B], DT[src + B : src + 2 * B], DT[src + 2 * B : src + 3 * B]
            Oa, Ob, Oc = OT[dst : dst + B], OT[dst + B : dst + 2 * B], OT[dst + 2 * B : dst + 3 * B]
            for b in range(B):
                jx, jy, jz, wx, wy, wz = Ja[b], Jb[b], Jc[b], w0[b], w1[b], w2[b]
                ex = Da[b] - (wy * jz - wz * jy)
                ey = Db[b] - (wz * jx - wx * jz)
                ez = Dc[b] - (wx * jy - wy * jx)
                Oa[b] = r00[b] * ex + r10[b] * ey + r20[b] * ez
                Ob[b] = r01[b] * ex + r11[b] * ey + r21[b] * ez
                Oc[b] = r02[b] * ex + r12[b] * ey + r22[b] * ez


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
    """One chunk's ``J̇`` or accelerations in the scratch ``S`` (``JT, DT, OT, V, P, w, A``).

    Returns where the result is: 0 ``DT`` (column c, row r at ``[(6c + r) B]``), 1 ``OT`` (the
    same layout) or 2 ``A`` (row r at ``[r B]``).
    """
    JT, DT, OT, V, P, w, A = S
    n = JT.shape[0] // (6 * B)
    _screws(geom, ints, ZO, Qdt, V, JT, DT)
    if variant == 1 and mode == JACOBIAN_DOT:
        return 0  # screw: [ω; v_o] rows as they are
    _reference_point(W, point, P)
    _conventional(JT, DT, V, P, n)
    if mode == ACCELERATION:
        _acceleration(JT, DT, Qdt, Qddt, Wk, n, variant == 3, A)
        return 2
    if variant == 0:
        return 0
    if variant == 2:  # body: {n}'s axes, ω_n of the end body, angular first
        _in_frame(JT, DT, W, V, n, True, OT)
    else:
        _angular_velocity(kgeom, kints, ZOk, Qdt, w)
        _in_frame(JT, DT, Wk, w, n, False, OT)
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
            np.empty(6 * B),
            np.empty(3 * B),
            np.empty(3 * B),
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
                S[1] if where == 0 else (S[2] if where == 1 else S[6]),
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
