"""Jacobian throughput of every path (Pinocchio loops, NumPy native, fast batched kernel), as JSON.

Usage: python benchmarks/bench_jacobians.py [MODEL ...] [--batch N ...] [--repeats R] [--peers]
       [--scaling] [--plot FILE.png] [--out FILE.json] [--json]

The same harness as ``jacserve bench`` (:mod:`jacserve.verify.bench`): one process, every path
warmed up then timed in R interleaved rounds, best and median run and their spread per figure,
ratios to the Pinocchio ``computeFrameJacobian`` loop and each path's largest difference from it.
Writes ``benchmarks/results/jacobians.json`` by default (versions, thread count and machine
included) and prints the tables (``--json``: the JSON).
Figures depend on the machine and on what else it is doing: compare ratios, and run twice before
believing a difference.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from jacserve import bench
from jacserve.results import jsonable


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    bench.add_arguments(p)
    p.add_argument(
        "--out",
        default=str(Path(__file__).with_name("results") / "jacobians.json"),
        help="where to write the JSON (default benchmarks/results/jacobians.json)",
    )
    args = p.parse_args()
    data, text = bench.run(args)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    dumped = json.dumps(jsonable(data), indent=2)
    out.write_text(dumped + "\n")
    print(dumped if args.json else f"{text}\n\nJSON written to {out}")


if __name__ == "__main__":
    main()
