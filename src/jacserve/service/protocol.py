"""The HTTP/1.1 connection layer: uvicorn's h11 protocol with the limits a public server needs.

uvicorn alone times out nothing before a request's headers are complete, counts idle connections
against its one concurrency limit, and answers its own errors in plain text. :class:`GuardedH11Protocol`
subclasses its h11 protocol (one instance per connection) and adds, per :class:`ConnectionGuard`
(one per server, shared by every connection):

* **header timeout**: a request's headers must be complete within ``header_timeout_s`` of the
  connection opening or of the previous answer; bytes trickling in do not extend it (slowloris);
* **body timeout**: its body within ``body_timeout_s`` of the headers;
* **write timeout**: a client that leaves an answer unread for ``write_timeout_s`` is dropped;
* **body memory**: every body the server holds for its clients counts against
  ``max_buffered_reply_bytes``: an answer from the moment it starts (its whole ``Content-Length``:
  the body waits in the app, a streaming generator or the transport until it is sent), a request
  body as its bytes arrive (it is held until the answer is done), each until the app is done with
  the request; plus whatever waits in a send buffer. An answer or a request body that does not fit
  first drops the clients that have stalled longest without reading; if it still does not fit it is
  replaced by (or cut with) ``503 busy`` with ``Retry-After`` (bodies up to
  :data:`SMALL_REPLY_BYTES` always go through: a request cap's worth of them is small). So clients
  that never read, or that send many large bodies, cannot grow the server's memory past the
  budget, however many requests they make;
* **clients**: an IPv4 address is one client, an IPv6 address counts as its /64 network
  (:func:`jacserve.service.fairness.client_group`, as in the worker pool's fairness): one user
  holds millions of IPv6 addresses, not millions of per-client caps;
* **connection caps**: ``max_connections_per_client`` per client and ``max_connections``
  in all (lowered to fit ``RLIMIT_NOFILE``, with room left for the worker pool and the connections
  accepted but not yet admitted or closed, :data:`ACCEPTS_IN_FLIGHT`). A new connection
  over a client's cap first **evicts** that client's oldest connection that has no request in
  progress (idle keep-alive, headers still arriving, lingering after an error, or an answer
  waiting unread); over the global cap it makes room at the expense of the client holding the
  most connections: its oldest such connection, else its oldest request whose body is still
  arriving (503 ``body_evicted``), else its connection stalled longest on an answer it does not
  read; then the next client's. Only when no client has any of these is the new one refused (503).
  So sockets a few clients hold open — idle, sending slowly or not reading — cannot lock everyone
  else out, even when the descriptor limit puts the connection cap below the request cap, and a
  fresh connection of a client with few (it has no request yet) is not the one closed;
* **request caps**: ``max_requests`` in progress in all (503) and ``max_requests_per_client``
  per address (429), both with ``Retry-After``; at the global cap the oldest request whose body is
  still arriving is cut (503 ``body_evicted``), else the connection stalled longest on an answer it
  does not read is dropped, to make room: slow bodies or unread answers from many addresses
  cannot hold the cap for ``body_timeout_s`` or ``write_timeout_s``;
* **pipelines**: an answer written while the client is not reading (its send buffer is full) ends
  the request: it holds no request slot, and the client's next pipelined request starts only once
  it has taken that answer. So a pipeline nobody reads costs one answer, not one per request;
* **head size**: request line and headers over :data:`MAX_HEADER_BYTES` are refused 431;
* **framing**: a request with both ``Content-Length`` and ``Transfer-Encoding`` (the request
  smuggling ambiguity, RFC 9112 §6.1) is refused 400;
* every answer this layer gives itself — 400, 408, 429, 431, 503 — is the service's JSON error
  ``{"error": {"code", "message"}}``, never plain text;
* **lingering close**: a connection closed while its client may still be sending (an error answer
  before the body or head was read: 413, 431, 408, a refusal) is half-closed after the answer and
  what the client still sends is read and discarded, up to ``linger_bytes`` or ``linger_s``, before
  it closes (RFC 9112 §9.6): closing with unread data would send a reset, and the client would lose
  the JSON answer it was sent.

Only the connection layer sees connections, so these limits live here; the ASGI app never knows
them. The client address is the TCP peer: behind a reverse proxy every request comes from the
proxy's address, so the per-client caps are the proxy's job there (README, "behind a reverse proxy").
"""

