"""``jacserve serve``: run the service under uvicorn, with JSON-lines logs on stderr.

:func:`add_arguments` adds the options to any ``argparse`` parser and :func:`run` serves until
SIGTERM or SIGINT (uvicorn stops accepting connections, lets the requests in flight finish within
``--graceful-timeout``, then the app's lifespan hook stops the worker processes and closes the
store). Options override the ``JACSERVE_*`` environment (:mod:`jacserve.service.settings`).

One process serves HTTP (an asyncio loop and a thread pool) and opens the store (SQLite or
PostgreSQL, checked before uvicorn starts: :mod:`jacserve.service.preflight`); the CPU work runs
in ``--workers`` isolated worker processes. Connections go through
:mod:`jacserve.service.protocol` (uvicorn's h11 protocol with header, body and write timeouts,
per-client and global connection and request caps, JSON answers for its own errors);
``--limit-concurrency`` is the cap on requests in progress (503 past it), and idle keep-alive
connections close after 5 s. A bad option (a port outside 1-65535, a store in a folder that does
not exist) is one line on stderr and exit status 2; a port in use, or a ``--host`` that is not an
address of this machine, is one line and exit status 1, before any worker starts
(:mod:`jacserve.core.listening`).
Every log line is one JSON object: the access log (one line per request, see
:mod:`jacserve.service.middleware`) and uvicorn's own messages. A first start on a machine compiles
the workers' numba kernels before their start timer runs, saying so in one line; a pool that cannot
start is one line saying what to do, not a traceback.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import json
import logging
import sys
import time
from pathlib import Path

from ..core.listening import listen_early, listen_problem

__all__ = ["LOG_CONFIG", "SETTING_OPTIONS", "JsonFormatter", "StartupFailureFilter", "add_arguments", "run"]


class JsonFormatter(logging.Formatter):
    """One JSON object per line; a message that is already a JSON object (the access log) is kept."""

    def format(self, record: logging.LogRecord) -> str:
        """The record as a JSON line."""
        message = record.getMessage()
        if record.name == "jacserve.access" and message.startswith("{"):
            return message
        out = {
            "ts": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(record.created)) + "Z",
            "level": record.levelname.lower(),
            "logger": record.name,
            "message": message,
        }
        if record.exc_info:
            out["exception"] = self.formatException(record.exc_info)
        return json.dumps(out)


class StartupFailureFilter(logging.Filter):
    """The worker pool's start-up failure as its one line, not the traceback Starlette relays.

    A pool that cannot start (:class:`~jacserve.service.pool.PoolStartError`: a worker that did
    not start in time, a warm-up that failed) fails the app's lifespan, and uvicorn logs the
    lifespan's traceback as one message; this keeps its last line, which says what to do.
    """

    _MARK = "PoolStartError: "

    def filter(self, record: logging.LogRecord) -> bool:
        """Shorten a pool start-up traceback to its message; pass every other record unchanged."""
        message = record.getMessage()
        if message.startswith("Traceback") and self._MARK in message:
            record.msg = message.rsplit(self._MARK, 1)[1].strip().splitlines()[0]
            record.args = ()
        return True


#: ``logging.config.dictConfig`` for uvicorn: every logger to stderr through :class:`JsonFormatter`.
LOG_CONFIG: dict = {
    "version": 1,
    "disable_existing_loggers": False,
    "formatters": {"json": {"()": JsonFormatter}},
    "handlers": {
        "stderr": {"class": "logging.StreamHandler", "formatter": "json", "stream": "ext://sys.stderr"}
    },
    "loggers": {
        "uvicorn": {"handlers": ["stderr"], "level": "INFO", "propagate": False},
        "uvicorn.error": {"level": "INFO"},
        "uvicorn.access": {"handlers": [], "level": "WARNING", "propagate": False},
        "jacserve": {"handlers": ["stderr"], "level": "INFO", "propagate": False},
    },
}


#: The listen backlog of the start-up (asyncio listens again with the connection layer's BACKLOG).
_BACKLOG = 64

#: The options that override a setting (:class:`~jacserve.service.settings.Settings`): dest -> field.
SETTING_OPTIONS = {
    "workers": "workers",
    "request_timeout": "request_timeout_s",
    "max_body_bytes": "max_body_bytes",
    "worker_memory_mb": "worker_memory_mb",
    "limit_concurrency": "max_requests",
    "allowed_hosts": "allowed_hosts",
    "max_connections": "max_connections",
    "max_connections_per_client": "max_connections_per_client",
    "header_timeout": "header_timeout_s",
}


def _default(field: str) -> str:
    """``(default N, or $JACSERVE_FIELD)``: a setting's default as the help states it."""
    from .settings import ENV_PREFIX, Settings

    value = {f.name: f.default for f in dataclasses.fields(Settings)}[field]
    shown = f"{value:g}" if isinstance(value, float) else str(value)
    return f"(default {shown}, or ${ENV_PREFIX}{field.upper()})"


