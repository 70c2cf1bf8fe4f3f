"""The isolated worker process: where untrusted URDF is parsed and every analysis runs.

Isolated, resource-limited and audited — not sandboxed: a worker is an ordinary child process of
the server, with the server's user, file system and network. What it has is its own address space
(a crash takes only it), kernel resource limits and a Python audit hook that *records* file,
process and network use while a task runs (it blocks nothing). There is no seccomp filter, no
namespace, chroot or privilege drop, and native code is not audited; the defence against a hostile
URDF is its validation and canonicalisation (:mod:`jacserve.model.urdf`), this process boundary
and these limits.

Pinocchio's URDF parser and its kinematics functions are native code; a hostile model that
slips past validation could still crash them (segfault, abort) or make them run or allocate
without bound. So the server process never imports Pinocchio: it sends each task to a worker
process (:mod:`jacserve.service.pool`), and a worker that dies or overruns takes only its own
request with it. A worker, on start:

* lowers its own limits with ``resource.setrlimit``: address space (``RLIMIT_AS``, the memory cap:
  an allocation past it raises ``MemoryError``, answered as a 422), no core files
  (``RLIMIT_CORE`` 0), few file descriptors (``RLIMIT_NOFILE``); hard limits included, so they
  cannot be raised again;
* points its stdout and stderr at ``/dev/null``: whatever a native parser prints is never seen by
  a client (nor mixed into the server's JSON logs);
* ignores SIGINT and SIGTERM: the server's lifespan hook stops its workers itself, after the
  requests in flight (a worker also exits when the server's end of its pipe closes);
* compiles (the first start on a machine) or loads from numba's disk cache the batched kernels,
  saying so to the server first (``{"preparing": "kernels"}``, then ``{"prepared": "kernels"}``):
  the server's start timer does not run meanwhile (:mod:`jacserve.service.pool`);
* imports and exercises every analysis once (:meth:`Engine.warm_up`), then installs an audit hook
  (``sys.addaudithook``) that records file opens, directory listings, process starts and socket
  use while a task runs. With every module already loaded, a task has no reason to touch the
  file system at all; anything recorded is reported to the server (``GET /health``,
  ``workers.sandbox_events``, a name kept for compatibility: they are audit events, recorded, not
  refused). Native code below Python is not audited; it is fed the canonical URDF only, which has
  no mesh or file reference left in it.

Protocol: the server sends one JSON task per message; the worker answers one message: a JSON
envelope line ``{"status", "code", "events"}``, a newline, then the JSON response body, passed
through to the client unparsed (a binary task, ``B`` + JSON line + raw bytes: a ``jacobians`` task's
``.npy`` bytes are answered with its labels in the envelope's ``headers`` and, its ``raw_bytes``
long, the ``.npy`` answer written raw on the pipe after the envelope message; an ``analyse`` task's
are its batch ``q``, float64 of the ``q_shape`` in its params, answered in JSON as any analysis).
A JSON body over :data:`RAW_ABOVE` bytes is written raw after its envelope too (``raw_bytes``).
A body over ``max_reply_bytes`` is replaced by
``422 reply_too_large`` here, so no answer the server relays is bigger than that. Nothing is
ever unpickled from a worker.
"""

from __future__ import annotations

import gc
import json
import mmap
import os
import signal
import sys

__all__ = [
    "AUDITED_EVENTS",
    "BINARY",
    "PRELOAD",
    "RAW_ABOVE",
    "read_raw",
    "start_fork_server",
    "worker_main",
    "write_raw",
]

#: What the ``forkserver`` start method's fork server imports once, before it forks any worker.
PRELOAD = ("jacserve.service.analyses",)

#: JSON answers longer than this [bytes] follow their envelope raw on the pipe, as binary ones do
#: (no joined copy here, no chunked reads into a growing buffer in the server).
RAW_ABOVE = 64 * 1024

#: First byte of a task message carrying a raw payload after its JSON line (JSON tasks start with ``{``).
BINARY = b"B"

