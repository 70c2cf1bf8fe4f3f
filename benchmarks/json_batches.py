"""JSON batches over HTTP: end-to-end Jacobians/s of ``POST /v1/models/{id}/jacobian`` with ``q`` a batch.

    python benchmarks/json_batches.py [--sizes 256 1000] [--repeats 5] [--stages 256 1000 4096 100000]
        [--out F]

Starts ``python -m jacserve.service`` on a free loopback port (one worker; the server's batch limit
raised to the schema's cap, ``HARD_MAX_BATCH`` = 1000 configurations, and its body, element, answer
and time limits with it), uploads ``ur5`` and posts ``{"q": [[...], ...]}`` batches of each size
with ``http.client`` on one kept-alive connection, after one warm-up request. Prints, per size, the
best and the median Jacobians/s of the timed requests (the machine is shared: both are reported,
with the load average), and the CPU time the server and its worker took per timed request (from
``/proc``: less sensitive than wall time to other work on a busy machine).

``--stages N ...`` also times, in this process and with the server's own functions, where a server's
time goes for one batch of each size, larger ones than the schema admits included (validated
element by element with the schema's own vector type): the body guard
(:mod:`jacserve.service.jsonguard`), FastAPI's JSON parse, pydantic validation and ``model_dump``,
the task's encoding for the worker pipe and its decoding in the worker, the analysis, and the
answer's encoding (:func:`jacserve.service.jsonout.encode` and ``decode``, or the standard
library's ``json.dumps(jsonable(...))`` and ``json.loads`` where that module is absent). What the
end-to-end time has beyond their sum is the pipe, HTTP and the client's read.
"""

from __future__ import annotations

import argparse
import http.client
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from load_service import start_server, stop_server

#: Limits raised for the benchmark (the defaults cap a JSON batch at 256 configurations).
LIMITS = {
    "JACSERVE_MAX_BATCH": "1000",
    "JACSERVE_MAX_BODY_BYTES": "50000000",
    "JACSERVE_MAX_JSON_ELEMENTS": "2000000",
    "JACSERVE_MAX_REPLY_BYTES": "400000000",
    "JACSERVE_MAX_BUFFERED_REPLY_BYTES": "1000000000",
    "JACSERVE_REQUEST_TIMEOUT_S": "300",
    "JACSERVE_WORKER_MEMORY_MB": "8192",
    "JACSERVE_BODY_TIMEOUT_S": "120",
    "JACSERVE_WRITE_TIMEOUT_S": "120",
}


def batch_body(rows: int, seed: int = 0) -> bytes:
    """``{"q": Q}`` for ``rows`` UR5 configurations drawn uniformly in ``[-π, π]`` [rad]."""
    Q = np.random.default_rng(seed).uniform(-np.pi, np.pi, (rows, 6))
    return json.dumps({"q": Q.tolist()}).encode()


def _tree_cpu_s(pid: int) -> float | None:
    """CPU time (user + system) [s] of process ``pid`` and its descendants so far; ``None`` without /proc."""
    tick = os.sysconf("SC_CLK_TCK")
    total, todo, seen = 0.0, [pid], set()
    try:
        while todo:
            p = todo.pop()
            seen.add(p)
            fields = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / tick
            for task in Path(f"/proc/{p}/task").iterdir():
                children = Path(task, "children")
                if children.exists():
                    todo += [int(c) for c in children.read_text().split() if int(c) not in seen]
    except (OSError, ValueError):
        return None
    return total


def end_to_end(sizes: list[int], repeats: int) -> list[dict]:
    """Best and median J/s per batch size against a real server on loopback."""
    tmp = Path(tempfile.mkdtemp(prefix="jacserve-json-"))
    os.environ.update(LIMITS)
    proc, url = start_server(tmp / "models.sqlite", tmp / "server.log", 1, False)
    port = int(url.rsplit(":", 1)[1])
    out = []
    try:
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=600)
        conn.request("POST", "/v1/models", json.dumps({"name": "ur5"}), {"content-type": "application/json"})
        ur5 = json.loads(conn.getresponse().read())["id"]
        for rows in sizes:
            body = batch_body(rows)
            runs = repeats
            rates, size, cpu0 = [], 0, None
            for k in range(runs + 1):  # the first request warms the worker (model, buffers)
                if k == 1:
                    cpu0 = _tree_cpu_s(proc.pid)
                t0 = time.perf_counter()
                conn.request("POST", f"/v1/models/{ur5}/jacobian", body, {"content-type": "application/json"})
                answer = conn.getresponse()
                data = answer.read()
                dt = time.perf_counter() - t0
                if answer.status != 200:
                    raise SystemExit(f"N={rows}: HTTP {answer.status}: {data[:300]!r}")
                size = len(data)
                if k:
                    rates.append(rows / dt)
            cpu1 = _tree_cpu_s(proc.pid)
            cpu = (cpu1 - cpu0) / runs if cpu0 is not None and cpu1 is not None else None
            row = {
                "N": rows,
                "server_cpu_ms_per_request": None if cpu is None else cpu * 1e3,
                "best_j_per_s": max(rates),
                "median_j_per_s": statistics.median(rates),
                "requests": runs,
                "body_bytes": len(body),
                "answer_bytes": size,
                "load_average": os.getloadavg()[0],
            }
            out.append(row)
            print(
                f"POST /jacobian (JSON batch), ur5, N={rows}: median {row['median_j_per_s']:.3g} J/s, "
                f"best {row['best_j_per_s']:.3g} J/s over {runs} requests (body {len(body)} B, answer "
                f"{size} B; server and worker CPU "
                + ("?" if cpu is None else f"{cpu * 1e3:.1f} ms")
                + f" per request; load average {row['load_average']:.1f} on {os.cpu_count()} CPUs)",
                flush=True,
            )
        conn.close()
    finally:
        stop_server(proc)
    return out


