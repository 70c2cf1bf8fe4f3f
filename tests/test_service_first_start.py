"""A slow first start (numba compiling) is waited for; a start that fails is one line (issue 24, item 9).

A worker compiles, or loads from numba's disk cache, its kernels before the server's start timer
runs (it says when it starts and ends that phase); a worker that still does not start in time is
one log line saying what to do, not the lifespan's traceback.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import subprocess
import sys
import threading
import time

from jacserve.service import pool as pool_module
from test_service_support import REPO, free_port


def _prepared_worker(*waits) -> None:
    """A worker whose kernels take 0.6 s, then warms up quickly: ``wait_ready(*waits)`` finds it ready."""
    parent, child = multiprocessing.Pipe(duplex=True)

    def worker_side():
        child.send_bytes(b'{"preparing": "kernels"}')
        time.sleep(0.6)
        child.send_bytes(b'{"prepared": "kernels"}')
        child.send_bytes(json.dumps({"ready": True, "pid": os.getpid()}).encode())

    worker = object.__new__(pool_module._Worker)
    worker.conn, worker.ready = parent, False
    sender = threading.Thread(target=worker_side)
    sender.start()
    try:
        worker.wait_ready(*waits)
    finally:
        sender.join(5)
    assert worker.ready


def test_the_kernels_preparation_is_not_timed():
    _prepared_worker(0.3)  # a 0.3 s timer, 0.6 s of kernels: ready (main: no ready message)


def test_a_slow_kernels_preparation_is_said_once(monkeypatch):
    monkeypatch.setattr(pool_module, "_KERNELS_SLOW_S", 0.05, raising=False)
    said: list = []
    _prepared_worker(0.3, lambda: said.append(1))
    assert said == [1]


def test_a_worker_that_does_not_start_in_time_is_one_line_saying_what_to_do(tmp_path):
    cmd = [sys.executable, "-m", "jacserve.service", "--port", str(free_port())]
    cmd += ["--store", str(tmp_path / "m.sqlite"), "--workers", "1"]
    env = {**os.environ, "JACSERVE_WORKER_START_TIMEOUT_S": "0.001"}
    run = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=REPO, timeout=120)
    assert run.returncode != 0
    assert "Traceback" not in run.stderr, run.stderr[-2000:]
    errors = [json.loads(line) for line in run.stderr.splitlines() if '"error"' in line]
    failure = [e["message"] for e in errors if "did not start" in e["message"]]
    assert len(failure) == 1 and "\n" not in failure[0], errors
    assert "JACSERVE_WORKER_START_TIMEOUT_S" in failure[0] and "--workers" in failure[0]
