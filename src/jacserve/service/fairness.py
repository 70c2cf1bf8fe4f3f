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
import threading
import time
from collections import Counter
from contextvars import ContextVar

from .errors import ServiceError

__all__ = ["PENALTY_FACTOR", "ClientShares", "TooManyTasksError", "current_client"]

#: The address of the client whose request is being handled (``None`` outside a request).
current_client: ContextVar[str | None] = ContextVar("jacserve_client", default=None)

#: A client that ran into the time limit is penalised for this many time limits.
PENALTY_FACTOR = 2.0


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