from __future__ import annotations

import json
import logging
import resource
import time
from collections import Counter, OrderedDict

import h11
from uvicorn.protocols.http.h11_impl import H11Protocol

from .fairness import client_group

__all__ = [
    "ACCEPTS_IN_FLIGHT",
    "BACKLOG",
    "SMALL_REPLY_BYTES",
    "ConnectionGuard",
    "GuardedH11Protocol",
    "QuietUvicornFilter",
    "error_bytes",
    "fd_budget",
    "loop_exception_handler",
    "protocol_class",
]

log = logging.getLogger("jacserve.service")

#: File descriptors kept free for everything but client connections (the store, logs, the
#: worker pool's pipes and process handles, the fork server) [descriptors].
FD_RESERVE_BASE = 64
FD_RESERVE_PER_WORKER = 8
#: The listen backlog, and so the most connections asyncio accepts in one go. A connection accepted
#: in one loop iteration is set up in the next, seen by the guard (admitted, or refused) in the one
#: after, and a connection that is closed then (refused, or an idle one evicted to make room) gives
#: its descriptor back one iteration later: with a new batch accepted in each of those iterations,
#: up to :data:`ACCEPTS_IN_FLIGHT` batches hold descriptors beyond the connection cap (measured:
#: 600 connections against a 400-descriptor server peaked at its limit with a backlog of 128).
BACKLOG = 64
#: Batches of accepted connections whose descriptors the guard has not yet given back, at most.
ACCEPTS_IN_FLIGHT = 4
_LOG_EVERY_S = 10.0
#: Largest request line plus headers [bytes] (431 past it).
MAX_HEADER_BYTES = 16 * 1024
#: Answers up to this size are never refused for want of body memory [bytes] (asyncio's send
#: buffer high-water mark: such an answer goes to the socket in one write).
SMALL_REPLY_BYTES = 64 * 1024
_MEMORY_CAP = "dropped a client that does not read its answers (server memory cap)"


def error_bytes(status: int, code: str, message: str, headers: dict[str, str] | None = None) -> bytes:
    """A complete HTTP/1.1 JSON error answer that closes the connection."""
    body = json.dumps({"error": {"code": code, "message": message}}).encode()
    reason = {400: "Bad Request", 408: "Request Timeout", 429: "Too Many Requests"}.get(status, "")
    reason = reason or {431: "Request Header Fields Too Large", 503: "Service Unavailable"}.get(status, "")
    lines = [
        f"HTTP/1.1 {status} {reason}",
        "content-type: application/json",
        f"content-length: {len(body)}",
        "connection: close",
        *(f"{k}: {v}" for k, v in (headers or {}).items()),
    ]
    return ("\r\n".join(lines) + "\r\n\r\n").encode("latin-1") + body


def fd_budget(workers: int) -> int:
    """Client connections the process's descriptor limit leaves room for (raising the soft limit first).

    The soft ``RLIMIT_NOFILE`` is raised to the hard one (a server should not trip over a shell's
    default 1024 while the kernel allows more); what remains after :data:`FD_RESERVE_BASE` and
    :data:`FD_RESERVE_PER_WORKER` per worker and :data:`ACCEPTS_IN_FLIGHT` batches of
    :data:`BACKLOG` connections (accepted, not yet seen or not yet closed) is for clients.
    """
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if hard == resource.RLIM_INFINITY or hard > soft:
        target = hard if hard != resource.RLIM_INFINITY else max(soft, 65536)
        try:
            resource.setrlimit(resource.RLIMIT_NOFILE, (target, hard))
            soft = target
        except (ValueError, OSError):
            pass
    in_flight = ACCEPTS_IN_FLIGHT * BACKLOG
    return max(16, soft - FD_RESERVE_BASE - FD_RESERVE_PER_WORKER * workers - in_flight)


