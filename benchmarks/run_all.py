"""Regenerate every benchmark result and the figures table of benchmarks/README.md, in one run.

Usage: python benchmarks/run_all.py [--repeats R (default 7)] [--sweep-samples S] [--runs K (default 3)]
                                   [--no-readme] [--only peers]

One process (plus one subprocess for the NumPy fallback), the harness of ``jacserve bench``
(:mod:`jacserve.verify.bench`): every path warmed up, timed in interleaved rounds, best and median
kept. Writes

* ``benchmarks/results/jacobians.json`` and ``jacobians.png``: ``jacserve bench planar-2r ur5 panda
  --peers --scaling`` (single calls, batched paths at N = 1e3, 1e4, 1e5, the peers, cost vs joints
  and vs N up to 1e7 in bounded memory);
  and the batched second order (J̇ and accelerations beside their Pinocchio loops);
* ``benchmarks/results/sweep_rates.json``: a whole UR5 sweep with every measure, and with the default ones;
* ``benchmarks/results/sweep_cli.json``: ``jacserve sweep ur5 --samples 2e6 --measure <all nine>`` end
  to end to ``.npz`` and ``.parquet`` (fresh processes), beside the compute-only rate and the Pinocchio
  loop in the same rounds (``bench_sweep.py --cli``);
* ``benchmarks/results/fallback.json``: ``jacserve bench ur5`` with ``JACSERVE_DISABLE_NUMBA=1``;
* ``benchmarks/results/http.json``: the service end to end on loopback, a real server each: binary
  ``.npy`` batches of 100,000 UR5 configurations (``load_service.py --npy``) and JSON batches of 256
  and 1000 (``json_batches.py``);
* ``benchmarks/results/startup.json``: ``startup.py``'s commands (``jacobian``, ``singularity``,
  ``analyze ur5 --report`` with a warm mesh cache) beside the minimal Pinocchio script in the same
  rounds, and ``jacserve serve``'s warm start (``startup.py --serve``);
* ``benchmarks/results/cluster.json``: the 2e6 sweep with every measure in this process and on running
  Dask clusters of one and two one-thread workers (``bench_sweep.py --cluster``);
* ``benchmarks/results/figures.md``: the figures table (each figure beside its target) of the last
  run, also written between the ``figures`` markers of ``benchmarks/README.md`` and printed;
* ``benchmarks/results/spread.json`` and ``spread.md``: the headline figures of each of the ``--runs``
  whole runs (default 3) side by side, with their spread (``max / min - 1``), also written between the
  ``spread`` markers of ``benchmarks/README.md``;
* ``benchmarks/results/peers.md``: the peers' table (from ``jacobians.json``).

``--only peers`` times the peers alone (UR5 and Panda at N = 1e3, 1e4, 1e5, each interleaved with a
Pinocchio loop) and writes ``results/peers.json`` and ``results/peers.md``, nothing else.

About 6 minutes a run on a 2-core machine (more on a busy one), so about 18 for the default three.
Figures measured on a busy machine are flagged (the baseline's spread); rerun on a quiet one before
quoting them.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jacserve
from jacserve.analysis.sweep import MEASURES
from jacserve.cli import bench as bench_cli
from jacserve.core.results import jsonable
from jacserve.verify.bench import BUSY_SPREAD, DEFAULT_BATCHES, measure_peers, sweep_rate

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
START, END = "<!-- figures:start (benchmarks/run_all.py) -->", "<!-- figures:end -->"
SPREAD_START, SPREAD_END = "<!-- spread:start (benchmarks/run_all.py) -->", "<!-- spread:end -->"
DEFAULT_MEASURES = ("manipulability", "sigma_min", "condition", "rank")
#: bench_sweep.py's arguments for the end-to-end sweeps: 2e6 UR5 samples, chunks of 1e4, every measure.
_SWEEP_2E6 = ("--model", "ur5", "--samples", "2000000", "--chunk", "10000", "--measures", "all")


def _jacobians(repeats: int) -> dict:
    parser = argparse.ArgumentParser()
    bench_cli.add_arguments(parser)
    args = parser.parse_args(
        ["planar-2r", "ur5", "panda", "--peers", "--scaling", "--repeats", str(repeats)]
        + ["--plot", str(RESULTS / "jacobians.png")]
    )
    data, text = bench_cli.run(args)
    data["plot"] = "jacobians.png"
    print(text, flush=True)
    return data


def _http(repeats: int) -> dict:
    """The service's batch endpoints end to end (load_service.py --npy, json_batches.py), a server each."""
    sys.path.insert(0, str(HERE))
    import json_batches
    import load_service

    binary = load_service.npy_figures(100_000, max(repeats, 10), workers=2)
    print(f"http: binary N=1e5 best {binary['best_j_per_s']:.3g} J/s", flush=True)
    return {"binary": binary, "json": json_batches.end_to_end([256, 1000], max(repeats, 7))}


