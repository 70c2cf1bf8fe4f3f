r"""The batched fast path: Jacobians and poses of N configurations at once, in one compiled kernel.

What it computes is exactly :mod:`jacserve.kinematics.jacobian` (docs/conventions.md), for a batch
``Q`` ``(N, n)``:
``J`` ``(N, m, n)`` in the conventional ``[v; w]`` (in {0} or any frame {k}), screw ``[w; v_o]`` or
body ``[w_b; v_b]`` form, task rows selected, and ``T_0_n`` as ``R_0_n`` ``(N, 3, 3)``, ``p_0_n``
``(N, 3)`` [m]. The batched API is :meth:`jacserve.Robot.jacobians` / :meth:`jacserve.Robot.poses`.

How
    A :class:`ChainPlan` is built once per (robot, frame) from the canonical URDF: the joints from
    {0} to the frame's link, fixed joints folded into the next moving joint's origin, as a
    structure of arrays. Each moving joint's frame {i} is seen through its *axis frame* {i'}, turned
    by a constant ``R_i_i'`` so that its z axis is the joint axis; per moving joint (parent {p'})::

        T_p'_i'(q_i) = [C, p_c] · [Rz(q_i), d_i e_z],  C = R_p'_p R_origin R_i_i',  p_c = R_p'_p p_origin
        M = R_0_p' C,  z_i = M e_z,  o_i = p_0_p' + R_0_p' p_c + d_i z_i,  R_0_i' = M Rz(q_i)

    so the per-configuration work is one ``sincos``, one 3×3 product and a rotation about z per
    joint. The kernel
    (numba ``@njit(parallel=True, cache=True, fastmath={"contract"})``: fused multiply-adds, nothing
    else of fast-math; in :mod:`jacserve.kinematics._fastkernels`)
    splits the batch into chunks of 64 configurations held in flat scratch buffers per thread (a few
    tens of KiB: they stay in the L1/L2 cache), loops over the chain's joints outside and over the
    chunk inside, so that the inner loops are straight-line code the compiler turns into SIMD
    instructions. The angle's ``sin`` and
    ``cos`` come from an inlined polynomial (fdlibm's kernels, Cody–Waite reduction, within 1 ulp of
    libm for ``|q| <= 1e6`` rad; beyond that the chunk uses libm), the one transcendental that would
    otherwise not vectorize. The columns are then those of docs/conventions.md, written one
    configuration at a time into its own block of the caller's ``(N, m, n)`` array (its final layout,
    whole cache lines; a scratch block only for a row subset; an output of :data:`STREAM_MIN_BYTES`
    or more goes through a small scratch block and non-temporal stores, :func:`streams`):

    * conventional in {0}: revolute ``[z_i x (p_0_n - o_i); z_i]``, prismatic ``[z_i; 0]``;
    * conventional in {k}: both blocks rotated by ``R_k_0 = R_0_k^T``;
    * screw: revolute ``[z_i; o_i x z_i]``, prismatic ``[0; z_i]`` (the joint screws);
    * body: ``[R_n_0 w; R_n_0 v]`` of the conventional column;

    and a mimic joint adds ``multiplier ×`` its column to its primary's. A configuration's result
    does not depend on its place in the batch, the chunking or the thread count.

Fallback
    numba is imported on first use of this module, never by ``import jacserve``. Where it is not
    installed, or compiling the kernel fails, or ``JACSERVE_DISABLE_NUMBA=1`` is set, the same calls
    run the same algorithm in NumPy (:mod:`jacserve.kinematics._fastnumpy`, whole-array operations
    over blocks of configurations), silently; :func:`backend` says which one runs. (The independent
    reimplementation, ``method="native"``, is no kinematics path: :mod:`jacserve.verify.reference`
    runs it.) Compiled code is cached on disk (numba ``cache=True``), so only the first process
    compiles. Kernel calls are serialized by a lock (numba's workqueue threading layer is
    not thread safe); the kernel itself runs on :func:`threads` threads and releases the GIL.
"""

from __future__ import annotations

import operator
import os
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..core.conventions import Form, natural_frame, parse_form, select_rows
from ..core.errors import InputError
from ..core.spatial import rpy_to_matrix, skew
from .buffers import check_out

if TYPE_CHECKING:  # pragma: no cover
    from .model import KinematicModel

