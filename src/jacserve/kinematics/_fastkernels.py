r"""numba kernels of :mod:`jacserve.kinematics.fast` (imported by it on first use; this imports numba).

Layout: one task of the parallel loop owns a run of chunks of :data:`B` configurations and a flat
scratch buffer per quantity, each component a row of ``B`` values (``W[k*B + b]``: component k of
configuration b of the chunk), so that every inner loop runs over ``b`` with unit stride and
compile-time constant offsets between rows; the compiler can then prove the rows do not overlap
and vectorize (indices that would need wraparound code are kept unsigned or taken through slices,
which would otherwise stop it). A short last chunk is padded with ``q = 0`` and only its real
configurations are copied out.

Scratch rows (per task):
    ``W``   pose of the current frame: ``R_0_i`` row-major 0:9, ``p_0_i`` [m] 9:12 (``Wk`` for {k});
    ``ZO``  per moving joint j, rows ``6j .. 6j+5``: ``z_j`` (3) and ``o_j`` [m] (3), in {0};
    ``Qt``  the chunk's configurations, transposed.

The forward kinematics is vectorized over the chunk; the Jacobians are then written one
configuration at a time, all its columns together into its own contiguous ``6n`` block in
``out``'s own layout (whole cache lines, no transposition pass): straight into ``out`` when all six
rows are wanted, else into a ``6n × B`` block whose selected rows are then copied. A large output
(``lead`` >= 0) is instead written by non-temporal full-line stores
(:mod:`jacserve.kinematics._streaming`), never read into the cache: when it starts a cache line
(``lead`` = 0, as every fresh result does) a *group* at a time, the fewest configurations whose
values fill whole lines (1, 2, 4 or 8), computed into a block of a few lines and streamed at once,
so that the scratch stays in L1 (6-10% faster than staging the chunk); otherwise, and for a
chunk's short tail, the chunk is staged in that layout and copied out.
Each task writes only its own configurations, so a fresh ``out``'s pages are first touched
(faulted in) by the thread that fills them, in parallel.

Every kernel is ``fastmath={"contract"}``: a multiply followed by an add may become one fused
multiply-add (a single IEEE rounding instead of two: ~10% faster, and never less accurate); no
reassociation, no approximate functions, no assumption about NaN or inf. Every loop over a chunk
runs exactly ``B`` iterations (no scalar remainder), so a configuration's arithmetic is the same
wherever it sits in a batch.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import njit, prange

from ._streaming import LINE, store_fence, stream_line

__all__ = [
    "PARALLEL_MIN",
    "TASKS_PER_THREAD",
    "B",
    "forward_kinematics",
    "jacobian_kernel",
    "launch",
    "load_chunk",
    "max_threads",
    "nonfinite",
    "num_threads",
    "numba_version",
    "pose_kernel",
    "set_threads",
    "sincos",
]

#: Configurations per chunk (a compile-time constant of every kernel; the scratch for one chunk is a
#: few tens of KiB, resident in the L1/L2 cache).
B = 64
#: Above this |q| [rad] a chunk takes libm's sin/cos instead of the inlined polynomial.
_LIMIT = 1.0e6
# fdlibm: 2/pi, pi/2 in three 33-bit pieces (k * piece is exact for |k| < 2**20), and the minimax
# coefficients of __kernel_sin / __kernel_cos on [-pi/4, pi/4].
_TWO_OVER_PI = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e00
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_3 = 2.02226624871116645580e-21
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


def numba_version() -> str:
    """The numba version string."""
    return numba.__version__


def num_threads() -> int:
    """Threads a parallel kernel launched from this thread runs on."""
    return int(numba.get_num_threads())


def max_threads() -> int:
    """Threads numba started (``NUMBA_NUM_THREADS``): the most a kernel can run on."""
    return int(numba.config.NUMBA_NUM_THREADS)


def set_threads(count: int) -> None:
    """Let kernels launched from this thread run on ``count`` threads."""
    numba.set_num_threads(count)


#: Below this many configurations a kernel runs on the calling thread alone: waking the other
#: threads costs more than it saves (and, on a busy machine, can cost a scheduler time slice).
PARALLEL_MIN = 2048


#: Tasks per thread of a parallel launch, handed out one at a time (dynamic scheduling): a thread
#: that another process slows down takes fewer of them instead of holding up the whole call.
TASKS_PER_THREAD = 16


def launch(kernel, args: tuple, N: int, chunk: int = B):
    """``kernel(*args, ntasks)`` over ``N`` items in whole chunks of ``chunk``, load-balanced; its result.

    Up to :data:`TASKS_PER_THREAD` tasks per thread (of 4 chunks at least), taken one at a time by
    whichever thread is free (numba's parallel chunk size 1); a small batch runs on the calling
    thread alone.
    """
    threads = num_threads() if N >= PARALLEL_MIN else 1
    # At least 4 chunks per task: a task's scratch buffers cost about a chunk's work to set up.
    ntasks = max(1, min(-(-N // (4 * chunk)), TASKS_PER_THREAD * threads))
    previous = num_threads()
    chunksize = numba.set_parallel_chunksize(1)  # this thread's next parallel launches only
    try:
        if threads != previous:
            numba.set_num_threads(threads)
        return kernel(*args, ntasks)
    finally:
        numba.set_parallel_chunksize(chunksize)
        if threads != previous:
            numba.set_num_threads(previous)


@njit(cache=True, fastmath={"contract"}, inline="always")
def sincos(x):
    """``(sin x, cos x)`` within 1 ulp of libm for ``|x| <= 1e6`` rad (branch-free, vectorizable)."""
    k = np.floor(x * _TWO_OVER_PI + 0.5)
    r = ((x - k * _PIO2_1) - k * _PIO2_2) - k * _PIO2_3  # x - k pi/2, |r| <= pi/4
    z = r * r
    s = r + (z * r) * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    cr = z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    c = w + (((1.0 - w) - hz) + z * cr)
    quadrant = np.int64(k) & 3
    odd = (quadrant & 1) == 1
    sa = c if odd else s
    ca = s if odd else c
    sin_x = -sa if quadrant >= 2 else sa
    cos_x = -ca if (quadrant == 1 or quadrant == 2) else ca
    return sin_x, cos_x


@njit(cache=True, fastmath={"contract"}, inline="always")
def _advance(W, zo, b, s, c, d, cs, slides):
    """Configuration b of the chunk through one joint: ``W`` from the parent's pose to the joint's.

    ``s``, ``c``: ``sin q``, ``cos q``; ``d``: the slide [m] of a prismatic joint (``slides``, a
    constant at each call: a revolute joint's code has no ``d`` terms at all); ``cs``: the joint's
    ``C`` (row-major) and ``p_c``. The joint's ``z``, ``o`` in {0} go to ``zo``.
    """
    c00, c01, c02, c10, c11, c12, c20, c21, c22, px, py, pz = cs
    r00, r01, r02 = W[0 * B + b], W[1 * B + b], W[2 * B + b]
    r10, r11, r12 = W[3 * B + b], W[4 * B + b], W[5 * B + b]
    r20, r21, r22 = W[6 * B + b], W[7 * B + b], W[8 * B + b]
    # M = R_0_p' C: the joint's axis frame at q_j = 0, in {0}.
    m00 = r00 * c00 + r01 * c10 + r02 * c20
    m01 = r00 * c01 + r01 * c11 + r02 * c21
    m02 = r00 * c02 + r01 * c12 + r02 * c22
    m10 = r10 * c00 + r11 * c10 + r12 * c20
    m11 = r10 * c01 + r11 * c11 + r12 * c21
    m12 = r10 * c02 + r11 * c12 + r12 * c22
    m20 = r20 * c00 + r21 * c10 + r22 * c20
    m21 = r20 * c01 + r21 * c11 + r22 * c21
    m22 = r20 * c02 + r21 * c12 + r22 * c22
    # o_j = p_0_p' + R_0_p' p_c (+ d z_j, z_j = M e_z): the joint frame's origin in {0}.
    ox = W[9 * B + b] + (r00 * px + r01 * py + r02 * pz)
    oy = W[10 * B + b] + (r10 * px + r11 * py + r12 * pz)
    oz = W[11 * B + b] + (r20 * px + r21 * py + r22 * pz)
    if slides:
        ox, oy, oz = ox + d * m02, oy + d * m12, oz + d * m22
    # R_0_j' = M Rz(q): Rz = [[c, -s, 0], [s, c, 0], [0, 0, 1]].
    W[0 * B + b] = c * m00 + s * m01
    W[1 * B + b] = c * m01 - s * m00
    W[2 * B + b] = m02
    W[3 * B + b] = c * m10 + s * m11
    W[4 * B + b] = c * m11 - s * m10
    W[5 * B + b] = m12
    W[6 * B + b] = c * m20 + s * m21
    W[7 * B + b] = c * m21 - s * m20
    W[8 * B + b] = m22
    W[9 * B + b] = ox
    W[10 * B + b] = oy
    W[11 * B + b] = oz
    zo[b] = m02
    zo[B + b] = m12
    zo[2 * B + b] = m22
    zo[3 * B + b] = ox
    zo[4 * B + b] = oy
    zo[5 * B + b] = oz


@njit(cache=True, fastmath={"contract"})
def _fk(Qt, geom, ints, tip, W, ZO, rotation):
    """``T_0_frame`` of the chunk into ``W``; every moving joint's ``z``, ``o`` into ``ZO``.

    Joint j in its axis frame {j'} (:class:`jacserve.kinematics.fast.ChainPlan`): with the parent's
    ``R_0_p'``, ``p_0_p'`` in ``W``, ``M = R_0_p' C``, ``z_j = M e_z``, ``o_j = p_0_p' + R_0_p' p_c +
    d z_j`` and ``R_0_j' = M Rz(q)``. ``rotation``: whether ``R_0_frame`` is wanted too; if not, only
    ``p_0_frame`` is (``W`` rows 0:9 then hold the last moving joint's ``R_0_j'``): the conventional
    Jacobian in {0} needs no frame rotation.
    """
    for b in range(B):
        W[0 * B + b] = 1.0
        W[1 * B + b] = 0.0
        W[2 * B + b] = 0.0
        W[3 * B + b] = 0.0
        W[4 * B + b] = 1.0
        W[5 * B + b] = 0.0
        W[6 * B + b] = 0.0
        W[7 * B + b] = 0.0
        W[8 * B + b] = 1.0
        W[9 * B + b] = 0.0
        W[10 * B + b] = 0.0
        W[11 * B + b] = 0.0
    for j in range(geom.shape[0]):
        g = geom[j]
        mul, off = g[12], g[13]
        # Slices keep every index below non-negative and affine in b (no wraparound: SIMD).
        qj = Qt[ints[j, 1] * B : (ints[j, 1] + 1) * B]
        zo = ZO[6 * j * B : 6 * (j + 1) * B]
        cs = (g[0], g[1], g[2], g[3], g[4], g[5], g[6], g[7], g[8], g[9], g[10], g[11])
        # The joint's own position q_j = multiplier * q[source] + offset (1, 0 unless a mimic joint).
        if ints[j, 0] == 1:  # prismatic: no rotation (sin 0, cos 1), slide d = q_j along z
            for b in range(B):
                _advance(W, zo, b, 0.0, 1.0, mul * qj[b] + off, cs, True)
        else:
            big = 0.0
            for b in range(B):
                big = max(big, abs(mul * qj[b] + off))
            if big <= _LIMIT:
                for b in range(B):
                    s, c = sincos(mul * qj[b] + off)
                    _advance(W, zo, b, s, c, 0.0, cs, False)
            else:
                for b in range(B):
                    x = mul * qj[b] + off
                    _advance(W, zo, b, np.sin(x), np.cos(x), 0.0, cs, False)
    t00, t01, t02, t10, t11, t12 = tip[0], tip[1], tip[2], tip[3], tip[4], tip[5]
    t20, t21, t22, tx, ty, tz = tip[6], tip[7], tip[8], tip[9], tip[10], tip[11]
    for b in range(B):
        # T_0_n = T_0_m T_m_n: the fixed joints after the last moving joint.
        r00, r01, r02 = W[0 * B + b], W[1 * B + b], W[2 * B + b]
        r10, r11, r12 = W[3 * B + b], W[4 * B + b], W[5 * B + b]
        r20, r21, r22 = W[6 * B + b], W[7 * B + b], W[8 * B + b]
        W[9 * B + b] = W[9 * B + b] + (r00 * tx + r01 * ty + r02 * tz)
        W[10 * B + b] = W[10 * B + b] + (r10 * tx + r11 * ty + r12 * tz)
        W[11 * B + b] = W[11 * B + b] + (r20 * tx + r21 * ty + r22 * tz)
    if not rotation:
        return
    for b in range(B):
        r00, r01, r02 = W[0 * B + b], W[1 * B + b], W[2 * B + b]
        r10, r11, r12 = W[3 * B + b], W[4 * B + b], W[5 * B + b]
        r20, r21, r22 = W[6 * B + b], W[7 * B + b], W[8 * B + b]
        W[0 * B + b] = r00 * t00 + r01 * t10 + r02 * t20
        W[1 * B + b] = r00 * t01 + r01 * t11 + r02 * t21
        W[2 * B + b] = r00 * t02 + r01 * t12 + r02 * t22
        W[3 * B + b] = r10 * t00 + r11 * t10 + r12 * t20
        W[4 * B + b] = r10 * t01 + r11 * t11 + r12 * t21
        W[5 * B + b] = r10 * t02 + r11 * t12 + r12 * t22
        W[6 * B + b] = r20 * t00 + r21 * t10 + r22 * t20
        W[7 * B + b] = r20 * t01 + r21 * t11 + r22 * t21
        W[8 * B + b] = r20 * t02 + r21 * t12 + r22 * t22


@njit(cache=True, fastmath={"contract"})
def _load_chunk(Q, i0, nb, Qt):
    """Configurations ``i0 .. i0+nb-1`` transposed into ``Qt``; padding rows get ``q = 0``.

    One joint at a time, over the chunk inside (strided loads, unit-stride stores: it vectorizes;
    half the time of a configuration-at-a-time copy, ``benchmarks/probe_stages.py``).
    """
    for k in range(Q.shape[1]):
        col = Q[i0 : i0 + nb, k]
        row = Qt[k * B : (k + 1) * B]
        for b in range(nb):
            row[b] = col[b]
        for b in range(nb, B):
            row[b] = 0.0


@njit(cache=True, fastmath={"contract", "reassoc"})
def _nonfinite(Qt):
    """0.0 when every value of ``Qt`` is finite, else NaN: the sum of ``x * 0`` (NaN for inf or NaN).

    Reassociation (this function's only fast-math beyond contraction) lets the sum vectorize; it
    cannot change the answer: a sum of zeros is zero in any order, and a NaN term stays NaN.
    ``x * 0`` is never folded to 0 (that would need "no NaNs" and "no signed zeros").
    """
    acc = 0.0
    for i in range(Qt.shape[0]):
        acc += Qt[i] * 0.0
    return acc


@njit(cache=True, fastmath={"contract"}, inline="always")
def _revolute_column(ZO, zo, px, py, pz):
    """A revolute joint's conventional column ``[z x (p_0_n - o); z]`` (``z``, ``o`` at ``ZO[zo::B]``)."""
    zx, zy, zz = ZO[zo], ZO[zo + B], ZO[zo + 2 * B]
    dx, dy, dz = px - ZO[zo + 3 * B], py - ZO[zo + 4 * B], pz - ZO[zo + 5 * B]
    return zy * dz - zz * dy, zz * dx - zx * dz, zx * dy - zy * dx, zx, zy, zz


@njit(cache=True, fastmath={"contract"})
def _columns(geom, ints, W, S, ZO, T, n, variant, lo, hi):
    """Configurations ``lo .. hi-1`` of the chunk into ``T``: b's 6×n matrix at ``T[6n (b - lo):]``.

    ``variant`` 0: conventional in {0}, 1: screw, 2: body (``S`` holds ``R_0_n``), 3: conventional in
    {k} (``S`` holds ``R_0_k``). Columns from docs/conventions.md; a mimic joint adds ``multiplier ×`` its
    column to its primary's. One configuration at a time, all its columns: its ``6n`` values are
    written together into its own contiguous block (whole cache lines, in the final layout), not
    spread over the chunk's passes.
    """
    J = geom.shape[0]
    plain = variant == 0  # conventional in {0}, every joint revolute, unscaled, in a column of its own
    for j in range(J):
        plain = plain and ints[j, 0] == 0 and ints[j, 2] == 1 and geom[j, 12] == 1.0
    if plain:  # the common case, with none of the branches and products below (~5% of the kernel)
        for b in range(lo, hi):
            t = T[(b - lo) * 6 * n : (b - lo + 1) * 6 * n]
            px, py, pz = W[9 * B + b], W[10 * B + b], W[11 * B + b]
            for j in range(J):
                col = ints[j, 1]
                zo = 6 * j * B + b
                vx, vy, vz, wx, wy, wz = _revolute_column(ZO, zo, px, py, pz)
                t[col] = vx
                t[n + col] = vy
                t[2 * n + col] = vz
                t[3 * n + col] = wx
                t[4 * n + col] = wy
                t[5 * n + col] = wz
        return
    for b in range(lo, hi):
        t = T[(b - lo) * 6 * n : (b - lo + 1) * 6 * n]
        px, py, pz = W[9 * B + b], W[10 * B + b], W[11 * B + b]
        if variant >= 2:
            # Both blocks into the axes of {n} (body) or {k}: R_n_0 = R_0_n^T, R_k_0 = R_0_k^T.
            r00, r01, r02 = S[b], S[B + b], S[2 * B + b]
            r10, r11, r12 = S[3 * B + b], S[4 * B + b], S[5 * B + b]
            r20, r21, r22 = S[6 * B + b], S[7 * B + b], S[8 * B + b]
        else:
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
        for j in range(J):
            mul = geom[j, 12]
            prism = ints[j, 0] == 1
            col = ints[j, 1]
            zo = 6 * j * B + b
            zx, zy, zz = ZO[zo], ZO[zo + B], ZO[zo + 2 * B]
            ox, oy, oz = ZO[zo + 3 * B], ZO[zo + 4 * B], ZO[zo + 5 * B]
            if variant == 1:
                # Screw [w; v_o]: revolute [z; o x z], prismatic [0; z].
                if prism:
                    a0, a1, a2, b0, b1, b2 = 0.0, 0.0, 0.0, zx, zy, zz
                else:
                    a0, a1, a2 = zx, zy, zz
                    b0, b1, b2 = oy * zz - oz * zy, oz * zx - ox * zz, ox * zy - oy * zx
            else:
                # Conventional [v; w] in {0}: revolute [z x (p_0_n - o); z], prismatic [z; 0].
                if prism:
                    vx, vy, vz, wx, wy, wz = zx, zy, zz, 0.0, 0.0, 0.0
                else:
                    vx, vy, vz, wx, wy, wz = _revolute_column(ZO, zo, px, py, pz)
                if variant == 0:
                    a0, a1, a2, b0, b1, b2 = vx, vy, vz, wx, wy, wz
                else:
                    tv0 = r00 * vx + r10 * vy + r20 * vz
                    tv1 = r01 * vx + r11 * vy + r21 * vz
                    tv2 = r02 * vx + r12 * vy + r22 * vz
                    tw0 = r00 * wx + r10 * wy + r20 * wz
                    tw1 = r01 * wx + r11 * wy + r21 * wz
                    tw2 = r02 * wx + r12 * wy + r22 * wz
                    if variant == 2:  # body: angular first, [w_b; v_b]
                        a0, a1, a2, b0, b1, b2 = tw0, tw1, tw2, tv0, tv1, tv2
                    else:  # conventional in {k}: [v; w]
                        a0, a1, a2, b0, b1, b2 = tv0, tv1, tv2, tw0, tw1, tw2
            if ints[j, 2] == 1:
                t[col] = mul * a0
                t[n + col] = mul * a1
                t[2 * n + col] = mul * a2
                t[3 * n + col] = mul * b0
                t[4 * n + col] = mul * b1
                t[5 * n + col] = mul * b2
            else:
                t[col] += mul * a0
                t[n + col] += mul * a1
                t[2 * n + col] += mul * a2
                t[3 * n + col] += mul * b0
                t[4 * n + col] += mul * b1
                t[5 * n + col] += mul * b2


#: :func:`_columns` inlined where it is called (once per group of a chunk: a call per group costs
#: more than the group's arithmetic); compiled from the same source.
_columns_inline = njit(cache=True, fastmath={"contract"}, inline="always")(_columns.py_func)


@njit(cache=True, fastmath={"contract"})
def _select_rows(src, dst, rowsel, n, count):
    """The selected rows of ``count`` full ``6 × n`` blocks of ``src`` into ``dst``, block by block.

    ``src`` holds all six rows of each configuration (``6n`` values), ``dst`` the ``m`` rows of
    ``rowsel`` in that order (``mn`` values per configuration).
    """
    m = rowsel.shape[0]
    for b in range(count):
        for r in range(m):
            row = 6 * b + rowsel[r]
            dst[(b * m + r) * n : (b * m + r + 1) * n] = src[row * n : (row + 1) * n]


@njit(cache=True, fastmath={"contract"})
def _stream_out(src, flat, start, count, lead):
    """``flat[start : start + count] = src[:count]``: whole 64-byte lines by non-temporal stores.

    ``lead`` is the index of ``flat``'s first value that starts a cache line (0 to 7): the values
    before the first line start in the range and after the last whole line, partial lines, are
    stored as usual (a line split between two chunks gets both halves that way, from either task).
    """
    head = min((lead - start) % LINE, count)
    for r in range(head):
        flat[start + r] = src[r]
    k = head
    while k + LINE <= count:
        stream_line(flat, start + k, src, k)
        k += LINE
    for r in range(k, count):
        flat[start + r] = src[r]


@njit(parallel=True, cache=True, fastmath={"contract"}, nogil=True)
def jacobian_kernel(Q, geom, ints, tip, kgeom, kints, ktip, variant, sparse, rowsel, lead, out, ntasks):
    """``out[i] = J(Q[i])[rowsel]`` for every configuration (``variant``: see :func:`_columns`).

    Returns 0.0 when every value of ``Q`` is finite, else NaN (then ``out`` holds garbage): the
    caller's finiteness check, done here on the chunks already in the cache instead of in a
    separate pass over ``Q``. A non-finite angle cannot make the kernel misbehave: no index or loop
    bound depends on a value of ``Q``.

    ``geom, ints, tip`` describe the chain to {n}; ``kgeom, kints, ktip`` the chain to {k} (variant 3).
    ``sparse``: some columns have no joint on the chain (they are zero). ``lead`` >= 0 (``out`` large;
    the index of its first value on a cache line): written by non-temporal full-line stores
    (:mod:`jacserve.kinematics._streaming`), a group of configurations at a time when ``lead`` = 0
    (whole lines each), else a chunk at a time staged in scratch in ``out``'s layout; ``lead`` = -1:
    a chunk goes straight into ``out`` when all six rows are wanted, else through a scratch block. Each task
    writes its own configurations, so a fresh ``out``'s pages are first touched by the thread that
    fills them.
    """
    N = Q.shape[0]
    n = out.shape[2]
    m = rowsel.shape[0]
    full = m == 6
    for r in range(m):
        full = full and rowsel[r] == r
    flat = out.reshape(N * m * n)
    chunks = (N + B - 1) // B
    stream = lead >= 0
    nzo = 6 * max(geom.shape[0], kgeom.shape[0], 1) * B
    # A group: the fewest configurations whose values fill whole 64-byte lines (1, 2, 4 or 8).
    g = 1
    while (m * n * g) % LINE != 0:
        g *= 2
    grouped = stream and lead == 0
    nonfinite = 0.0
    for t in prange(ntasks):
        bad = 0.0
        W = np.empty(12 * B)
        Wk = np.empty(12 * B)
        ZO = np.empty(nzo)
        Qt = np.empty(Q.shape[1] * B)
        Ja = np.empty(6 * n * B)
        Js = np.empty(m * n * B if stream and not full else 0)
        Ga = np.empty(6 * n * g if grouped else 0)
        Gs = np.empty(m * n * g if grouped and not full else 0)
        for chunk in range(t * chunks // ntasks, (t + 1) * chunks // ntasks):
            i0 = chunk * B
            nb = min(B, N - i0)
            _load_chunk(Q, i0, nb, Qt)
            bad += _nonfinite(Qt)
            if variant == 3:
                _fk(Qt, kgeom, kints, ktip, Wk, ZO, True)  # R_0_k only (ZO is overwritten next)
            _fk(Qt, geom, ints, tip, W, ZO, variant == 2)  # R_0_n: the body form only
            S = W if variant == 2 else Wk
            if grouped and nb == B:
                # A line-aligned output, a whole chunk: a group at a time into a block of a few
                # lines, streamed at once (the scratch stays in L1, where a staged chunk would not).
                for b0 in range(0, B, g):
                    if sparse:
                        Ga[:] = 0.0
                    _columns_inline(geom, ints, W, S, ZO, Ga, n, variant, b0, b0 + g)
                    if not full:
                        _select_rows(Ga, Gs, rowsel, n, g)
                    src = Ga if full else Gs
                    base = (i0 + b0) * m * n  # a multiple of LINE: i0 is one of B, b0 of g
                    for k in range(0, g * m * n, LINE):
                        stream_line(flat, base + k, src, k)
                continue
            direct = full and not stream
            T = flat[i0 * 6 * n : (i0 + nb) * 6 * n] if direct else Ja
            if sparse:
                T[:] = 0.0
            _columns(geom, ints, W, S, ZO, T, n, variant, 0, nb)
            if not full:
                # The selected rows, each (m, n) block contiguous: into out, or into the staging
                # block Js when streaming.
                _select_rows(Ja, Js if stream else flat[i0 * m * n : (i0 + nb) * m * n], rowsel, n, nb)
            if stream:
                _stream_out(Ja if full else Js, flat, i0 * m * n, nb * m * n, lead)
        if stream:
            store_fence()
        nonfinite += bad
    return nonfinite


@njit(parallel=True, cache=True, fastmath={"contract"}, nogil=True)
def pose_kernel(Q, geom, ints, tip, R_out, p_out, ntasks):
    """``R_out[i], p_out[i] = T_0_frame(Q[i])`` for every configuration."""
    N = Q.shape[0]
    chunks = (N + B - 1) // B
    nzo = 6 * max(geom.shape[0], 1) * B
    for t in prange(ntasks):
        W = np.empty(12 * B)
        ZO = np.empty(nzo)
        Qt = np.empty(Q.shape[1] * B)
        for chunk in range(t * chunks // ntasks, (t + 1) * chunks // ntasks):
            i0 = chunk * B
            nb = min(B, N - i0)
            _load_chunk(Q, i0, nb, Qt)
            _fk(Qt, geom, ints, tip, W, ZO, True)
            for b in range(nb):
                for r in range(3):
                    for c in range(3):
                        R_out[i0 + b, r, c] = W[(3 * r + c) * B + b]
                    p_out[i0 + b, r] = W[(9 + r) * B + b]


#: The chunk stages the second-order kernels (:mod:`jacserve.kinematics._dotkernels`) share.
forward_kinematics, load_chunk, nonfinite = _fk, _load_chunk, _nonfinite
