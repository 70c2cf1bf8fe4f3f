"""A sweep's chunks as Dask tasks: on a running scheduler (``tcp://HOST:PORT``) or a LocalCluster.

Each task computes a run of consecutive chunks of the sweep (the same chunks, so the same numbers
bit for bit as a local run): about :data:`TASK_CONFIGURATIONS` configurations, so that a task's
cost (scheduling, sending its result back) stays small beside its work, but at least
:data:`TASKS_PER_THREAD` tasks per worker thread, so that the load stays balanced to the end. Each
Dask thread runs one task's kernels on one thread: the cluster's parallelism is its threads. A few
tasks per thread are in flight at once (the next one waits on the worker while the current runs),
and the client writes each result as it comes (:class:`jacserve.analysis.sweep_store.SweepStore`),
so its memory stays bounded by the tasks in flight.

The client takes each result straight from its worker where it can connect to every worker (checked
once, when the sweep starts; Dask's ``distributed.client.direct-to-workers``, where set, decides
instead), else through the scheduler: relayed, a result costs the scheduler its bytes in and out.

A worker that dies takes its tasks with it; the scheduler runs them again elsewhere (the results
are the same wherever they run). A client that dies leaves ``OUT.parts`` with every chunk it wrote;
``--resume`` computes the rest.

Workers build the sweep's model once per process from the canonical URDF text in the spec (they
need jacserve, ``pip install 'jacserve[dask]'``, but not the model's files).
"""

from __future__ import annotations

import os
import zlib

import numpy as np

from ..core.errors import InputError
from .sweep_store import written

__all__ = [
    "TASKS_PER_THREAD",
    "TASK_CONFIGURATIONS",
    "chunk_groups",
    "compute_chunks",
    "compute_task",
    "run_dask",
    "unpack",
]

TASK_CONFIGURATIONS = 250_000  # configurations a task computes at most (about 0.25 s on one thread)
TASKS_PER_THREAD = 4  # tasks per worker thread at least (balance), where the sweep is long enough
_IN_FLIGHT = 2  # tasks submitted per worker thread ahead of the results
_PROBE_S = 2.0  # seconds a worker has to accept a connection from the client (direct results)