__all__ = [
    "ChainPlan",
    "axis_frame",
    "backend",
    "build_plan",
    "fresh_output",
    "idle_threads_sleep",
    "jacobians",
    "kernel_lock",
    "limited_threads",
    "loaded",
    "output_buffer",
    "plan",
    "poses",
    "status",
    "streams",
    "threads",
    "warm_up",
]

# Kernel variants: conventional in {0}, screw, body; 3 is the conventional form in another frame {k}.
_FORM_CODE = {Form.CONVENTIONAL: 0, Form.SCREW: 1, Form.BODY: 2}
_IN_K = 3
# geom row layout (one moving joint): C 0:9 (row-major), p_c 9:12, multiplier 12, offset 13.
# ints row: kind, source column, first.
_GEOM_WIDTH = 14
_REVOLUTE, _PRISMATIC = 0, 1


@dataclass(frozen=True)
class ChainPlan:
    """The chain from {0} to one frame as a structure of arrays (fixed joints folded in).

    Every moving joint's frame {j} is replaced by its *axis frame* {j'} = {j} rotated by a constant
    ``R_j_j'`` whose z axis is the joint axis (``R_j_j' e_z = a``), so that the joint's own motion is
    a rotation about (or a slide along) z: ``T_p'_j'(q) = [C, p_c] · [Rz(q), d e_z]``. The constant
    rotations are folded into ``C`` and ``p_c`` (``C = R_p'_p R_origin R_j_j'``, ``p_c = R_p'_p
    p_origin``); the joint axis in {0} is then the third column of ``R_0_j'``.

    Attributes:
        frame: the frame the chain ends at.
        geom: ``(J, 14)`` per moving joint: ``C`` (9, row-major), ``p_c`` [m] (3), multiplier, offset;
            ``[C, p_c]`` is the pose of the joint's axis frame at q = 0 in its parent moving joint's
            axis frame (or {0}), the fixed joints in between folded in.
        ints: ``(J, 3)`` per moving joint: kind (0 revolute/continuous, 1 prismatic), the column
            (public joint variable) driving it, and 1 where it is the first joint writing that column.
        tip: ``(12,)`` ``R`` (9, row-major) and ``p`` [m] (3) of the frame in the last moving joint's
            frame (the child link's frame; fixed joints after it folded in).
        kernel_tip: ``tip`` seen from the last moving joint's axis frame (what the kernels use).
        n: number of columns of the model.
        sparse: whether some columns have no joint on the chain (they are zero).
    """

    frame: str
    geom: np.ndarray
    ints: np.ndarray
    tip: np.ndarray
    kernel_tip: np.ndarray
    n: int
    sparse: bool


def plan(model: KinematicModel, frame: str) -> ChainPlan:
    """The :class:`ChainPlan` of ``frame`` (built once per model and frame: ``model.chain_plan``)."""
    return model.chain_plan(frame)


def axis_frame(axis: np.ndarray) -> np.ndarray:
    """A rotation ``R`` with ``R e_z = axis`` (unit ``axis``): exactly the identity for ``+z``.

    Rodrigues' formula about ``e_z x axis``; the half turn about x for ``-z``. Coordinate axes give
    rotations with entries exactly 0 and ±1.
    """
    v = np.cross((0.0, 0.0, 1.0), axis)
    s2, c = float(v @ v), float(axis[2])
    if s2 < 1e-30:
        return np.eye(3) if c > 0 else np.diag((1.0, -1.0, -1.0))
    K = skew(v)
    return np.eye(3) + K + K @ K * ((1.0 - c) / s2)


