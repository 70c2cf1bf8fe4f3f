"""``jacserve view``'s options and runner: load the model, serve the page on loopback until Ctrl-C.

MODEL, its xacro options (``--xacro-arg``, ``--package-path``), ``--q``, ``--deg``, ``--frame`` and
``--json`` are the options every analysis command shares (``jacserve.cli.arguments.model_args``,
added by the CLI, with ``--no-meshes``); :func:`add_arguments` adds the view's own. The meshes are
read once, before the server listens; a mesh file that cannot be drawn is one ``warning:`` line
on stderr naming it. Under ``--deg`` the page's sliders of
revolute and continuous joints, and ``--q``'s angles, are in degrees (prismatic joints stay in
metres; the page's requests and the JSON stay in radians). ``--json`` writes one JSON line on
stdout once the server listens: ``{"url", "model", "report_dir", "degrees"}``.
"""

from __future__ import annotations

import argparse
import json
import socket
import sys

from ..core.listening import listen_problem

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser, model: bool = True) -> None:
    """Add the ``view`` options to ``parser``.

    Args:
        parser: the ``view`` subcommand's parser.
        model: also add MODEL, ``--q`` and ``--frame`` (``False``: the caller added them, with the
            xacro options and ``--deg``, as every analysis command has them).
    """
    if model:
        parser.add_argument(
            "model",
            metavar="MODEL",
            help="URDF, .xacro or MJCF .xml path, bundled or example-robot-data name",
        )
        parser.add_argument("--q", help="the sliders' start, comma-separated [rad|m] (default: neutral)")
        parser.add_argument("--frame", help="end-effector frame (default: the model's tip)")
    parser.add_argument("--rows", help="task rows of the measures (default: the model's)")
    parser.add_argument("--host", default="127.0.0.1", help="interface to listen on (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=8050, help="TCP port (default 8050; 0: any free port)")
    parser.add_argument(
        "--report-dir",
        default=".",
        metavar="DIR",
        help="where the report button writes (default: ., the current folder)",
    )


def _cannot_listen(host: str, port: int) -> str:
    """The one line for a server that did not start listening (another process took the port)."""
    return f"jacserve view: error: cannot listen on {host}:{port} (in use? choose another --port)\n"


def _free_port(host: str) -> int:
    """A port free on ``host`` now (``--port 0``: the URL announced is the one served)."""
    try:
        with socket.create_server((host, 0), family=socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
            return int(s.getsockname()[1])
    except OSError:
        return 0  # the host itself cannot be bound: listen_problem says why


def _load(args: argparse.Namespace):
    """The model, with the xacro options when given (``.xacro`` MODELs only)."""
    from ..robot import load

    xacro_args = getattr(args, "xacro_arg", None)
    package_paths = getattr(args, "package_path", None)
    if not xacro_args and not package_paths:
        return load(args.model)
    return load(args.model, xacro_args=xacro_args, package_paths=package_paths)


def _start_q(args: argparse.Namespace, robot):
    """``--q`` in SI units: its angles read in degrees under ``--deg``; ``None`` without ``--q``."""
    from ..core.parsing import parse_vector

    if args.q is None:
        return None
    angular = [j.type != "prismatic" for j in robot.joints]
    return parse_vector(args.q, "--q", degrees=bool(getattr(args, "deg", False)), angular=angular)


def run(args: argparse.Namespace) -> int:
    """Serve the view until interrupted.

    Returns:
        0 after a clean stop, 1 if the model cannot be served or the port bound, 2 for a bad
        option (a port outside 0-65535).
    """
    import uvicorn

    from .app import ViewSession, create_app

    if not 0 <= args.port <= 65535:
        sys.stderr.write(
            f"jacserve view: error: --port {args.port} is not a TCP port; "
            "valid ports: 1-65535 (0: any free port)\n"
        )
        return 2
    problem = listen_problem(args.host, args.port)  # before the model loads: a busy port, a foreign host
    if problem is not None:
        sys.stderr.write(f"jacserve view: error: {problem}\n")
        return 1
    robot = _load(args)
    degrees = bool(getattr(args, "deg", False))
    session = ViewSession(
        robot,
        args.frame,
        args.rows,
        args.report_dir,
        _start_q(args, robot),
        degrees=degrees,
        meshes=not getattr(args, "no_meshes", False),
    )
    sys.stderr.writelines(f"warning: {line}\n" for line in session.mesh_warnings)
    app = create_app(session)
    host = args.host
    port = args.port or _free_port(host)
    problem = listen_problem(host, port)  # again: the model took a while, the port may be taken now
    if problem is not None:
        sys.stderr.write(f"jacserve view: error: {problem}\n")
        return 1
    url = f"http://{host}:{port}/"
    sys.stderr.write(
        f"jacserve view: {robot.name} at {url} (Ctrl-C to stop); reports go to {args.report_dir}\n"
    )
    if getattr(args, "json", False):
        line = {"url": url, "model": robot.name, "report_dir": str(args.report_dir), "degrees": degrees}
        sys.stdout.write(json.dumps(line) + "\n")
        sys.stdout.flush()
    server = uvicorn.Server(
        uvicorn.Config(app, host=host, port=port, log_level="critical", server_header=False)
    )
    try:
        server.run()
    except SystemExit:  # uvicorn exits when it cannot bind: say it in one line of our own
        pass
    if not server.started:
        sys.stderr.write(_cannot_listen(host, port))
        return 1
    return 0
