"""``jacserve singularity``: the analysis at q, and the scan (``--scan``, ``--grid``, ``--plot``).

With a scan, the text keeps the two apart: a one-line summary of the configuration the scan holds
its other joints at (labelled as such, not a finding), then the scan's own table of singular
configurations, each with its kind (boundary or interior) and location (wrist, elbow, shoulder).
"""

from __future__ import annotations

import numpy as np

from ..core.errors import InputError
from ..present import text as render
from ..usecases import commands
from .common import angle_unit, angles, header, joint_positions, load_model, progress, rows_line


def cmd_singularity(args) -> tuple[dict, str]:
    """Singularity analysis at q, and optionally a scan for singular configurations."""
    _check_scan_options(args)  # before any work: a scan that could not end as asked is refused now
    robot = load_model(args)
    q = joint_positions(args, robot)
    res = commands.singularity(
        robot,
        q,
        args.frame,
        args.rows,
        args.expressed_in,
        args.tol,
        gradient=getattr(args, "gradient", False),
    )
    data = res.to_dict()
    scanning = args.scan is not None or args.grid is not None or args.plot is not None
    note = rows_line(robot, args.rows, res.frame)
    if scanning:
        text = [
            header(robot, q, f"singularity scan, rows {','.join(res.rows)} (conventional form)", args),
            *([render.prose(note)] if note else []),
            "",
            render.prose(_at_q_summary(args, res)),
            "",
            _scan(args, robot, q, data),
        ]
    else:
        text = _at_q(args, robot, q, res)
        if note:
            text.insert(2, render.prose(note))
    return data, "\n".join(text)


def _check_scan_options(args) -> None:
    """``--scan`` with ``--grid``, or ``--plot`` with a random scan: refused in one line."""
    if args.grid is not None and args.scan is not None:
        raise InputError("give --scan N (random samples) or --grid J1,J2, not both")
    if args.plot is not None and args.scan is not None:
        raise InputError("--plot draws a grid scan: add --grid J1,J2 (or drop --scan)")


def _case_line(res) -> str:
    n = len(res.moving_joints) or len(res.joints)
    moving = "" if n == len(res.joints) else f" joints that move {res.frame}"
    return (
        f"frame {res.frame} · expressed in {res.expressed_in} · case {res.case} "
        f"(m = {len(res.rows)}, n = {n}{moving})"
    )


def _at_q(args, robot, q, res) -> list[str]:
    """The full analysis at q."""
    text = [
        header(robot, q, f"singularity analysis, rows {','.join(res.rows)} (conventional form)", args),
        _case_line(res),
        "",
        render.kv(
            [
                ("rank", f"{res.rank} (tolerance {res.tolerance:.1e} on the scaled σ)"),
                ("singular", f"{res.singular}" + (f" — {_kind(res.kind, res.location)}" if res.kind else "")),
                ("singular values", render.vector(res.singular_values)),
                ("det J", "n/a (not square)" if res.det is None else render.fmt(res.det)),
                ("manipulability", render.fmt(res.manipulability)),
                (
                    "condition number",
                    render.condition(res.condition_number)
                    + f" (inverse {render.fmt(res.inverse_condition)})",
                ),
            ]
        ),
    ]
    if res.manipulability_gradient is not None:
        grad = res.manipulability_gradient
        text.append(
            "manipulability gradient ∂w/∂q: "
            + (
                "undefined at a singularity (w = 0 is not differentiable there)"
                if np.isnan(grad).any()
                else ", ".join(f"{j} {render.fmt(g)}" for j, g in zip(res.joints, grad))
            )
        )
    for name, block in (
        ("translation (v rows, m/rad)", res.translation),
        ("rotation (ω rows, rad/rad)", res.rotation),
    ):
        if block is not None:
            text.append(
                f"{name}: σ = {render.vector(block.singular_values)}, "
                f"manipulability {render.fmt(block.manipulability)}, "
                f"condition {render.condition(block.condition_number)}"
            )
    if res.singular:
        text.append("")
        text += [f"lost task direction: {d.text}" for d in res.lost_directions]
        text += [f"joint motion that moves nothing: {d.text}" for d in res.null_motions]
        text += [
            f"second-order test along {r['direction']}: {r['verdict']} "
            f"(eigenvalues {render.vector(r['eigenvalues'])})"
            for r in res.second_order
        ]
        text.append(f"kind: {res.kind} ({res.kind_method})")
        if res.location:
            text.append(f"location: {res.location} (dependent joint axes: {', '.join(res.dependent_joints)})")
        if res.collinear_axes:
            text.append("collinear joint axes: " + "; ".join(f"{a} and {b}" for a, b in res.collinear_axes))
        if res.parallel_axes:
            text.append("parallel joint axes: " + "; ".join(f"{a} and {b}" for a, b in res.parallel_axes))
    return text