def _fallback(repeats: int) -> dict:
    env = {**os.environ, "JACSERVE_DISABLE_NUMBA": "1"}
    cmd = [
        sys.executable,
        "-m",
        "jacserve",
        "bench",
        "ur5",
        "--batch",
        "10000",
        "--repeats",
        str(repeats),
        "--json",
    ]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def _sweeps(samples: int) -> dict:
    robot = jacserve.load("ur5")
    return {
        "all measures": sweep_rate(robot, samples, MEASURES),
        "default measures": sweep_rate(robot, samples, DEFAULT_MEASURES),
    }


def _fresh(script: str, *args: str) -> dict:
    """``python benchmarks/SCRIPT ARGS --out F`` in a fresh process; its JSON figures (its output shown).

    The parts that time whole commands run this way: a child's peak memory (``ru_maxrss``) starts
    at its parent's resident size, which this process's earlier parts have made large (~800 MB).
    """
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp, "figures.json")
        flag = "--json" if script == "startup.py" else "--out"
        subprocess.run([sys.executable, str(HERE / script), *args, flag, str(out)], check=True)
        return json.loads(out.read_text())


def _sweep_cli(rounds: int) -> dict:
    """The CLI sweep end to end beside compute-only and the Pinocchio loop (bench_sweep.py --cli)."""
    return _fresh("bench_sweep.py", "--cli", str(rounds), *_SWEEP_2E6)


def _startup(rounds: int) -> dict:
    """The CLI's start-up beside the minimal Pinocchio script, and ``serve``'s warm start (startup.py)."""
    commands = _fresh("startup.py", "--rounds", str(rounds))
    serve = _fresh("startup.py", "--serve", "--rounds", str(rounds))
    return {"commands": commands, "serve": serve}


def _cluster(rounds: int) -> dict:
    """The 2e6 sweep here and on running clusters of one and two one-thread workers (bench_sweep.py)."""
    return _fresh("bench_sweep.py", "--cluster", str(rounds), *_SWEEP_2E6)


def _startup_rows(start: dict) -> list[str]:
    """The figures-table rows of :func:`_startup`: each command beside the minimal script, and serve."""
    rows = []
    by_name = {r["command"]: r for r in start["commands"]["rows"]}
    base = by_name["minimal"]
    for name, goal in (("jacobian", 1.5), ("singularity", 2.0)):
        r = by_name[name]
        rows.append(
            _row(
                f"`jacserve {name} ur5 --q …` [s]",
                f"≤ {goal}× the minimal script",
                f"{r['best_s']:.3f} = {r['ratio_best']:.2f}×",
                base["best_s"],
                base["median_s"],
                r["ratio_best"] <= goal,
                f"median {r['median_s']:.3f} s = {r['ratio_median']:.2f}×; peak {r['peak_mb']:.0f} MB "
                "(baseline: the minimal Pinocchio script)",
            )
        )
    r = by_name["analyze --report"]
    rows.append(
        _row(
            "`jacserve analyze ur5 --q … --report` [s]",
            "≤ 3 s, peak < 250 MB",
            f"{r['best_s']:.2f}, peak {r['peak_mb']:.0f} MB",
            base["best_s"],
            base["median_s"],
            r["best_s"] <= 3.0 and r["peak_mb"] < 250,
            f"median {r['median_s']:.2f} s; meshes from a warm cache",
        )
    )
    r = start["serve"]["rows"][0]
    rows.append(
        _row(
            "`jacserve serve` warm start: first connection [s]",
            "≤ 3 s",
            f"{r['connect_best_s']:.2f}",
            None,
            None,
            r["connect_best_s"] <= 3.0,
            f"median {r['connect_median_s']:.2f} s; first 200 on /health {r['health_best_s']:.2f} / "
            f"{r['health_median_s']:.2f} s",
        )
    )
    return rows


