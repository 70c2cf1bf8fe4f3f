"""Sweep throughput on UR5: configurations/s in this process vs on a Dask LocalCluster.

Usage: python benchmarks/bench_sweep.py [--samples 400000] [--chunk 20000] [--workers 2] [--out FILE.json]
       python benchmarks/bench_sweep.py --compute R [--measures all] [--samples 1000000] [--chunk 50000]

Both runs compute the same chunks (same seed and chunking) and the script checks that their
outputs are equal bit for bit before it reports the rates. Figures depend on the machine; the
JSON records it.

With ``--compute R`` it times only the measures (every chunk computed by
:func:`jacserve.analysis.sweep.compute_chunk`, nothing written), ``R`` times after a warm-up, and
prints the best and the median rate and the time of each step of one chunk (configurations,
Jacobians, the measures): the figure ``benchmarks/run_all.py`` reports as "the measures".
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

import jacserve
from jacserve.analysis.sweep import MEASURES, compute_chunk
from jacserve.sweep import make_spec, run_sweep

DEFAULT_MEASURES = ("manipulability", "sigma_min", "condition", "rank")


def _compute_only(robot, spec, repeats: int) -> None:
    """Print the rate of the measures alone (best and median of ``repeats``) and one chunk's steps."""
    compute_chunk(spec, 0)  # builds the model, compiles and warms the kernels
    rates, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        for c in range(spec.n_chunks):
            compute_chunk(spec, c)
        rates.append(spec.total / (time.perf_counter() - t0))
        cpu.append(spec.total / (time.process_time() - c0))
    Q, steps = spec.configurations(1)[1], {}
    for name, step in (
        ("configurations", lambda: spec.configurations(1)),
        ("jacobians", lambda: robot.jacobians(Q, spec.frame, rows=spec.rows)),
        ("whole chunk", lambda: compute_chunk(spec, 1)),
    ):
        steps[name] = min(_timed(step) for _ in range(5))
    print(
        f"{spec.model}: {spec.total} configurations, chunks of {spec.chunk}, "
        f"measures {','.join(spec.measures)}"
    )
    print(
        f"  the measures: best {max(rates):.3g}, median {np.median(rates):.3g} configurations/s "
        f"({repeats} runs)"
    )
    print(
        f"  per CPU second (all threads): best {max(cpu):.3g} configurations/s (less noisy on a busy machine)"
    )
    for name, seconds in steps.items():
        print(f"  one chunk, {name:15s} {1e3 * seconds:7.2f} ms (best of 5)")


def _timed(step) -> float:
    t0 = time.perf_counter()
    step()
    return time.perf_counter() - t0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", default="ur5")
    p.add_argument("--samples", type=int, default=400_000)
    p.add_argument("--chunk", type=int, default=20_000)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default=str(Path(__file__).with_name("results") / "sweep.json"))
    p.add_argument("--measures", default=",".join(DEFAULT_MEASURES), help="comma-separated, or 'all'")
    p.add_argument("--compute", type=int, default=0, metavar="R", help="time only the measures, R times")
    args = p.parse_args()
    robot = jacserve.load(args.model)
    measures = MEASURES if args.measures == "all" else tuple(args.measures.split(","))
    spec = make_spec(robot, samples=args.samples, seed=0, chunk=args.chunk, measures=measures)
    if args.compute:
        _compute_only(robot, spec, args.compute)
        return
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, kwargs in (
            ("local", {}),
            (f"dask local:{args.workers}", {"cluster": f"local:{args.workers}"}),
        ):
            t0 = time.perf_counter()
            run_sweep(spec, Path(tmp, f"{name.split()[0]}.npz"), robot, **kwargs)
            dt = time.perf_counter() - t0
            rows[name] = {"seconds": dt, "configurations_per_s": args.samples / dt}
        a, b = np.load(Path(tmp, "local.npz")), np.load(Path(tmp, "dask.npz"))
        equal = all(np.array_equal(a[k], b[k]) for k in a.files)
    result = {
        "model": args.model,
        "samples": args.samples,
        "chunk": args.chunk,
        "workers": args.workers,
        "equal_bit_for_bit": equal,
        "runs": rows,
        "machine": {
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
        },
        "note": "wall time includes the summary (refining the 5 closest configurations) and the output; "
        "the Dask run includes starting the LocalCluster",
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=2))
    print(f"{args.model}: {args.samples} configurations, chunks of {args.chunk}")
    for name, r in rows.items():
        print(f"  {name:16s} {r['seconds']:7.2f} s  {r['configurations_per_s']:12.0f} configurations/s")
    print(f"  outputs equal bit for bit: {equal}   (written {args.out})")


if __name__ == "__main__":
    main()
