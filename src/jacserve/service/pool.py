"""The worker pool: a fixed number of isolated worker processes, each replaced when it fails.

Isolated, resource-limited and audited (:mod:`jacserve.service.worker` says what that does and does
not cover): not a sandbox.

Why not ``concurrent.futures.ProcessPoolExecutor``: when one of its workers dies the whole pool
breaks (every request in flight fails), and a task past its time limit cannot be stopped without
killing the pool. Here each worker is one ``multiprocessing`` process with its own pipe; a request
takes an idle worker from a queue, sends its task and waits on the pipe with the time limit:

* answer within the limit: the worker goes back to the queue;
* the pipe closes (the worker crashed: segfault, abort, killed for memory): the request gets
  ``503 worker_crashed`` (with the signal that ended it), the dead process is reaped and a fresh
  worker takes its slot; the restart is counted (``GET /health``);
* no answer within the limit: the worker is killed (SIGKILL) and replaced; ``422
  time_limit_exceeded``;
* no idle worker within ``queue_timeout_s``: ``503 busy`` with ``Retry-After``.

A slot whose replacement cannot start (the process is out of file descriptors, ``EMFILE``; out of
memory; the fork server gone) is never lost: it stays vacant and one refill thread retries with
back-off (0.1 s doubling to 5 s), logging the failure once per streak and then at most every 30 s,
until a worker stands in it again. ``GET /health`` says ``degraded`` while a slot is vacant (and
answers 503 while no worker is alive at all).

Fairness (:mod:`jacserve.service.fairness`): one client (an IPv4 address, or an IPv6 /64) may hold
at most ``workers - 1`` workers at once (one if the pool has one), and a client whose request ran
into the time limit may not take the last idle worker for a while; either answers ``429`` with
``Retry-After``. The last idle worker is kept for work expected to be short: the pool measures the
worker time of each kind of request (:class:`~jacserve.service.fairness.CostBook`), and a task
still running after :data:`~jacserve.service.fairness.SHORT_S` is recorded as long before it ends.

A request that crashes its worker is not retried on another one: the request is the likely cause.
A worker found dead *before* a task was sent (killed from outside while idle) is replaced and the
task sent to the new one. Workers start with the ``forkserver`` method by default: the fork server
imports Pinocchio and the analyses once (``set_forkserver_preload``) and forks a ready worker in a
few milliseconds, so restarts are cheap; ``spawn`` is the portable fallback. Workers are daemonic,
and each exits when its pipe closes, so none outlives the server.
"""

from __future__ import annotations

import json
import logging
import mmap
import multiprocessing
import queue
import signal
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field

from .errors import BusyError, ServiceError, TimeLimitError, WorkerCrashedError
from .fairness import SHORT_S, ClientShares, Cost, CostBook, FairQueue, client_group, current_client
from .settings import Settings
from .worker import BINARY, PRELOAD, read_raw, worker_main

__all__ = ["PoolStartError", "PoolStats", "Reply", "WorkerPool"]

_PRELOAD = list(PRELOAD)
_ENVELOPE_BYTES = 64 * 1024  # the reply's envelope line, on top of the body cap
_MAX_EVENTS_KEPT = 50
#: A task as it goes to a worker: its JSON head, then its binary payload if any (joined as it is sent).
_Parts = tuple[bytes, ...]
_REFILL_FIRST_S, _REFILL_MAX_S, _REFILL_LOG_EVERY_S = 0.1, 5.0, 30.0
_KERNELS_SLOW_S, _KERNELS_TIMEOUT_S = 5.0, 900.0  # a worker's numba kernels: log past, give up past [s]
_START_ADVICE = "on a busy machine raise JACSERVE_WORKER_START_TIMEOUT_S or start fewer --workers"

log = logging.getLogger("jacserve.service")


@dataclass(frozen=True)
class Reply:
    """A worker's answer: HTTP ``status``, error ``code`` (or ``None``), audit ``events``, ``body``.

    ``headers``: the labels a binary answer echoes (``None`` for JSON answers). ``body`` is a
    ``bytearray`` or an ``mmap`` (:func:`~jacserve.service.worker.read_raw`) when it came raw on
    the pipe (a binary answer, or a large JSON one).
    """

    status: int
    code: str | None
    events: tuple[str, ...]
    body: bytes | bytearray | mmap.mmap
    headers: dict | None = None

    def json(self):
        """The body, parsed."""
        return json.loads(self.body if isinstance(self.body, (bytes, bytearray)) else bytes(self.body))


