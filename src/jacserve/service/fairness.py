"""Per-client shares of the worker pool: clients that run into the time limit cannot hold every worker.

Workers are few (``--workers``, 2 by default) and a request may hold one for up to the time limit,
so two clients looping slow requests would otherwise make every other request wait for them. The
pool asks :class:`ClientShares` before it hands out a worker. A client whose request ran into the
time limit is *penalised* for :data:`PENALTY_FACTOR` time limits; while penalised it

* may hold at most ``max(1, workers - 1)`` workers at once, and
* may not take the last idle worker,

so with two workers or more one is left for everybody else. Clients whose requests finish in time
are never refused here (their concurrency is capped per connection layer, see
:mod:`jacserve.service.protocol`). The first slow request of a client is not known to be slow until
it runs into the limit: that one still holds its worker up to the time limit.

A refusal is ``429 too_many_requests`` with ``Retry-After``. The client is the TCP peer's
address, set for each request by :class:`jacserve.service.middleware.AccessLogMiddleware` in the
:data:`current_client` context variable (FastAPI runs the handlers in threads that inherit it).
Requests without a client (in-process calls, tests) are not counted.

A client is an address *group* (:func:`client_group`): an IPv4 address by itself, an IPv6 address by
its /64 network (one user is routinely given a whole /64, millions of addresses), so that changing
address inside one's own network neither sheds a penalty nor wins a fresh share. A group never
seen before counts as *just served* in the round robin (:class:`FairQueue`): a new address waits
behind the clients that have been waiting longest, not before them.

Which tasks may take the last free worker (:class:`CostBook`): only those expected to be short.
The expectation comes from what the pool has measured: each kind of request (the analysis, the
model, the options that are not per configuration and the batch's size class) has its worker
time per configuration recorded, and a request expected to run past :data:`SHORT_S` is *heavy*.
A kind never measured yet is judged by its declared work (configurations × ``n ** cost_exponent``, see
:func:`jacserve.usecases.declarations.Analysis`) against :data:`UNMEASURED_WORK`, and by what
its analysis has cost per unit of work on other models; and only one request of unmeasured cost
may hold a worker it took as light at a time. A task still running after :data:`SHORT_S` is
recorded as long at once, before it ends, so that the requests of the same kind that come from
then on are heavy already (those already queued keep the judgement they were admitted with).
"""

from __future__ import annotations

import contextlib
import hashlib
import ipaddress
import json
import math
import queue
import threading
import time
from collections import Counter
from contextvars import ContextVar
from dataclasses import dataclass

from .errors import ServiceError

__all__ = [
    "HEAVY_WORK",
    "PENALTY_FACTOR",
    "SHORT_S",
    "UNMEASURED_WORK",
    "ClientShares",
    "Cost",
    "CostBook",
    "FairQueue",
    "TooManyTasksError",
    "client_group",
    "current_client",
    "is_heavy",
]

#: The address of the client whose request is being handled (``None`` outside a request).
current_client: ContextVar[str | None] = ContextVar("jacserve_client", default=None)

#: A client that ran into the time limit is penalised for this many time limits.
PENALTY_FACTOR = 2.0
#: A task is heavy past this much work: configurations × joint variables (× 10 for ``check``,
#: which runs finite differences and the native path per sample). A 256-configuration batch on a
#: 6-joint arm (1536) is light; the same batch on a 100-joint chain (25600) is heavy.
HEAVY_WORK = 2000
#: A task expected to hold its worker longer than this [s] is heavy (it may not take the last
#: free worker); a valid client beside slow ones then waits at most about this long for a worker.
SHORT_S = 0.25
#: A kind of request not measured yet may take the last free worker only up to this declared work
#: (configurations × n^cost_exponent: 5 configurations of a 100-joint chain for a linear analysis,
#: one of a 7-joint arm for a cubic one): unknown cost is not known to be short.
UNMEASURED_WORK = 500
_KINDS_KEPT = 4096  # measured kinds remembered (the least recently seen forgotten first)


def is_heavy(configurations: int, dof: int, check: bool = False) -> bool:
    """Whether a task of ``configurations`` on a ``dof``-joint model counts as heavy."""
    return configurations * max(1, dof) * (10 if check else 1) > HEAVY_WORK