def build_plan(robot: KinematicModel, frame: str) -> ChainPlan:
    """Build the :class:`ChainPlan` of ``frame`` from the canonical URDF."""
    urdf = robot.urdf
    column = {j.name: j.column for j in robot.joints}
    by_child = {j.child: j for j in urdf.joints}
    link = robot.link_of(frame)
    path = []
    while link in by_child:
        path.append(by_child[link])
        link = by_child[link].parent
    path.reverse()
    # Accumulated fixed transform T_m_acc from the last moving joint's frame {m} (or {0}), and
    # R_m'_m = R_m_m'^T from that joint's axis frame {m'}.
    R_acc, p_acc, R_axis_t = np.eye(3), np.zeros(3), np.eye(3)
    geom, ints, written = [], [], set()
    for j in path:
        R_o = R_acc @ rpy_to_matrix(j.rpy)  # T_m_child(0) = T_m_acc · T_origin
        p_o = p_acc + R_acc @ np.asarray(j.xyz, dtype=float)
        if not j.moving:
            R_acc, p_acc = R_o, p_o
            continue
        axis = np.asarray(j.axis, dtype=float)
        R_a = axis_frame(axis / np.linalg.norm(axis))  # R_j_j'
        C, p_c = R_axis_t @ R_o @ R_a, R_axis_t @ p_o  # frame change {m} -> {m'} on the left
        if j.mimic is None:
            col, mult, off = column[j.name], 1.0, 0.0
        else:
            col, mult, off = column[j.mimic.joint], j.mimic.multiplier, j.mimic.offset
        geom.append(np.concatenate((C.ravel(), p_c, (mult, off))))
        kind = _PRISMATIC if j.type == "prismatic" else _REVOLUTE
        ints.append((kind, col, int(col not in written)))
        written.add(col)
        R_acc, p_acc, R_axis_t = np.eye(3), np.zeros(3), R_a.T
    return ChainPlan(
        frame=frame,
        geom=np.ascontiguousarray(np.reshape(geom, (-1, _GEOM_WIDTH)), dtype=np.float64),
        ints=np.ascontiguousarray(np.reshape(ints, (-1, 3)), dtype=np.int64),
        tip=np.concatenate((R_acc.ravel(), p_acc)),
        kernel_tip=np.concatenate(((R_axis_t @ R_acc).ravel(), R_axis_t @ p_acc)),
        n=robot.n,
        sparse=len(written) < robot.n,
    )


# ---------------------------------------------------------------------------------- numba, lazily
_lock = threading.Lock()
_state: dict = {"kernels": None, "reason": None, "import_s": None, "first_call_s": {}}


def _load_kernels():
    """The compiled kernels, or ``None`` (numba missing, disabled or failing); imported once."""
    if _state["kernels"] is None and _state["reason"] is None:
        if os.environ.get("JACSERVE_DISABLE_NUMBA", "").strip() not in ("", "0"):
            _state["reason"] = "disabled by JACSERVE_DISABLE_NUMBA"
            return None
        t0 = time.perf_counter()
        try:
            from . import _fastkernels
        except Exception as exc:  # not installed (ImportError), or broken against this NumPy/LLVM
            _state["reason"] = f"numba is not available ({type(exc).__name__}: {exc})"
            return None
        _state["import_s"] = time.perf_counter() - t0
        _state["kernels"] = _fastkernels
    return _state["kernels"]


def loaded() -> bool:
    """Whether this process has loaded the compiled kernels (or found that it cannot), loading nothing.

    ``True`` once numba and the kernels are imported, or known missing, disabled or failing: their
    one-time cost is behind the process.
    """
    return _state["kernels"] is not None or _state["reason"] is not None


def kernel_lock() -> threading.Lock:
    """The lock every numba kernel launch holds (numba's workqueue threading layer is not thread safe)."""
    return _lock


def backend() -> str:
    """``"numba"`` when the compiled kernel runs, ``"numpy"`` when the NumPy twin stands in."""
    return "numba" if _load_kernels() is not None else "numpy"


def threads() -> int:
    """Threads the kernel runs on (numba's ``get_num_threads()``; 1 on the NumPy path)."""
    kernels = _load_kernels()
    return kernels.num_threads() if kernels is not None else 1


@contextmanager
def limited_threads(count: int) -> Iterator[int]:
    """Run this thread's kernels on at most ``count`` threads inside the ``with`` block; yields the count.

    numba's own setting (``numba.set_num_threads``), for the calling thread only; on the NumPy path,
    nothing changes (it runs on one thread).
    """
    kernels = _load_kernels()
    if kernels is None:
        yield 1
        return
    previous = kernels.num_threads()
    use = max(1, min(int(count), kernels.max_threads()))
    kernels.set_threads(use)
    try:
        yield use
    finally:
        kernels.set_threads(previous)


def idle_threads_sleep() -> bool:
    """Let the OpenMP threads that wait between kernels sleep instead of spinning; whether it was set.

    Sets ``OMP_WAIT_POLICY=PASSIVE`` for this process (and the processes it starts) unless the
    user set a policy: theirs stands. OpenMP reads it once, when its runtime loads (``import
    pinocchio`` loads it), so call this at the start of a command, before the model loads. In a
    process that runs other work beside the kernels (a sweep's writer thread), OpenMP's default
    (threads spin a while after each kernel, holding their core) takes that core from it; asleep,
    a thread costs a wake-up of tens of microseconds per kernel, nothing beside a sweep's chunk of
    10,000 configurations. Nothing changes under numba's other threading layers (TBB, workqueue).
    """
    if "OMP_WAIT_POLICY" in os.environ:
        return False
    os.environ["OMP_WAIT_POLICY"] = "PASSIVE"
    return True