class _RateLimitedLog:
    """Logs a repeated warning at most once per :data:`_LOG_EVERY_S`, with how many were folded in."""

    def __init__(self) -> None:
        self.last: dict[str, float] = {}
        self.folded: Counter[str] = Counter()

    def warning(self, key: str, message: str) -> None:
        now = time.monotonic()
        if now - self.last.get(key, -_LOG_EVERY_S) >= _LOG_EVERY_S:
            more = f" ({self.folded[key]} more since the last report)" if self.folded[key] else ""
            log.warning(message + more)
            self.last[key], self.folded[key] = now, 0
        else:
            self.folded[key] += 1


class ConnectionGuard:
    """The limits shared by every connection of one server (see the module docstring).

    Args:
        settings: the service settings (timeouts, caps).
        max_connections: the connection cap after :func:`fd_budget` (default ``settings.max_connections``).
    """

    def __init__(self, settings, max_connections: int | None = None) -> None:
        self.settings = settings
        self.max_connections = max_connections or settings.max_connections
        self.per_client: Counter[str] = Counter()
        self.requests: Counter[str] = Counter()
        self.total_requests = 0
        # Connections with no request in progress, oldest first, per client address.
        self.evictable: dict[str, OrderedDict[GuardedH11Protocol, None]] = {}
        self.open = 0
        # Connections whose send buffer is full (the client is not reading), longest stalled first,
        # with the bytes in that buffer when it stalled (it only drains while stalled), and their sum.
        self.stalled: OrderedDict[GuardedH11Protocol, int] = OrderedDict()
        self.stalled_bytes = 0
        # Requests whose body is still arriving, oldest first (may be cut at the request cap).
        self.receiving: OrderedDict[GuardedH11Protocol, None] = OrderedDict()
        # Bytes of the answers started and not yet let go by the app (``Content-Length`` each).
        self.answers = 0
        self.log = _RateLimitedLog()
        self.evicted = 0
        self.refused = 0
        self.dropped = 0

    # -------------------------------------------------------------- connections
    def admit(self, conn: GuardedH11Protocol) -> bool:
        """Count a new connection in; evict one to make room, or return False (refuse it)."""
        ip = conn.ip
        if self.per_client[ip] >= self.settings.max_connections_per_client and not self._evict(ip):
            return False
        if self.open >= self.max_connections and not self._evict_at_cap():
            return False
        self.per_client[ip] += 1
        self.open += 1
        self.set_evictable(conn, True)
        return True

    def release(self, conn: GuardedH11Protocol) -> None:
        """The connection closed (or is counted out now because it is being closed)."""
        self.set_evictable(conn, False)
        self.unstall(conn)
        self.per_client[conn.ip] -= 1
        if self.per_client[conn.ip] <= 0:
            del self.per_client[conn.ip]
        self.open -= 1

    def set_evictable(self, conn: GuardedH11Protocol, idle: bool) -> None:
        """Mark the connection idle (no request in progress: may be evicted) or busy."""
        queue = self.evictable.setdefault(conn.ip, OrderedDict())
        if idle:
            queue[conn] = None
        else:
            queue.pop(conn, None)
            if not queue:
                del self.evictable[conn.ip]

    def _evict(self, ip: str) -> bool:
        """Close the oldest idle connection of ``ip``."""
        queue = self.evictable.get(ip)
        if not queue:
            return False
        victim = next(iter(queue))
        self._count_out(victim)
        victim.evict()
        return True

    def _evict_at_cap(self) -> bool:
        """At the connection cap: make room at the expense of the client holding the most connections.

        From that client (else the next): its oldest idle connection; else its oldest request whose
        body is still arriving (503 ``body_evicted``); else its connection stalled longest on an
        answer it does not read. The descriptor is needed now: the victim is counted out at once
        and closed, not left to linger. So a client with one fresh connection (which looks idle
        until its headers arrive) is not closed for one holding hundreds of slow bodies.
        """
        receiving: dict[str, GuardedH11Protocol] = {}
        for c in self.receiving:
            receiving.setdefault(c.ip, c)
        unread: dict[str, GuardedH11Protocol] = {}
        for c in self.stalled:
            if c.counted:
                unread.setdefault(c.ip, c)
        for ip in sorted(self.per_client, key=self.per_client.__getitem__, reverse=True):
            if self._evict(ip):
                return True
            victim = receiving.get(ip)
            if victim is not None:
                self._count_out(victim)
                victim.evict_body()
                return True
            victim = unread.get(ip)
            if victim is not None:
                self._count_out(victim)
                victim.drop("dropped a client that does not read its answers (connection cap)")
                return True
        return False

    def _count_out(self, victim: GuardedH11Protocol) -> None:
        # The victim's descriptor is freed when its transport closes; count it out now.
        self.evicted += 1
        victim.released = True
        self.release(victim)

    # -------------------------------------------------------------- requests
    def make_room_for_request(self) -> None:
        """At the request cap: cut the oldest body still arriving, else drop the oldest unread answer."""
        if self.receiving:
            next(iter(self.receiving)).evict_body()  # slow bodies from many addresses
            return
        victim = self._unread_request()
        if victim is not None:  # answers (pipelined, or one big one) that their clients do not read
            victim.drop("dropped a client that does not read its answers (request cap)")

    def _unread_request(self) -> GuardedH11Protocol | None:
        """The connection stalled longest with a request in progress (its answer is not being read)."""
        return next((c for c in self.stalled if c.counted), None)

    # -------------------------------------------------------------- answers not read
    def held(self) -> int:
        """Body bytes the server holds for its clients [bytes], at most: bodies counted in, send buffers.

        The send buffers of stalled connections count as they were when they stalled (O(1));
        :meth:`_recount` measures them again before a client is refused or dropped for the excess.
        """
        return self.answers + self.stalled_bytes

    def _recount(self) -> None:
        """Measure the send buffers of the stalled connections again (they may have drained since)."""
        for c in self.stalled:
            self.stalled[c] = c.buffered()
        self.stalled_bytes = sum(self.stalled.values())

    def reserve(self, conn: GuardedH11Protocol, size: int, total: int | None = None) -> bool:
        """Count ``size`` bytes of a body in; False: they do not fit (a 503 instead).

        An answer is counted whole before it starts, a request body as its bytes arrive. The check
        applies to bodies over :data:`SMALL_REPLY_BYTES` in all (``total``: the whole body so far,
        default ``size``). To make room, the connections stalled longest (not reading) are dropped
        first.
        """
        budget = self.settings.max_buffered_reply_bytes
        if (size if total is None else total) > SMALL_REPLY_BYTES:
            if size > budget:
                return False
            if self.held() + size > budget:
                self._recount()
            while self.held() + size > budget:
                victim = next((c for c in self.stalled if c is not conn), None)
                if victim is None:
                    self.log.warning("answers", "refused a body: the body memory is held by readers")
                    return False
                victim.drop(_MEMORY_CAP)
        conn.committed += size
        self.answers += size
        return True

    def hold_body(self, conn: GuardedH11Protocol, size: int) -> None:
        """Count ``size`` bytes of ``conn``'s request body in as they arrive, or cut it (503 ``busy``)."""
        held = conn.held_request
        if held is None or not held.open:
            return
        if self.reserve(conn, size, total=held.bytes + size):
            held.bytes += size
            return
        held.open = False
        message = "the server holds too many request and answer bodies; retry shortly"
        conn.cut_body(503, "busy", message, {"retry-after": "1"})

    def settle(self, conn: GuardedH11Protocol, size: int) -> None:
        """The app let go of an answer counted in by :meth:`reserve` (dropped ones are counted out)."""
        size = min(size, conn.committed)
        conn.committed -= size
        self.answers -= size

    def forget(self, conn: GuardedH11Protocol) -> None:
        """Count out a connection being dropped: its answers and its place among the stalled."""
        self.unstall(conn)
        self.receiving.pop(conn, None)
        self.answers -= conn.committed
        conn.committed = 0

    def stall(self, conn: GuardedH11Protocol) -> None:
        """The connection's send buffer is full: the client is not reading (yet)."""
        self.unstall(conn)
        self.stalled[conn] = size = conn.buffered()
        self.stalled_bytes += size
        if self.held() > self.settings.max_buffered_reply_bytes:
            self._recount()
        while self.held() > self.settings.max_buffered_reply_bytes and self.stalled:
            next(iter(self.stalled)).drop(_MEMORY_CAP)

    def unstall(self, conn: GuardedH11Protocol) -> None:
        """The connection's send buffer drained (or the connection is gone)."""
        self.stalled_bytes -= self.stalled.pop(conn, 0)


