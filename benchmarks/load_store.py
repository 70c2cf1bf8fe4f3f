"""The model store under load: replica races (SQLite, PostgreSQL) and a big listing beside valid requests.

    python benchmarks/load_store.py [--uploads 200] [--models 300] [--duration 20] [--src DIR] [--out F]

Three bounded runs, each against real ``python -m jacserve.service`` processes on loopback:

* ``race-sqlite``: two servers on one SQLite file; ``--uploads`` concurrent uploads, in pairs: each
  of ``--uploads``/2 distinct URDFs is sent to both servers at the same moment (16 client threads),
  so every model is a race between the two. Counts the answers by status; the target is 0 of 5xx
  and exactly one ``201`` per model (issue 13: 85 of 400 were ``500 IntegrityError`` before).
* ``race-postgresql``: the same on one PostgreSQL database (started here with ``pgserver``); a
  source tree without PostgreSQL support is reported as such.
* ``listing``: one server holding ``--models`` models of ~100 KB canonical URDF each; for
  ``--duration`` seconds one client loops ``GET /v1/models?limit=1000`` while another loops a
  valid Jacobian. Reports both latencies (p50/p99/max), their status counts and the server
  process's peak RSS (the workers are separate processes).

``--src DIR`` runs the servers from another source tree (e.g. a checkout of the previous
version, to measure "before"). Writes the figures as JSON with ``--out``. Nothing is asserted:
performance is measured here, never in the tests.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx
import numpy as np

REPO = Path(__file__).resolve().parents[1]
PLANAR_2R = (REPO / "models" / "planar_2r.urdf").read_text()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """One server process on loopback; ``rss_peak_mb`` is sampled while it runs."""

    def __init__(self, store: str, src: Path, log: Path, env: dict | None = None) -> None:
        self.port = _free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        full_env = {**os.environ, "PYTHONPATH": str(src), **(env or {})}
        cmd = [sys.executable, "-m", "jacserve.service", "--port", str(self.port), "--store", store]
        self._log = open(log, "ab")
        self.process = subprocess.Popen(  # cwd: a relative --store lands in the temporary folder
            cmd + ["--workers", "2"],
            stderr=self._log,
            stdout=subprocess.DEVNULL,
            env=full_env,
            cwd=log.parent,
        )
        self.rss_peak_mb = 0.0
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"server exited with {self.process.returncode}: {log.read_text()[-500:]}")
            try:
                if httpx.get(self.url + "/health", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        else:
            self.stop()
            raise RuntimeError("server did not start within 90 s")
        self._sampling = True
        self._sampler = threading.Thread(target=self._sample, daemon=True)
        self._sampler.start()

    def _sample(self) -> None:
        while self._sampling and self.process.poll() is None:
            try:
                for line in Path(f"/proc/{self.process.pid}/status").read_text().splitlines():
                    if line.startswith("VmRSS:"):
                        self.rss_peak_mb = max(self.rss_peak_mb, int(line.split()[1]) / 1024)
            except OSError:
                pass
            time.sleep(0.1)

    def stop(self) -> None:
        self._sampling = False
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(10)
        self._log.close()


def _race(store: str, src: Path, tmp: Path, uploads: int) -> dict:
    servers = [Server(store, src, tmp / f"race{k}.log") for k in range(2)]
    clients = [httpx.Client(base_url=s.url, timeout=60) for s in servers]
    bodies = [
        {"urdf": PLANAR_2R.replace('name="planar_2r"', f'name="race{k}"', 1)} for k in range(uploads // 2)
    ]
    try:
        t0 = time.perf_counter()
        with ThreadPoolExecutor(max_workers=16) as pool:

            def pair(body: dict) -> list[httpx.Response]:
                barrier = threading.Barrier(2)

                def one(c: httpx.Client) -> httpx.Response | str:
                    barrier.wait(60)  # both servers get this model at the same moment
                    try:
                        return c.post("/v1/models", json=body)
                    except httpx.HTTPError as exc:  # no HTTP answer at all: counted by its kind
                        return type(exc).__name__

                with ThreadPoolExecutor(max_workers=2) as two:
                    return list(two.map(one, clients))

            answers = [r for f in [pool.submit(pair, b) for b in bodies] for r in f.result(timeout=300)]
        elapsed = time.perf_counter() - t0
        replies = [r for r in answers if not isinstance(r, str)]
        statuses = Counter(r.status_code for r in replies)
        statuses.update(r for r in answers if isinstance(r, str))
        codes = Counter(_code(r) for r in replies if r.status_code >= 400)
        ids = {r.json().get("id") for r in replies if r.status_code < 300}
        return {
            "uploads": len(answers),
            "models": len(bodies),
            "statuses": {str(k): v for k, v in sorted(statuses.items(), key=str)},
            "5xx": sum(v for k, v in statuses.items() if isinstance(k, int) and k >= 500),
            "no_answer": sum(v for k, v in statuses.items() if isinstance(k, str)),
            "error_codes": dict(codes),
            "distinct_ids": len(ids),
            "seconds": round(elapsed, 2),
        }
    finally:
        for c in clients:
            c.close()
        for s in servers:
            s.stop()


def _code(r: httpx.Response) -> str:
    try:
        return r.json()["error"]["code"]
    except (ValueError, KeyError, TypeError):
        return f"non-JSON {r.headers.get('content-type', '')}: {r.text[:60]}"


def _big_urdf(k: int, links: int = 400) -> str:
    """A 6-joint arm carrying ``links`` fixed links with long names (~400 KB stored, info included)."""
    parts = [f'<robot name="big{k}"><link name="base"/>']
    prev = "base"
    for i in range(1, 7):
        parts.append(
            f'<link name="l{i}"/><joint name="j{i}" type="revolute"><parent link="{prev}"/>'
            f'<child link="l{i}"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>'
            '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
        )
        prev = f"l{i}"
    for i in range(links):
        name = f"fixture_{k}_{i:04d}_" + "x" * 120
        parts.append(
            f'<link name="{name}"/><joint name="f{name}" type="fixed"><parent link="l6"/>'
            f'<child link="{name}"/></joint>'
        )
    return "".join(parts) + "</robot>"


def _percentiles(values: list[float]) -> dict:
    if not values:
        return {"n": 0}
    a = np.asarray(values) * 1000.0
    return {
        "n": len(values),
        "p50_ms": round(float(np.percentile(a, 50)), 1),
        "p99_ms": round(float(np.percentile(a, 99)), 1),
        "max_ms": round(float(a.max()), 1),
    }


def _listing(src: Path, tmp: Path, models: int, duration: float) -> dict:
    server = Server(str(tmp / "listing.sqlite"), src, tmp / "listing.log")
    try:
        with httpx.Client(base_url=server.url, timeout=120) as c:
            t0 = time.perf_counter()
            with ThreadPoolExecutor(max_workers=2) as pool:
                fills = list(
                    pool.map(
                        lambda k: c.post("/v1/models", json={"urdf": _big_urdf(k)}).status_code, range(models)
                    )
                )
            fill_s = time.perf_counter() - t0
            ur5 = c.post("/v1/models", json={"name": "ur5"}).json()["id"]
        stop = time.monotonic() + duration
        lat: dict[str, list[float]] = {"listing": [], "jacobian": []}
        status: dict[str, Counter] = {"listing": Counter(), "jacobian": Counter()}

        def loop(kind: str) -> None:
            with httpx.Client(base_url=server.url, timeout=120) as c:
                while time.monotonic() < stop:
                    t = time.perf_counter()
                    if kind == "listing":
                        r = c.get("/v1/models", params={"limit": 1000})
                    else:
                        r = c.post(f"/v1/models/{ur5}/jacobian", json={"q": [0.1, -1.0, 1.2, -0.3, 0.8, 0.2]})
                    lat[kind].append(time.perf_counter() - t)
                    status[kind][r.status_code] += 1

        threads = [threading.Thread(target=loop, args=(k,)) for k in ("listing", "jacobian")]
        for t in threads:
            t.start()
        for t in threads:
            t.join(duration + 300)
        size_mb = sum(f.stat().st_size for f in tmp.glob("listing.sqlite*")) / 1e6
        return {
            "models": models,
            "fill_statuses": dict(Counter(fills)),
            "fill_seconds": round(fill_s, 1),
            "store_mb": round(size_mb, 1),
            "listing": {**_percentiles(lat["listing"]), "statuses": dict(status["listing"])},
            "jacobian_beside_listing": {
                **_percentiles(lat["jacobian"]),
                "statuses": dict(status["jacobian"]),
            },
            "server_rss_peak_mb": round(server.rss_peak_mb, 1),
        }
    finally:
        server.stop()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uploads", type=int, default=200, help="concurrent same-URDF uploads per race")
    parser.add_argument("--models", type=int, default=300, help="big models stored for the listing run")
    parser.add_argument("--duration", type=float, default=20.0, help="seconds of the listing run")
    parser.add_argument("--src", type=Path, default=REPO / "src", help="source tree the servers run")
    parser.add_argument("--only", choices=["race-sqlite", "race-postgresql", "listing"], action="append")
    parser.add_argument("--out", type=Path, help="write the results as JSON")
    args = parser.parse_args(argv)
    runs = args.only or ["race-sqlite", "race-postgresql", "listing"]
    tmp = Path(tempfile.mkdtemp(prefix="jacserve-load-store-"))
    own = args.src.resolve() == (REPO / "src").resolve()
    results: dict = {
        "src": "src" if own else "another tree (--src)",
        "machine": platform.platform(),
        "cpus": os.cpu_count(),
    }
    try:
        if "race-sqlite" in runs:
            results["race-sqlite"] = _race(str(tmp / "shared.sqlite"), args.src, tmp, args.uploads)
            print("race-sqlite", json.dumps(results["race-sqlite"]), flush=True)
        if "race-postgresql" in runs:
            results["race-postgresql"] = _race_postgres(args.src, tmp, args.uploads)
            print("race-postgresql", json.dumps(results["race-postgresql"]), flush=True)
        if "listing" in runs:
            results["listing"] = _listing(args.src, tmp, args.models, args.duration)
            print("listing", json.dumps(results["listing"]), flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(results, indent=2) + "\n")
    return 0


def _race_postgres(src: Path, tmp: Path, uploads: int) -> dict:
    if not (src / "jacserve" / "service" / "store" / "postgres.py").is_file():
        return {"unsupported": "this source tree has no PostgreSQL store (it takes the URL as a file path)"}
    import pgserver

    root = Path(tempfile.mkdtemp(prefix="jacserve-pg-"))
    server = pgserver.get_server(str(root), cleanup_mode="stop")
    try:
        server.psql("CREATE DATABASE race;")
        try:
            return _race(server.get_uri("race"), src, tmp, uploads)
        except RuntimeError as exc:  # a source tree without PostgreSQL support does not start
            return {"unsupported": str(exc)[-300:]}
    finally:
        server.cleanup()
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    raise SystemExit(main())
