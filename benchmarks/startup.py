"""Start-up of the CLI beside a minimal Pinocchio script: each command's wall time and peak memory.

Usage: python benchmarks/startup.py [--rounds 5] [--tree LABEL=SRC ...] [--json OUT.json] [--no-analyze]
                                    [--panda] [--mesh-cache warm|cold]
       python benchmarks/startup.py --serve [--rounds 3] [--tree LABEL=SRC ...] [--json OUT.json]

The baseline is the minimal script of issue 25: import pinocchio, load the UR5 URDF (example-robot-data's
file, the one ``jacserve … ur5`` loads), compute and print one frame Jacobian. Beside it, in fresh
processes:

* ``jacserve jacobian ur5 --q 0.1,0.2,0.3,0.4,0.5,0.6``;
* ``jacserve singularity ur5 --q …`` (same q);
* ``jacserve analyze ur5 --q … --report r.html`` (a temporary file; ``--no-analyze`` leaves it out).

Every command runs once first (warm-up: bytecode caches written, the numba cache filled, the page
cache warm), then ``--rounds`` interleaved rounds (minimal, jacobian, singularity, analyze, minimal,
…): a busy machine slows every command of a round alike. Each process's wall time is from its start to
its exit (``python -m jacserve …``); its CPU time (user + system) and its peak resident memory are its
own (``os.wait4``). The report gives each command's best and median wall time, its ratio to the
minimal script's (best to best, median to median), its best CPU time with that ratio (less sensitive
than wall time to other work on a busy machine) and its largest peak.

The mesh cache (:mod:`jacserve.present.mesh_cache`) is a temporary folder of the run
(``JACSERVE_CACHE_DIR``), never the user's: with ``--mesh-cache warm`` (the default) one folder per
tree, filled by the warm-up, so every timed report reads its meshes from the cache; with
``--mesh-cache cold`` every ``analyze`` run gets an empty folder of its own, so it reads the mesh files
(what a tree without the cache always does). ``--panda`` adds ``jacserve analyze panda --q … --report``
(its DAE meshes: pycollada).

``--tree LABEL=SRC`` (repeatable) times the commands of more than one source tree in the same rounds,
e.g. ``--tree main=../main/src --tree branch=src``: each tree's ``src`` goes first on ``PYTHONPATH``.
Without it the jacserve that ``python -m jacserve`` imports here is timed. ``PYTHONDONTWRITEBYTECODE``
is dropped from the children's environment, so that the warm-up writes the bytecode a user's install
has. Nothing is asserted; the targets (issue 25) are printed beside the ratios.

``--serve`` times ``jacserve serve --workers 1`` instead (:func:`measure_serve`): from the process
start to the first TCP connection its port accepts, and to the first ``200`` on ``GET /health``,
after one warm-up start per tree (so every timed start is warm: bytecode and numba cache filled).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["MINIMAL", "main", "measure", "measure_serve", "serve_start"]

Q = "0.1,0.2,0.3,0.4,0.5,0.6"
Q_PANDA = "0.1,-0.5,0.2,-2.0,0.3,1.5,0.4"

#: The baseline: the minimal Pinocchio script of issue 25 (argv[1]: the UR5 URDF).
MINIMAL = """\
import sys, pinocchio as pin, numpy as np
m = pin.buildModelFromUrdf(sys.argv[1]); d = m.createData()
q = np.array([0.1,0.2,0.3,0.4,0.5,0.6]); fid = m.getFrameId("tool0")
pin.computeFrameJacobian(m, d, q, fid, pin.LOCAL_WORLD_ALIGNED)
print(pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED))
"""

#: command -> (its arguments after ``python -m jacserve``, its target as a ratio to the minimal script).
COMMANDS = {
    "jacobian": (["jacobian", "ur5", "--q", Q], "≤ 1.5×"),
    "singularity": (["singularity", "ur5", "--q", Q], "≤ 2×"),
    "analyze --report": (["analyze", "ur5", "--q", Q, "--report", "{report}"], "≤ 3 s, peak < 250 MB"),
}
#: With ``--panda``: the Panda's report (DAE meshes), no target of its own.
PANDA = {"analyze panda --report": (["analyze", "panda", "--q", Q_PANDA, "--report", "{report}"], "-")}


def _ur5_urdf() -> str:
    """The example-robot-data UR5 URDF that ``jacserve … ur5`` resolves to."""
    from jacserve.model.registry import resolve

    return str(resolve("ur5").path)


def _run(argv: list[str], env: dict[str, str]) -> tuple[float, float, float]:
    """Run one process to its end: wall time [s], CPU time (user + system) [s], peak resident memory [MB].

    Raises ``RuntimeError`` if it failed.
    """
    start = time.perf_counter()
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    if proc.stderr:
        proc.stderr.close()
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} exited {proc.returncode}: {err.strip()[-500:]}")
    cpu = usage.ru_utime + usage.ru_stime
    return wall, cpu, usage.ru_maxrss / 1024.0  # ru_maxrss is in KiB on Linux


def measure(
    rounds: int = 5,
    trees: dict[str, str] | None = None,
    analyze: bool = True,
    panda: bool = False,
    mesh_cache: str = "warm",
) -> dict:
    """Time the minimal script and every command (of every tree) in interleaved rounds (module docstring)."""
    urdf = _ur5_urdf()
    commands = {**COMMANDS, **(PANDA if panda and analyze else {})}
    base_env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp, "minimal.py")
        script.write_text(MINIMAL)
        report = str(Path(tmp, "r.html"))
        jobs: dict[str, tuple[list[str], dict[str, str]]] = {
            "minimal": ([sys.executable, str(script), urdf], base_env)
        }
        cold: set[str] = set()  # the jobs that get an empty mesh cache every run
        for label, src in (trees or {"": ""}).items():
            env = dict(base_env)
            env["JACSERVE_CACHE_DIR"] = tempfile.mkdtemp(dir=tmp, prefix="cache-")
            if src:
                env["PYTHONPATH"] = os.pathsep.join(
                    filter(None, (str(Path(src).resolve()), env.get("PYTHONPATH")))
                )
            for name, (args, _target) in commands.items():
                if name.startswith("analyze") and not analyze:
                    continue
                argv = [sys.executable, "-m", "jacserve", *(a.format(report=report) for a in args)]
                key = f"{label}: {name}" if label else name
                jobs[key] = (argv, env)
                if name.startswith("analyze") and mesh_cache == "cold":
                    cold.add(key)

        def env_of(name: str) -> dict[str, str]:
            env = jobs[name][1]
            if name in cold:
                return {**env, "JACSERVE_CACHE_DIR": tempfile.mkdtemp(dir=tmp, prefix="cold-")}
            return env

        for name, (argv, _env) in jobs.items():  # warm-up
            _run(argv, env_of(name))
        times: dict[str, list[float]] = {name: [] for name in jobs}
        cpus: dict[str, list[float]] = {name: [] for name in jobs}
        peaks: dict[str, list[float]] = {name: [] for name in jobs}
        for _ in range(rounds):
            for name, (argv, _env) in jobs.items():
                wall, cpu, peak = _run(argv, env_of(name))
                times[name].append(wall)
                cpus[name].append(cpu)
                peaks[name].append(peak)
    base_best, base_median = min(times["minimal"]), statistics.median(times["minimal"])
    base_cpu = min(cpus["minimal"])
    rows = []
    for name in jobs:
        best, median = min(times[name]), statistics.median(times[name])
        command = name.split(": ", 1)[-1]
        rows.append(
            {
                "command": name,
                "best_s": best,
                "median_s": median,
                "ratio_best": best / base_best,
                "ratio_median": median / base_median,
                "cpu_best_s": min(cpus[name]),
                "ratio_cpu_best": min(cpus[name]) / base_cpu,
                "peak_mb": max(peaks[name]),
                "target": commands[command][1] if command in commands else "baseline",
                "runs_s": times[name],
            }
        )
    return {
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}",
        "load_average": os.getloadavg(),
        "rounds": rounds,
        "mesh_cache": mesh_cache,
        "urdf": Path(urdf).name,
        "rows": rows,
    }


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def serve_start(argv: list[str], env: dict[str, str], timeout: float = 180.0) -> tuple[float, float]:
    """Start ``argv`` (a ``serve`` on the port after ``--port``); stop it once ``/health`` answered.

    Returns:
        Seconds from the process start to the first TCP connection accepted on the port, and to the
        first ``200`` answer of ``GET /health`` (asked on a fresh connection every 20 ms, each
        waiting up to its whole answer).

    Raises ``RuntimeError`` if the server exits or does not answer within ``timeout`` [s].
    """
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from load_service import stop_server  # the benchmarks' one way to stop a server

    port = int(argv[argv.index("--port") + 1])
    start = time.perf_counter()
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    connected = None
    try:
        while time.perf_counter() - start < timeout:
            if proc.poll() is not None:
                err = proc.stderr.read()[-500:]
                raise RuntimeError(f"{' '.join(argv)} exited {proc.returncode}: {err!r}")
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=timeout) as conn:
                    if connected is None:
                        connected = time.perf_counter() - start
                    conn.sendall(b"GET /health HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")
                    head = conn.recv(64)
                if head.startswith(b"HTTP/1.1 200"):
                    return connected, time.perf_counter() - start
            except OSError:
                pass
            time.sleep(0.02 if connected is not None else 0.005)
        raise RuntimeError(f"{' '.join(argv)}: no 200 on /health within {timeout:g} s")
    finally:
        stop_server(proc)
        if proc.stderr:
            proc.stderr.close()


def measure_serve(rounds: int = 3, trees: dict[str, str] | None = None) -> dict:
    """``jacserve serve`` (one worker) of every tree in interleaved rounds, after one warm-up start each.

    The warm-up start fills the bytecode and numba caches: every timed start is a warm start.
    """
    base_env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        jobs = {}
        for label, src in (trees or {"": ""}).items():
            env = dict(base_env)
            if src:
                env["PYTHONPATH"] = os.pathsep.join(
                    filter(None, (str(Path(src).resolve()), env.get("PYTHONPATH")))
                )
            jobs[label or "serve"] = env
        argv = [sys.executable, "-m", "jacserve", "serve", "--workers", "1", "--log-level", "warning"]
        argv += ["--store", str(Path(tmp, "models.sqlite")), "--port"]
        for env in jobs.values():  # warm-up
            serve_start([*argv, str(_free_port())], env)
        runs: dict[str, list[tuple[float, float]]] = {name: [] for name in jobs}
        for _ in range(rounds):
            for name, env in jobs.items():
                runs[name].append(serve_start([*argv, str(_free_port())], env))
    for name, values in runs.items():
        connects, healths = [v[0] for v in values], [v[1] for v in values]
        rows.append(
            {
                "command": f"{name}: serve" if name != "serve" else "serve",
                "connect_best_s": min(connects),
                "connect_median_s": statistics.median(connects),
                "health_best_s": min(healths),
                "health_median_s": statistics.median(healths),
                "runs_s": values,
                "target": "accepts a connection within 3 s",
            }
        )
    return {"load_average": os.getloadavg(), "rounds": rounds, "rows": rows}


def serve_table(result: dict) -> str:
    """The serve figures as a Markdown table."""
    lines = [
        f"serve, one worker, warm start; {result['rounds']} interleaved rounds after a warm-up; load "
        "average " + ", ".join(f"{x:.1f}" for x in result["load_average"]),
        "",
        "| command | first connection best / median [s] | first 200 on /health best / median [s] | target |",
        "|---|---|---|---|",
    ]
    for row in result["rows"]:
        lines.append(
            f"| {row['command']} | {row['connect_best_s']:.2f} / {row['connect_median_s']:.2f} | "
            f"{row['health_best_s']:.2f} / {row['health_median_s']:.2f} | {row['target']} |"
        )
    return "\n".join(lines)


def table(result: dict) -> str:
    """The figures as a Markdown table."""
    lines = [
        f"{result['machine']}; {result['rounds']} interleaved rounds after a warm-up; "
        f"mesh cache {result.get('mesh_cache', 'warm')}; load average "
        + ", ".join(f"{x:.1f}" for x in result["load_average"]),
        "",
        "| command | best [s] | median [s] | × minimal, best / median | CPU best [s] (× minimal) "
        "| peak [MB] | target |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in result["rows"]:
        lines.append(
            f"| {row['command']} | {row['best_s']:.3f} | {row['median_s']:.3f} | "
            f"{row['ratio_best']:.2f} / {row['ratio_median']:.2f} | "
            f"{row['cpu_best_s']:.3f} ({row['ratio_cpu_best']:.2f}) | {row['peak_mb']:.0f} | "
            f"{row['target']} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Parse the arguments, measure, print the table (and write the JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--rounds", type=int, default=5, help="interleaved rounds after the warm-up (default 5)"
    )
    parser.add_argument(
        "--tree", action="append", default=[], metavar="LABEL=SRC", help="a source tree to time"
    )
    parser.add_argument("--json", metavar="OUT.json", help="also write the figures as JSON")
    parser.add_argument("--no-analyze", action="store_true", help="leave out analyze --report")
    parser.add_argument("--panda", action="store_true", help="also time analyze panda --report")
    parser.add_argument(
        "--mesh-cache",
        choices=("warm", "cold"),
        default="warm",
        help="warm: the reports read a mesh cache the warm-up filled; cold: an empty one every run",
    )
    parser.add_argument(
        "--serve", action="store_true", help="time serve's start-up instead (first connection, first /health)"
    )
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error("--rounds must be at least 1")
    trees = {}
    for spec in args.tree:
        label, sep, src = spec.partition("=")
        if not sep or not label or not Path(src).is_dir():
            parser.error(f"--tree {spec!r}: expected LABEL=SRC with SRC a directory")
        trees[label] = src
    if args.serve:
        result = measure_serve(args.rounds, trees or None)
        print(serve_table(result))
    else:
        result = measure(
            args.rounds, trees or None, not args.no_analyze, panda=args.panda, mesh_cache=args.mesh_cache
        )
        print(table(result))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
