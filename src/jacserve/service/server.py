"""``jacserve serve``: run the service under uvicorn, with JSON-lines logs on stderr.

:func:`add_arguments` adds the options to any ``argparse`` parser and :func:`run` serves until
SIGTERM or SIGINT (uvicorn stops accepting connections, lets the requests in flight finish within
``--graceful-timeout``, then the app's lifespan hook stops the worker processes and closes the
store). Options override the ``JACSERVE_*`` environment (:mod:`jacserve.service.settings`).

One process serves HTTP (an asyncio loop and a thread pool) and opens the store (SQLite or
PostgreSQL, checked before uvicorn starts: :mod:`jacserve.service.preflight`); the CPU
work runs in ``--workers`` sandboxed worker processes. uvicorn's ``limit_concurrency`` answers
503 past ``--limit-concurrency`` open requests, and idle keep-alive connections close after 5 s.
Every log line is one JSON object: the access log (one line per request, see
:mod:`jacserve.service.middleware`) and uvicorn's own messages.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time

__all__ = ["LOG_CONFIG", "JsonFormatter", "add_arguments", "run"]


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


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``serve`` options to ``parser``."""
    parser.add_argument("--host", default="127.0.0.1", help="interface to listen on (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=8000, help="TCP port (default 8000)")
    parser.add_argument("--workers", type=int, help="sandboxed worker processes for the analyses (default 2)")
    parser.add_argument(
        "--store",
        metavar="STORE",
        help="model store: PATH or sqlite:///PATH (default $XDG_DATA_HOME/jacserve/models.sqlite), "
        "or postgresql://… shared by replicas",
    )
    parser.add_argument(
        "--request-timeout", type=float, metavar="S", help="time limit of one request's work [s]"
    )
    parser.add_argument(
        "--max-body-bytes", type=int, metavar="N", help="request body cap [bytes] (default 2e6)"
    )
    parser.add_argument(
        "--worker-memory-mb", type=int, metavar="MB", help="address-space cap per worker [MiB]"
    )
    parser.add_argument(
        "--limit-concurrency", type=int, default=64, metavar="N", help="open requests before 503 (default 64)"
    )
    parser.add_argument(
        "--graceful-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="shutdown wait for requests in flight [s]",
    )
    parser.add_argument("--log-level", default="info", choices=["debug", "info", "warning", "error"])
    parser.add_argument(
        "--api-keys", metavar="FILE", help="require Authorization: Bearer KEY, keys one per line in FILE"
    )


def run(args: argparse.Namespace) -> int:
    """Serve until stopped; return 0 after a clean shutdown, 1 if startup failed, 2 for bad settings."""
    import uvicorn

    from .app import create_app
    from .preflight import check_startup, store_settings
    from .settings import Settings

    try:
        settings = Settings.from_env().replace(
            **store_settings(args.store),
            api_keys_file=getattr(args, "api_keys", None),
            workers=args.workers,
            request_timeout_s=args.request_timeout,
            max_body_bytes=args.max_body_bytes,
            worker_memory_mb=args.worker_memory_mb,
        )
    except (ValueError, TypeError) as exc:
        sys.stderr.write(f"jacserve serve: error: {exc}\n")
        return 2
    problem = check_startup(settings)  # the store and the keys file, before uvicorn starts
    if problem is not None:
        sys.stderr.write(f"jacserve serve: error: {problem}\n")
        return 2
    config = dict(LOG_CONFIG)
    config["loggers"] = {k: {**v, "level": v["level"]} for k, v in LOG_CONFIG["loggers"].items()}
    level = args.log_level.upper()
    config["loggers"]["jacserve"]["level"] = level
    config["loggers"]["uvicorn"]["level"] = level
    server = uvicorn.Server(
        uvicorn.Config(
            create_app(settings),
            host=args.host,
            port=args.port,
            log_config=config,
            access_log=False,
            limit_concurrency=args.limit_concurrency,
            timeout_keep_alive=5,
            timeout_graceful_shutdown=args.graceful_timeout,
            server_header=False,
        )
    )
    server.run()
    return 0 if server.started else 1