def _cluster_rows(fig: dict) -> list[str]:
    """The figures-table row of :func:`_cluster`: two workers beside local and one worker."""
    s, rates = fig["seconds"], fig["rates"]
    local, one = fig["two_workers_over_local"], fig["two_workers_over_one"]
    return [
        _row(
            "ur5 sweep on a Dask cluster, 2 one-thread workers [configurations/s]",
            "≥ 0.9× local, ≥ 1.6× one worker",
            f"{_g(rates['2 workers'])} = {local:.2f}× local, {one:.2f}× one worker",
            rates["local"],
            fig["samples"] / s["local"]["median"],
            local >= 0.9 and one >= 1.6,
            f"{fig['samples']:.0e} samples, {len(fig['measures'])} measures to .npz, "
            f"best of {fig['rounds']}; "
            f"one worker {_g(rates['1 worker'])}; bit-identical to local: {fig['equal_bit_for_bit']} "
            "(baseline: local)",
        )
    ]


def key_figures(
    jac: dict, cli: dict, http: dict, start: dict | None = None, cluster: dict | None = None
) -> dict[str, float]:
    """The headline figure of each issue-25 item and of the kernels, by name, for the spread of runs."""
    out = {}
    for model in ("ur5", "panda"):
        rec = jac["models"][model]["batched"]["100000"]
        out[f"{model} N=1e5 fast-fresh ÷ Pinocchio loop (best)"] = (
            rec["fast-fresh"]["best_jacobians_per_s"] / rec["pinocchio"]["best_jacobians_per_s"]
        )
        dot = jac["models"][model].get("second_order", {}).get("100000")
        if dot:
            out[f"{model} N=1e5 batched J̇ ÷ Pinocchio J̇ loop (best)"] = dot["fast-jacobians-dot"][
                "best_ratio_to_baseline"
            ]
    for fmt in ("npz", "parquet"):
        out[f"sweep CLI .{fmt}: configurations/s after start-up"] = cli[fmt]["rate_after_startup"]
        out[f"sweep CLI .{fmt}: compute-only ÷ end to end"] = cli[fmt]["compute_over_end_to_end"]
    if cluster:
        out["Dask: 2 workers ÷ local"] = cluster["two_workers_over_local"]
        out["Dask: 2 workers ÷ 1 worker"] = cluster["two_workers_over_one"]
    if start:
        by_name = {r["command"]: r for r in start["commands"]["rows"]}
        out["jacobian ÷ minimal script (best)"] = by_name["jacobian"]["ratio_best"]
        out["singularity ÷ minimal script (best)"] = by_name["singularity"]["ratio_best"]
        out["analyze ur5 --report: best [s]"] = by_name["analyze --report"]["best_s"]
        out["analyze ur5 --report: peak [MB]"] = by_name["analyze --report"]["peak_mb"]
        out["serve: first connection, best [s]"] = start["serve"]["rows"][0]["connect_best_s"]
    for row in http["json"]:
        out[f"JSON batch N={row['N']}: median J/s"] = row["median_j_per_s"]
    out["binary N=1e5: median J/s"] = http["binary"]["median_j_per_s"]
    out["binary N=1e5: best J/s"] = http["binary"]["best_j_per_s"]
    return out


def spread_table(runs: list[dict[str, float]]) -> str:
    """The headline figures of every run side by side, with their spread ``max / min - 1``."""
    names = list(dict.fromkeys(k for run in runs for k in run))
    head = " | ".join(f"run {i + 1}" for i in range(len(runs)))
    lines = [
        f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}: {len(runs)} whole runs of "
        "`run_all.py`, one after another; each figure as its run measured it (a ratio: against the "
        "baseline timed in the same rounds).",
        "",
        f"| figure | {head} | spread |",
        "|---|" + "---|" * len(runs) + "---|",
    ]
    for name in names:
        values = [run.get(name) for run in runs]
        known = [v for v in values if v is not None]
        spread = f"{max(known) / min(known) - 1:.0%}" if known and min(known) > 0 else "—"
        cells = " | ".join("—" if v is None else _g(v) for v in values)
        lines.append(f"| {name} | {cells} | {spread} |")
    return "\n".join(lines)


