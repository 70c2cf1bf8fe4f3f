"""``jacserve singularity``: the analysis at q, and the scan (``--scan``, ``--grid``, ``--plot``)."""

from __future__ import annotations

import numpy as np

from ..core.errors import InputError
from ..present import text as render
from .common import header, joint_positions, limits_note, load_model, show_progress


def cmd_singularity(args) -> tuple[dict, str]:
    """Singularity analysis at q, and optionally a scan for singular configurations."""
    robot = load_model(args)
    q = joint_positions(args, robot)
    res = robot.singularity(
        q,
        frame=args.frame,
        rows=args.rows,
        expressed_in=args.expressed_in,
        tol=args.tol,
        gradient=getattr(args, "gradient", False),
    )
    data = res.to_dict()
    text = [
        header(robot, q, f"singularity analysis, rows {','.join(res.rows)} (conventional form)"),
        f"frame {res.frame} · expressed in {res.expressed_in} · case {res.case} "
        f"(m = {len(res.rows)}, n = {robot.n})",
        "",
        render.kv(
            [
                ("rank", f"{res.rank} (tolerance {res.tolerance:.1e} on σ)"),
                ("singular", f"{res.singular}" + (f" — {res.kind}" if res.kind else "")),
                ("singular values", render.vector(res.singular_values)),
                ("det J", "n/a (not square)" if res.det is None else render.fmt(res.det)),
                ("manipulability", render.fmt(res.manipulability)),
                (
                    "condition number",
                    render.fmt(res.condition_number) + f" (inverse {render.fmt(res.inverse_condition)})",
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
                f"condition {render.fmt(block.condition_number)}"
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
        if res.collinear_axes:
            text.append("collinear joint axes: " + "; ".join(f"{a} and {b}" for a, b in res.collinear_axes))
        if res.parallel_axes:
            text.append("parallel joint axes: " + "; ".join(f"{a} and {b}" for a, b in res.parallel_axes))
    if args.scan is not None or args.grid is not None or args.plot is not None:
        scan_text = _scan(args, robot, q, data)
        text += ["", scan_text]
    return data, limits_note(robot, q) + "\n".join(text)


def _scan(args, robot, q, data: dict) -> str:
    from ..analysis.scan import scan

    frame = robot.resolve_frame(args.frame)
    grid = None
    if args.grid is not None and args.scan is not None:
        raise InputError("give --scan N (random samples) or --grid J1,J2, not both")
    if args.grid is not None:
        grid = tuple(t.strip() for t in args.grid.split(","))
    elif args.scan is None:  # --plot alone: a grid over two joints
        names = robot.joint_names
        grid = (names[0], names[1]) if robot.n == 2 else (names[1], names[2]) if robot.n > 2 else None
        if grid is None:
            raise InputError("a manipulability map needs at least two joints")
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
        progress=lambda done, total: show_progress(args, f"refining {done}/{total}"),
    )
    show_progress(args, None)
    data["scan"] = res.to_dict()
    rows = [
        [
            str(i + 1),
            render.vector(p["q"], 4),
            f"{p['sigma_min']:.1e}",
            p["kind"] or "-",
            p["lost_direction"],
            "; ".join(" & ".join(c) for c in p["collinear_axes"]) or "-",
        ]
        for i, p in enumerate(res.points)
    ]
    what = (
        f"grid {grid[0]} × {grid[1]} ({args.steps}×{args.steps})" if grid else f"{res.samples} random samples"
    )
    text = [
        f"scan over {what}: {res.candidates} candidates below σ_min/σ_max {res.threshold}, "
        f"{len(res.points)} distinct singular configurations, refined and classified "
        f"(at most --max-points {args.max_points}, spread over the candidates):",
        render.table(
            ["#", "q", "σ_min", "kind", "lost direction", "collinear axes"], rows, align_right=False
        ),
    ]
    if args.plot is not None:
        from ..present import plots

        if res.grid is None:
            raise InputError("--plot draws a grid scan: add --grid J1,J2 (or drop --scan)")
        plt = plots.pyplot()
        planar = plots.is_planar(robot, q)
        fig, axes = plt.subplots(1, 2 if planar else 1, figsize=(12 if planar else 6.4, 5.0), squeeze=False)
        plots.manipulability_map(res, robot, axes[0][0])
        if planar:
            plots.arm_figure(robot, q, frame, axes[0][1])
        with open(args.plot, "wb") as fh:
            fh.write(plots.png(fig))
        data["plot"] = args.plot
        text.append(f"plot written to {args.plot}")
    return "\n".join(text)