def client_group(address: str | None) -> str | None:
    """The client an address counts as: an IPv4 address itself, an IPv6 address its /64 network.

    An IPv4-mapped IPv6 address (``::ffff:192.0.2.1``) is its IPv4 address; anything that is not an
    IP address (a Unix socket peer, a test client's name) is kept as it is.
    """
    if address is None:
        return None
    try:
        ip = ipaddress.ip_address(address.split("%", 1)[0])  # an IPv6 zone (fe80::1%eth0) dropped
    except ValueError:
        return address
    if isinstance(ip, ipaddress.IPv6Address):
        if ip.ipv4_mapped is not None:
            return str(ip.ipv4_mapped)
        return str(ipaddress.IPv6Network((ip, 64), strict=False))
    return str(ip)


@dataclass(frozen=True)
class Cost:
    """What a task is, for :class:`CostBook`: its kind, its size and its declared work.

    Attributes:
        analysis: the analysis (what its cost per unit of work is learnt under).
        kind: the exact kind: a digest of the analysis, the model, the options that are not
            per configuration and the batch's size class (1, 2–4, 5–16, 17–64, …: a task's fixed
            overhead weighs on one configuration as it does not on 256), what its time per
            configuration is measured under; a fixed 32 characters, however long the options.
        configurations: configurations (or samples) in the request.
        work: the declared work, configurations × n^cost_exponent (× 10 for ``check``).
    """

    analysis: str
    kind: str
    configurations: int
    work: float

    @classmethod
    def of(cls, analysis: str, model_id: str, options: dict, configurations: int, work: float) -> Cost:
        """The cost of ``analysis`` on model ``model_id`` with ``options`` (the non-batched params)."""
        configurations = max(1, int(configurations))
        size_class = ((configurations - 1).bit_length() + 1) // 2  # ceil(log4): 1, 2-4, 5-16, ...
        text = json.dumps([analysis, model_id, options, size_class], sort_keys=True, default=str)
        kind = hashlib.blake2b(text.encode(), digest_size=16).hexdigest()
        return cls(analysis, kind, configurations, float(work))


class CostBook:
    """Measured worker time per kind of request, and which requests may take the last free worker.

    Thread-safe. :meth:`admit` says whether a task is heavy (and, for a task of unmeasured cost
    admitted as light, makes it the one such task in flight); :meth:`observe` records a worker
    time (a lower bound while the task still runs); :meth:`release` ends an admitted task.
    At most ``_KINDS_KEPT`` kinds are remembered, the least recently observed forgotten first, so
    that a client inventing new kinds (new options, new models) cannot push out the ones in use.

    A kind's cost can still depend on the configurations (the singularity report's second-order
    test runs only at a singular ``q``): a request of a kind measured short may then hold the
    last worker longer than expected, once; past :data:`SHORT_S` its kind is recorded long, and
    the requests of that kind admitted from then on are heavy.

    Args:
        short_s: a task expected to run longer than this [s] is heavy.
    """

    def __init__(self, short_s: float = SHORT_S) -> None:
        self.short_s = short_s
        self._per_config: dict[str, float] = {}  # kind -> worker seconds per configuration (ended tasks)
        self._floor: dict[str, float] = {}  # kind -> at least this, from a task of it still running
        self._per_work: dict[str, float] = {}  # analysis -> worker seconds per unit of declared work
        self._probe: Cost | None = None  # the task of unmeasured cost holding a worker as light
        self._lock = threading.Lock()

    def expected_s(self, cost: Cost) -> float | None:
        """The worker time expected for ``cost`` [s] from its kind's measurements, or ``None``."""
        with self._lock:
            known = [
                r for r in (self._per_config.get(cost.kind), self._floor.get(cost.kind)) if r is not None
            ]
        return max(known) * cost.configurations if known else None

    def admit(self, cost: Cost) -> bool:
        """Whether ``cost`` is heavy; a light task of unmeasured cost becomes the probe until released.

        A kind whose only measurement is a task still running is not measured yet: its declared work
        still counts (a smaller batch of a kind found long is not let through by that task's
        lower bound).
        """
        with self._lock:
            rate, floor = self._per_config.get(cost.kind), self._floor.get(cost.kind, 0.0)
            if rate is not None:
                return max(rate, floor) * cost.configurations > self.short_s
            per_work = self._per_work.get(cost.analysis, 0.0)
            if floor * cost.configurations > self.short_s or cost.work > UNMEASURED_WORK:
                return True
            if per_work * cost.work > self.short_s:
                return True
            if self._probe is not None:  # one task of unknown cost at a time may take the last worker
                return True
            self._probe = cost
            return False

    def observe(self, cost: Cost, seconds: float, running: bool = False) -> None:
        """``cost``'s task has held its worker ``seconds`` [s]: in all, or so far (``running``).

        A task that ended sets its kind's estimate, which rises at once and falls by a quarter of
        the difference per task, so a kind that was slow once stays suspect for a while. A task
        still running gives a lower bound, which only ever raises what is expected of its kind.
        """
        per_config = seconds / cost.configurations
        with self._lock:
            if running:
                _keep(self._floor, cost.kind, max(self._floor.get(cost.kind, 0.0), per_config))
            else:
                self._floor.pop(cost.kind, None)
                _keep(self._per_config, cost.kind, _rise(self._per_config.get(cost.kind), per_config))
            if seconds > self.short_s:  # long enough that the per-task overhead does not matter
                per_work, old = seconds / max(cost.work, 1.0), self._per_work.get(cost.analysis)
                new = max(old or 0.0, per_work) if running else _rise(old, per_work)
                self._per_work[cost.analysis] = new

    def release(self, cost: Cost) -> None:
        """``cost``'s task no longer holds a worker."""
        with self._lock:
            if self._probe is cost:
                self._probe = None