def _kind(kind: str | None, where: str | None) -> str:
    """``interior, wrist``: the kind and, when named, the location."""
    return ", ".join(x for x in (kind, where) if x) or "-"


def _at_q_summary(args, res) -> str:
    """One labelled line on the configuration the scan starts from: context, not a finding."""
    given = "the given --q" if args.q is not None else "the neutral q (no --q given)"
    role = "the other joints are held at" if args.grid or args.scan is None else "the scan does not use"
    state = f"singular ({_kind(res.kind, res.location)})" if res.singular else "not singular"
    return (
        f"at {given}, which {role}: {state}, rank {res.rank}, σ_min {render.fmt(res.singular_values[-1])}"
        " (`jacserve singularity` without --scan/--grid for the full analysis)"
    )


def _scan(args, robot, q, data: dict) -> str:
    from ..analysis.scan import scan

    frame = robot.resolve_frame(args.frame)
    grid = None
    if args.grid is not None:
        grid = tuple(t.strip() for t in args.grid.split(","))
    elif args.scan is None:  # --plot alone: a grid over two joints
        names = robot.joint_names
        grid = (names[0], names[1]) if robot.n == 2 else (names[1], names[2]) if robot.n > 2 else None
        if grid is None:
            raise InputError("a manipulability map needs at least two joints")
    with progress(args, "refining candidates") as update:
        res = scan(
            robot,
            q,
            frame,
            rows=args.rows or robot.default_rows,
            expressed_in=args.expressed_in,
            grid=grid,
            steps=args.steps,
            samples=2000 if args.scan is None else args.scan,
            seed=args.seed,
            max_points=args.max_points,
            tol=args.tol,
            progress=update,
        )
    data["scan"] = res.to_dict()
    text = [render.prose(_scan_heading(args, res, grid)), _points_table(args, robot, res)]
    if args.plot is not None:
        text.append(_plot(args, robot, q, frame, res, data))
    return "\n".join(text)


def _scan_heading(args, res, grid) -> str:
    what = (
        f"grid {grid[0]} × {grid[1]} ({args.steps}×{args.steps})" if grid else f"{res.samples} random samples"
    )
    return (
        f"scan over {what}: {res.candidates} candidates below scaled σ_min/σ_max {res.threshold}; "
        f"{len(res.points)} distinct singular configurations found, refined and classified "
        f"(at most --max-points {args.max_points}):"
    )


def _points_table(args, robot, res) -> str:
    """The scan's findings: q, σ_min, kind and location, then what is lost and which axes depend."""
    number = {name: str(k + 1) for k, name in enumerate(robot.joint_names)}
    first = [
        [str(i + 1), angles(args, robot, p.q, 4), f"{p.sigma_min:.1e}", p.kind or "-", p.location or "-"]
        for i, p in enumerate(res.points)
    ]
    second = [
        [str(i + 1), p.lost_direction or "-", " ".join(number[j] for j in p.dependent_joints) or "-"]
        for i, p in enumerate(res.points)
    ]
    return "\n".join(
        [
            render.table(
                ["#", f"q [{angle_unit(args)}|m]", "scaled σ_min", "kind", "location"],
                first,
                align_right=False,
            ),
            "",
            render.table(
                ["#", "lost task direction", "dependent joints (1 = base)"], second, align_right=False
            ),
        ]
    )


def _plot(args, robot, q, frame, res, data) -> str:
    from ..present import plots

    if res.grid is None:
        raise InputError("--plot draws a grid scan: add --grid J1,J2 (or drop --scan)")
    fig = plots.scan_figure(robot, q, frame, res, star=args.q is not None)
    with open(args.plot, "wb") as fh:
        fh.write(plots.png(fig))
    data["plot"] = args.plot
    return f"plot written to {args.plot}"
