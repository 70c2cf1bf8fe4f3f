"""``jacserve view MODEL``: the live page (:mod:`jacserve.view`), its parser and its run."""

from __future__ import annotations

import sys

from ..core.errors import JacserveError
from .arguments import meshes_arg, model_args
from .common import check_output_folder

__all__ = ["add_view", "run_view"]

_DEG_HELP = (
    "angles in degrees: --q read so, and the sliders of revolute joints in degrees "
    "(prismatic ones stay in metres; the page's requests and JSON stay in rad)"
)


def add_view(sub) -> None:
    """The ``view`` subcommand: the model options every analysis command has, then the view's own."""
    from ..view.server import add_arguments  # cheap: neither FastAPI nor Pinocchio at import

    p = sub.add_parser("view", help="a live page: a slider per joint, the arm in 3D, σ_min, a report button")
    model_args(p, deg_help=_DEG_HELP)  # MODEL, --xacro-arg, --package-path, --q, --deg, --frame, --json
    add_arguments(p, model=False)
    meshes_arg(p)


def run_view(args, in_cli_words=None) -> int:
    """Serve the view until interrupted (a long-running command: its own exit codes).

    ``in_cli_words(exc, args)`` words an error as the other commands do (led by its flag).
    """
    from ..view.server import run

    try:
        check_output_folder(args.report_dir, "--report-dir")  # before the model loads
        return run(args)
    except JacserveError as exc:
        sys.stderr.write(f"jacserve view: error: {in_cli_words(exc, args) if in_cli_words else exc}\n")
        return 1
    except KeyboardInterrupt:
        return 0