def _keep(table: dict[str, float], kind: str, value: float) -> None:
    """Set ``table[kind]`` as the most recently seen; past ``_KINDS_KEPT`` forget the least recent."""
    table.pop(kind, None)
    if len(table) >= _KINDS_KEPT:
        table.pop(next(iter(table)))
    table[kind] = value


def _rise(old: float | None, new: float) -> float:
    """An estimate that takes a higher value at once and a lower one a quarter at a time."""
    return new if old is None or new >= old else old + 0.25 * (new - old)


class TooManyTasksError(ServiceError):
    """The client already holds its share of the workers."""

    code = "too_many_requests"
    status = 429


class ClientShares:
    """Who holds how many workers, and who is penalised (thread-safe).

    Args:
        workers: the pool size.
        time_limit_s: the request time limit [s] (the penalty is :data:`PENALTY_FACTOR` times it).
    """

    def __init__(self, workers: int, time_limit_s: float) -> None:
        self.max_held = max(1, workers - 1)
        self.penalty_s = PENALTY_FACTOR * time_limit_s
        self.held: Counter[str] = Counter()
        self.penalised_until: dict[str, float] = {}
        self._lock = threading.Lock()

    @contextlib.contextmanager
    def hold(self, client: str | None, idle: int):
        """Count one worker task of ``client`` while the block runs; raise if it is over its share.

        Args:
            client: the client address (``None``: not counted).
            idle: workers idle now.

        Raises:
            TooManyTasksError: the client is penalised and holds ``max_held`` workers already, or
                only one worker is idle.
        """
        if client is None:
            yield
            return
        with self._lock:
            now = time.monotonic()
            until = self.penalised_until.get(client, 0.0)
            if until <= now:
                self.penalised_until.pop(client, None)
            if until > now and self.held[client] >= self.max_held:
                raise TooManyTasksError(
                    f"this client already has {self.held[client]} analyses running (at most "
                    f"{self.max_held} at once); retry when one is answered",
                    headers={"Retry-After": "1"},
                )
            if until > now and idle <= 1:
                wait = math.ceil(until - now)
                raise TooManyTasksError(
                    "this client's last request ran into the time limit; until the penalty ends "
                    f"(in {wait} s) it may not take the last free worker",
                    headers={"Retry-After": str(wait)},
                )
            self.held[client] += 1
        try:
            yield
        finally:
            with self._lock:
                self.held[client] -= 1
                if self.held[client] <= 0:
                    del self.held[client]

    def penalise(self, client: str | None) -> None:
        """``client``'s request ran into the time limit."""
        if client is not None:
            with self._lock:
                now = time.monotonic()
                if len(self.penalised_until) > 10_000:  # many addresses: forget the expired ones
                    self.penalised_until = {c: t for c, t in self.penalised_until.items() if t > now}
                self.penalised_until[client] = now + self.penalty_s