def chunk_groups(todo: list[int], chunk: int, threads: int) -> list[tuple[int, ...]]:
    """``todo`` cut into tasks of consecutive chunks (see the module docstring), in order."""
    balanced = -(-len(todo) // (TASKS_PER_THREAD * threads))
    per_task = max(1, min(TASK_CONFIGURATIONS // max(1, chunk), balanced))
    groups, run = [], []
    for c in todo:
        if run and (c != run[-1] + 1 or len(run) == per_task):
            groups.append(tuple(run))
            run = []
        run.append(c)
    if run:
        groups.append(tuple(run))
    return groups


def compute_chunks(spec, chunks: tuple[int, ...]) -> tuple[list[dict], np.ndarray]:
    """The task: :func:`jacserve.analysis.sweep.compute_chunk` of each chunk, kernels on one thread.

    Returns the results, each without its ``index`` (the client knows it: ``c * chunk, …``) and
    with its share of the summary in place of the sample and the closest configurations it is made
    of (``summary:KEY`` for each key of :func:`jacserve.analysis.sweep_summary.chunk_summary`, its
    ``sample`` flat): reduced here, the client does not read a chunk's measures for their
    extremes. And ``crcs[i, j]``: the CRC-32 of the bytes chunk ``i`` writes into the output's array
    ``written(spec)[j]`` (its configurations ``q`` included, which the client regenerates rather
    than receives): the client writes them into the ``.npz``'s checksums as they are, so the bytes
    are checked from where they were computed to the file, and the client does not read them for it.
    """
    from ..kinematics import fast
    from .sweep_chunk import compute_with_q
    from .sweep_summary import chunk_summary

    names = written(spec)  # index, q, the measures
    with fast.limited_threads(1):
        results = [compute_with_q(spec, c) for c in chunks]
    crcs = np.zeros((len(chunks), len(names)), dtype=np.int64)
    for i, (r, Q) in enumerate(results):
        for j, name in enumerate(names):
            crcs[i, j] = zlib.crc32(np.ascontiguousarray(Q if name == "q" else r[name]))
        del r["index"]
        part = chunk_summary(spec, r)
        for key in [k for k in r if k.startswith(("sample:", "smallest:"))]:
            del r[key]
        part["sample"] = part["sample"].reshape(-1)
        r.update({f"summary:{k}": v for k, v in part.items()})
    return [r for r, _ in results], crcs


def compute_task(
    spec, chunks: tuple[int, ...]
) -> tuple[list[str], np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """The task as sent: :func:`compute_chunks`, each array concatenated over the chunks.

    Returns ``(keys, sizes, packed, crcs)``: ``packed[k]`` the chunks' ``k`` one after the other,
    ``sizes[i, j]`` the length of chunk ``i``'s ``keys[j]``, ``crcs`` :func:`compute_chunks`'.
    One array a key, not one a chunk and a key: a result of 25 chunks goes as 24 frames instead of
    527, which cost the worker 9 ms to serialize and the client 4 ms to take apart
    (:func:`unpack` gives back the chunks' arrays as views, the same values bit for bit).
    """
    results, crcs = compute_chunks(spec, chunks)
    keys = list(results[0])
    sizes = np.array([[len(r[k]) for k in keys] for r in results], dtype=np.int64).reshape(-1, len(keys))
    return keys, sizes, {k: np.concatenate([r[k] for r in results]) for k in keys}, crcs


def unpack(
    keys: list[str], sizes: np.ndarray, packed: dict[str, np.ndarray], crcs: np.ndarray | None = None
) -> list[dict]:
    """The per-chunk results of :func:`compute_task`'s packed ones (views into them).

    With ``crcs``, each chunk's result also holds ``"crc"``: its row of ``crcs``, the CRC-32s of
    what it writes (:func:`jacserve.analysis.sweep_store.written`'s arrays, in that order). A
    chunk's ``summary:KEY`` arrays become ``"summary"``: its
    :func:`jacserve.analysis.sweep_summary.chunk_summary`, as the store takes it.
    """
    ends = np.cumsum(sizes, axis=0)
    out = [
        {k: packed[k][ends[i, j] - sizes[i, j] : ends[i, j]] for j, k in enumerate(keys)}
        for i in range(len(sizes))
    ]
    for r in out:
        part = {k.removeprefix("summary:"): r.pop(k) for k in [k for k in r if k.startswith("summary:")]}
        if part:
            part["sample"] = part["sample"].reshape(len(part["lo"]), -1)
            r["summary"] = part
    if crcs is not None:
        for r, row in zip(out, crcs, strict=True):
            r["crc"] = row
    return out


def _client(scheduler: str | None, cluster: str | None):
    """A Dask client on ``scheduler``, or on a new LocalCluster (returned too, to close it)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise InputError("distributed sweeps need Dask: pip install 'jacserve[dask]'") from None
    if scheduler:
        try:
            return Client(scheduler), None  # within Dask's distributed.comm.timeouts.connect
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(
                f"cannot reach the Dask scheduler at {scheduler} ({type(exc).__name__}); "
                "start one (dask scheduler) or give tcp://HOST:PORT of a running one"
            ) from None
    _, _, workers = cluster.partition(":")
    try:
        n_workers = int(workers) if workers else (os.cpu_count() or 2)
    except ValueError:
        raise InputError(f"--cluster local:WORKERS takes a number of workers, got {workers!r}") from None
    if n_workers < 1:
        raise InputError("--cluster local:WORKERS needs at least 1 worker")
    # One thread per worker process; keep the kernels in each worker to one thread too.
    env = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    local = LocalCluster(
        n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=None, env=env
    )
    return Client(local), local


def _reaches_workers(client, addresses: list[str], timeout: float = _PROBE_S) -> bool:
    """Whether this process connects to every worker at ``addresses`` (within ``timeout`` seconds each)."""
    from distributed.comm import connect

    async def probe() -> None:
        for address in addresses:
            comm = await connect(address, timeout=timeout, **client.connection_args)
            await comm.close()

    try:
        client.sync(probe)
    except Exception:  # unreachable (OSError, TimeoutError, a refused handshake): go through the scheduler
        return False
    return bool(addresses)


def run_dask(spec, store, progress, scheduler: str | None, cluster: str | None) -> None:
    """Compute ``store.todo`` as Dask tasks; hand each chunk to ``store`` as its task's result comes."""
    from distributed import as_completed

    client, local = _client(scheduler, cluster)
    try:
        info = client.scheduler_info()
        if client.direct_to_workers is None:  # Dask's distributed.client.direct-to-workers left unset
            # Results straight from the workers: relayed by the scheduler, each result costs the
            # scheduler its bytes twice (in, out) and a hop; that is Dask's default for a client
            # that cannot reach the workers, kept where this one cannot.
            client.direct_to_workers = local is not None or _reaches_workers(client, list(info["workers"]))
        threads = sum(w.get("nthreads", 1) for w in info.get("workers", {}).values()) or 1
        pending = list(reversed(chunk_groups(store.todo, spec.chunk, threads)))
        # The spec goes by value in every task (a few kB pickled), not scattered: scattered data
        # cannot be recomputed, and Dask's active memory manager drops a broadcast's extra
        # replicas within seconds, so a killed worker that held the last one cancelled every task.
        running = as_completed()
        done = spec.n_chunks - len(store.todo)
        prefix = f"jacserve-chunks-{spec.key()[:12]}"

        def submit() -> None:
            group = pending.pop()
            fut = client.submit(compute_task, spec, group, key=f"{prefix}-{group[0]}-{group[-1]}")
            running.add(fut)

        for _ in range(min(_IN_FLIGHT * threads, len(pending))):
            submit()
        for fut in running:
            results = unpack(*fut.result())
            first, last = (int(x) for x in fut.key.rsplit("-", 2)[1:])
            fut.release()
            if pending:
                submit()  # before writing: the workers keep busy while the client writes
            for c, result in zip(range(first, last + 1), results):
                start = c * spec.chunk
                result["index"] = np.arange(start, min(start + spec.chunk, spec.total))
                store.add(c, result)  # its configurations regenerated there: cheaper than sent
                done += 1
                progress(done, spec.n_chunks)
    finally:
        client.close()
        if local is not None:
            local.close()