#: Audit events recorded while a task runs (file, directory, process and network access).
AUDITED_EVENTS = frozenset(
    {
        "open",
        "os.listdir",
        "os.scandir",
        "os.exec",
        "os.posix_spawn",
        "os.spawn",
        "os.system",
        "os.fork",
        "subprocess.Popen",
        "socket.connect",
        "socket.bind",
        "socket.getaddrinfo",
        "urllib.Request",
        "ctypes.dlopen",
    }
)
_MAX_EVENTS = 20


class _Recorder:
    """An audit hook that records :data:`AUDITED_EVENTS` between :meth:`start` and :meth:`stop`."""

    def __init__(self) -> None:
        self.active = False
        self.events: list[str] = []

    def __call__(self, event: str, args: tuple) -> None:
        if not self.active or event not in AUDITED_EVENTS:
            return
        if len(self.events) < _MAX_EVENTS:
            self.events.append(f"{event}: {str(args[0] if args else '')[:200]}")

    def start(self) -> None:
        self.events = []
        self.active = True

    def stop(self) -> list[str]:
        self.active = False
        return self.events


def start_fork_server() -> None:
    """Start multiprocessing's fork server now, importing :data:`PRELOAD` (Pinocchio, the analyses).

    The import runs in the fork server's own process, beside whatever this process does meanwhile
    (``jacserve serve`` imports its application): the pool's first workers are forked from it once
    it is ready, as they would be had the pool started it.
    """
    import multiprocessing
    from multiprocessing import forkserver

    multiprocessing.get_context("forkserver").set_forkserver_preload(list(PRELOAD))
    forkserver.ensure_running()


def _limit_resources(memory_mb: int) -> None:
    import resource

    memory = int(memory_mb) * 1024 * 1024
    resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    cap = 256 if hard == resource.RLIM_INFINITY else min(256, hard)
    resource.setrlimit(resource.RLIMIT_NOFILE, (min(soft, cap), cap))


def _silence_output() -> None:
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    os.close(devnull)


#: The send buffer asked for on the worker's end of its pipe [bytes] (the kernel caps it at
#: ``net.core.wmem_max``): a large answer goes out in a few writes, not one per 200 KiB.
SEND_BUFFER_BYTES = 4 << 20


def _widen_send_buffer(fd: int) -> None:
    """Ask for :data:`SEND_BUFFER_BYTES` of send buffer on socket ``fd`` (a pipe end); nothing if refused."""
    import socket

    try:
        sock = socket.socket(fileno=os.dup(fd))
    except OSError:  # pragma: no cover - not a socket (an os.pipe): its own buffer stays
        return
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER_BYTES)
    except OSError:  # pragma: no cover
        pass
    finally:
        sock.close()


def write_raw(fd: int, data) -> None:
    """Write all of ``data`` to ``fd`` (the pipe), straight from its buffer."""
    view = memoryview(data).cast("B")
    while view:
        view = view[os.write(fd, view) :]


#: Raw answers from this size on [bytes] are read into an anonymous mapping whose pages the kernel
#: puts in place at once (``MAP_POPULATE``, Linux): a megabyte answer read into a fresh
#: ``bytearray`` (its own mapping: the server's glibc threshold) took a page fault per 4 KiB.
POPULATE_FROM = 256 * 1024


def _buffer(size: int) -> bytearray | mmap.mmap:
    """A zeroed, writable buffer of ``size`` bytes (see :data:`POPULATE_FROM`)."""
    populate = getattr(mmap, "MAP_POPULATE", 0)
    if size >= POPULATE_FROM and populate:
        try:
            return mmap.mmap(-1, size, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS | populate)
        except (OSError, ValueError):  # pragma: no cover - out of mappings: the plain way
            pass
    return bytearray(size)


def read_raw(fd: int, size: int) -> bytearray | mmap.mmap:
    """Read exactly ``size`` bytes from ``fd`` into one buffer (no intermediate copies).

    The buffer is a ``bytearray``, or an anonymous ``mmap`` from :data:`POPULATE_FROM` bytes on:
    either gives a writable ``memoryview`` and is freed with its last reference.

    Raises:
        EOFError: the pipe closed first.
    """
    buf = _buffer(size)
    view = memoryview(buf)
    got = 0
    while got < size:
        n = os.readv(fd, [view[got:]])
        if n == 0:
            raise EOFError("the pipe closed mid-answer")
        got += n
    return buf


