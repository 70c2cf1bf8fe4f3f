"""Where one batched Jacobian's time goes: the fast kernel's stages, one thread, per Jacobian.

Usage: python benchmarks/probe_stages.py [--models ur5 panda] [--batches 8192 100000] [--rounds 15]

Runs the kernel's own stages (:mod:`jacserve.kinematics._fastkernels`) on one thread, chunk by
chunk, cumulatively, interleaved over ``--rounds`` rounds, and prints the best CPU time per
Jacobian [ns] (``time.process_time``: time the process ran, so another process's load shows less
than in wall time) of:

* ``read Q``: the chunk's configurations loaded and transposed;
* ``+ forward kinematics``: every joint's axis and origin and the frame's pose, vectorized;
* ``+ columns, cached stores``: the Jacobians written into the output (what runs below
  ``STREAM_MIN_BYTES``);
* ``+ columns, streamed``: the same through a scratch chunk and non-temporal full-line stores
  (what runs from ``STREAM_MIN_BYTES`` on, into an aligned output);

and, for scale, the cost of only writing an output of that size (``fill``, cached and streamed
stores): the memory's own floor. The output is reused across rounds (no page faults). Every
staged output is checked against the NumPy native path. Nothing is asserted about time.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numba import njit

import jacserve
from jacserve.kinematics import _fastkernels as kernels
from jacserve.kinematics import fast
from jacserve.kinematics._streaming import LINE, store_fence, stream_line

__all__ = ["fill", "main", "stages"]


@njit(cache=False, fastmath={"contract"})
def stages(Q, geom, ints, tip, out, upto, stream):
    """The kernel's stages up to ``upto`` (0 read Q, 1 + FK, 2 + columns) for every chunk, one thread."""
    N, n = Q.shape[0], out.shape[2]
    flat = out.reshape(N * 6 * n)
    B = kernels.B
    W, ZO = np.empty(12 * B), np.empty(6 * max(geom.shape[0], 1) * B)
    Qt, Ja = np.empty(Q.shape[1] * B), np.empty(6 * n * B)
    for chunk in range((N + B - 1) // B):
        i0 = chunk * B
        nb = min(B, N - i0)
        kernels._load_chunk(Q, i0, nb, Qt)
        if upto >= 1:
            kernels._fk(Qt, geom, ints, tip, W, ZO, False)
        if upto >= 2:
            T = Ja if stream else flat[i0 * 6 * n : (i0 + nb) * 6 * n]
            kernels._columns(geom, ints, W, W, ZO, T, n, 0, 0, nb)
            if stream:
                kernels._stream_out(Ja, flat, i0 * 6 * n, nb * 6 * n, 0)  # out is aligned
    if stream:
        store_fence()


@njit(cache=False)
def fill(out, stream):
    """Write zeros over ``out`` (64-byte aligned when ``stream``): by cached or by streaming stores."""
    flat = out.reshape(out.size)
    zeros = np.zeros(LINE)
    if stream:
        for k in range(0, flat.size - flat.size % LINE, LINE):
            stream_line(flat, k, zeros, 0)
        store_fence()
        for k in range(flat.size - flat.size % LINE, flat.size):
            flat[k] = 0.0
    else:
        for k in range(flat.size):
            flat[k] = 0.0


#: The stage each cumulative figure adds to (its increment is printed beside it).
_BUILDS_ON = {
    "+ forward kinematics": "read Q",
    "+ columns, cached stores": "+ forward kinematics",
    "+ columns, streamed": "+ forward kinematics",
}


def _aligned(shape):
    count = int(np.prod(shape))
    raw = np.empty(count + LINE)
    skip = (-raw.ctypes.data % 64) // 8
    return raw[skip : skip + count].reshape(shape)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", nargs="+", default=["ur5", "panda"])
    ap.add_argument("--batches", nargs="+", type=int, default=[8192, 100_000])
    ap.add_argument("--rounds", type=int, default=15)
    args = ap.parse_args(argv)
    labels = {
        "read Q": (0, False),
        "+ forward kinematics": (1, False),
        "+ columns, cached stores": (2, False),
        "+ columns, streamed": (2, True),
    }
    for name in args.models:
        robot = jacserve.load(name)
        plan = fast.plan(robot, robot.default_frame)
        for N in args.batches:
            Q = robot.random_configurations(N, np.random.default_rng(0))
            out = _aligned((N, 6, robot.n))
            reference = robot.jacobians(Q, method="native")
            g = (Q, plan.geom, plan.ints, plan.kernel_tip, out)
            runs = {label: (lambda u=u, s=s, g=g: stages(*g, u, s)) for label, (u, s) in labels.items()}
            runs["fill, cached stores"] = lambda out=out: fill(out, False)
            runs["fill, streamed"] = lambda out=out: fill(out, True)
            for label, (u, s) in labels.items():  # compile, and check what the stages wrote
                out[...] = np.nan
                stages(*g, u, s)
                if u == 2:
                    error = float(np.max(np.abs(out - reference)))
                    assert error < 1e-12, f"{label}: off the native path by {error:.1e}"
            times = {label: [] for label in runs}
            runs["fill, cached stores"](), runs["fill, streamed"]()
            for _ in range(args.rounds):
                for label, fn in runs.items():
                    t0 = time.process_time()
                    fn()
                    times[label].append(time.process_time() - t0)
            mb = out.nbytes / 1e6
            print(f"{name} N={N} (output {mb:.1f} MB), one thread, best CPU ns per Jacobian:")
            best = {label: min(t) / N * 1e9 for label, t in times.items()}
            for label, ns in best.items():
                base = _BUILDS_ON.get(label)
                step = f"  (+{ns - best[base]:.1f} over {base!r})" if base else ""
                print(f"  {label:28s} {ns:7.1f}{step}")
            print()


if __name__ == "__main__":
    main()