def status() -> dict:
    """Backend, numba version and threads, why numba is not used (if not), and measured load costs [s].

    ``import_s`` is the time ``import numba`` plus this module's kernels took; ``first_call_s`` maps
    each kernel to its first call in this process: a compile, or a load from numba's on-disk cache.
    """
    kernels = _load_kernels()
    return {
        "backend": "numba" if kernels is not None else "numpy",
        "numba": kernels.numba_version() if kernels is not None else None,
        "threads": threads(),
        "reason": _state["reason"],
        "import_s": _state["import_s"],
        "first_call_s": dict(_state["first_call_s"]),
        "chunk": kernels.B if kernels is not None else None,
    }


#: What :func:`_run` returns when numba cannot run the kernel (the NumPy path runs instead).
_FAILED = object()


def _run(name: str, *args):
    """Kernel ``name``'s result, or :data:`_FAILED` if numba cannot run it (then the NumPy path runs)."""
    kernels = _load_kernels()
    if kernels is None:
        return _FAILED
    fn = getattr(kernels, name)
    first = name not in _state["first_call_s"]
    t0 = time.perf_counter()
    try:
        with _lock:
            result = kernels.launch(fn, args, args[0].shape[0])
    except Exception as exc:  # a numba typing/lowering/LLVM failure: run the NumPy path instead
        if not first:
            raise
        _state["kernels"], _state["reason"] = None, f"numba failed: {type(exc).__name__}: {exc}"
        return _FAILED
    if first:
        _state["first_call_s"][name] = time.perf_counter() - t0
    return result


def warm_up() -> dict:
    """Compile (or load from the disk cache) every kernel now, on a tiny problem; return :func:`status`."""
    kernels = _load_kernels()
    if kernels is not None:
        geom = np.zeros((1, _GEOM_WIDTH))
        geom[0, [0, 4, 8, 12]] = 1.0
        ints = np.array([[_REVOLUTE, 0, 1]], dtype=np.int64)
        tip = np.r_[np.eye(3).ravel(), np.zeros(3)]
        Q = np.zeros((1, 1))
        out = np.empty((1, 6, 1))
        rows = np.arange(6, dtype=np.int64)
        _run("jacobian_kernel", Q, geom, ints, tip, geom, ints, tip, 0, False, rows, -1, out)
        _run("pose_kernel", Q, geom, ints, tip, np.empty((1, 3, 3)), np.empty((1, 3)))
    return status()


# ---------------------------------------------------------------------------------- fresh outputs
#: Results between these sizes [bytes] come from a small pool of released ones (see :func:`fresh_output`).
POOL_MIN_BYTES, POOL_MAX_BYTES = 1 << 20, 64 << 20
_POOL_TOTAL_BYTES = 160 << 20  # at most this much memory held by released results
_pool: dict[tuple[int, ...], list[np.ndarray]] = {}
_pool_lock = threading.Lock()


#: Outputs from this size [bytes] on are written by streaming (non-temporal) stores
#: (:mod:`jacserve.kinematics._streaming`). Measured by ``benchmarks/probe_stages.py`` on the 2-core
#: machine of ``benchmarks/README.md``: a UR5 output of 2.4 or 4.7 MB is written faster through the
#: cache (its lines are still there), one of 9.4 MB or more faster streamed.
STREAM_MIN_BYTES = 8 << 20
_ALIGN = 64  # bytes: a cache line


def streams(out: np.ndarray) -> bool:
    """Whether the kernel writes ``out`` by streaming stores: large, C-contiguous, 8-byte aligned values."""
    return out.nbytes >= STREAM_MIN_BYTES and out.flags.c_contiguous and out.ctypes.data % 8 == 0


def _stream_lead(out: np.ndarray) -> int:
    """The kernel's ``lead``: index of ``out``'s first value on a 64-byte line, or -1 (not streamed)."""
    return (-out.ctypes.data % _ALIGN) // 8 if streams(out) else -1