def _cli_rows(cli: dict) -> list[str]:
    """The figures-table rows of :func:`_sweep_cli`: each output beside the compute-only rate."""
    rows = []
    for fmt in ("npz", "parquet"):
        r = cli[fmt]
        after, ratio = r["rate_after_startup"], r["compute_over_end_to_end"]
        peak = cli["peak_rss_mb"][f"cli .{fmt}"]
        rows.append(
            _row(
                f"ur5 sweep CLI, all measures + q to .{fmt} [configurations/s after start-up]",
                "≥ 1e6, compute-only ≤ 1.5× it",
                f"{_g(after)} (compute-only {ratio:.2f}×)",
                cli["compute_rate"],
                cli["samples"] / cli["seconds"]["compute only"]["median"],
                after >= 1e6 and ratio <= 1.5,
                f"{cli['samples']:.0e} samples, best of {cli['rounds']} fresh processes minus a one-chunk "
                f"run; whole command {_g(r['rate_whole_command'])}; {r['over_pinocchio_loop']:.1f}× the "
                f"Pinocchio loop; peak RSS {peak:.0f} MB (baseline: compute-only)",
            )
        )
    return rows


def _g(x: float) -> str:
    return f"{x:.3g}"


def _row(what, target, value, base_best=None, base_median=None, met=None, note=""):
    base = f"{_g(base_best)} / {_g(base_median)}" if base_best is not None else "—"
    mark = "" if met is None else (" ✓" if met else " ✗")
    return f"| {what} | {target} | {value}{mark} | {base} | {note} |"


