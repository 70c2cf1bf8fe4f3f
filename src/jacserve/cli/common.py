"""Helpers every ``jacserve`` command shares: loading the model, q, headers, notes, units, progress.

The text helpers (headers, units under ``--deg``, the default-rows note) are
:mod:`jacserve.present.texts`'s, re-exported here for the commands.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..core.errors import InputError
from ..core.parsing import parse_vector
from ..present.texts import angle_unit, angles, crosscheck_line, header, rows_line, shown

__all__ = [
    "angle_unit",
    "angles",
    "check_output_folder",
    "check_output_path",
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
    """The model ``args.model`` names (a URDF, .xacro or MJCF path, bundled or example-robot-data name).

    A ``.xacro`` file is expanded with ``--xacro-arg NAME:=VALUE`` and ``--package-path DIR``.
    """
    from ..robot import load  # imported lazily: `jacserve --help` stays fast

    xacro_args = getattr(args, "xacro_arg", None)
    package_paths = getattr(args, "package_path", None)
    if not xacro_args and not package_paths:
        return load(args.model)
    return load(args.model, xacro_args=xacro_args, package_paths=package_paths)


def _writable_folder(folder: Path, flag: str, value: str, creates: bool) -> None:
    """Refuse ``folder`` unless files can be written in it (``creates``: or it can be made)."""
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent  # the first folder of the path that exists
    if not existing.is_dir():
        raise InputError(f"{flag} {value}: {existing} is a file, not a folder")
    if existing != folder and not creates:
        raise InputError(f"{flag} {value}: folder {folder} does not exist; create it first")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise InputError(f"{flag} {value}: folder {existing} is not writable")


def check_output_path(value: str, flag: str, creates_folders: bool = False) -> None:
    """Refuse, before any work, a file path the command could not write (one line naming ``flag``).

    Args:
        value: the path as given.
        flag: the option that gave it (``--report``).
        creates_folders: whether the command makes missing folders itself (``--junit`` does).

    Raises:
        InputError: the path is a folder, its folder does not exist (and is not made), is a file
            or is not writable, or the file exists and is not writable.
    """
    path = Path(value).expanduser()
    if path.is_dir():
        raise InputError(f"{flag} {value}: is a folder; give a file path in it")
    _writable_folder(path.absolute().parent, flag, value, creates_folders)
    if path.exists() and not os.access(path, os.W_OK):
        raise InputError(f"{flag} {value}: the file exists and is not writable")


def check_output_folder(value: str, flag: str) -> None:
    """Refuse, before any work, a folder the command could neither write in nor make."""
    path = Path(value).expanduser().absolute()
    if path.exists() and not path.is_dir():
        raise InputError(f"{flag} {value}: is a file, not a folder")
    _writable_folder(path, flag, value, creates=True)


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