@dataclass
class PoolStats:
    """Counters reported by ``GET /health``."""

    tasks: int = 0
    restarts: int = 0
    crashes: int = 0
    timeouts: int = 0
    last_failure: str | None = None
    #: The workers' audit events (file, process, network use recorded during tasks; nothing is
    #: refused): ``workers.sandbox_events`` of ``GET /health``, a name kept for compatibility.
    sandbox_events: list[str] = field(default_factory=list)


class _StartError(Exception):
    pass


class PoolStartError(RuntimeError):
    """The pool could not start its workers (one line: what failed and what to do)."""


def _exit_description(process) -> str:
    code = process.exitcode
    if code is None:
        return "still running"
    if code < 0:
        try:
            return f"killed by signal {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exited with status {code}"


class _Worker:
    """One worker process and the server's end of its pipe."""

    def __init__(self, ctx, config: Mapping, index: int) -> None:
        self.conn, child = ctx.Pipe(duplex=True)
        try:
            self.process = ctx.Process(
                target=worker_main, args=(child, dict(config)), name=f"jacserve-worker-{index}", daemon=True
            )
            self.process.start()
        except BaseException:  # e.g. EMFILE: give both ends of the pipe back before the caller retries
            self.conn.close()
            child.close()
            raise
        child.close()
        self.ready = False
        self.pid = self.process.pid

    def wait_ready(self, timeout: float, on_slow_kernels=None) -> None:
        """Wait for the ready message: ``timeout`` [s], not counting the kernels' preparation.

        A worker says when it compiles or loads the numba kernels (see :mod:`.worker`); that is
        waited for up to :data:`_KERNELS_TIMEOUT_S`, and ``on_slow_kernels()`` is called once if it
        lasts over :data:`_KERNELS_SLOW_S` (a first start compiling them). The timer then starts.

        Raises:
            _StartError: no ready message in time, or the worker died first.
        """
        if self.ready:
            return
        try:
            message = self._message(timeout, f"worker did not start within {timeout:g} s")
            if message.get("preparing"):
                if not self.conn.poll(_KERNELS_SLOW_S) and on_slow_kernels is not None:
                    on_slow_kernels()
                self._message(
                    _KERNELS_TIMEOUT_S,
                    f"the worker's numba kernels did not compile within {_KERNELS_TIMEOUT_S:g} s; "
                    "set JACSERVE_DISABLE_NUMBA=1 to serve without them",
                )
                message = self._message(timeout, f"worker did not start within {timeout:g} s")
        except (EOFError, OSError, ValueError):
            self.process.join(1.0)
            raise _StartError(f"worker failed to start ({_exit_description(self.process)})") from None
        self.ready = bool(message.get("ready"))
        if not self.ready:  # pragma: no cover - protocol error
            raise _StartError("worker sent no ready message")

    def _message(self, timeout: float, late: str) -> dict:
        """The worker's next start-up message, within ``timeout`` [s] (``late``: the error past it)."""
        if not self.conn.poll(timeout):
            raise _StartError(f"{late}; {_START_ADVICE}")
        return json.loads(self.conn.recv_bytes(4096))

    def stop(self, timeout: float = 2.0) -> None:
        try:
            self.conn.send_bytes(b'{"op": "stop"}')
        except (OSError, ValueError):
            pass
        self.process.join(timeout)
        self.kill()

    def kill(self) -> None:
        try:
            if self.process.is_alive():
                self.process.kill()
            self.process.join(5.0)
        finally:
            self.conn.close()


def _answered(worker: _Worker, timeout: float, costs: CostBook, cost: Cost | None) -> bool:
    """Wait up to ``timeout`` [s] for ``worker``'s answer; past :data:`SHORT_S` record it as long.

    True also when the pipe closed (the worker died) or was closed under us (shutting down).
    """
    t0 = time.monotonic()
    try:
        if cost is not None and timeout > SHORT_S:
            if worker.conn.poll(SHORT_S):
                costs.observe(cost, time.monotonic() - t0)
                return True
            costs.observe(cost, time.monotonic() - t0, running=True)  # long, known now
            timeout -= time.monotonic() - t0
        answered = worker.conn.poll(max(timeout, 0.0))
    except (OSError, ValueError):
        return True
    if cost is not None:
        costs.observe(cost, time.monotonic() - t0)
    return answered


