"""The ``jacserve`` command line: parser built apart from ``main``, dispatch by table.

Every analysis command takes a MODEL (URDF, .xacro or MJCF .xml path, bundled or example-robot-data name),
``--q`` (comma-separated joint positions [rad or m] in the model's joint order; ``pi``
multiples such as ``-pi/2`` are accepted, and ``(0.3, 0.9)``, ``[0.3,0.9]`` or a trailing comma),
``--deg`` (angles in degrees, in and out; the JSON stays in SI radians), ``--frame``, ``--json``
and ``--wide`` (tables wider than 100 columns instead of cut into blocks). Errors are one line
on stderr and exit code 1 (2 for a malformed command line); never a traceback for user error.
Progress bars (rich) show on a terminal for long steps, never off one nor under ``--json``.

A command line builds the parser of its own subcommand alone and imports that command's module
alone (:func:`get_argument_parser` with ``command``): ``jacserve jacobian`` never imports the
benchmarks, the service or the reports. ``jacserve``, ``jacserve --help`` or an unknown command build
the whole parser.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from .. import __version__
from ..core.errors import JacserveError
from ..core.parsing import parse_vector
from ..core.results import jsonable
from ..present import text as render
from ..usecases.catalog import analyses
from ..usecases.declarations import ROWS, Analysis, Kind
from . import derived
from .arguments import DEG_HELP as _DEG_HELP
from .arguments import MODEL_HELP as _MODEL_HELP
from .arguments import meshes_arg as _meshes_arg
from .arguments import model_args as _model_args
from .arguments import xacro_args as _xacro_args
from .common import check_output_path

__all__ = ["COMMANDS", "commands", "get_argument_parser", "main", "parse_vector"]  # noqa: F822

#: The other commands' flags whose value may start with "-" (a vector such as -1,2): transform's.
_OTHER_VECTOR_OPTIONS = ("--pose", "--matrix")
_VECTOR_KINDS = frozenset(
    {Kind.JOINT_POSITIONS, Kind.JOINT_RATES, Kind.JOINT_EFFORTS, Kind.TASK_VECTOR, Kind.WRENCH, Kind.VECTOR3}
)

_ROWS_HELP = ROWS.described("cli")  # the declared task rows, as every analysis command says them


class _Formatter(argparse.HelpFormatter):
    """argparse's help formatter, the terminal's width found as :func:`shutil.get_terminal_size` finds it.

    argparse makes one for every flag it adds, and its own would import :mod:`shutil` (and with it
    zlib, bz2 and lzma) for the width: a few milliseconds of every command's start-up.
    """

    def __init__(self, prog, indent_increment=2, max_help_position=24, width=None) -> None:
        super().__init__(
            prog, indent_increment, max_help_position, _terminal_columns() - 2 if width is None else width
        )


def _terminal_columns() -> int:
    """The terminal's width in columns: ``COLUMNS`` if a positive number, else stdout's terminal, else 80."""
    try:
        columns = int(os.environ["COLUMNS"])
    except (KeyError, ValueError):
        columns = 0
    if columns <= 0:
        try:
            columns = os.get_terminal_size(sys.__stdout__.fileno()).columns
        except (AttributeError, ValueError, OSError):
            columns = 0
    return columns or 80


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (and whose help is formatted by :class:`_Formatter`)."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", _Formatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message} (see {self.prog} --help)\n")
        raise SystemExit(2)


#: The commands that are not declared analyses (those are derived: :mod:`jacserve.cli.derived`), each
#: the function ``cmd_<name>`` of its module (:func:`_other_command`), imported when it runs.
_OTHER_COMMANDS = (
    "models",
    "info",
    "transform",
    "check",
    "analyze",
    "sweep",
    "bench",
    "snapshot",
    "regress",
    "diff",
)


def _other_command(name: str) -> Callable[[argparse.Namespace], tuple[dict, str]]:
    """The function of the command ``name`` of :data:`_OTHER_COMMANDS` (its module imported now)."""
    if name in ("models", "info", "transform"):
        from . import commands_basic as module
    elif name in ("check", "sweep", "bench"):
        from . import commands_batch as module
    elif name == "analyze":
        from . import commands_analyze as module
    elif name in ("snapshot", "regress", "diff"):
        from . import commands_regress as module
    else:
        raise KeyError(name)
    return getattr(module, f"cmd_{name}")


def _singularity(args: argparse.Namespace) -> tuple[dict, str]:
    """``jacserve singularity``: the analysis at q, and --scan / --grid / --plot (imported when it runs)."""
    from .commands_singularity import cmd_singularity

    return cmd_singularity(args)


derived.CUSTOM["singularity"] = _singularity


def commands() -> dict[str, Callable[[argparse.Namespace], tuple[dict, str]]]:
    """Every subcommand's function, by name: the declared analyses and the others."""
    out = {name: _other_command(name) for name in _OTHER_COMMANDS}
    for name, analysis in analyses().items():
        out[name] = functools.partial(derived.run_command, analysis)
    return out