def _prepare_kernels(conn) -> None:
    """Compile or load the numba kernels, saying so to the server before and after.

    The compiled kernels come first, outside the server's start timer: the first start on a machine
    compiles them (a minute or more on a busy one), later starts load them from numba's disk cache.
    """
    conn.send_bytes(b'{"preparing": "kernels"}')
    from ..analysis import batch_warnings
    from ..kinematics import fast, fast_dot

    fast.warm_up()
    fast_dot.warm_up()  # the batched J̇ and accelerations of the binary endpoint
    batch_warnings.warm_up()  # the singular values of a JSON batch's warnings
    conn.send_bytes(b'{"prepared": "kernels"}')


def worker_main(conn, config: dict) -> None:
    """Serve tasks from ``conn`` until it closes or a ``stop`` task arrives (runs in the worker).

    Args:
        conn: the worker's end of a duplex ``multiprocessing`` pipe.
        config: JSON-ready limits (see :class:`jacserve.service.analyses.Engine`).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    # A worker starts no processes. Under the forkserver start method numba's threading layer would
    # create a named multiprocessing lock (a /dev/shm/sem.mp-* file) that a killed worker never
    # unlinks; with "spawn" as this process's start method numba takes a no-op lock instead.
    import multiprocessing

    multiprocessing.set_start_method("spawn", force=True)
    if not config.get("keep_output"):
        _silence_output()
    _limit_resources(config["memory_mb"])
    from .analyses import Engine  # heavy (Pinocchio); already imported when preloaded by the forkserver
    from .jsonout import decode  # orjson, else json.loads: the values json.loads gives

    _prepare_kernels(conn)
    engine = Engine(config)
    engine.warm_up()
    _widen_send_buffer(conn.fileno())
    gc.freeze()  # what the warm-up loaded lives as long as the worker: no collection walks it again
    recorder = _Recorder()
    sys.addaudithook(recorder)
    conn.send_bytes(json.dumps({"ready": True, "pid": os.getpid()}).encode())
    while True:
        try:
            message = conn.recv_bytes()
        except (EOFError, OSError):  # the server went away
            return
        headers: dict = {}
        if message[:1] == BINARY:  # b"B" + JSON task + b"\n" + raw payload (a .npy batch)
            split = message.index(b"\n")
            task, payload = decode(message[1:split]), memoryview(message)[split + 1 :]
        else:
            task, payload = decode(message), None
        if task.get("op") == "stop":
            return
        recorder.start()
        try:
            if payload is not None and task.get("op") != "analyse":  # a .npy batch, answered .npy
                status, code, body, headers = engine.run_binary(task, payload)
            else:  # a JSON answer; an analysis's q may be the raw payload (q_shape in its params)
                status, code, body = engine.run(task, payload)
        finally:
            events = recorder.stop()
        cap = int(config.get("max_reply_bytes", 64 * 1024 * 1024))
        if len(body) > cap:  # the server relays the body as it is: never more than the cap
            status, code = 422, "reply_too_large"
            message = (
                f"the answer would be {len(body)} bytes, over this server's {cap}-byte limit; "
                "ask for fewer configurations per request"
            )
            body = json.dumps({"error": {"code": code, "message": message}}).encode()
        reply = {"status": status, "code": code, "events": events}
        raw = bool(headers) or len(body) > RAW_ABOVE
        if raw:  # a binary or large answer: the envelope, then the body's raw bytes on the pipe (no copy)
            reply["raw_bytes"] = len(body)
            if headers:
                reply["headers"] = headers
        envelope = json.dumps(reply).encode()
        try:
            if raw:
                conn.send_bytes(envelope + b"\n")
                write_raw(conn.fileno(), body)
            else:
                conn.send_bytes(envelope + b"\n" + body)
        except (BrokenPipeError, OSError):
            return