def _timed(fn, *args):
    t0 = time.perf_counter()
    value = fn(*args)
    return value, time.perf_counter() - t0


def stages(rows: int) -> dict:
    """Seconds per server stage for one batch of ``rows`` (in this process, the server's functions)."""
    from pydantic import TypeAdapter

    import jacserve
    from jacserve.core.results import jsonable
    from jacserve.service import analyses
    from jacserve.service.jsonguard import inspect_json, scan_bytes
    from jacserve.service.schemas import HARD_MAX_BATCH, JacobianRequest, JointVector

    try:
        from jacserve.service.jsonout import decode, encode
    except ImportError:  # before orjson: the standard library's encoding and parse

        def encode(body):
            return json.dumps(jsonable(body), allow_nan=False, separators=(",", ":")).encode()

        decode = json.loads

    robot = jacserve.load("ur5")
    body = batch_body(rows)
    limit = 10 * rows * 6 + 100
    t = {}
    _, t["guard"] = _timed(lambda: (scan_bytes(body, limit), inspect_json(body, limit)))
    data, t["parse"] = _timed(json.loads, body)
    if rows <= HARD_MAX_BATCH:
        request, t["validate"] = _timed(JacobianRequest.model_validate, data)
        params, t["model_dump"] = _timed(request.model_dump)
    else:  # over the schema's cap: the same element checks, without the length limit
        q, t["validate"] = _timed(TypeAdapter(list[JointVector]).validate_python, data["q"])
        params, t["model_dump"] = JacobianRequest.model_validate({"q": q[0]}).model_dump(), 0.0
        params["q"] = q
    task = {"op": "analyse", "analysis": "jacobian", "model": {}, "params": params}
    wire, t["task_encode"] = _timed(lambda: json.dumps(task, allow_nan=False).encode())
    task, t["task_decode"] = _timed(decode, wire)
    result, t["compute"] = _timed(analyses.ANALYSES["jacobian"], robot, task["params"])
    _, t["serialize"] = _timed(encode, result)
    if rows <= HARD_MAX_BATCH:
        t.update(fast_path_stages(robot, body, limit))
    return t


def fast_path_stages(robot, body: bytes, limit: int) -> dict:
    """Seconds per stage of what the server really runs for a plain JSON batch (the fast path).

    The guard's scan and its parse and walk (:mod:`jacserve.service.jsonguard`), ``q`` as one array
    and the other fields validated (:mod:`jacserve.service.routers.fastbatch`), the task's JSON head
    (the model record included) and its raw ``q``, their reading in the worker, the analysis and its
    answer's encoding. Empty where the tree has no fast path.
    """
    try:
        from jacserve.service import jsonguard
        from jacserve.service.analyses import ANALYSES, _attach_q
        from jacserve.service.jsonout import decode, encode
        from jacserve.service.routers import fastbatch
        from jacserve.usecases.catalog import analyses as declared
    except ImportError:
        return {}
    inspect = getattr(jsonguard, "_inspect", jsonguard.inspect_body)
    t = {}
    _, t["fast_scan"] = _timed(jsonguard.scan_bytes, body, limit)
    found, t["fast_parse_walk"] = _timed(inspect, body, limit)
    data = found[1]
    typed = len(found) > 2 and id(data["q"]) in found[2]
    kwargs = {"typed": True} if typed else {}
    Q, t["fast_array"] = _timed(lambda: fastbatch.batch_array(data["q"], **kwargs))
    analysis = declared()["jacobian"]
    params, t["fast_validate"] = _timed(fastbatch._others_valid, analysis, data, data["q"][0])
    model = {"id": "0" * 64, "urdf": robot.urdf.xml, "name": robot.name, "default_frame": None}
    model["default_rows"] = None  # the store's record of the model, as each task carries it

    def head():
        task = {"op": "analyse", "analysis": "jacobian", "model": model}
        task["params"] = {**params, "q": None, "q_shape": list(Q.shape)}
        return json.dumps(task, allow_nan=False).encode(), Q.tobytes()

    (wire, raw), t["fast_task_encode"] = _timed(head)

    def read():
        task = decode(wire)
        _attach_q(task, memoryview(raw))
        return task

    task, t["fast_task_decode"] = _timed(read)
    result, t["fast_compute"] = _timed(ANALYSES["jacobian"], robot, task["params"])
    _, t["fast_serialize"] = _timed(encode, result)
    return t


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[256, 1000], help="batch sizes over HTTP")
    parser.add_argument("--repeats", type=int, default=5, help="timed requests per size")
    parser.add_argument(
        "--stages", type=int, nargs="*", metavar="N", help="also time the server's stages for these sizes"
    )
    parser.add_argument("--out", help="write the figures as JSON here")
    args = parser.parse_args(argv)
    result = {"end_to_end": end_to_end(args.sizes, args.repeats)}
    if args.stages:
        result["stages_s"] = {}
        for rows in args.stages:
            runs = [stages(rows) for _ in range(3 if rows <= 4096 else 1)]
            t = {k: min(r[k] for r in runs) for k in runs[0]}  # the best of each stage
            result["stages_s"][rows] = t
            print(
                f"N={rows} stages [ms]: " + ", ".join(f"{k} {v * 1e3:.1f}" for k, v in t.items()), flush=True
            )
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