class _Transport:
    """The connection's transport as uvicorn sees it: ``close`` may linger (see the module docstring).

    While the connection lingers it is closing to every user (``is_closing``). Writes to a closing
    transport are dropped: after an abort (a dropped client) asyncio would log one line for each
    chunk a streaming answer still writes. Everything else goes to the real transport.
    """

    def __init__(self, transport, protocol: GuardedH11Protocol) -> None:
        self.real = transport
        self._protocol = protocol

    def __getattr__(self, name: str):
        return getattr(self.real, name)

    def is_closing(self) -> bool:
        return self.real.is_closing() or self._protocol.lingering

    def write(self, data) -> None:
        if not self.is_closing():
            self.real.write(data)

    def close(self) -> None:
        self._protocol.close_gently()


class GuardedH11Protocol(H11Protocol):
    """uvicorn's h11 protocol under a :class:`ConnectionGuard` (set by :func:`protocol_class`)."""

    guard: ConnectionGuard

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.conn = _CheckedConnection(self.conn, self)
        self.refusal: tuple | None = None
        self._inner_app, self.app = self.app, self._counted_app
        self.lingering = self.lost = self.deferred = False
        self.committed = 0
        self.held_request: _Held | None = None

    def connection_made(self, transport) -> None:  # noqa: D102 - asyncio.Protocol
        super().connection_made(transport)
        self.transport = _Transport(transport, self)
        self.ip = client_group(self.client[0]) if self.client else "?"  # the client: IPv6 by /64
        self.released = self.in_request = self.counted = False
        self.header_timer = self.body_timer = self.write_timer = self.linger_timer = None
        if not self.guard.admit(self):
            self.guard.refused += 1
            self.released = True
            self.guard.log.warning(
                "refused", "refused a connection: every connection has a request in progress"
            )
            self._answer(503, "too_many_connections", "the server has too many connections; retry shortly")
            return
        self._arm_header_timer()

    def connection_lost(self, exc) -> None:  # noqa: D102 - asyncio.Protocol
        self.lost = True
        self.lingering = False
        for timer in (self.header_timer, self.body_timer, self.write_timer, self.linger_timer):
            if timer is not None:
                timer.cancel()
        self.guard.forget(self)
        self._request_done()
        if not self.released:
            self.released = True
            self.guard.release(self)
        super().connection_lost(exc)

    # -------------------------------------------------------------- timers
    def _arm_header_timer(self) -> None:
        if self.header_timer is not None:
            self.header_timer.cancel()
        self.header_timer = self.loop.call_later(self.guard.settings.header_timeout_s, self._header_timeout)

    def _header_timeout(self) -> None:
        self.header_timer = None
        if self.transport.is_closing() or self.in_request:
            return
        if self.conn.their_state is h11.IDLE and not self.conn.trailing_data[0]:
            self.transport.close()  # nothing of a request arrived: an idle keep-alive connection
            return
        self._answer(408, "header_timeout", f"the request headers took longer than {self._t('header')} s")

    def _body_timeout(self) -> None:
        self.cut_body(408, "body_timeout", f"the request body took longer than {self._t('body')} s")

    def _body_done(self) -> None:
        if self.body_timer is not None:
            self.body_timer.cancel()
            self.body_timer = None
        self.guard.receiving.pop(self, None)

    def cut_body(self, status: int, code: str, message: str, headers: dict[str, str] | None = None) -> None:
        """Stop a request whose body is still arriving: the app sees a disconnect, the client JSON."""
        self._body_done()
        if self.held_request is not None:
            self.held_request.open = False
        if self.transport.is_closing() or self.cycle is None or self.cycle.response_started:
            if self.released:  # counted out to free its descriptor: close it whatever its state
                self.abort()
            return
        self.cycle.disconnected = True
        self.cycle.message_event.set()
        self._request_done()
        self._answer(status, code, message, headers)

    def evict_body(self) -> None:
        """Cut to make room at a cap (the oldest request still sending its body).

        A connection counted out already (at the connection cap) is closed at once; any other one
        lingers (:meth:`close_gently`).
        """
        self.cut_body(503, "body_evicted", "the server needed room for requests that are complete; retry")

    def _t(self, which: str) -> str:
        return f"{getattr(self.guard.settings, which + '_timeout_s'):g}"

    def _answer(self, status: int, code: str, message: str, headers: dict[str, str] | None = None) -> None:
        if not self.transport.is_closing():
            self.transport.write(error_bytes(status, code, message, headers))
            self.transport.close()

    # -------------------------------------------------------------- closing
    def close_gently(self) -> None:
        """Close; or, if the client may still be sending, half-close and linger (module docstring)."""
        real = self.transport.real
        if self.lingering:
            return  # the linger ends by itself
        if self.lost or self.released or real.is_closing() or not self._client_may_send():
            real.close()
            return
        self.lingering = True
        self.linger_left = self.guard.settings.linger_bytes
        for timer in (self.header_timer, self.body_timer):
            if timer is not None:
                timer.cancel()
        self.header_timer = self.body_timer = None
        self.guard.receiving.pop(self, None)
        self.guard.set_evictable(self, True)  # its exchange is over: the first to go at a cap
        if real.can_write_eof():
            real.write_eof()  # the answer, then FIN: the client reads it to the end
        real.resume_reading()
        self.linger_timer = self.loop.call_later(self.guard.settings.linger_s, real.close)

    def _client_may_send(self) -> bool:
        """Whether the client may still be sending bytes of its request (closing would reset them)."""
        state = self.conn.their_state
        if state in (h11.SEND_BODY, h11.ERROR):
            return True
        return state in (h11.IDLE, h11.DONE) and bool(self.conn.trailing_data[0])

    # -------------------------------------------------------------- eviction and flow control
    def evict(self) -> None:
        """Closed to make room for a new connection (it had no request in progress)."""
        if self.deferred:  # its last answer waits unread in the send buffer: nothing more can reach it
            self.abort()
        elif self.lingering:
            self.transport.real.close()
        elif self.conn.their_state is h11.IDLE and not self.conn.trailing_data[0]:
            self.transport.close()
        else:
            self._answer(503, "connection_evicted", "the server needed this idle connection; retry")

    def buffered(self) -> int:
        """Bytes waiting in the send buffer."""
        try:
            return self.transport.get_write_buffer_size()
        except (AttributeError, RuntimeError):  # pragma: no cover - closed transport
            return 0

    def abort(self) -> None:
        """Drop the connection and whatever it had not read."""
        self.transport.abort()

    def drop(self, why: str) -> None:
        """Drop a client that does not read its answers: its answers and its request are counted out now."""
        self.guard.forget(self)
        self._request_done()
        self.guard.dropped += 1
        self.guard.log.warning(why, why)
        self.abort()

    def pause_writing(self) -> None:  # noqa: D102 - asyncio.Protocol
        super().pause_writing()
        if self.write_timer is None:
            self.write_timer = self.loop.call_later(self.guard.settings.write_timeout_s, self._write_timeout)
        if not self.lost:
            self.guard.stall(self)

    def resume_writing(self) -> None:  # noqa: D102 - asyncio.Protocol
        super().resume_writing()
        if self.write_timer is not None:
            self.write_timer.cancel()
            self.write_timer = None
        self.guard.unstall(self)
        if self.deferred:  # the client took its answer: on to its next (pipelined) request
            self.deferred = False
            if not self.transport.is_closing():
                self._arm_header_timer()
                super().on_response_complete()

    def _write_timeout(self) -> None:
        self.write_timer = None
        self.drop(f"dropped a client that left an answer unread for {self._t('write')} s")

    # -------------------------------------------------------------- answers
    async def _counted_app(self, scope, receive, send) -> None:
        """The ASGI app, with each answer counted against the body memory (or replaced by a 503)."""
        size, refused, held = 0, False, self.held_request

        async def counted_send(message) -> None:
            nonlocal size, refused
            if message["type"] == "http.response.start":
                declared = _content_length(message.get("headers", ()))
                if not self.guard.reserve(self, declared):
                    refused = True
                    await _send_busy(send)
                    return
                size = declared
            elif refused:
                return  # the app's own answer is not sent
            await send(message)

        try:
            await self._inner_app(scope, receive, counted_send)
        finally:
            if held is not None:
                held.open = False
                size += held.bytes
            self.guard.settle(self, size)

    # -------------------------------------------------------------- requests
    def data_received(self, data: bytes) -> None:  # noqa: D102 - asyncio.Protocol
        if self.lingering:  # read and discard what the client still sends, up to a bound
            self.linger_left -= len(data)
            if self.linger_left < 0:
                self.transport.real.close()
            return
        if self.released and not self.in_request:
            return  # refused or evicted: nothing more is read
        super().data_received(data)

    def on_event(self, event) -> None:
        """Every event uvicorn's loop takes from h11: check a request before uvicorn dispatches it."""
        if isinstance(event, h11.Request):
            refusal = self._admit_request(event)
            if refusal is not None:
                self.refusal = refusal
                raise h11.RemoteProtocolError(refusal[2])
        elif isinstance(event, h11.Data):
            self.guard.hold_body(self, len(event.data))
        elif isinstance(event, h11.EndOfMessage):
            self._body_done()

    def on_protocol_error(self, exc: h11.RemoteProtocolError) -> None:
        """h11 could not parse the request: note the JSON answer ``send_400_response`` will give."""
        if self.refusal is None:
            status = 431 if exc.error_status_hint == 431 else 400
            code = "headers_too_large" if status == 431 else "bad_http_request"
            self.refusal = (status, code, f"invalid HTTP request: {exc}", None)
            self.guard.log.warning("bad-http", f"invalid HTTP request from a client: {exc}")

    def _admit_request(self, event: h11.Request) -> tuple | None:
        """Count the request in; or return the refusal ``(status, code, message, headers)``."""
        names = {name.lower() for name, _ in event.headers}
        size = len(event.target) + sum(len(k) + len(v) + 4 for k, v in event.headers)
        if size > MAX_HEADER_BYTES:  # h11 caps an *incomplete* head only; a whole one arrives at once
            return 431, "headers_too_large", f"the request head is over {MAX_HEADER_BYTES} bytes", None
        if b"content-length" in names and b"transfer-encoding" in names:
            message = "a request may not carry both Content-Length and Transfer-Encoding"
            return 400, "bad_http_request", message, None
        if self.header_timer is not None:
            self.header_timer.cancel()
            self.header_timer = None
        guard, settings = self.guard, self.guard.settings
        if guard.requests[self.ip] >= settings.max_requests_per_client:
            message = f"this client has {settings.max_requests_per_client} requests in progress already"
            return 429, "too_many_requests", message, {"retry-after": "1"}
        if guard.total_requests >= settings.max_requests:
            guard.make_room_for_request()
        if guard.total_requests >= settings.max_requests:
            message = "the server has too many requests in progress; retry shortly"
            return 503, "busy", message, {"retry-after": "1"}
        self.in_request = self.counted = True
        self.held_request = _Held()
        guard.requests[self.ip] += 1
        guard.total_requests += 1
        guard.set_evictable(self, False)
        if b"content-length" in names or b"transfer-encoding" in names:
            self.body_timer = self.loop.call_later(settings.body_timeout_s, self._body_timeout)
            guard.receiving[self] = None
        return None

    def _request_done(self) -> None:
        if self.counted:
            self.counted = False
            self.guard.requests[self.ip] -= 1
            if self.guard.requests[self.ip] <= 0:
                del self.guard.requests[self.ip]
            self.guard.total_requests -= 1
        self.in_request = False

    def on_response_complete(self) -> None:
        """The answer is written: the request is done; the next pipelined one waits until it is read.

        While the answer waits in a full send buffer (the client is not reading) the connection
        holds no request slot and starts no next request: :meth:`resume_writing` goes on.
        """
        self._body_done()
        self._request_done()
        if not self.released and not self.transport.is_closing():
            self.guard.set_evictable(self, True)
            if self.flow.write_paused:
                self.deferred = True
                return
            self._arm_header_timer()
        super().on_response_complete()

    def send_400_response(self, msg: str) -> None:  # noqa: D102 - uvicorn's plain-text 400, as JSON
        status, code, message, headers = self.refusal or (400, "bad_http_request", msg, None)
        self.refusal = None
        self._answer(status, code, message, headers)