class FairQueue:
    """The idle workers, handed out fairly: the waiting client that holds the fewest goes first.

    **Heavy** tasks (see :func:`is_heavy`: many configurations times joints) never take the last
    idle worker of a pool of two or more: it is kept for light requests, so a few clients asking
    for big batches or long checks — however many addresses they use — leave one worker to
    everyone else.

    A plain FIFO queue serves requests in arrival order, so two clients that queue twenty slow
    requests each make a third client wait for all forty. Here each waiting request holds a
    ticket; when a worker is free it goes to the ticket whose client holds the fewest workers
    now, then whose client was served longest ago (round robin), then the oldest ticket. A client
    with nothing running is served next, whatever others have queued. A client never seen before
    counts as served just now: a new address goes behind the clients already waiting, so that a
    new address per request buys no place in the queue.
    """

    def __init__(self, reserve: bool = True) -> None:
        self._reserve = reserve  # keep the last idle worker for light tasks
        self._idle: list = []
        self._waiting: list[tuple[int, str | None, bool]] = []
        self._holding: Counter[str | None] = Counter()
        self._served: dict[str | None, float] = {}  # client -> when it was last served (a serve count)
        self._serves = 0
        self._seq = 0
        self._cond = threading.Condition()

    def qsize(self) -> int:
        """Idle workers now."""
        return len(self._idle)

    def _first(self) -> tuple[int, str | None, bool] | None:
        """The ticket served next, among those that may take a worker now."""
        heavy_ok = not self._reserve or len(self._idle) >= 2
        eligible = [t for t in self._waiting if heavy_ok or not t[2]]
        if not self._idle or not eligible:
            return None
        return min(eligible, key=lambda t: (self._holding[t[1]], self._served.get(t[1], 0), t[0]))

    def get(self, client: str | None, timeout: float, heavy: bool = False):
        """An idle worker for ``client``, waiting up to ``timeout`` [s].

        Args:
            client: the client address (``None``: unknown).
            timeout: longest wait [s].
            heavy: the task is heavy (it may not take the last idle worker).

        Raises:
            queue.Empty: none became free in time.
        """
        deadline = time.monotonic() + timeout
        with self._cond:
            self._seq += 1
            ticket = (self._seq, client, heavy)
            if client not in self._served:  # never seen: as if served just now, behind those waiting
                self._served[client] = self._serves + 0.5
            self._waiting.append(ticket)
            try:
                while self._first() != ticket:
                    left = deadline - time.monotonic()
                    if left <= 0:
                        raise queue.Empty
                    self._cond.wait(left)
                self._holding[client] += 1
                if len(self._served) > 10_000:  # many addresses: keep those waiting or holding
                    keep = {waiting[1] for waiting in self._waiting} | set(self._holding)
                    self._served = {c: t for c, t in self._served.items() if c in keep}
                self._serves += 1
                self._served[client] = self._serves
                return self._idle.pop(0)
            finally:
                self._waiting.remove(ticket)
                self._cond.notify_all()

    def put(self, worker, client: str | None = None, held: bool = False) -> None:
        """Give a worker back (``held``: by ``client``, who got it from :meth:`get`)."""
        with self._cond:
            if held:
                self._release(client)
            self._idle.append(worker)
            self._cond.notify_all()

    def release(self, client: str | None) -> None:
        """``client`` no longer holds the worker it got (the worker was lost: its slot is vacant)."""
        with self._cond:
            self._release(client)

    def _release(self, client: str | None) -> None:
        self._holding[client] -= 1
        if self._holding[client] <= 0:
            del self._holding[client]
