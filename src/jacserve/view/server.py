"""``jacserve view``'s options and runner: load the model, serve the page on loopback until Ctrl-C."""

from __future__ import annotations

import argparse
import socket
import sys

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``view`` options to ``parser``."""
    parser.add_argument(
        "model", metavar="MODEL", help="URDF path, bundled model name or example-robot-data name"
    )
    parser.add_argument("--q", help="the sliders' start, comma-separated [rad|m] (default: neutral)")
    parser.add_argument("--frame", help="end-effector frame (default: the model's tip)")
    parser.add_argument("--rows", help="task rows of the measures (default: the model's)")
    parser.add_argument("--host", default="127.0.0.1", help="interface to listen on (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=8050, help="TCP port (default 8050)")
    parser.add_argument(
        "--report-dir", default=".", metavar="DIR", help="where the report button writes (default: here)"
    )


def _cannot_listen(args) -> str:
    return f"jacserve view: error: cannot listen on {args.host}:{args.port} (in use? choose another --port)\n"


def _can_listen(host: str, port: int) -> bool:
    """Whether ``host:port`` can be bound now (checked before announcing the URL)."""
    try:
        with socket.create_server((host, port)):
            return True
    except OSError:
        return False


def run(args: argparse.Namespace) -> int:
    """Serve the view until interrupted; 0 after a clean stop, 1 if the server could not start."""
    import uvicorn

    from ..core.parsing import parse_vector
    from ..robot import load
    from .app import ViewSession, create_app

    robot = load(args.model)
    q = None if args.q is None else parse_vector(args.q, "--q")
    session = ViewSession(robot, args.frame, args.rows, args.report_dir, q)
    app = create_app(session)
    if not _can_listen(args.host, args.port):
        sys.stderr.write(_cannot_listen(args))
        return 1
    sys.stderr.write(
        f"jacserve view: {robot.name} at http://{args.host}:{args.port}/ (Ctrl-C to stop); "
        f"reports go to {args.report_dir}\n"
    )
    server = uvicorn.Server(
        uvicorn.Config(app, host=args.host, port=args.port, log_level="critical", server_header=False)
    )
    try:
        server.run()
    except SystemExit:  # uvicorn exits when it cannot bind: say it in one line of our own
        pass
    if not server.started:
        sys.stderr.write(_cannot_listen(args))
        return 1
    return 0