class _Held:
    """Request body bytes counted against the body memory (until the app is done with the request)."""

    __slots__ = ("bytes", "open")

    def __init__(self) -> None:
        self.bytes = 0
        self.open = True


def _content_length(headers) -> int:
    """An answer's declared ``Content-Length`` [bytes] (0 when it has none: chunked or empty)."""
    for name, value in headers:
        if name.lower() == b"content-length":
            try:
                return max(0, int(value))
            except ValueError:
                return 0
    return 0


async def _send_busy(send) -> None:
    """Answer ``503 busy`` (JSON, ``Retry-After``) in place of an answer the body memory cannot hold."""
    message = "the server holds too many answers its clients have not read yet; retry shortly"
    body = json.dumps({"error": {"code": "busy", "message": message}}).encode()
    headers = [
        (b"content-type", b"application/json"),
        (b"content-length", str(len(body)).encode()),
        (b"retry-after", b"1"),
    ]
    await send({"type": "http.response.start", "status": 503, "headers": headers})
    await send({"type": "http.response.body", "body": body, "more_body": False})


class _CheckedConnection:
    """An ``h11.Connection`` whose ``next_event`` shows each event to the protocol first.

    uvicorn's event loop reads events with ``conn.next_event()`` and answers any
    ``h11.RemoteProtocolError`` with ``send_400_response``; the protocol raises one to refuse a
    request before uvicorn dispatches it, and says how in its own ``send_400_response``.

    ``send`` of a body chunk that h11 frames as it is (an answer with a ``Content-Length``) gives
    the chunk's own buffer to the transport: h11 would join it into a fresh copy, a megabyte per
    large answer.
    """

    def __init__(self, conn: h11.Connection, protocol: GuardedH11Protocol) -> None:
        self._conn = conn
        self._protocol = protocol

    def __getattr__(self, name: str):
        return getattr(self._conn, name)

    def send(self, event):
        """``h11.Connection.send``: the bytes to write; a body chunk h11 adds nothing to, uncopied."""
        if type(event) is not h11.Data:
            return self._conn.send(event)
        parts = self._conn.send_with_data_passthrough(event)
        if parts is None:  # h11: the connection is closed
            return None
        return parts[0] if len(parts) == 1 else b"".join(parts)

    def next_event(self):
        """The next event, checked."""
        try:
            event = self._conn.next_event()
        except h11.RemoteProtocolError as exc:
            self._protocol.on_protocol_error(exc)
            raise
        self._protocol.on_event(event)
        return event


