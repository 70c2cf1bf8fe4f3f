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
"""

from __future__ import annotations

import contextlib
import math
import queue
import threading
import time
from collections import Counter
from contextvars import ContextVar

from .errors import ServiceError

__all__ = [
    "HEAVY_WORK",
    "PENALTY_FACTOR",
    "ClientShares",
    "FairQueue",
    "TooManyTasksError",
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


def is_heavy(configurations: int, dof: int, check: bool = False) -> bool:
    """Whether a task of ``configurations`` on a ``dof``-joint model counts as heavy."""
    return configurations * max(1, dof) * (10 if check else 1) > HEAVY_WORK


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
    with nothing running is served next, whatever others have queued.
    """

    def __init__(self, reserve: bool = True) -> None:
        self._reserve = reserve  # keep the last idle worker for light tasks
        self._idle: list = []
        self._waiting: list[tuple[int, str | None, bool]] = []
        self._holding: Counter[str | None] = Counter()
        self._served: dict[str | None, int] = {}  # client -> when it was last served (a serve count)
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
            self._waiting.append(ticket)
            try:
                while self._first() != ticket:
                    left = deadline - time.monotonic()
                    if left <= 0:
                        raise queue.Empty
                    self._cond.wait(left)
                self._holding[client] += 1
                if len(self._served) > 10_000:  # many addresses: keep those waiting or holding
                    keep = {c for _, c in self._waiting} | set(self._holding)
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
