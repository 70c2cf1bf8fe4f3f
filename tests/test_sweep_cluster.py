"""Sweeps on a real Dask cluster: a ``dask scheduler`` and ``dask worker`` processes started apart.

Every process listens on 127.0.0.1 only, is bounded in time (the scheduler's idle timeout, the
workers' death timeout, every wait here) and is stopped when the test ends. The numbers are checked
against the same sweep run in this process, bit for bit.
"""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
import zipfile
import zlib
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from jacserve.analysis import sweep_store
from jacserve.cli import main
from jacserve.sweep import make_spec, run_sweep

pytest.importorskip("distributed", reason="the dask extra is part of the test extra")

SRC = Path(__file__).resolve().parents[1] / "src"
_START_S = 90.0  # the most a scheduler or a worker may take to come up on a busy machine


def _env() -> dict:
    path = os.pathsep.join(p for p in (str(SRC), os.environ.get("PYTHONPATH", "")) if p)
    return {**os.environ, "PYTHONPATH": path, "NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


@contextmanager
def cluster(tmp_path: Path, workers: int):
    """A scheduler and ``workers`` one-thread worker processes (no nanny: a killed one stays dead).

    Yields ``(address, [worker Popen, ...])``; stops them all afterwards.
    """
    from distributed import Client

    file = tmp_path / "scheduler.json"
    dask = [sys.executable, "-m", "dask"]
    procs = [
        subprocess.Popen(
            [*dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"]
            + ["--scheduler-file", str(file), "--idle-timeout", "300"],
            env=_env(),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        deadline = time.monotonic() + _START_S
        while not file.exists() or not file.read_text().strip():
            assert time.monotonic() < deadline and procs[0].poll() is None, "the scheduler did not start"
            time.sleep(0.1)
        address = json.loads(file.read_text())["address"]
        for _ in range(workers):
            procs.append(
                subprocess.Popen(
                    [*dask, "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard"]
                    + ["--host", "127.0.0.1", "--death-timeout", "60", "--local-directory", str(tmp_path)],
                    env=_env(),
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(workers, timeout=_START_S)
        yield address, procs[1:]
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=20)


def _equal_files(a: Path, b: Path) -> None:
    with zipfile.ZipFile(b) as z:
        assert z.testzip() is None  # zipfile checks every member's bytes against its CRC-32
    with np.load(a) as x, np.load(b) as y:
        assert x.files == y.files
        for k in x.files:
            assert x[k].dtype == y[k].dtype and np.array_equal(x[k], y[k]), k


def test_a_running_scheduler_gives_the_local_numbers_and_survives_a_killed_worker(robot, tmp_path):
    r = robot("ur5")
    measures = ("manipulability", "sigma_min", "condition", "rank", "det")
    spec = make_spec(r, samples=24_000, seed=7, chunk=500, measures=measures)
    local = run_sweep(spec, tmp_path / "local.npz", r)
    parquet = importlib.util.find_spec("pyarrow") is not None
    if parquet:
        run_sweep(spec, tmp_path / "local.parquet", r)
    with cluster(tmp_path, 2) as (address, workers):
        if parquet:  # two workers: results come in any order; the file's rows are in the sweep's
            run_sweep(spec, tmp_path / "dask.parquet", r, scheduler=address)
        killed = []

        def kill_one(done, total):  # once the first results are in, one worker dies with its tasks
            if not killed:
                workers[0].send_signal(signal.SIGKILL)
                workers[0].wait(timeout=20)
                killed.append(done)

        dist = run_sweep(spec, tmp_path / "dask.npz", r, scheduler=address, progress=kill_one)
        assert killed and killed[0] < spec.n_chunks and workers[0].returncode == -signal.SIGKILL
        assert workers[1].poll() is None  # the other one computed the rest
    _equal_files(tmp_path / "local.npz", tmp_path / "dask.npz")
    assert dist.to_dict()["measures"] == local.to_dict()["measures"]
    if parquet:
        import pyarrow.parquet as pq

        a, b = pq.read_table(tmp_path / "local.parquet"), pq.read_table(tmp_path / "dask.parquet")
        assert a.schema.equals(b.schema, check_metadata=True) and a.equals(b)
    assert not (tmp_path / "dask.npz.parts").exists()


def test_a_killed_worker_is_survived_after_dasks_memory_manager_has_run(robot, tmp_path):
    """Nothing the tasks need lives only on a worker: Dask's active memory manager drops extra replicas.

    Every 2 s by default (``ReduceReplicas``), so data scattered to every worker soon has one copy; a
    sweep whose tasks depended on scattered data was cancelled when the worker holding it died. Here
    the manager runs at once, no key but the sweep's own results may be held, and the worker holding
    the most keys is killed: the sweep still ends with the local numbers.
    """
    from distributed import default_client

    r = robot("ur5")
    spec = make_spec(r, samples=24_000, seed=11, chunk=500, measures=("sigma_min", "rank", "det"))
    run_sweep(spec, tmp_path / "local.npz", r)
    with cluster(tmp_path, 2) as (address, workers):
        by_pid = {w.pid: w for w in workers}
        killed, foreign = [], []

        def kill_one(done, total):
            if killed:
                return
            watcher = default_client()  # the sweep's own client
            watcher.amm.run_once()
            held = watcher.who_has()
            foreign.extend(k for k in held if not str(k).startswith("jacserve-chunks-"))
            pids = watcher.run(os.getpid)  # worker address -> its process id
            counts = {a: sum(a in holders for holders in held.values()) for a in pids}
            victim = by_pid[pids[max(counts, key=counts.get)]]
            victim.send_signal(signal.SIGKILL)
            victim.wait(timeout=20)
            killed.append(done)

        run_sweep(spec, tmp_path / "dask.npz", r, scheduler=address, progress=kill_one)
        assert killed and killed[0] < spec.n_chunks
        assert sum(w.poll() is None for w in workers) == 1
    assert foreign == []  # no scattered data: every task can be recomputed from its own spec
    _equal_files(tmp_path / "local.npz", tmp_path / "dask.npz")


def test_resume_on_the_cluster_finishes_a_sweep_whose_client_died(robot, tmp_path):
    r = robot("ur5")
    argv = ["sweep", "ur5", "--samples", "400000", "--chunk", "1000", "--seed", "3"]
    argv += ["--measure", "sigma_min,rank,manipulability_rotation"]
    spec = make_spec(
        r, samples=400_000, chunk=1000, seed=3, measures=("sigma_min", "rank", "manipulability_rotation")
    )
    run_sweep(spec, tmp_path / "local.npz", r)
    out = tmp_path / "dask.npz"
    parts = sweep_store.parts_dir(out)
    with cluster(tmp_path, 2) as (address, _):
        client = subprocess.Popen(
            [sys.executable, "-m", "jacserve", *argv, "--scheduler", address, "--out", str(out)],
            env=_env(),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            deadline = time.monotonic() + 120
            while not list(parts.glob("chunk-*.npz")):  # the first chunks are written: kill it
                assert client.poll() is None and time.monotonic() < deadline, "no chunk was written"
                time.sleep(0.005)
        finally:
            client.send_signal(signal.SIGKILL)
            client.wait(timeout=20)
        written = len(list(parts.glob("chunk-*.npz")))
        assert not out.exists() and 0 < written < spec.n_chunks
        assert main([*argv, "--scheduler", address, "--out", str(out)]) == 1  # refused without --resume
        assert main([*argv, "--scheduler", address, "--out", str(out), "--resume", "--json"]) == 0
    _equal_files(tmp_path / "local.npz", out)
    assert not parts.exists()


def test_an_unreachable_scheduler_is_a_one_line_error(tmp_path, capsys):
    import socket

    import dask

    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    argv = ["sweep", "planar-2r", "--samples", "100", "--out", str(tmp_path / "o.npz")]
    with dask.config.set({"distributed.comm.timeouts.connect": "2s"}):
        assert main([*argv, "--scheduler", f"tcp://127.0.0.1:{port}"]) == 1
    err = capsys.readouterr().err
    assert "cannot reach the Dask scheduler" in err and err.count("\n") == 1


def test_results_come_straight_from_workers_the_client_reaches(robot, tmp_path, monkeypatch):
    """Not relayed by the scheduler (its bytes in and out) where the client can connect to every worker."""
    import socket

    import dask
    from distributed import Client

    from jacserve.analysis import sweep_dask

    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        closed = f"tcp://127.0.0.1:{s.getsockname()[1]}"
    r = robot("ur5")
    spec = make_spec(r, samples=4000, seed=2, chunk=500, measures=("sigma_min", "rank"))
    run_sweep(spec, tmp_path / "local.npz", r)
    chosen = []
    opened = sweep_dask._client

    def recording(scheduler, cluster_):
        client, local = opened(scheduler, cluster_)
        close = client.close
        client.close = lambda *a, **k: (chosen.append(client.direct_to_workers), close(*a, **k))[1]
        return client, local

    monkeypatch.setattr(sweep_dask, "_client", recording)
    with cluster(tmp_path, 1) as (address, _):
        with Client(address, timeout="30s") as client:
            workers = list(client.scheduler_info()["workers"])
            assert sweep_dask._reaches_workers(client, workers)
            assert not sweep_dask._reaches_workers(client, [*workers, closed], timeout=2.0)
            assert not sweep_dask._reaches_workers(client, [])
        run_sweep(spec, tmp_path / "direct.npz", r, scheduler=address)
        with dask.config.set({"distributed.client.direct-to-workers": False}):  # the user's choice stands
            run_sweep(spec, tmp_path / "relayed.npz", r, scheduler=address)
    assert chosen == [True, False]
    _equal_files(tmp_path / "local.npz", tmp_path / "direct.npz")
    _equal_files(tmp_path / "local.npz", tmp_path / "relayed.npz")


def test_a_task_result_packed_and_unpacked_is_each_chunk_bit_for_bit(robot):
    """One array a key on the wire (a few frames, not a few per chunk), the chunks' arrays unchanged.

    Each chunk's values, and its share of the summary as the client would make it from the chunk.
    """
    from distributed.protocol import deserialize, serialize

    from jacserve.analysis import sweep_dask
    from jacserve.analysis.sweep_chunk import compute_chunk
    from jacserve.analysis.sweep_summary import chunk_summary

    r = robot("ur5")
    spec = make_spec(r, samples=4300, seed=5, chunk=1000, measures=("sigma_min", "rank", "det"))
    chunks = (2, 3, 4)  # the last one shorter (300 configurations)
    header, frames = serialize(sweep_dask.compute_task(spec, chunks))
    keys = len(compute_chunk(spec, 0)) - 1  # the arrays of a chunk's result (its index stays home)
    assert len(frames) <= keys + 3 < len(chunks) * keys  # one frame a key, not one a chunk and a key
    for c, got in zip(chunks, sweep_dask.unpack(*deserialize(header, frames)), strict=True):
        whole = compute_chunk(spec, c)
        want = {m: whole[m] for m in spec.measures}  # the values; the rest reduced on the worker:
        want |= {f"summary:{k}": v for k, v in chunk_summary(spec, whole).items()}
        got |= {f"summary:{k}": v for k, v in got.pop("summary").items()}
        del got["crc"]  # test_a_task_sends_zlib_s_crc32_of_each_array_a_chunk_writes
        assert got.keys() == want.keys()
        for k in want:
            assert got[k].dtype == want[k].dtype and got[k].shape == want[k].shape, k
            assert got[k].tobytes() == want[k].tobytes(), k  # bit for bit, NaN and -0.0 included


def test_a_task_sends_zlib_s_crc32_of_each_array_a_chunk_writes(robot):
    """The CRC-32s the output's checksums take from the workers: of each chunk's index, q and measures."""
    from jacserve.analysis import sweep_dask
    from jacserve.analysis.sweep_chunk import compute_chunk

    r = robot("ur5")
    spec = make_spec(r, samples=4300, seed=5, chunk=1000, measures=("sigma_min", "rank", "det"))
    chunks = (2, 3, 4)
    results = sweep_dask.unpack(*sweep_dask.compute_task(spec, chunks))
    for c, got in zip(chunks, results, strict=True):
        index, Q = spec.configurations(c)
        local = compute_chunk(spec, c)
        want = [zlib.crc32(index.astype(np.int64).tobytes()), zlib.crc32(Q.tobytes())]
        want += [zlib.crc32(local[m].tobytes()) for m in spec.measures]
        assert [int(x) for x in got["crc"]] == want


def test_a_result_corrupted_on_its_way_fails_the_output_s_crc32(robot, tmp_path, monkeypatch):
    """The checksums come from the workers: bytes changed after them are caught, not certified."""
    from jacserve.analysis import sweep_dask

    r = robot("ur5")
    spec = make_spec(r, samples=6000, seed=2, chunk=1000, measures=("sigma_min", "rank"))
    unpack = sweep_dask.unpack

    def corrupted(*packed):
        results = unpack(*packed)
        results[0]["sigma_min"] = results[0]["sigma_min"].copy()
        results[0]["sigma_min"][7] += 1.0  # one value of each task, after its worker's CRC-32
        return results

    monkeypatch.setattr(sweep_dask, "unpack", corrupted)
    with cluster(tmp_path, 1) as (address, _):
        run_sweep(spec, tmp_path / "dask.npz", r, scheduler=address)
    with zipfile.ZipFile(tmp_path / "dask.npz") as z:
        assert z.testzip() == "sigma_min.npy"  # the first member whose bytes fail their CRC-32
        bad = [n for n in z.namelist() if n != "sigma_min.npy" and _fails_crc(z, n)]
    assert bad == []
    with pytest.raises(zipfile.BadZipFile, match="CRC"), np.load(tmp_path / "dask.npz") as d:
        d["sigma_min"]


def _fails_crc(z: zipfile.ZipFile, name: str) -> bool:
    try:
        z.read(name)
    except zipfile.BadZipFile:
        return True
    return False