def figures_table(
    jac: dict,
    sweeps: dict,
    fallback: dict,
    http: dict,
    cli: dict | None = None,
    start: dict | None = None,
    cluster: dict | None = None,
) -> str:
    """The figures table in Markdown: each figure beside its target, the baseline's best and median."""
    lines = [
        "| figure | target | measured (best run) | baseline best / median | note |",
        "|---|---|---|---|---|",
    ]
    for model in ("ur5", "panda"):
        rec = jac["models"][model]["batched"]["100000"]
        pin = rec["pinocchio"]
        b, m = pin["best_jacobians_per_s"], pin["jacobians_per_s"]
        busy = f"baseline spread {pin['spread']:.0%}" + (" (busy)" if pin["spread"] > BUSY_SPREAD else "")
        for path, target, goal in (
            ("fast-fresh", "≥ 25× (aim 40×)", 25.0),
            ("fast", "more than fresh", None),
            ("fast-np-empty", "reported", None),
            ("fast-1-thread", "reported", None),
        ):
            r = rec[path]
            ratio = r["best_jacobians_per_s"] / b
            lines.append(
                _row(
                    f"{model} N=1e5, {path} [J/s]",
                    target,
                    f"{_g(r['best_jacobians_per_s'])} = {ratio:.1f}× best",
                    b,
                    m,
                    None if goal is None else ratio >= goal,
                    f"median {_g(r['jacobians_per_s'])}; {busy}",
                )
            )
        lean = rec["pinocchio-lean"]
        lines.append(
            _row(
                f"{model} N=1e5, Pinocchio lean recipe [J/s]",
                "reported",
                f"{_g(lean['best_jacobians_per_s'])}",
                b,
                m,
                None,
                "computeFrameJacobian bound once, no reshape",
            )
        )
    lines += second_order_rows(jac)
    single = jac["models"]["ur5"]["single"]
    pin = single["pinocchio"]
    path_note = "compiled hot path" if jac["versions"].get("single_call") == "compiled" else "Python path"
    for path, goal in (
        ("robot.jacobian", 2.0),
        ("robot.jacobian_matrix", 1.3),
        ("robot.jacobian (Python path)", None),
        ("robot.jacobian_matrix (Python path)", None),
    ):
        r = single.get(path)
        if r is None:  # the Python path rows: only where the compiled one is in use
            continue
        ratio = r["best_us_per_call"] / pin["best_us_per_call"]
        note = "the Python function alone" if goal is None else path_note
        lines.append(
            _row(
                f"ur5 single call, {path} [µs]",
                f"≤ {goal}× raw Pinocchio" if goal else "reported",
                f"{r['best_us_per_call']:.2f} = {ratio:.2f}×",
                pin["best_us_per_call"],
                pin["us_per_call"],
                ratio <= goal if goal else None,
                f"{note}; median {r['us_per_call']:.2f} µs (baseline in µs)",
            )
        )
    for name, rec in sweeps.items():
        goal = 1e6 if name == "all measures" else None
        rate = rec["compute_configurations_per_s"]
        lines.append(
            _row(
                f"ur5 sweep, {name}: the measures [configurations/s]",
                "≥ 1e6" if goal else "reported",
                _g(rate),
                None,
                None,
                None if goal is None else rate >= goal,
                f"{rec['samples']:.0e} samples, every chunk computed in {rec['compute_seconds']:.2f} s",
            )
        )
        lines.append(
            _row(
                f"ur5 sweep, {name}: the whole command [configurations/s]",
                "reported",
                _g(rec["configurations_per_s"]),
                None,
                None,
                None,
                f"{rec['seconds']:.2f} s wall in this process: chunks written in place, summary refined",
            )
        )
    lines += _cli_rows(cli) if cli else []
    lines += _cluster_rows(cluster) if cluster else []
    lines += _startup_rows(start) if start else []
    rec = fallback["models"]["ur5"]["batched"]["10000"]
    pin = rec["pinocchio"]
    for path, what, goal in (
        ("fast", "the fast path's NumPy twin", 1.0),
        ("native", "the native reference", None),
    ):
        r = rec[path]
        ratio = r["best_jacobians_per_s"] / pin["best_jacobians_per_s"]
        lines.append(
            _row(
                f"ur5 N=1e4 without numba, {what} [J/s]",
                "≥ 1× the Pinocchio loop" if goal else "reported",
                f"{_g(r['best_jacobians_per_s'])} = {ratio:.2f}×",
                pin["best_jacobians_per_s"],
                pin["jacobians_per_s"],
                None if goal is None else ratio >= goal,
                f"JACSERVE_DISABLE_NUMBA=1 (backend {fallback['fast_path']['backend']}); median "
                f"{_g(r['jacobians_per_s'])}",
            )
        )
    binary = http["binary"]
    lines.append(
        _row(
            "ur5 N=1e5 over HTTP, binary .npy batches [J/s]",
            "≥ 1e6",
            _g(binary["best_j_per_s"]),
            None,
            None,
            binary["median_j_per_s"] >= 1e6,
            f"median {_g(binary['median_j_per_s'])} over {binary['requests']} requests end to end on "
            f"loopback ({binary['body_bytes'] / 1e6:.1f} MB in, {binary['answer_bytes'] / 1e6:.1f} MB out)",
        )
    )
    for row in http["json"]:
        lines.append(
            _row(
                f"ur5 N={row['N']} over HTTP, JSON batches [J/s]",
                "≥ 2e5" if row["N"] == 1000 else "reported",
                _g(row["best_j_per_s"]),
                None,
                None,
                row["median_j_per_s"] >= 2e5 if row["N"] == 1000 else None,
                f"median {_g(row['median_j_per_s'])} over {row['requests']} requests (orjson answers)",
            )
        )
    m = jac["machine"]
    v = jac["versions"]
    head = (
        f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} on {m['machine']}, "
        f"{m['cpu_count']} CPUs, "
        f"Python {v['python']}, NumPy {v['numpy']}, Pinocchio {v['pinocchio']}, numba {v['numba']}; "
        f"fast path on {jac['threads']['fast']} threads. Ratios are best run to best run."
    )
    warn = [f"> warning: {w}" for w in jac.get("warnings", [])]
    out = [
        head,
        "",
        *lines,
        "",
        "Peers (N = 1e5; ratios to the Pinocchio loop timed in the same rounds):",
        "",
        peers_table(jac["models"], ("100000",)),
    ]
    if warn:
        out += ["", *warn]
    return "\n".join(out)


