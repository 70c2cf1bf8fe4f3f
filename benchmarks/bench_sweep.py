"""Sweep throughput on UR5: configurations/s in this process vs on a Dask LocalCluster.

Usage: python benchmarks/bench_sweep.py [--samples 400000] [--chunk 20000] [--workers 2] [--out FILE.json]
       python benchmarks/bench_sweep.py --compute R [--measures all] [--samples 1000000] [--chunk 50000]
       python benchmarks/bench_sweep.py --cli R [--measures all] [--samples 2000000] [--chunk 10000]
       python benchmarks/bench_sweep.py --cluster R [--measures all] [--samples 2000000] [--chunk 10000]

Both runs compute the same chunks (same seed and chunking) and the script checks that their
outputs are equal bit for bit before it reports the rates. Figures depend on the machine; the
JSON records it.

With ``--compute R`` it times only the measures (every chunk computed by
:func:`jacserve.analysis.sweep.compute_chunk`, nothing written), ``R`` times after a warm-up, and
prints the best and the median rate and the time of each step of one chunk (configurations,
Jacobians, the measures): the figure ``benchmarks/run_all.py`` reports as "the measures".

With ``--cli R`` it times what a user runs, end to end, beside its baselines in the same run
(:func:`cli_figures`): ``jacserve sweep MODEL --samples N --measure … --out x.npz`` and
``… x.parquet`` as fresh processes, the same command at one chunk (its start-up: imports, the
model, the kernels' load, the estimate, the summary's refinement; one for each format), the
compute-only rate of the same chunks in this process, and the Pinocchio loop of bare Jacobians;
``R`` interleaved rounds.
"After start-up" is ``(N - one chunk) / (T(N) - T(one chunk))``; the ratio to compute-only is of
the two best runs. Each CLI run's peak RSS is kept (bounded memory: compare ``--samples`` 2e6
with 8e6).

With ``--cluster R`` it starts a ``dask scheduler`` and one-thread ``dask worker`` processes on
127.0.0.1 (as a real cluster is run, :func:`cluster_figures`) and times, in ``R`` interleaved rounds,
the same sweep in this process, on one worker and on two, and checks the outputs are equal bit for
bit. Beside each run's seconds it keeps the CPU seconds (user + system) each process spent on it:
this one (the client, which writes the output), the scheduler, and each worker with its nanny, the
steadier figure on a busy machine and what shows where two workers' time goes.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import subprocess
import sys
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


def _cli_run(argv: list[str]) -> tuple[float, float, float]:
    """Wall seconds, CPU seconds and peak RSS [MB] of ``python -m jacserve ARGV``, a fresh process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "jacserve", *argv], stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    seconds = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode:
        raise RuntimeError(f"jacserve {' '.join(argv)} exited with {proc.returncode}")
    return seconds, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024


def _pinocchio_rate(robot, Q) -> float:
    """Bare Jacobians/s of the Pinocchio loop (``computeFrameJacobian`` per configuration)."""
    robot.jacobians(Q[:100], method="pinocchio")
    return len(Q) / _timed(lambda: robot.jacobians(Q, method="pinocchio"))