def _aligned_empty(shape: tuple[int, ...]) -> np.ndarray:
    """``np.empty(shape)`` whose first value starts a 64-byte cache line (no partial line to stream)."""
    count = int(np.prod(shape))
    raw = np.empty(count + _ALIGN // 8)
    skip = (-raw.ctypes.data % _ALIGN) // 8
    return raw[skip : skip + count].reshape(shape)


def output_buffer(shape: tuple[int, ...]) -> np.ndarray:
    """An uninitialised float64 ``out=`` buffer of ``shape`` for reuse across batched calls.

    Like ``np.empty(shape)``, but its first value starts a 64-byte cache line, as a result of
    ``robot.jacobians`` from 8 MiB on does: a streamed output that starts a line is written a group
    of configurations at a time, the kernel's fastest path; ``np.empty``'s data usually start 16
    bytes into a line, and such an output is staged a chunk at a time instead (same values).
    ``shape``: non-negative integers, e.g. ``(N, 6, n)``; anything else raises
    :class:`~jacserve.core.errors.InputError`.
    """
    try:
        dims = tuple(operator.index(d) for d in shape)
    except TypeError:
        dims = None
    if dims is None or any(d < 0 for d in dims):
        raise InputError(
            f"output_buffer: shape must be non-negative integers such as (N, 6, n), got {shape!r}",
            field="shape",
        )
    return _aligned_empty(dims)


def _free_counts() -> tuple[int, int] | None:
    """The reference counts a pooled array and the block under its view show when nothing else holds them.

    Measured once, with the very expressions :func:`fresh_output` uses (how many references a loop
    name or an argument takes differs between interpreters). ``None`` where counts cannot say it:
    a free-threaded build (deferred, per-thread counts), or counts that do not rise when the caller
    holds one more reference; then nothing is pooled.
    """
    if not getattr(sys, "_is_gil_enabled", lambda: True)():
        return None
    kept = [_aligned_empty((8,))]
    for buf in kept:  # the pool's loop, exactly
        free = (sys.getrefcount(buf), sys.getrefcount(buf.base))
    held = kept[0]  # one outside reference, as a caller's result
    for buf in kept:
        busy = (sys.getrefcount(buf), sys.getrefcount(buf.base))
    view = held[2:]  # and a view of it, which counts on the block under it
    for buf in kept:
        viewed = sys.getrefcount(buf.base)
    del held, view
    if busy[0] <= free[0] or viewed <= free[1]:
        return None
    return free


_FREE = _free_counts()


def fresh_output(shape: tuple[int, ...]) -> np.ndarray:
    """A new float64 array of ``shape`` that no one else references, for a result.

    A large array fresh from the operating system costs a page fault per 4 KiB page on first write
    (and the kernel zeroes each page), about as long as filling it. So results of 1 to 64 MiB are
    taken from a pool of at most two per shape (160 MiB in all): a pooled array is handed out again
    only once its last outside reference is gone (its reference count says so, views included),
    exactly as a memory allocator reuses a freed block; any other size is ``np.empty``. Results from
    :data:`STREAM_MIN_BYTES` on start on a 64-byte boundary (a view of a slightly larger block).
    """
    nbytes = 8 * int(np.prod(shape))
    fresh = _aligned_empty if nbytes >= STREAM_MIN_BYTES else np.empty
    if not POOL_MIN_BYTES <= nbytes <= POOL_MAX_BYTES or _FREE is None:
        return fresh(shape)
    free_view, free_block = _FREE
    with _pool_lock:
        kept = _pool.setdefault(shape, [])
        for buf in kept:
            # Free: no reference but the pool's own (the counts of _free_counts), and for an aligned
            # view none to the block under it but the view's (a view of the view has that block as
            # its base, so it counts there).
            if sys.getrefcount(buf) <= free_view and (
                buf.base is None or sys.getrefcount(buf.base) <= free_block
            ):
                return buf
        buf = fresh(shape)
        if len(kept) < 2:
            held = sum(8 * b.size for k in _pool.values() for b in k)
            if held + nbytes > _POOL_TOTAL_BYTES:  # make room: forget the other shapes' arrays
                for other in [k for k in _pool if k != shape]:
                    del _pool[other]
            kept.append(buf)
        return buf


# ---------------------------------------------------------------------------------- public calls
def _kernel_input(Q) -> np.ndarray:
    """``Q`` as a C-contiguous, writeable float64 ``(N, n)`` array (the type the kernel is compiled for)."""
    Q = np.ascontiguousarray(Q, dtype=np.float64)
    return Q if Q.flags.writeable else Q.copy()


def _kernel_buffer(out: np.ndarray) -> np.ndarray:
    """``out`` itself when the kernel can write it in place (C-contiguous), else a scratch copy."""
    return out if out.flags.c_contiguous else np.empty(out.shape)


def jacobians(
    robot: KinematicModel,
    Q: np.ndarray,
    frame: str,
    form=Form.CONVENTIONAL,
    expressed_in: str | None = None,
    rows=None,
    out: np.ndarray | None = None,
    checked: bool = True,
) -> np.ndarray:
    """Batched Jacobians ``(N, m, n)`` of ``frame`` (see :meth:`jacserve.Robot.jacobians`).

    Args:
        robot: the model.
        Q: configurations ``(N, n)`` [rad or m] (public q: one value per joint), float64; checked
            finite unless ``checked`` is false.
        frame: end-effector frame {n}, checked.
        form: ``conventional``, ``screw`` or ``body``.
        expressed_in: conventional form only: the frame {k} whose axes the rows use (default {0}).
        rows: task-row selection (:func:`jacserve.core.conventions.select_rows`).
        out: optional ``(N, m, n)`` float64 buffer, overwritten and returned (C-contiguous: in place).
        checked: whether ``Q`` is known to be finite. If not, the kernel checks it on the way
            (no separate pass over ``Q``) and a non-finite value raises
            :class:`~jacserve.errors.ConfigurationError` after it ran (``out`` then holds garbage);
            the other paths check first.
    """
    form = parse_form(form)
    natural = natural_frame(form, frame, robot.base_frame, expressed_in)
    robot.frame_id(natural)
    idx = np.asarray(select_rows(rows, form)[0], dtype=np.int64)
    Q = _kernel_input(Q)
    shape = (Q.shape[0], idx.size, robot.n)
    out = fresh_output(shape) if out is None else check_out(out, shape)
    if Q.shape[0] == 0:
        return out
    in_k = form is Form.CONVENTIONAL and natural != robot.base_frame
    chain = plan(robot, frame)
    k_chain = plan(robot, natural) if in_k else chain
    args = (Q, chain.geom, chain.ints, chain.kernel_tip, k_chain.geom, k_chain.ints, k_chain.kernel_tip)
    variant = _IN_K if in_k else _FORM_CODE[form]
    buf = _kernel_buffer(out)
    lead = _stream_lead(buf)
    nonfinite = _run("jacobian_kernel", *args, variant, chain.sparse, idx, lead, buf)
    if nonfinite is not _FAILED:
        if not checked and nonfinite != 0.0:  # NaN: some value of Q is inf or NaN
            robot.configurations(Q)  # raises, saying so
        if buf is not out:
            out[...] = buf
        return out
    if not checked:
        robot.configurations(Q)
    from . import _fastnumpy  # numba unavailable: the same algorithm in NumPy, block by block

    return _fastnumpy.jacobians(Q, chain, k_chain, variant, idx, out)


def poses(
    robot: KinematicModel,
    Q: np.ndarray,
    frame: str,
    out: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Batched ``T_0_frame``: ``R_0_n`` ``(N, 3, 3)`` and ``p_0_n`` ``(N, 3)`` [m].

    Args:
        robot: the model.
        Q: checked configurations ``(N, n)`` [rad or m].
        frame: the frame, checked.
        out: optional ``(R, p)`` float64 buffers of those shapes, overwritten and returned.
    """
    Q = _kernel_input(Q)
    N = Q.shape[0]
    R_out, p_out = (None, None) if out is None else out
    R_out = check_out(R_out, (N, 3, 3), "out[0] (R)")
    p_out = check_out(p_out, (N, 3), "out[1] (p)")
    if N == 0:
        return R_out, p_out
    chain = plan(robot, frame)
    R_buf, p_buf = _kernel_buffer(R_out), _kernel_buffer(p_out)
    args = (Q, chain.geom, chain.ints, chain.kernel_tip, R_buf, p_buf)
    if _run("pose_kernel", *args) is not _FAILED:
        if R_buf is not R_out:
            R_out[...] = R_buf
        if p_buf is not p_out:
            p_out[...] = p_buf
        return R_out, p_out
    from . import _fastnumpy  # numba unavailable: the same algorithm in NumPy

    _fastnumpy.poses(Q, chain, R_out, p_out)
    return R_out, p_out