_REPEATED = ("Invalid HTTP request received.", "Exceeded concurrency limit.", "Unsupported upgrade request.")


class QuietUvicornFilter(logging.Filter):
    """Drops uvicorn's one line per refused request (this layer logs those itself, rate-limited)."""

    def filter(self, record: logging.LogRecord) -> bool:
        """False for the lines a flood of bad requests would repeat."""
        message = str(record.msg)
        return message not in _REPEATED and not message.startswith("No supported WebSocket library")


def loop_exception_handler(loop, context: dict) -> None:
    """The event loop's handler for errors no task catches (e.g. ``accept()`` failing with EMFILE).

    One JSON log line per kind of error, at most every 10 s, without a traceback.
    """
    exc = context.get("exception")
    what = f"{type(exc).__name__}: {exc}" if exc is not None else ""
    key = context.get("message", "asyncio")
    _LOOP_LOG.warning(key, f"event loop: {context.get('message', 'error')} {what}".strip())


_LOOP_LOG = _RateLimitedLog()


def protocol_class(guard: ConnectionGuard) -> type[GuardedH11Protocol]:
    """A :class:`GuardedH11Protocol` subclass bound to ``guard`` (uvicorn's ``http=`` option)."""
    return type("JacserveH11Protocol", (GuardedH11Protocol,), {"guard": guard})