def second_order_rows(jac: dict) -> list[str]:
    """Rows of the batched J̇ and accelerations at N = 1e5 (UR5, Panda) beside their Pinocchio loops.

    From the bench's ``second_order`` records (:func:`jacserve.verify.bench.second_order`): J̇ against
    the computeJointJacobiansTimeVariation + getFrameJacobianTimeVariation loop (target ≥ 10×),
    accelerations against forwardKinematics(q, q̇, q̈) + getFrameClassicalAcceleration.
    """
    rows = []
    for model in ("ur5", "panda"):
        rec = jac["models"][model].get("second_order", {}).get("100000")
        if rec is None:
            continue
        for path, target, goal in (
            ("fast-jacobians-dot", "≥ 10× the Pinocchio J̇ loop", 10.0),
            ("fast-jacobians-dot-1-thread", "reported", None),
            ("fast-accelerations", "reported", None),
        ):
            r, base = rec[path], rec[rec[path]["baseline"]]
            busy = f"baseline spread {base['spread']:.0%}"
            busy += " (busy)" if base["spread"] > BUSY_SPREAD else ""
            rows.append(
                _row(
                    f"{model} N=1e5, {path} [per s]",
                    target,
                    f"{_g(r['best_per_s'])} = {r['best_ratio_to_baseline']:.1f}× best",
                    base["best_per_s"],
                    base["per_s"],
                    None if goal is None else r["best_ratio_to_baseline"] >= goal,
                    f"median {_g(r['per_s'])} = {r['ratio_to_baseline']:.1f}×; {busy}; "
                    f"max abs error {r['max_abs_error']:.1e}",
                )
            )
    return rows


def peers_table(models: dict, batches=None) -> str:
    """The peers in Markdown: J/s best and median, ratios to the Pinocchio loop of their rounds, errors.

    One row per model, peer and N, then one line per peer on how it is called.
    """
    lines = [
        "| model | peer | N | best J/s | median J/s | × Pinocchio loop, best / median "
        "| Pinocchio loop best / median J/s | max abs error |",
        "|---|---|---|---|---|---|---|---|",
    ]
    how = {}
    for model, entry in models.items():
        for peer, prec in entry.get("peers", {}).items():
            if prec["status"] != "ok":
                lines.append(f"| {model} | {peer} | — | — | — | {prec['status']}: {prec['note']} | — | — |")
                continue
            how[peer] = prec["api"] + (f"; {prec['runtime']}" if prec.get("runtime") else "")
            for N, r in prec["batches"].items():
                if batches is not None and N not in batches:
                    continue
                timed = "" if r["n_timed"] == int(N) else f" (timed at {r['n_timed']}, per Jacobian)"
                lines.append(
                    f"| {model} | {peer} {prec.get('version') or ''} | {int(N):.0e}{timed} | "
                    f"{_g(r['best_jacobians_per_s'])} | {_g(r['jacobians_per_s'])} | "
                    f"{r['best_ratio_to_pinocchio']:.3f} / {r['ratio_to_pinocchio']:.3f} | "
                    f"{_g(r['pinocchio_best_jacobians_per_s'])} / {_g(r['pinocchio_jacobians_per_s'])} | "
                    f"{r['max_abs_error']:.1e} |"
                )
    if how:
        lines += [""] + [f"* {peer}: {text}" for peer, text in how.items()]
    return "\n".join(lines)


def _peers_only(repeats: int) -> None:
    """Time the peers alone on UR5 and Panda; write results/peers.json and results/peers.md."""
    robots = ((name, jacserve.load(name)) for name in ("ur5", "panda"))
    data = measure_peers(robots, DEFAULT_BATCHES, repeats, jacserve_version=jacserve.__version__)
    (RESULTS / "peers.json").write_text(json.dumps(jsonable(data), indent=2) + "\n")
    (RESULTS / "peers.md").write_text(_peers_md(data) + "\n")
    print(_peers_md(data))