def cli_figures(model: str, samples: int, chunk: int, measures, rounds: int) -> dict:
    """The CLI sweep end to end (``.npz``, ``.parquet``) beside compute-only and the Pinocchio loop.

    ``rounds`` interleaved rounds of: each CLI run (fresh processes), the compute-only rate of the
    same chunks here (:func:`jacserve.analysis.sweep.compute_chunk`, warm), the Pinocchio loop on
    20,000 of the sweep's configurations. Returns best and median of each, the rates after
    start-up, their ratio to compute-only and the peak RSS of each CLI run [MB].
    """
    robot = jacserve.load(model)
    spec = make_spec(robot, samples=samples, seed=0, chunk=chunk, measures=measures)
    compute_chunk(spec, 0)
    Q = spec.configurations(0)[1]
    Q = np.concatenate([Q, spec.configurations(1)[1]])[:20_000] if spec.n_chunks > 1 else Q
    base = ["sweep", model, "--measure", ",".join(measures), "--chunk", str(chunk), "--yes"]
    times: dict[str, list[float]] = {}
    rss: dict[str, list[float]] = {}
    cpu: dict[str, list[float]] = {}  # CPU seconds, all threads (less noisy than wall on a busy machine)
    with tempfile.TemporaryDirectory() as tmp:
        runs = {
            "start-up .npz (one chunk)": [*base, "--samples", str(chunk), "--out", f"{tmp}/s.npz"],
            "cli .npz": [*base, "--samples", str(samples), "--out", f"{tmp}/x.npz"],
            "start-up .parquet (one chunk)": [*base, "--samples", str(chunk), "--out", f"{tmp}/s.parquet"],
            "cli .parquet": [*base, "--samples", str(samples), "--out", f"{tmp}/x.parquet"],
        }
        for _ in range(rounds):
            for name, argv in runs.items():
                seconds, cpu_s, peak = _cli_run(argv)
                times.setdefault(name, []).append(seconds)
                cpu.setdefault(name, []).append(cpu_s)
                rss.setdefault(name, []).append(peak)
                for f in Path(tmp).iterdir():
                    f.unlink()
            t0, c0 = time.perf_counter(), time.process_time()
            for c in range(spec.n_chunks):
                compute_chunk(spec, c)
            times.setdefault("compute only", []).append(time.perf_counter() - t0)
            cpu.setdefault("compute only", []).append(time.process_time() - c0)
            times.setdefault("pinocchio loop (per Jacobian)", []).append(1.0 / _pinocchio_rate(robot, Q))
    best = {k: min(v) for k, v in times.items()}
    out = {
        "model": model,
        "samples": samples,
        "chunk": chunk,
        "measures": list(measures),
        "rounds": rounds,
        "seconds": {k: {"best": min(v), "median": float(np.median(v)), "all": v} for k, v in times.items()},
        "peak_rss_mb": {k: max(v) for k, v in rss.items()},
        "cpu_seconds": {k: {"best": min(v), "median": float(np.median(v))} for k, v in cpu.items()},
        "load_average": os.getloadavg(),
        "compute_rate": samples / best["compute only"],
        "pinocchio_rate": 1.0 / best["pinocchio loop (per Jacobian)"],
    }
    for fmt in ("npz", "parquet"):
        start, total = best[f"start-up .{fmt} (one chunk)"], best[f"cli .{fmt}"]
        after = (samples - chunk) / max(total - start, 1e-9)
        out[fmt] = {
            "rate_whole_command": samples / total,
            "rate_after_startup": after,
            "compute_over_end_to_end": out["compute_rate"] / after,
            "over_pinocchio_loop": after / out["pinocchio_rate"],
        }
    return out


def _print_cli(fig: dict) -> None:
    print(
        f"{fig['model']}: jacserve sweep --samples {fig['samples']} --chunk {fig['chunk']}, "
        f"{len(fig['measures'])} measures, best / median of {fig['rounds']} interleaved rounds "
        f"(load average {fig['load_average'][0]:.2f})"
    )
    for name, s in fig["seconds"].items():
        extra = f"  peak RSS {fig['peak_rss_mb'][name]:.0f} MB" if name in fig["peak_rss_mb"] else ""
        if name in fig["cpu_seconds"]:
            extra = f"  CPU {fig['cpu_seconds'][name]['best']:6.3g} s" + extra
        print(f"  {name:30s} {s['best']:9.3g} s / {s['median']:9.3g} s{extra}")
    print(
        f"  compute only: {fig['compute_rate']:.3g} configurations/s; "
        f"Pinocchio loop {fig['pinocchio_rate']:.3g} J/s"
    )
    for fmt in ("npz", "parquet"):
        r = fig[fmt]
        print(
            f"  .{fmt}: {r['rate_after_startup']:.3g} configurations/s after start-up "
            f"({r['rate_whole_command']:.3g} whole command), compute-only / end-to-end "
            f"{r['compute_over_end_to_end']:.2f}, {r['over_pinocchio_loop']:.1f}x the Pinocchio loop"
        )