def _command(name: str) -> Callable[[argparse.Namespace], tuple[dict, str]]:
    """The function of the subcommand ``name`` alone (what :func:`commands` has under that name)."""
    analysis = analyses().get(name)
    if analysis is not None:
        return functools.partial(derived.run_command, analysis)
    return _other_command(name)


def __getattr__(name: str):
    """``COMMANDS``: :func:`commands`, for scripts written against the old table."""
    if name == "COMMANDS":
        return commands()
    raise AttributeError(name)


# ---------------------------------------------------------------------------------------- the parser
def _add_models(sub) -> None:
    """The ``models`` subcommand."""
    p = sub.add_parser("models", help="bundled and example-robot-data models")
    p.add_argument("--json", action="store_true", help="machine-readable JSON on stdout")


def _add_info(sub) -> None:
    """The ``info`` subcommand."""
    p = sub.add_parser("info", help="joints (name, type, axis, limits), frames, n, default rows")
    _model_args(p, q=False)
    p.add_argument("--deg", action="store_true", help="angle limits in degrees (JSON stays in rad)")


def _add_check(sub) -> None:
    """The ``check`` subcommand."""
    p = sub.add_parser("check", help="Pinocchio vs native vs finite differences (regression tests)")
    p.add_argument("model", metavar="MODEL", nargs="?", help=f"{_MODEL_HELP}; or use --all")
    p.add_argument("--all", action="store_true", help="every bundled and example-robot-data arm")
    p.add_argument("--samples", type=int, default=20, help="random configurations per model (default 20)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--json", action="store_true", help="machine-readable JSON on stdout")
    p.add_argument(
        "--junit", metavar="FILE.xml", help="write a JUnit report: one test case per quantity (and model)"
    )
    _xacro_args(p)


def _add_analyze(sub) -> None:
    """The ``analyze`` subcommand."""
    p = sub.add_parser("analyze", help="the main job: everything at one configuration, --report FILE.html")
    p.add_argument("model", metavar="MODEL", help=_MODEL_HELP)
    p.add_argument(
        "--q", help="joint positions as for the other commands, or random[:SEED] (default: neutral)"
    )
    p.add_argument("--deg", action="store_true", help=_DEG_HELP)
    p.add_argument("--frame", help="end-effector frame (default: the model's tip)")
    p.add_argument("--rows", help=_ROWS_HELP)
    p.add_argument("--qdot", help="joint rates for the velocity section")
    p.add_argument("--wrench", help="tip wrench fx,fy,fz,nx,ny,nz (default: a unit force along each axis)")
    p.add_argument("--report", metavar="FILE.html", help="write a self-contained HTML report with plots")
    p.add_argument("--map", metavar="J1,J2", help="joints of the report's manipulability map")
    _meshes_arg(p)
    p.add_argument("--json", action="store_true", help="machine-readable JSON on stdout")
    _xacro_args(p)