def _return_freed_buffers_to_the_os() -> None:
    """Have glibc hand every freed block over 1 MiB back to the OS at once (``M_MMAP_THRESHOLD``).

    By default glibc raises its mmap threshold as large blocks are freed (up to 32 MiB), so the
    request and answer bodies of a burst (megabytes each) are later served from the heap, and once
    freed they stay in the process: its RSS stays at the burst's peak, not at the bytes the
    connection layer's body memory counts (``max_buffered_reply_bytes``). With the threshold fixed,
    each such block is its own mapping and is unmapped when freed. Other C libraries: nothing.
    """
    try:
        import ctypes

        ctypes.CDLL(None).mallopt(-3, 1 << 20)  # M_MMAP_THRESHOLD = -3 in glibc's malloc.h
    except (OSError, AttributeError):  # pragma: no cover - not glibc
        pass


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``serve`` options to ``parser``; each help states the option's default."""
    parser.add_argument("--host", default="127.0.0.1", help="interface to listen on (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=8000, help="TCP port (default 8000; 0: any free port)")
    parser.add_argument(
        "--workers", type=int, help=f"isolated worker processes for the analyses {_default('workers')}"
    )
    parser.add_argument(
        "--store",
        metavar="STORE",
        help="model store: PATH or sqlite:///PATH (default $XDG_DATA_HOME/jacserve/models.sqlite), "
        "or postgresql://… shared by replicas",
    )
    parser.add_argument(
        "--request-timeout",
        type=float,
        metavar="S",
        help=f"time limit of one request's work [s] {_default('request_timeout_s')}",
    )
    parser.add_argument(
        "--max-body-bytes",
        type=int,
        metavar="N",
        help=f"request body cap [bytes] {_default('max_body_bytes')}",
    )
    parser.add_argument(
        "--worker-memory-mb",
        type=int,
        metavar="MB",
        help=f"address-space cap per worker [MiB] {_default('worker_memory_mb')}",
    )
    parser.add_argument(
        "--limit-concurrency",
        type=int,
        metavar="N",
        help=f"requests in progress before 503 {_default('max_requests')}",
    )
    parser.add_argument(
        "--graceful-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="shutdown wait for requests in flight [s] (default 10)",
    )
    parser.add_argument(
        "--log-level",
        default="info",
        choices=["debug", "info", "warning", "error"],
        help="the least severe JSON log line written to stderr (default: info)",
    )
    parser.add_argument(
        "--api-keys",
        metavar="FILE",
        help="require Authorization: Bearer KEY, keys one per line in FILE (default: no keys, open)",
    )
    parser.add_argument(
        "--allowed-hosts",
        metavar="H1,H2",
        help="Host header names accepted (default: the bound address and localhost; '*': any)",
    )
    parser.add_argument(
        "--max-connections",
        type=int,
        metavar="N",
        help=f"open connections in all, fitted to ulimit -n {_default('max_connections')}",
    )
    parser.add_argument(
        "--max-connections-per-client",
        type=int,
        metavar="N",
        help=f"open connections per client address {_default('max_connections_per_client')}",
    )
    parser.add_argument(
        "--header-timeout",
        type=float,
        metavar="S",
        help=f"time to send a request's headers [s] {_default('header_timeout_s')}",
    )


def _check_options(args: argparse.Namespace) -> None:
    """Raise ValueError, naming the flag, for an option that cannot work."""
    if not 0 <= args.port <= 65535:
        raise ValueError(f"--port {args.port} is not a TCP port; valid ports: 1-65535 (0: any free port)")
    store = args.store or ""
    store = store[len("sqlite:///") :] if store.startswith("sqlite:///") else store
    if store and "://" not in store:  # a database URL is checked when the store opens it
        folder = Path(store).expanduser().resolve().parent
        if not folder.is_dir():
            raise ValueError(f"--store {args.store}: folder {folder} does not exist; create it first")


def run(args: argparse.Namespace) -> int:
    """Serve until stopped; return 0 after a clean shutdown, 1 if startup failed, 2 for bad settings.

    The port listens before the application is imported and its workers start (:func:`listen_early`,
    for an address given as such): a client connecting during the start-up is accepted at once, and
    its request waits in the backlog until the server serves (after the workers are ready), then is
    answered as any other. A start-up that fails closes the port. The workers' fork server starts
    then too (:func:`~jacserve.service.worker.start_fork_server`): its imports run beside the app's.
    """
    from .preflight import check_startup, store_settings
    from .settings import Settings

    try:
        _check_options(args)
        settings = Settings.from_env().replace(
            **store_settings(args.store),
            api_keys_file=getattr(args, "api_keys", None),
            **{name: getattr(args, dest, None) for dest, name in SETTING_OPTIONS.items()},
        )
        if not settings.allowed_hosts and args.host not in ("0.0.0.0", "::", ""):
            # The default: the bound host and localhost. Bound to every interface, the middleware
            # allows the address each connection came in on, and localhost.
            settings = settings.replace(allowed_hosts=f"{args.host},localhost,127.0.0.1,::1")
    except (ValueError, TypeError) as exc:
        sys.stderr.write(f"jacserve serve: error: {exc}\n")
        return 2
    problem = listen_problem(args.host, args.port)  # a busy port, a foreign host: before any worker
    if problem is not None:
        sys.stderr.write(f"jacserve serve: error: {problem}\n")
        return 1
    problem = check_startup(settings)  # the store and the keys file, before uvicorn starts
    if problem is not None:
        sys.stderr.write(f"jacserve serve: error: {problem}\n")
        return 2
    sockets = listen_early(args.host, args.port, _BACKLOG)  # before the heavy imports and the workers
    if settings.start_method == "forkserver":  # Pinocchio imported there while the app is here
        from .worker import start_fork_server

        start_fork_server()
    try:
        return _serve(args, settings, sockets)
    finally:
        for sock in sockets or ():
            sock.close()


def _serve(args: argparse.Namespace, settings, sockets) -> int:
    """Run uvicorn on ``sockets`` (``None``: it binds ``args.host:args.port`` itself)."""
    import uvicorn

    class _EarlyServer(uvicorn.Server):
        """uvicorn's server, saying where it runs also when given its sockets (uvicorn does not)."""

        async def startup(self, sockets=None) -> None:
            await super().startup(sockets=sockets)
            if sockets and self.started:
                host, port = self.config.host, sockets[0].getsockname()[1]
                where = f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
                logging.getLogger("uvicorn.error").info(
                    "Uvicorn running on http://%s (Press CTRL+C to quit)", where
                )

    from .app import create_app
    from .protocol import BACKLOG, ConnectionGuard, QuietUvicornFilter, fd_budget, protocol_class

    config = dict(LOG_CONFIG)
    config["loggers"] = {k: {**v, "level": v["level"]} for k, v in LOG_CONFIG["loggers"].items()}
    level = args.log_level.upper()
    config["loggers"]["jacserve"]["level"] = level
    config["loggers"]["uvicorn"]["level"] = level
    _return_freed_buffers_to_the_os()
    guard = ConnectionGuard(settings, min(settings.max_connections, fd_budget(settings.workers)))
    app = create_app(settings)
    # The imported modules and the app live as long as the process: out of the collector's sight,
    # so that a full collection, which a request's parse may trigger, walks only what requests made.
    gc.freeze()
    server = _EarlyServer(
        uvicorn.Config(
            app,
            host=args.host,
            port=args.port,
            log_config=config,
            access_log=False,
            http=protocol_class(guard),
            limit_concurrency=None,  # requests and connections are capped by the guard instead
            backlog=BACKLOG,
            timeout_keep_alive=5,
            timeout_graceful_shutdown=args.graceful_timeout,
            server_header=False,
        )
    )
    logging.getLogger("uvicorn.error").addFilter(QuietUvicornFilter())
    logging.getLogger("uvicorn.error").addFilter(StartupFailureFilter())
    try:
        server.run(sockets=sockets)
    except SystemExit:  # uvicorn's exit when its start-up fails (its log says why): ours is 1
        pass
    return 0 if server.started else 1
