"""Helpers every ``jacserve`` command shares: loading the model, q, headers, notes, units, progress."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np

from ..core.parsing import parse_vector
from ..present import text as render

__all__ = [
    "angle_unit",
    "angles",
    "crosscheck_line",
    "header",
    "joint_positions",
    "joint_rates",
    "load_model",
    "progress",
    "progress_enabled",
    "rows_line",
    "shown",
]


def load_model(args):
    """The model ``args.model`` names (a URDF or .xacro path, bundled or example-robot-data name).

    A ``.xacro`` file is expanded with ``--xacro-arg NAME:=VALUE`` and ``--package-path DIR``.
    """
    from ..robot import load  # imported lazily: `jacserve --help` stays fast

    xacro_args = getattr(args, "xacro_arg", None)
    package_paths = getattr(args, "package_path", None)
    if not xacro_args and not package_paths:
        return load(args.model)
    return load(args.model, xacro_args=xacro_args, package_paths=package_paths)


def _angular(robot) -> list[bool]:
    """Which joint variables are angles (revolute, continuous), not lengths (prismatic)."""
    return [j.type != "prismatic" for j in robot.joints]


def joint_positions(args, robot) -> np.ndarray:
    """``--q`` as a configuration of ``robot`` (its neutral one when not given).

    With ``--deg`` the angles of ``--q`` are in degrees (prismatic joints stay in metres); the
    result is always in radians, as every library call and the JSON take it.
    """
    if args.q is None:
        return robot.neutral()
    deg = bool(getattr(args, "deg", False))
    return robot.configuration(parse_vector(args.q, "--q", degrees=deg, angular=_angular(robot)))


def joint_rates(args, robot, text: str, flag: str = "--qdot", what: str = "qdot") -> np.ndarray:
    """A joint-space vector (``--qdot``, ``--secondary``) in rad/s, from degrees/s under ``--deg``."""
    deg = bool(getattr(args, "deg", False))
    return robot.configuration(parse_vector(text, flag, degrees=deg, angular=_angular(robot)), what=what)


def shown(args, robot, values, per_joint: bool = True) -> np.ndarray:
    """Joint values (positions, rates, accelerations) as shown: angles in degrees under ``--deg``.

    Prismatic joints stay in metres; with ``per_joint=False`` every value is an angle.
    """
    values = np.asarray(values, dtype=float)
    if not getattr(args, "deg", False):
        return values
    mask = np.array(_angular(robot)) if per_joint else np.ones(values.size, bool)
    return np.where(mask, np.rad2deg(values), values)


def angles(args, robot, values, digits: int = 6, per_joint: bool = True) -> str:
    """Joint values as text: ``(a, b)`` in rad|m, or with ``--deg`` the angles in degrees."""
    return render.vector(shown(args, robot, values, per_joint), digits)


def angle_unit(args) -> str:
    """``deg`` under ``--deg``, else ``rad``."""
    return "deg" if getattr(args, "deg", False) else "rad"


def header(robot, q, what: str, args=None) -> str:
    """The two header lines of a command's text: model, what, q (in ``--deg`` if asked) and the joints."""
    unit = angle_unit(args) if args is not None else "rad"
    shown = angles(args, robot, q) if args is not None else render.vector(q)
    return f"{robot.name} · {what}\nq = {shown} [{unit}|m]  ({', '.join(robot.joint_names)})"


def rows_line(robot, rows, frame: str | None) -> str | None:
    """The line that says which default rows were used, and how to change them (CLI words)."""
    from ..usecases.commands import default_rows_kind

    kind = default_rows_kind(robot, rows, frame)
    if kind == "model":
        return (
            f"rows {robot.default_rows}: the default of {robot.name} (its natural task); "
            "--rows all for all six"
        )
    if kind == "planar":
        return (
            "note: this arm is planar (it moves only vx, vy, wz) and all six rows are analysed; a "
            "singularity in its plane need not lower the rank. Add --rows vx,vy (the bundled planar "
            "arms' default) or --rows planar (vx,vy,wz)"
        )
    return None


def progress_enabled(args) -> bool:
    """Whether to show progress: on a terminal (stderr), and never under ``--json``."""
    return not getattr(args, "json", False) and sys.stderr.isatty()


@contextmanager
def progress(args, description: str) -> Iterator[Callable[..., None]]:
    """A progress bar (rich) on stderr while the block runs; silent off a terminal and under --json.

    Yields ``update(done, total, note=None)``; the bar disappears when the block ends.
    """
    if not progress_enabled(args):
        yield lambda done, total, note=None: None
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    bar = Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        TextColumn("{task.fields[note]}"),
        console=Console(file=sys.stderr, force_terminal=True),
        transient=True,
    )
    task = bar.add_task(description, total=None, note="")
    bar.start()

    def update(done: int, total: int | None, note: str | None = None) -> None:
        bar.update(task, completed=done, total=total, note=note or "")

    try:
        yield update
    finally:
        bar.stop()


def crosscheck_line(result) -> str:
    """The text line of an attached native residual (``--crosscheck``), or nothing."""
    c = getattr(result, "crosscheck", None)
    if c is None:
        return ""
    return (
        f"\ncross-check vs native: max abs error {c.max_abs_error:.2e} "
        f"(tolerance {c.tolerance:.0e} scaled) {'ok' if c.passed else 'FAILED'}"
    )