class _Cluster:
    """A ``dask scheduler`` and ``workers`` one-thread ``dask worker`` processes on 127.0.0.1."""

    def __init__(self, tmp: str, workers: int):
        from distributed import Client

        env = {**os.environ, "NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
        file = Path(tmp, f"scheduler-{workers}.json")
        quiet = {"env": env, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        dask = [sys.executable, "-m", "dask"]
        self.procs = [
            subprocess.Popen(
                [*dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"]
                + ["--scheduler-file", str(file), "--idle-timeout", "600"],
                **quiet,
            )
        ]
        deadline = time.monotonic() + 120
        while not file.exists() or not file.read_text().strip():
            if time.monotonic() > deadline or self.procs[0].poll() is not None:
                self.close()
                raise RuntimeError("the scheduler did not start")
            time.sleep(0.1)
        self.address = json.loads(file.read_text())["address"]
        for _ in range(workers):
            self.procs.append(
                subprocess.Popen(
                    [*dask, "worker", self.address, "--nthreads", "1", "--no-dashboard"]
                    + ["--host", "127.0.0.1", "--death-timeout", "60", "--local-directory", tmp],
                    **quiet,
                )
            )
        with Client(self.address, timeout="60s") as client:
            client.wait_for_workers(workers, timeout=120)

    def cpu(self) -> dict[str, float]:
        """CPU seconds (user + system) so far of the scheduler and of each worker with its nanny."""
        import psutil  # a dependency of distributed

        out = {}
        for i, p in enumerate(self.procs):
            proc = psutil.Process(p.pid)
            seconds = 0.0
            for q in (proc, *proc.children(recursive=True)):
                with contextlib.suppress(psutil.NoSuchProcess):
                    t = q.cpu_times()
                    seconds += t.user + t.system
            out["scheduler" if i == 0 else f"worker {i}"] = seconds
        return out

    def close(self) -> None:
        for p in reversed(self.procs):
            if p.poll() is None:
                p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def cluster_figures(model: str, samples: int, chunk: int, measures, rounds: int) -> dict:
    """The sweep in this process, and on running clusters of one and two one-thread workers.

    Each run is ``run_sweep`` to a ``.npz`` (the summary included), warm: the clusters are started
    first and given one small sweep each. Returns best and median seconds, rates and ratios.
    """
    robot = jacserve.load(model)
    spec = make_spec(robot, samples=samples, seed=0, chunk=chunk, measures=measures)
    warm = make_spec(robot, samples=4 * chunk, seed=1, chunk=chunk, measures=measures)
    times: dict[str, list[float]] = {}
    cpu: dict[str, dict[str, list[float]]] = {}  # run -> process -> CPU seconds of each round
    with tempfile.TemporaryDirectory() as tmp:
        clusters = {}
        try:
            for w in (1, 2):
                clusters[f"{w} worker{'s' if w > 1 else ''}"] = _Cluster(tmp, w)
            run_sweep(warm, Path(tmp, "w.npz"), robot)
            for c in clusters.values():
                run_sweep(warm, Path(tmp, "w.npz"), robot, scheduler=c.address)
            for _ in range(rounds):
                for name, c in {"local": None, **clusters}.items():
                    before = {"client": time.process_time(), **(c.cpu() if c else {})}
                    t0 = time.perf_counter()
                    kwargs = {"scheduler": c.address} if c else {}
                    run_sweep(spec, Path(tmp, f"{name.split()[0]}.npz"), robot, **kwargs)
                    times.setdefault(name, []).append(time.perf_counter() - t0)
                    after = {"client": time.process_time(), **(c.cpu() if c else {})}
                    for proc, seconds in after.items():
                        cpu.setdefault(name, {}).setdefault(proc, []).append(seconds - before[proc])
            a = np.load(Path(tmp, "local.npz"))
            equal = all(
                all(np.array_equal(a[k], b[k]) for k in a.files)
                for b in (np.load(Path(tmp, f"{w}.npz")) for w in (1, 2))
            )
        finally:
            for c in clusters.values():
                c.close()
    best = {k: min(v) for k, v in times.items()}
    return {
        "model": model,
        "samples": samples,
        "chunk": chunk,
        "measures": list(measures),
        "rounds": rounds,
        "equal_bit_for_bit": equal,
        "load_average": os.getloadavg(),
        "seconds": {k: {"best": min(v), "median": float(np.median(v)), "all": v} for k, v in times.items()},
        "cpu_seconds_median": {k: {p: float(np.median(v)) for p, v in d.items()} for k, d in cpu.items()},
        "rates": {k: samples / v for k, v in best.items()},
        "two_workers_over_local": best["local"] / best["2 workers"],
        "two_workers_over_one": best["1 worker"] / best["2 workers"],
    }


def _print_cluster(fig: dict) -> None:
    print(
        f"{fig['model']}: sweep of {fig['samples']} in chunks of {fig['chunk']}, {len(fig['measures'])} "
        f"measures, best / median of {fig['rounds']} rounds (load average {fig['load_average'][0]:.2f})"
    )
    for name, s in fig["seconds"].items():
        rate = fig["rates"][name]
        procs = ", ".join(f"{p} {v:.2f}" for p, v in fig.get("cpu_seconds_median", {}).get(name, {}).items())
        print(
            f"  {name:10s} {s['best']:7.3g} s / {s['median']:7.3g} s  {rate:9.3g} configurations/s"
            f"  CPU s (median): {procs}"
        )
    print(
        f"  2 workers / local {fig['two_workers_over_local']:.2f}, 2 workers / 1 worker "
        f"{fig['two_workers_over_one']:.2f}; outputs equal bit for bit: {fig['equal_bit_for_bit']}"
    )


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
    p.add_argument("--cli", type=int, default=0, metavar="R", help="time the CLI end to end, R rounds")
    p.add_argument("--cluster", type=int, default=0, metavar="R", help="time running clusters, R rounds")
    args = p.parse_args()
    robot = jacserve.load(args.model)
    measures = MEASURES if args.measures == "all" else tuple(args.measures.split(","))
    if args.cli or args.cluster:
        if args.cli:
            fig = cli_figures(args.model, args.samples, args.chunk, measures, args.cli)
            _print_cli(fig)
        else:
            fig = cluster_figures(args.model, args.samples, args.chunk, measures, args.cluster)
            _print_cluster(fig)
        if args.out != p.get_default("out"):
            Path(args.out).write_text(json.dumps(fig, indent=2))
        return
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
