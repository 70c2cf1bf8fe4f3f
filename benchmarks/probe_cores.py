"""How far two threads can scale on this machine, whatever jacserve does.

Usage: python benchmarks/probe_cores.py [--threads 2] [--rounds 5]

Times two numba loops on 1 and on ``--threads`` threads (each thread the same work; best of
``--rounds``) and prints the speed-up of the many-thread run over the one-thread one:

* ``latency-bound``: one dependent multiply-add chain per thread (the core mostly waits on
  latency, so threads sharing one physical core's execution units still scale);
* ``throughput-bound``: SIMD multiply-adds over an L1-resident array (it needs the core's vector
  units and load/store ports to itself: threads scale only on distinct physical cores).

A latency-bound speed-up near the thread count with a throughput-bound one far below it says the
virtual CPUs share physical cores (SMT siblings on the host) or are otherwise throttled: then a
SIMD kernel such as the batched Jacobians cannot scale either, and its many-thread figure is
bounded by the throughput-bound speed-up times its one-thread figure. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np
from numba import njit, prange

__all__ = ["latency_bound", "main", "speedup", "throughput_bound"]


@njit(parallel=True, fastmath={"contract"})
def latency_bound(steps: int, ntasks: int) -> float:
    """One dependent chain of ``steps`` multiply-adds per task; their sum (keeps the work alive)."""
    acc = np.zeros(ntasks)
    for t in prange(ntasks):
        x = 1.0 + t
        for _ in range(steps):
            x = x * 0.9999999 + 1e-7
        acc[t] = x
    return acc.sum()


@njit(parallel=True, fastmath={"contract"})
def throughput_bound(reps: int, ntasks: int) -> float:
    """``reps`` SIMD passes of ``a = 0.9999999 a + b`` over 512 doubles (4 KiB) per task."""
    acc = np.zeros(ntasks)
    for t in prange(ntasks):
        a = np.full(512, 1.0 + t)
        b = np.full(512, 0.5)
        for _ in range(reps):
            for i in range(512):
                a[i] = a[i] * 0.9999999 + b[i]
        acc[t] = a.sum()
    return acc.sum()


def speedup(kernel, work: int, threads: int, rounds: int) -> float:
    """Rate on ``threads`` threads over the rate on one (each thread the same ``work``), best runs."""
    rates = {}
    previous = numba.get_num_threads()
    try:
        for th in (1, threads):
            numba.set_num_threads(th)
            best = float("inf")
            for _ in range(rounds):
                t0 = time.perf_counter()
                kernel(work, th)
                best = min(best, time.perf_counter() - t0)
            rates[th] = th / best
    finally:
        numba.set_num_threads(previous)
    return rates[threads] / rates[1]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=min(2, numba.config.NUMBA_NUM_THREADS))
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args(argv)
    latency_bound(10, 1), throughput_bound(1, 1)  # compile
    lat = speedup(latency_bound, 10_000_000, args.threads, args.rounds)
    thr = speedup(throughput_bound, 100_000, args.threads, args.rounds)
    print(f"{args.threads} threads over 1 (best of {args.rounds}):")
    print(f"  latency-bound    {lat:.2f}x")
    print(f"  throughput-bound {thr:.2f}x")


if __name__ == "__main__":
    main()
