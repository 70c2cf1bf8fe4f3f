"""The commands that are not analyses at a configuration: ``models``, ``info`` and ``transform``.

(The analyses' commands are derived from their declarations: :mod:`jacserve.cli.derived`.)
"""

from __future__ import annotations

import numpy as np

from ..core.errors import JacserveError
from ..core.parsing import parse_vector
from ..model.registry import BUNDLED, EXAMPLE_ROBOT_DATA, NOT_ARMS
from ..present import text as render
from ..usecases import commands
from .common import angle_unit, load_model


def cmd_models(args) -> tuple[dict, str]:
    """List the bundled and example-robot-data models."""
    from ..robot import load

    entries = []
    for entry in (*BUNDLED, *EXAMPLE_ROBOT_DATA):
        row = {"name": entry.name, "source": entry.source, "summary": entry.summary}
        try:
            robot = load(entry.name)
            row.update(n=robot.n, default_frame=robot.default_frame, available=True)
        except JacserveError as exc:
            row.update(n=None, default_frame=entry.default_frame, available=False, error=str(exc))
        entries.append(row)
    data = {"models": entries, "not_served": [{"name": k, "reason": v} for k, v in NOT_ARMS.items()]}
    rows = [
        [
            e["name"],
            e["source"],
            "-" if e["n"] is None else str(e["n"]),
            e["default_frame"] or "(choose)",
            e["summary"] if e["available"] else f"unavailable: {e['error']}",
        ]
        for e in entries
    ]
    text = render.table(["model", "source", "n", "default frame", "summary"], rows, align_right=False)
    text += (
        f"\n\nNot served by name (not fixed-base arms): {len(NOT_ARMS)} example-robot-data robots, "
        "e.g. " + ", ".join(list(NOT_ARMS)[:8]) + " (see --json)."
    )
    return data, text


def cmd_info(args) -> tuple[dict, str]:
    """Joints, frames and notes of a model."""
    robot = load_model(args)
    data = robot.info()
    rows = []
    deg = bool(getattr(args, "deg", False))
    for j in robot.joints:
        lo, hi = (
            (j.lower, j.upper)
            if not deg or j.type == "prismatic" or j.lower is None
            else (
                np.rad2deg(j.lower),
                np.rad2deg(j.upper),
            )
        )
        limits = "unlimited" if j.lower is None else f"[{render.fmt(lo)}, {render.fmt(hi)}]"
        rows.append([j.name, j.type, render.vector(j.axis, 4), limits, j.child, ", ".join(j.mimics) or "-"])
    text = [
        f"{robot.name}: n = {robot.n} joints, base frame {robot.base_frame!r}, "
        "default end-effector frame "
        + (repr(robot.default_frame) if robot.default_frame else "none (a tree: choose --frame)"),
        "",
        render.table(
            ["joint", "type", "axis", f"limits [{angle_unit(args)}|m]", "child link", "mimicked by"],
            rows,
            align_right=False,
        ),
        "",
        render.prose(f"frames ({len(data['frames'])}): " + ", ".join(f["name"] for f in data["frames"])),
        f"default task rows: {data['default_rows']}"
        + (" (the model's natural task)" if robot.default_rows else " (all six)"),
    ]
    if data["mimic_joints"]:
        text.append(
            "mimic joints: "
            + ", ".join(
                f"{m['name']} = {m['multiplier']:g}·{m['mimics']} + {m['offset']:g}"
                for m in data["mimic_joints"]
            )
        )
    for note in data["notes"]:
        text.append(f"note: {note}")
    return data, "\n".join(text)


def cmd_transform(args) -> tuple[object, str]:
    """6×6 twist or wrench transform from a pose T_a_b."""
    res = commands.transform(
        pose=None if args.pose is None else parse_vector(args.pose, "--pose", 6),
        matrix=None if args.matrix is None else parse_vector(args.matrix, "--matrix", 16),
        twist=None if args.twist is None else parse_vector(args.twist, "--twist", 6),
        wrench=None if args.wrench is None else parse_vector(args.wrench, "--wrench", 6),
        order=args.order,
    )
    kind = res.kind
    text = [
        f"pose T_a_b: xyz = {render.vector(res.pose['xyz'])} m, rpy = {render.vector(res.pose['rpy'])} rad",
        f"order: {res.order}",
        "",
        f"{kind} transform X (frame b's {kind} -> frame a's): {kind}_a = X {kind}_b",
        "",
        render.matrix_table(res.matrix, res.rows, res.rows),
    ]
    if res.input is not None:
        text += [
            "",
            render.table(
                ["row", f"{kind}_b", f"{kind}_a"],
                [[lab, render.fmt(a), render.fmt(b)] for lab, a, b in zip(res.rows, res.input, res.result)],
            ),
        ]
    return res, "\n".join(text)
