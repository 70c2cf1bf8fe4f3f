"""Helpers every ``jacserve`` command shares: loading the model, q, headers, notes, progress."""

from __future__ import annotations

import sys

import numpy as np

from ..core.parsing import parse_vector
from ..present import text as render

__all__ = ["crosscheck_line", "header", "joint_positions", "limits_note", "load_model", "show_progress"]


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


def joint_positions(args, robot) -> np.ndarray:
    """``--q`` as a configuration of ``robot`` (its neutral one when not given)."""
    if args.q is None:
        return robot.neutral()
    return robot.configuration(parse_vector(args.q, "--q"))


def limits_note(robot, q) -> str:
    """A note line naming the joints q puts outside their limits, or nothing."""
    out = robot.outside_limits(q)
    return f"note: q outside the limits of {', '.join(out)}\n" if out else ""


def header(robot, q, what: str) -> str:
    """The two header lines of a command's text: model, what, q and the joint names."""
    return f"{robot.name} · {what}\nq = {render.vector(q)}  ({', '.join(robot.joint_names)})"


def show_progress(args, message: str | None) -> None:
    """A one-line progress display on a terminal; silent under --json or a pipe."""
    if getattr(args, "json", False) or not sys.stderr.isatty():
        return
    sys.stderr.write("\r\033[K" + (message or ""))
    sys.stderr.flush()


def crosscheck_line(result) -> str:
    """The text line of an attached native residual (``--crosscheck``), or nothing."""
    c = getattr(result, "crosscheck", None)
    if c is None:
        return ""
    return (
        f"\ncross-check vs native: max abs error {c.max_abs_error:.2e} "
        f"(tolerance {c.tolerance:.0e} scaled) {'ok' if c.passed else 'FAILED'}"
    )