def _say_compiling(said: list) -> None:
    """Log, once per pool start (``said`` remembers), that the workers compile their kernels."""
    if not said:
        said.append(True)
        log.info(
            "worker pool: compiling the numba kernels (the first start on this machine does, "
            "later starts load them from the disk cache); waiting up to %g s",
            _KERNELS_TIMEOUT_S,
        )


class WorkerPool:
    """``settings.workers`` isolated workers; :meth:`run` sends a task to one of them."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.size = settings.workers
        self.config = {
            "memory_mb": settings.worker_memory_mb,
            "max_urdf_bytes": settings.max_urdf_bytes,
            "max_links": settings.max_links,
            "max_depth": settings.max_depth,
            "max_dof": settings.max_dof,
            "robot_cache_size": settings.robot_cache_size,
            "debug_hooks": settings.debug_hooks,
            "max_name_chars": settings.max_name_chars,
            "max_reply_bytes": settings.max_reply_bytes,
        }
        self.stats = PoolStats()
        self._ctx = multiprocessing.get_context(settings.start_method)
        if settings.start_method == "forkserver":
            self._ctx.set_forkserver_preload(_PRELOAD)
        self._idle = FairQueue(reserve=self.size >= 2)  # idle workers, handed out fairly
        self._workers: list[_Worker] = []
        self._lock = threading.Lock()
        self._count = 0
        self._closed = False
        self.vacant = 0  # slots whose worker could not be started yet (see _refill)
        self._refiller: threading.Thread | None = None
        self.shares = ClientShares(self.size, settings.request_timeout_s)
        self.costs = CostBook()  # measured worker time per kind of request

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        """Start every worker and wait until each is ready.

        The workers' numba kernels are compiled or loaded before their start timer runs (one log
        line when that takes a while: a first start compiling them).

        Raises:
            PoolStartError: a worker did not start (e.g. the analyses failed their warm-up); a
                ``RuntimeError``, its message one line.
        """
        workers = [self._new_worker() for _ in range(self.size)]
        said: list = []
        for w in workers:
            try:
                w.wait_ready(self.settings.worker_start_timeout_s, lambda: _say_compiling(said))
            except _StartError as exc:
                self.close()
                raise PoolStartError(f"jacserve service: {exc}") from None
            self._idle.put(w)

    def close(self) -> None:
        """Stop every worker (idempotent): ask each to exit, then kill what is left."""
        with self._lock:
            self._closed = True
            workers, self._workers = self._workers, []
        for w in workers:
            w.stop()

    def alive(self) -> int:
        """How many worker processes are alive."""
        with self._lock:
            return sum(w.process.is_alive() for w in self._workers)

    def pids(self) -> list[int]:
        """Process ids of the current workers."""
        with self._lock:
            return [w.pid for w in self._workers]

    def idle(self) -> int:
        """How many workers wait for a task."""
        return self._idle.qsize()

    def serving(self) -> str:
        """``ok`` (every slot has a live worker), ``degraded`` (some do), or ``down`` (none)."""
        alive = self.alive()
        if alive == 0:
            return "down"
        return "ok" if alive >= self.size and self.vacant == 0 else "degraded"

    def health(self) -> dict:
        """The counters of ``GET /health``."""
        return _counters(self)

    # ------------------------------------------------------------------ tasks
    def run(
        self,
        task: dict,
        timeout: float | None = None,
        heavy: bool = False,
        payload: bytes | None = None,
        cost: Cost | None = None,
    ) -> Reply:
        """Send ``task`` to an idle worker and return its reply.

        Args:
            task: a JSON-ready task (see :mod:`jacserve.service.analyses`).
            timeout: wall-clock limit [s] (default ``settings.request_timeout_s``).
            payload: raw bytes sent after the task (a binary task; see :mod:`jacserve.service.worker`).
            heavy: a heavy task (:func:`jacserve.service.fairness.is_heavy`): it never takes the
                last idle worker of a pool of two or more.
            cost: what the task is (:class:`~jacserve.service.fairness.Cost`): its worker time is
                measured, and whether it is heavy is decided from what its kind has cost so far
                (``heavy`` is then ignored).

        Raises:
            BusyError: no worker free within ``queue_timeout_s``.
            WorkerCrashedError: the worker died while handling the task (it has been replaced).
            TimeLimitError: no answer within the time limit (the worker has been killed and replaced).
            ServiceError: the pool is closed.
        """
        timeout = self.settings.request_timeout_s if timeout is None else timeout
        head = json.dumps(task, allow_nan=False).encode()
        # Joined only as it is sent: a binary body waiting for a worker is held once, not twice.
        data = (head,) if payload is None else (BINARY + head + b"\n", payload)
        if self._closed:
            raise ServiceError("the server is shutting down")
        # The test hooks (/v1/debug) stall workers on purpose: they do not count against a client.
        client = client_group(current_client.get()) if task.get("op") != "debug" else None
        with self.shares.hold(client, self.idle()):
            if cost is None:
                return self._run(data, timeout, client, heavy, None)
            heavy = self.costs.admit(cost)
            try:
                return self._run(data, timeout, client, heavy, cost)
            finally:
                self.costs.release(cost)

    def _run(self, data: _Parts, timeout: float, client: str | None, heavy: bool, cost: Cost | None) -> Reply:
        try:
            worker: _Worker | None = self._idle.get(client, self.settings.queue_timeout_s, heavy)
        except queue.Empty:
            more = f" ({self.vacant} restarting)" if self.vacant else ""
            raise BusyError(
                f"all {self.size} workers are busy{more}; retry shortly", headers={"Retry-After": "1"}
            ) from None
        # This request owns one slot until it puts a worker back: the same one, or a replacement.
        clean = False  # True once the worker's pipe holds no unread reply of this task
        try:
            for _attempt in range(3):
                try:
                    worker.wait_ready(self.settings.worker_start_timeout_s)
                    worker.conn.send_bytes(b"".join(data))
                    break
                except (_StartError, OSError):  # found dead before the task: not the request's fault
                    worker = self._replace(worker, f"worker {worker.pid} found dead", wait=True)
                    if worker is None:
                        clean = True
                        raise BusyError(
                            "no worker could be started just now; retry shortly",
                            headers={"Retry-After": "1"},
                        ) from None
            else:
                clean = True
                raise WorkerCrashedError("no worker could be started; see the server log")
            answered = _answered(worker, timeout, self.costs, cost)
            if not answered:
                reason = f"worker {worker.pid} ran past the {timeout:g} s time limit"
                worker = self._replace(worker, reason, counter="timeouts")
                self.shares.penalise(client)
                clean = True
                raise TimeLimitError(
                    f"the request ran past the {timeout:g} s time limit and its worker was stopped "
                    "(ask for fewer configurations or samples, or use a smaller model)"
                )
            try:
                raw = worker.conn.recv_bytes(self.settings.max_reply_bytes + _ENVELOPE_BYTES)
                head, _, body = raw.partition(b"\n")
                envelope = json.loads(head)
                size = envelope.get("raw_bytes")
                if size is not None:  # a binary or large answer: its body follows, raw
                    if not 0 <= int(size) <= self.settings.max_reply_bytes + _ENVELOPE_BYTES:
                        raise ValueError(f"binary answer of {size} bytes")
                    body = read_raw(worker.conn.fileno(), int(size))
            except (EOFError, OSError, ValueError):
                worker.process.join(2.0)
                how = _exit_description(worker.process)
                worker = self._replace(worker, f"worker {worker.pid} {how}", counter="crashes")
                clean = True
                raise WorkerCrashedError(
                    f"the worker handling this request died ({how}) and has been replaced; "
                    "the request may be what crashed it, so it is not retried"
                ) from None
            clean = True
        finally:
            if worker is not None and not clean:  # interrupted mid-exchange: its pipe state is unknown
                worker = self._replace(worker, "worker abandoned mid-task")
            if worker is not None:
                self._idle.put(worker, client, held=True)
            else:  # the slot is vacant (or the pool closed): the refill thread puts a worker back
                self._idle.release(client)
        events = tuple(envelope.get("events") or ())
        with self._lock:
            self.stats.tasks += 1
            for e in events:
                if e not in self.stats.sandbox_events and len(self.stats.sandbox_events) < _MAX_EVENTS_KEPT:
                    self.stats.sandbox_events.append(e)
        return Reply(int(envelope["status"]), envelope.get("code"), events, body, envelope.get("headers"))

    def _replace(
        self, worker: _Worker, reason: str, counter: str | None = None, wait: bool = False
    ) -> _Worker | None:
        """Kill ``worker`` and have its slot refilled.

        By default the slot becomes vacant and the refill thread starts the new worker, which
        joins the idle workers once it is ready: the request that lost its worker answers at once,
        and no request is handed a worker that is still starting. With ``wait`` (a worker found
        dead before a task was sent: the task is retried) the new worker is started here and
        returned, not yet ready. ``None`` once the pool is closed or when the slot is vacant.
        ``counter`` (``crashes`` or ``timeouts``) is the :class:`PoolStats` field to count it in.
        """
        try:
            worker.kill()
        except OSError:  # pragma: no cover - its pipe is closed regardless
            pass
        with self._lock:
            if counter is not None:
                setattr(self.stats, counter, getattr(self.stats, counter) + 1)
            self.stats.last_failure = reason
            if worker in self._workers:
                self._workers.remove(worker)
            if self._closed:
                return None
            self.stats.restarts += 1
        if not wait:
            self._vacate(None)
            return None
        try:
            return self._new_worker()
        except Exception as exc:  # EMFILE, ENOMEM, the fork server gone: keep the slot, refill later
            self._vacate(exc)
            return None

    def _vacate(self, exc: BaseException | None) -> None:
        with self._lock:
            self.vacant += 1
            if exc is not None:
                self.stats.last_failure = f"a worker could not be started: {type(exc).__name__}: {exc}"[:300]
            if self._refiller is None or not self._refiller.is_alive():
                self._refiller = threading.Thread(target=self._refill, name="jacserve-refill", daemon=True)
                self._refiller.start()

    def _refill(self) -> None:
        """Start workers for the vacant slots, backing off while starting fails; log once per streak."""
        delay, failures, logged = _REFILL_FIRST_S, 0, -_REFILL_LOG_EVERY_S
        while True:
            with self._lock:
                if self._closed or self.vacant == 0:
                    self._refiller = None
                    return
            worker = None
            try:
                worker = self._new_worker()
                worker.wait_ready(self.settings.worker_start_timeout_s)
            except Exception as exc:
                failures += 1
                now = time.monotonic()
                if now - logged >= _REFILL_LOG_EVERY_S:
                    log.warning(
                        "worker pool: %d slot(s) vacant, a worker could not be started (%s: %s); "
                        "retrying with back-off (%d failures so far)",
                        self.vacant,
                        type(exc).__name__,
                        exc,
                        failures,
                    )
                    logged = now
                if worker is not None:  # started but died before it was ready: try again, a restart
                    self._discard(worker)
                    with self._lock:
                        self.stats.restarts += 1
                time.sleep(delay)
                delay = min(delay * 2.0, _REFILL_MAX_S)
                continue
            with self._lock:
                self.vacant -= 1
            if failures:
                log.warning("worker pool: a vacant slot is filled again after %d failed starts", failures)
            failures, delay = 0, _REFILL_FIRST_S
            self._idle.put(worker)

    def _discard(self, worker: _Worker) -> None:
        try:
            worker.kill()
        except OSError:  # pragma: no cover
            pass
        with self._lock:
            if worker in self._workers:
                self._workers.remove(worker)

    def _new_worker(self) -> _Worker:
        with self._lock:
            if self._closed:  # the refill thread must not start a worker that nobody would stop
                raise ServiceError("the pool is closed")
            self._count += 1
            worker = _Worker(self._ctx, self.config, self._count)
            self._workers.append(worker)
            return worker


def _counters(pool: WorkerPool) -> dict:
    """The pool's counters, as ``GET /health`` shows them."""
    s = pool.stats
    return {
        "size": pool.size,
        "vacant": pool.vacant,
        "pids": pool.pids(),
        "alive": pool.alive(),
        "idle": pool.idle(),
        "tasks": s.tasks,
        "restarts": s.restarts,
        "crashes": s.crashes,
        "timeouts": s.timeouts,
        "last_failure": s.last_failure,
        "sandbox_events": list(s.sandbox_events),
    }