def _add_sweep(sub) -> None:
    """The ``sweep`` subcommand."""
    p = sub.add_parser("sweep", help="Jacobian measures over a joint grid or random samples, chunked, Dask")
    p.add_argument("model", metavar="MODEL", help=_MODEL_HELP)
    p.add_argument("--frame", help="end-effector frame (default: the model's tip)")
    p.add_argument("--rows", help=_ROWS_HELP)
    p.add_argument("--q", help="where the joints not swept are held [rad|m] (default: neutral)")
    p.add_argument(
        "--grid", help="JOINT=start:stop:count,… (pi allowed), e.g. joint1=-pi:pi:121,joint2=-pi:pi:121"
    )
    p.add_argument(
        "--deg",
        action="store_true",
        help="angles of --q and --grid in degrees, and shown so; JSON stays in rad",
    )
    p.add_argument("--samples", type=int, help="N random configurations within the limits")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument(
        "--measure",
        default="manipulability,sigma_min,condition,rank",
        help="comma-separated: manipulability, sigma_min, sigma_max, condition, inverse_condition, "
        "rank, det, manipulability_translation, manipulability_rotation; or all "
        "(default: manipulability,sigma_min,condition,rank)",
    )
    p.add_argument("--out", required=True, help="RESULT.npz or RESULT.parquet")
    p.add_argument("--chunk", type=int, default=10_000, help="configurations per chunk (default 10000)")
    p.add_argument("--scheduler", help="run on a Dask cluster: tcp://HOST:PORT")
    p.add_argument("--cluster", help="run on a local Dask cluster: local or local:WORKERS")
    p.add_argument("--resume", action="store_true", help="continue an interrupted sweep from OUT.parts")
    p.add_argument("--keep-parts", action="store_true", help="keep OUT.parts after writing OUT")
    p.add_argument(
        "--yes",
        action="store_true",
        help="run a large sweep without asking (above 1e7 configurations, 1 GB or 10 minutes "
        "estimated, a terminal asks and anything else refuses without --yes)",
    )
    p.add_argument("--json", action="store_true", help="machine-readable JSON on stdout")
    _xacro_args(p)


def _add_bench(sub) -> None:
    """The ``bench`` subcommand."""
    from . import bench  # cheap: neither numba nor pinocchio at import

    p = sub.add_parser(
        "bench", help="Jacobian throughput of every path (Pinocchio, native, fast), one process"
    )
    bench.add_arguments(p)


def _add_serve(sub) -> None:
    """The ``serve`` subcommand."""
    from ..service.server import add_arguments as add_serve_arguments  # cheap: no FastAPI at import

    p = sub.add_parser("serve", help="the HTTP service (FastAPI + uvicorn), models kept in SQLite")
    add_serve_arguments(p)


def _add_transform(sub) -> None:
    """The ``transform`` subcommand."""
    p = sub.add_parser("transform", help="6×6 twist/wrench transform from a pose T_a_b")
    p.add_argument("--pose", help="x,y,z,roll,pitch,yaw of frame b in frame a [m, rad] (URDF rpy)")
    p.add_argument("--matrix", help="the 4×4 T_a_b, 16 numbers row-major")
    p.add_argument("--twist", help="a twist of frame b, 6 numbers in --order")
    p.add_argument("--wrench", help="a wrench at frame b, 6 numbers in --order (force first if linear-first)")
    p.add_argument(
        "--order",
        default="linear-first",
        choices=["linear-first", "angular-first"],
        help="the 6-vectors' order: linear-first [v; ω] / [f; n] or angular-first [ω; v] / [n; f] "
        "(default: linear-first)",
    )
    p.add_argument("--json", action="store_true", help="machine-readable JSON on stdout")


def _add_regress_command(name: str) -> Callable[[Any], None]:
    """The builder of ``snapshot``, ``regress`` or ``diff`` (:mod:`.commands_regress`, imported on use)."""

    def add(sub) -> None:
        from . import commands_regress

        getattr(commands_regress, f"add_{name}")(sub)

    return add


def _add_view(sub) -> None:
    """The ``view`` subcommand (:mod:`.commands_view`)."""
    from .commands_view import add_view

    add_view(sub)


#: The builders of the subcommands that are not declared analyses, by name; ``jacserve --help`` lists
#: models and info, then the declared analyses, then the others in this order.
_BUILDERS: dict[str, Callable[[Any], None]] = {
    "models": _add_models,
    "info": _add_info,
    "check": _add_check,
    "analyze": _add_analyze,
    "sweep": _add_sweep,
    "bench": _add_bench,
    "snapshot": _add_regress_command("snapshot"),
    "regress": _add_regress_command("regress"),
    "diff": _add_regress_command("diff"),
    "serve": _add_serve,
    "transform": _add_transform,
    "view": _add_view,
}
_BEFORE_ANALYSES = ("models", "info")