def _peers_md(data: dict) -> str:
    m, v = data["machine"], data["versions"]
    head = (
        f"Peers measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} on {m['machine']}, "
        f"{m['cpu_count']} CPUs, Python {v['python']}, NumPy {v['numpy']}, Pinocchio {v['pinocchio']}; "
        "each peer timed in interleaved rounds with a Pinocchio computeFrameJacobian loop (the baseline), "
        "after a warm-up; max abs error against that loop's Jacobians ([v; w] in the base frame)."
    )
    warn = [f"> warning: {w}" for w in data.get("warnings", [])]
    return "\n".join([head, "", peers_table(data["models"]), *([""] + warn if warn else [])])


def _write_readme(table: str, start: str = START, end: str = END) -> None:
    """Put ``table`` between the markers ``start`` and ``end`` of benchmarks/README.md (if both are there)."""
    readme = HERE / "README.md"
    text = readme.read_text()
    if start in text and end in text:
        head, rest = text.split(start, 1)
        _, tail = rest.split(end, 1)
        readme.write_text(f"{head}{start}\n{table}\n{end}{tail}")


def _one_run(args) -> tuple[str, dict[str, float]]:
    """Every measurement once; writes the results files; the figures table and the headline figures."""
    jac = _jacobians(args.repeats)
    (RESULTS / "jacobians.json").write_text(json.dumps(jsonable(jac), indent=2) + "\n")
    (RESULTS / "peers.md").write_text(_peers_md(jac) + "\n")
    sweeps = _sweeps(args.sweep_samples)
    (RESULTS / "sweep_rates.json").write_text(json.dumps(jsonable(sweeps), indent=2) + "\n")
    cli = _sweep_cli(min(args.repeats, 3))
    (RESULTS / "sweep_cli.json").write_text(json.dumps(jsonable(cli), indent=2) + "\n")
    cluster = _cluster(min(args.repeats, 3))
    (RESULTS / "cluster.json").write_text(json.dumps(jsonable(cluster), indent=2) + "\n")
    start = _startup(min(args.repeats, 5))
    (RESULTS / "startup.json").write_text(json.dumps(jsonable(start), indent=2) + "\n")
    fallback = _fallback(args.repeats)
    (RESULTS / "fallback.json").write_text(json.dumps(jsonable(fallback), indent=2) + "\n")
    http = _http(args.repeats)
    (RESULTS / "http.json").write_text(json.dumps(jsonable(http), indent=2) + "\n")
    table = figures_table(jac, sweeps, fallback, http, cli, start, cluster)
    return table, key_figures(jac, cli, http, start, cluster)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=7, help="interleaved rounds per figure (default 7)")
    p.add_argument(
        "--sweep-samples", type=int, default=1_000_000, help="configurations per sweep (default 1e6)"
    )
    p.add_argument(
        "--runs", type=int, default=3, help="whole runs, for the spread of the headline figures (default 3)"
    )
    p.add_argument(
        "--no-readme", action="store_true", help="do not rewrite the tables in benchmarks/README.md"
    )
    p.add_argument(
        "--only", choices=["peers"], help="run one part only: peers (writes results/peers.json, peers.md)"
    )
    args = p.parse_args()
    RESULTS.mkdir(exist_ok=True)
    t0 = time.perf_counter()
    if args.only == "peers":
        _peers_only(args.repeats)
        print(f"\n(peers in {time.perf_counter() - t0:.0f} s; results in {RESULTS})")
        return
    runs = []
    for k in range(max(1, args.runs)):
        print(f"\n=== run {k + 1} of {max(1, args.runs)} ===", flush=True)
        table, figures = _one_run(args)
        runs.append(figures)
        (RESULTS / "figures.md").write_text(table + "\n")
    spread = spread_table(runs)
    (RESULTS / "spread.json").write_text(json.dumps(runs, indent=2) + "\n")
    (RESULTS / "spread.md").write_text(spread + "\n")
    if not args.no_readme:
        _write_readme(table)
        _write_readme(spread, SPREAD_START, SPREAD_END)
    print("\n" + table + "\n\n" + spread)
    print(f"\n(all in {time.perf_counter() - t0:.0f} s; results in {RESULTS})")


if __name__ == "__main__":
    main()