def get_argument_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The ``jacserve`` parser: every subcommand, or ``command``'s alone.

    ``command``: a subcommand's name (a declared analysis or another command): the parser has that
    subcommand alone, with the same flags, help and errors as in the full parser, and the other
    commands' modules stay unimported (what :func:`main` parses a command line with). ``None`` or a
    name that is no subcommand: every subcommand (whose error lists them).
    """
    parser = _Parser(prog="jacserve", description="Velocity and static-force analysis of URDF arms.")
    parser.add_argument("--version", action="version", version=f"jacserve {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    declared = analyses()
    if command in declared:
        derived.add_command(sub, declared[command])
    elif command in _BUILDERS:
        _BUILDERS[command](sub)
    else:
        _add_all(sub, declared)
    for name, p in sub.choices.items():
        if name != "serve":
            p.add_argument("--wide", action="store_true", help=_WIDE_HELP.get(name, _WIDE_HELP[None]))
    return parser


#: ``--wide``'s help, by command: what it does there.
_WIDE_HELP = {
    None: "let tables run wider than 100 columns (default: cut into blocks that fit)",
    "view": "no effect: the page prints no table (it fits its window); accepted as by every command",
}


def _add_all(sub, declared: Mapping[str, Analysis]) -> None:
    """Every subcommand, in the order ``jacserve --help`` lists them."""
    for name in _BEFORE_ANALYSES:
        _BUILDERS[name](sub)
    for analysis in declared.values():
        derived.add_command(sub, analysis)
    for name, add in _BUILDERS.items():
        if name not in _BEFORE_ANALYSES:
            add(sub)


def _command_of(argv: Sequence[str]) -> str | None:
    """The subcommand a command line names: its first word, unless that is an option (``--help``)."""
    return argv[0] if argv and not argv[0].startswith("-") else None


def _vector_options() -> set[str]:
    """The flags whose value is a vector of numbers (declared, and the other commands')."""
    declared = {p.option for a in analyses().values() for p in a.params if p.kind in _VECTOR_KINDS}
    return declared | set(_OTHER_VECTOR_OPTIONS)


def _join_vector_values(argv: Sequence[str]) -> list[str]:
    """Let ``--q -1,2`` through argparse (which takes ``-1,2`` for an option) as ``--q=-1,2``."""
    vectors = _vector_options()
    out: list[str] = []
    it = iter(range(len(argv)))
    for i in it:
        arg = argv[i]
        if arg in vectors and i + 1 < len(argv) and argv[i + 1].startswith("-"):
            out.append(f"{arg}={argv[i + 1]}")
            next(it, None)
        else:
            out.append(arg)
    return out


def _in_cli_words(exc: JacserveError, args=None) -> str:
    """The error's one line, led by the flag it is about (the library names the argument, not the flag)."""
    message = str(exc)
    flag = _flags().get(_frame_flag(exc, args) or exc.field or "")
    flag = _COMMAND_FLAGS.get((getattr(args, "command", None), exc.field), flag)
    if flag is None or message.startswith(flag):
        return message
    return f"{flag}: {message}"


def _frame_flag(exc: JacserveError, args) -> str | None:
    """Which frame argument an unknown-frame error is about: the library says ``frame`` for all."""
    if exc.field != "frame" or args is None:
        return None
    for name in ("expressed_in", "wrench_frame"):
        value = getattr(args, name, None)
        if value is not None and value != getattr(args, "frame", None) and f"frame {value!r}" in str(exc):
            return name
    return None


#: The other commands' arguments: Python API name -> the CLI flag that sets it.
_OTHER_FLAGS = {
    name: "--" + name.replace("_", "-")
    for name in (
        "samples",
        "seed",
        "grid",
        "steps",
        "pose",
        "matrix",
        "order",
        "chunk",
        "measure",
        "twist",
        "wrench",
    )
}
_OTHER_FLAGS.update(xacro_args="--xacro-arg", package_paths="--package-path")


def _flags() -> dict[str, str]:
    """Python API argument name -> the CLI flag that sets it (the declared ones from their declarations)."""
    out = dict(_OTHER_FLAGS)
    for analysis in analyses().values():
        out.update({p.name: p.option for p in analysis.params})
    return out


#: (command, API argument name) -> the flag where one command spells it differently.
_COMMAND_FLAGS = {("singularity", "samples"): "--scan"}


#: The files each command writes: (dest, flag, whether it makes missing folders itself).
_OUTPUTS = {
    "analyze": (("report", "--report", False),),
    "singularity": (("plot", "--plot", False),),
    "check": (("junit", "--junit", True),),
    "regress": (("junit", "--junit", True),),
    "sweep": (("out", "--out", False),),
    "snapshot": (("out", "--out", False),),
    "bench": (("plot", "--plot", False),),
}


def _check_outputs(args) -> None:
    """Refuse, before the command does any work, an output path it could not write."""
    for dest, flag, creates in _OUTPUTS.get(args.command, ()):
        value = getattr(args, dest, None)
        if value:
            check_output_path(value, flag, creates_folders=creates)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; return the exit code."""
    argv = _join_vector_values(list(sys.argv[1:] if argv is None else argv))
    parser = get_argument_parser(_command_of(argv))
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    if args.command == "serve":  # long-running: its own exit codes and logging
        from ..service.server import run as serve

        try:
            return serve(args)
        except JacserveError as exc:
            sys.stderr.write(f"jacserve serve: error: {exc}\n")
            return 1
    if args.command == "view":  # long-running, like serve
        from .commands_view import run_view

        return run_view(args, _in_cli_words)
    try:
        render.WIDE = bool(getattr(args, "wide", False))
        _check_outputs(args)
        with _batches(args.command):
            data, text, *code = _command(args.command)(args)
        out = _json_text(args, data) if getattr(args, "json", False) else render.fit(text)
        if not getattr(args, "json", False):  # text mode: the result's warnings on stderr, one a line
            warned = data.get("warnings") if isinstance(data, dict) else getattr(data, "warnings", None)
            sys.stderr.writelines(f"warning: {line}\n" for line in warned or ())
        sys.stdout.write(out + "\n")
        sys.stdout.flush()
        if code and code[0]:
            return code[0]
    except JacserveError as exc:
        sys.stderr.write(f"jacserve {args.command}: error: {_in_cli_words(exc, args)}\n")
        return 1
    except BrokenPipeError:  # e.g. `jacserve models | head`
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except OSError as exc:  # a path the user gave cannot be read or written
        where = f": {exc.filename}" if exc.filename else ""
        sys.stderr.write(f"jacserve {args.command}: error: {exc.strerror or exc}{where}\n")
        return 1
    except KeyboardInterrupt:
        sys.stderr.write("jacserve: interrupted\n")
        return 130
    except Exception as exc:  # a bug, not a user error: one line unless debugging
        if os.environ.get("JACSERVE_DEBUG"):
            raise
        sys.stderr.write(
            f"jacserve {args.command}: internal error: {type(exc).__name__}: {exc} "
            "(set JACSERVE_DEBUG=1 for a traceback, and please report it)\n"
        )
        return 3
    finally:
        render.WIDE = False
    return 0


#: The cyclic collector's first threshold while a short-lived command runs (CPython's default: 700
#: allocations). A command at one configuration allocates many objects that live until it ends (the
#: modules it imports, matplotlib's artists, plotly's traces), so frequent young collections find
#: little to free: about 350 collections and 0.1 s of a UR5 report's 2.3 s CPU, 4 and 0.03 s with
#: this threshold (the peak memory no higher). Cyclic garbage is still collected, less often.
_SHORT_LIVED_GC_THRESHOLD = 50_000


@contextlib.contextmanager
def _fewer_collections():
    """Within the block, the collector's first threshold is :data:`_SHORT_LIVED_GC_THRESHOLD`."""
    import gc

    before = gc.get_threshold()
    gc.set_threshold(max(before[0], _SHORT_LIVED_GC_THRESHOLD), *before[1:])
    try:
        yield
    finally:
        gc.set_threshold(*before)


@contextlib.contextmanager
def _batches(command: str):
    """How the command runs: as a short-lived process for the analyses at one configuration.

    The declared analyses (``singularity --scan`` included) and ``analyze`` run in
    :func:`jacserve.kinematics.jacobian.short_lived` (their batches are small, and loading numba's
    kernels for them would cost more than it saves) and with fewer young collections
    (:data:`_SHORT_LIVED_GC_THRESHOLD`). The others (``check``, which checks the kernel, ``sweep``,
    ``bench``, …) run as a library call does.
    """
    if command != "analyze" and command not in analyses():
        yield
        return
    from ..kinematics.jacobian import short_lived

    with short_lived(), _fewer_collections():
        yield


def _json_text(args, data) -> str:
    """The ``--json`` output (:mod:`json` imported on use: a text command never writes JSON)."""
    import json

    return json.dumps(_json(args, data), indent=2)


def _json(args, data):
    """The JSON of a result; under ``--deg`` it says that its values stay in SI radians."""
    out = jsonable(data)
    if getattr(args, "deg", False) and isinstance(out, dict):
        out["units"] = "SI: angles in rad, rates in rad/s (--deg changes the text only)"
    return out


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
