"""The ``jacserve`` command line: parser built apart from ``main``, dispatch by table.

Every analysis command takes a MODEL (URDF path, bundled name or example-robot-data name),
``--q`` (comma-separated joint positions [rad or m] in the model's joint order; ``pi``
multiples such as ``-pi/2`` are accepted), ``--frame`` and ``--json``. Errors are one line on
stderr and exit code 1 (2 for a malformed command line); never a traceback for user error.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Sequence

import numpy as np

from .. import __version__
from ..core.errors import InputError, JacserveError
from ..core.parsing import parse_vector
from ..core.results import jsonable
from ..model.registry import BUNDLED, EXAMPLE_ROBOT_DATA, NOT_ARMS
from ..present import text as render
from ..usecases import commands

__all__ = ["get_argument_parser", "main", "parse_vector"]

_VECTOR_OPTIONS = ("--q", "--qdot", "--twist", "--wrench", "--pose", "--matrix")
class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message} (see {self.prog} --help)\n")
        raise SystemExit(2)


# ---------------------------------------------------------------------------------------- helpers
def _load(args):
    from ..robot import load  # imported lazily: `jacserve --help` stays fast

    return load(args.model)


def _q(args, robot) -> np.ndarray:
    if args.q is None:
        return robot.neutral()
    return robot.configuration(parse_vector(args.q, "--q"))


def _limits_note(robot, q) -> str:
    out = robot.outside_limits(q)
    return f"note: q outside the limits of {', '.join(out)}\n" if out else ""


def _header(robot, q, what: str) -> str:
    return f"{robot.name} · {what}\nq = {render.vector(q)}  ({', '.join(robot.joint_names)})"


# ---------------------------------------------------------------------------------------- commands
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
    robot = _load(args)
    data = robot.info()
    rows = []
    for j in robot.joints:
        limits = "unlimited" if j.lower is None else f"[{render.fmt(j.lower)}, {render.fmt(j.upper)}]"
        rows.append([j.name, j.type, render.vector(j.axis, 4), limits, j.child, ", ".join(j.mimics) or "-"])
    text = [
        f"{robot.name}: n = {robot.n} joints, base frame {robot.base_frame!r}, "
        "default end-effector frame "
        + (repr(robot.default_frame) if robot.default_frame else "none (a tree: choose --frame)"),
        "",
        render.table(
            ["joint", "type", "axis", "limits [rad|m]", "child link", "mimicked by"], rows, align_right=False
        ),
        "",
        f"frames ({len(data['frames'])}): " + ", ".join(f["name"] for f in data["frames"]),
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


def cmd_jacobian(args) -> tuple[dict, str]:
    """The Jacobian in a chosen form, frame and expressed-in frame."""
    robot = _load(args)
    q = _q(args, robot)
    J = commands.jacobian(robot, q, args.frame, args.form, args.expressed_in, args.rows, args.crosscheck)
    extra = _crosscheck_line(J)
    order = "[v; ω]" if J.form == "conventional" else ("[ω; v_o]" if J.form == "screw" else "[ω_b; v_b]")
    text = "\n".join(
        [
            _header(robot, q, f"Jacobian, {J.form} form {order}"),
            f"frame {J.frame} · expressed in {J.expressed_in} · reference point: {J.reference_point}",
            "",
            render.matrix_table(J.matrix, J.rows, J.joints),
        ]
    )
    return J, _limits_note(robot, q) + text + extra


def cmd_velocity(args) -> tuple[dict, str]:
    """The direct velocity problem."""
    robot = _load(args)
    q = _q(args, robot)
    qdot = robot.configuration(parse_vector(args.qdot, "--qdot"), what="qdot")
    res = commands.velocity(robot, q, qdot, args.frame, args.form, args.crosscheck)
    extra = _crosscheck_line(res)
    rows = [
        [
            lv.name,
            render.vector(lv.v),
            render.vector(lv.w),
            render.vector(lv.v_base),
            render.vector(lv.w_base),
        ]
        for lv in res.links
    ]
    text = "\n".join(
        [
            _header(robot, q, f"direct velocity, {res.form} form"),
            f"qdot = {render.vector(qdot)} [rad/s | m/s]",
            f"frame {res.frame} · expressed in {res.expressed_in} · reference point: {res.reference_point}",
            "",
            render.table(["row", "value"], [[r, render.fmt(x)] for r, x in zip(res.rows, res.twist)]),
            "",
            "link velocities (v: origin of the link frame [m/s], ω [rad/s]):",
            render.table(["link", "v (own frame)", "ω (own frame)", "v (base axes)", "ω (base axes)"], rows),
        ]
    )
    return res, _limits_note(robot, q) + text + extra


def cmd_statics(args) -> tuple[dict, str]:
    """Static joint torques for a tip wrench, or (with --tau) the wrench a torque vector balances."""
    robot = _load(args)
    q = _q(args, robot)
    wrench = None if args.wrench is None else parse_vector(args.wrench, "--wrench", 6)
    tau = None if args.tau is None else parse_vector(args.tau, "--tau")
    point = None if args.point is None else parse_vector(args.point, "--point", 3)
    res = commands.statics(
        robot,
        q,
        wrench=wrench,
        tau=tau,
        frame=args.frame,
        pairing=args.pairing,
        gravity=args.gravity,
        wrench_frame=args.wrench_frame,
        point=point,
        rows=args.rows,
        crosscheck=args.crosscheck,
    )
    if tau is not None:
        return res, _inverse_statics_text(robot, q, res)
    extra = _crosscheck_line(res)
    unit = {"revolute": "N·m", "continuous": "N·m", "prismatic": "N"}
    rows = [[j.name, render.fmt(t), unit[j.type]] for j, t in zip(robot.joints, res.tau)]
    headers = ["joint", "tau", "unit"]
    if res.gravity_tau is not None:
        headers.append("gravity tau (apart)")
        rows = [[*r, render.fmt(g)] for r, g in zip(rows, res.gravity_tau)]
    links = [
        [lf.name, lf.joint, render.vector(lf.f), render.vector(lf.n), render.fmt(lf.tau)] for lf in res.links
    ]
    text = [_header(robot, q, f"statics, {res.pairing} pairing (gravity excluded from tau)")]
    if args.wrench_frame or point is not None:
        where = (
            f"at frame {args.wrench_frame}"
            if args.wrench_frame
            else f"at point {render.vector(point)} of {res.frame}"
        )
        text.append(f"wrench given {where}: {render.vector(wrench)}, converted with the wrench transform")
    text += [
        f"wrench exerted by {res.frame} on its environment: "
        + ", ".join(f"{k}={render.fmt(v)}" for k, v in zip(res.wrench_labels, res.wrench)),
        f"expressed in {res.expressed_in} axes · moment about the {res.moment_about}",
        "",
        render.table(headers, rows),
        "",
        "inward trace (wrench on each link from its parent, own frame; f [N], n [N·m] about its origin):",
        render.table(["link", "joint", "f", "n", "joint share"], links),
    ]
    return res, _limits_note(robot, q) + "\n".join(text) + extra


def _inverse_statics_text(robot, q, res) -> str:
    tau = res.tau
    return "\n".join(
        [
            _header(robot, q, f"inverse statics: the tip wrench that tau balances ({res.case})"),
            f"tau = {render.vector(tau)} [N·m | N]",
            f"frame {res.frame} · expressed in {res.expressed_in} axes · moment about the {res.moment_about}",
            "",
            render.table(
                ["component", "wrench"], [[k, render.fmt(v)] for k, v in zip(res.wrench_labels, res.wrench)]
            ),
            "",
            f"unbalanced torque (no tip wrench can balance it): {render.vector(res.unbalanced_tau)}"
            f"  (norm {render.fmt(res.unbalanced_norm)})",
            f"rank {res.rank}; wrench directions borne by the structure: {len(res.structural_wrenches)}",
        ]
    )


def cmd_inverse_velocity(args) -> tuple[dict, str]:
    """The inverse velocity problem."""
    robot = _load(args)
    q = _q(args, robot)
    twist = parse_vector(args.twist, "--twist")
    secondary = None if args.secondary is None else parse_vector(args.secondary, "--secondary")
    res = robot.inverse_velocity(
        q,
        twist,
        frame=args.frame,
        form=args.form,
        rows=args.rows,
        expressed_in=args.expressed_in,
        method=args.method,
        damping=args.damping,
        secondary=secondary,
        tol=args.tol,
    )
    data = res.to_dict()
    rows = [[j, render.fmt(v)] for j, v in zip(res.joints, res.qdot)]
    text = [
        _header(robot, q, f"inverse velocity, {res.form} form, rows {','.join(res.rows)}"),
        f"frame {res.frame} · expressed in {res.expressed_in} · reference point: {res.reference_point}",
        f"case: {res.case} (m = {len(res.rows)}, n = {robot.n}) · rank {res.rank} · "
        f"condition number {render.fmt(res.condition_number, 4)}",
        f"method: {res.method}",
        "",
        render.table(["joint", "qdot [rad/s | m/s]"], rows),
        "",
        f"residual ẋ - J q̇: {render.vector(res.residual)} (norm {render.fmt(res.residual_norm, 3)})",
        f"amplification |q̇|/|ẋ| = {render.fmt(res.amplification, 4)} · worst case 1/σ_min = "
        f"{render.fmt(res.max_amplification, 4)}",
    ]
    if any(abs(x) > 1e-12 for x in res.unreachable):
        text.append(f"unreachable part of the twist: {render.vector(res.unreachable)}")
    if len(res.null_space):
        text.append(
            f"null space ({len(res.null_space)}): " + "; ".join(_label(v, res.joints) for v in res.null_space)
        )
    if res.secondary is not None:
        text.append(f"secondary motion added (projected into the null space): {render.vector(res.secondary)}")
    text += [f"note: {n}" for n in res.notes]
    return data, _limits_note(robot, q) + "\n".join(text)


def _label(vector, names) -> str:
    from ..analysis.singularity import label

    return label(vector, names)  # the analysis layer's wording of a direction


def cmd_singularity(args) -> tuple[dict, str]:
    """Singularity analysis at q, and optionally a scan for singular configurations."""
    robot = _load(args)
    q = _q(args, robot)
    res = robot.singularity(q, frame=args.frame, rows=args.rows, expressed_in=args.expressed_in, tol=args.tol)
    data = res.to_dict()
    text = [
        _header(robot, q, f"singularity analysis, rows {','.join(res.rows)} (conventional form)"),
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
    return data, _limits_note(robot, q) + "\n".join(text)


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
        progress=lambda done, total: _progress(args, f"refining {done}/{total}"),
    )
    _progress(args, None)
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


def _q_or_random(args, robot) -> np.ndarray:
    if args.q is not None and args.q.strip().lower().startswith("random"):
        _, _, seed = args.q.partition(":")
        try:
            rng = np.random.default_rng(int(seed) if seed else 0)
        except ValueError:
            raise InputError(f"--q random:SEED needs an integer seed, got {seed!r}") from None
        return robot.random_configurations(1, rng)[0]
    return _q(args, robot)


def cmd_analyze(args) -> tuple[dict, str]:
    """The main job: audit, Jacobians, singularity, velocity, statics and cross-check at q."""
    from ..usecases.analyze import analyze

    robot = _load(args)
    q = _q_or_random(args, robot)
    qdot = None if args.qdot is None else parse_vector(args.qdot, "--qdot")
    wrench = None if args.wrench is None else parse_vector(args.wrench, "--wrench", 6)
    map_joints = None if args.map is None else tuple(t.strip() for t in args.map.split(","))
    if map_joints is not None and (
        len(map_joints) != 2 or any(j not in robot.joint_names for j in map_joints)
    ):
        raise InputError(f"--map takes two joint names, e.g. {','.join(robot.joint_names[:2])}")
    rep = analyze(robot, q, args.frame, args.rows, qdot, wrench, progress=lambda m: _progress(args, m))
    if args.report:
        from ..present import report as html_report

        page, _ = html_report.build(robot, rep, map_joints, progress=lambda m: _progress(args, m))
        try:
            with open(args.report, "w", encoding="utf-8") as fh:
                fh.write(page)
        except OSError as exc:
            raise InputError(f"cannot write the report to {args.report}: {exc.strerror}") from None
        rep = rep.with_(report=args.report)
    _progress(args, None)
    a, s = rep["audit"], rep["singularity"]
    text = [
        f"{robot.name} · analysis at q = {render.vector(q)}",
        "",
        "== model audit",
        f"n = {a['n']} · base {a['base_frame']} · frame {a['frame']} · chain {' → '.join(a['chain'])}",
        f"task rows {','.join(a['task_rows'])} · rows the arm moves at all: {','.join(a['active_rows'])}",
        render.table(
            ["joint", "type", "axis", "limits"],
            [
                [
                    j["name"],
                    j["type"],
                    render.vector(j["axis"], 4),
                    "unlimited"
                    if j["limits"] is None
                    else f"[{render.fmt(j['limits'][0])}, {render.fmt(j['limits'][1])}]",
                ]
                for j in a["joints"]
            ],
            align_right=False,
        ),
        "fixed joints kept as frames: " + (", ".join(f["joint"] for f in a["fixed_frames"]) or "none"),
        *[f"note: {u}" for u in a["unusual"]],
    ]
    for form in ("conventional", "screw", "body"):
        J = rep["jacobians"][form]
        text += [
            "",
            f"== Jacobian, {form} form (expressed in {J['expressed_in']}, reference point: "
            f"{J['reference_point']})",
            render.matrix_table(J["matrix"], J["rows"], J["joints"]),
        ]
    text += [
        "",
        f"== singularity (rows {','.join(s['rows'])}, {s['case']})",
        f"rank {s['rank']} · singular {s['singular']}"
        + (f" ({s['kind']})" if s["kind"] else "")
        + f" · σ = {render.vector(s['singular_values'])} · manipulability {render.fmt(s['manipulability'])}"
        + f" · condition {render.fmt(s['condition_number']) if s['condition_number'] is not None else 'inf'}",
        *[f"lost direction: {d['text']}" for d in s["lost_directions"]],
        *[f"null motion: {d['text']}" for d in s["null_motions"]],
        "nearest singular configuration along each joint alone:",
        render.table(
            ["joint", "at", "distance", "kind"],
            [
                [
                    r["joint"],
                    render.fmt(r["at"]) if r["at"] is not None else "none in range",
                    render.fmt(r["distance"]) if r["distance"] is not None else "-",
                    r["kind"] or "-",
                ]
                for r in rep["nearest_singular"]
            ],
        ),
    ]
    if rep["velocity"] is not None:
        v = rep["velocity"]
        text += [
            "",
            "== velocity (conventional twist of the frame)",
            render.table(["row", "value"], [[r, render.fmt(x)] for r, x in zip(v["rows"], v["twist"])]),
        ]
    st = rep["statics"]
    text += ["", "== statics (gravity excluded)"]
    if st["wrench"] is not None:
        w = st["wrench"]
        text.append(
            render.table(["joint", "tau"], [[j, render.fmt(t)] for j, t in zip(w["joints"], w["tau"])])
        )
    else:
        text.append("joint torques balancing a unit tip force (1 N) along each base axis:")
        text.append(
            render.table(
                ["joint", "fx = 1", "fy = 1", "fz = 1"],
                [
                    [j, *(render.fmt(st["unit_forces"][k]["tau"][i]) for k in ("fx", "fy", "fz"))]
                    for i, j in enumerate(st["joints"])
                ],
            )
        )
    cc = rep["crosscheck"]
    worst = max(r["max_abs_error"] for r in cc["results"])
    text += [
        "",
        "== cross-check against the native implementation",
        f"{len(cc['results'])} results, max abs error {worst:.2e}; check on 5 random configurations: "
        f"{'passed' if cc['check']['passed'] else 'FAILED'} → {'verified' if cc['passed'] else 'MISMATCH'}",
    ]
    if args.report:
        text += ["", f"report written to {args.report}"]
    return rep, _limits_note(robot, q) + "\n".join(text), 0 if cc["passed"] else 1


def cmd_sweep(args) -> tuple[dict, str]:
    """A joint-space sweep of Jacobian measures, chunked, locally or on Dask, resumable."""
    from ..analysis.sweep import make_spec, parse_grid, run_sweep

    robot = _load(args)
    if (args.grid is None) == (args.samples is None):
        raise InputError("give --grid JOINT=start:stop:count,… or --samples N")
    grid = parse_grid(robot, args.grid) if args.grid is not None else None
    q = None if args.q is None else parse_vector(args.q, "--q")
    spec = make_spec(
        robot,
        args.frame,
        args.rows or robot.default_rows,
        q,
        grid,
        args.samples,
        args.seed,
        args.measure.split(","),
        args.chunk,
    )
    summary = run_sweep(
        spec,
        args.out,
        robot,
        resume=args.resume,
        scheduler=args.scheduler,
        cluster=args.cluster,
        progress=lambda d, t: _progress(args, f"sweep: chunk {d}/{t}"),
        keep_parts=args.keep_parts,
    )
    _progress(args, None)
    rows = []
    for m, st in summary["measures"].items():
        qs = st["quantiles"]
        rows.append(
            [
                m,
                render.fmt(st["min"]) if st["min"] is not None else "-",
                *(render.fmt(qs.get(p, float("nan"))) for p in ("0.05", "0.5", "0.95")),
                render.fmt(st["max"]) if st["max"] is not None else "-",
            ]
        )
    near = [
        [
            str(c["index"]),
            render.vector(c["q"], 4),
            f"{c['sigma_min']:.2e}",
            render.vector(c["refined_q"], 4),
            c["kind"] or "regular",
            c["lost_direction"] or "-",
        ]
        for c in summary["closest_to_singular"]
    ]
    where = args.scheduler or (f"Dask {args.cluster}" if args.cluster else "this process")
    text = "\n".join(
        [
            f"{robot.name} · sweep of {summary['configurations']} configurations in {summary['chunks']} "
            f"chunks of {summary['chunk']} ({where}), frame {spec.frame}, rows {spec.rows or 'all'}",
            "",
            render.table(["measure", "min", "q05", "median", "q95", "max"], rows),
            "(quantiles exact)"
            if summary["quantiles_exact"]
            else "(quantiles from a seeded sample of 200,000)",
            "",
            "closest to singular: the sampled configurations, each refined onto the nearby singularity, "
            "which is classified:",
            render.table(
                ["index", "sampled q", "σ_min there", "refined q", "kind", "lost direction"],
                near,
                align_right=False,
            ),
            "",
            f"results written to {summary['out']}",
        ]
    )
    return summary, text


def cmd_bench(args) -> tuple[dict, str]:
    """Jacobian throughput of every path, in one process (see :mod:`jacserve.bench`)."""
    from ..verify import bench

    return bench.run(args)


def _check_table(report) -> str:
    rows = [
        [q.name, q.compared, f"{q.max_abs_error:.2e}", f"{q.tolerance:.0e}", "ok" if q.passed else "FAILED"]
        for q in report.quantities
    ]
    return render.table(
        ["quantity", "compared", "max abs error", "tolerance (scaled)", ""], rows, align_right=False
    )


def cmd_check(args) -> tuple[dict, str, int]:
    """Pinocchio vs native vs finite differences on seeded random configurations."""
    from ..robot import load
    from ..verify.crosscheck import check

    if (args.model is None) == (not args.all):
        raise InputError("give a MODEL or --all")
    if not args.all:
        robot = _load(args)
        report = check(robot, samples=args.samples, seed=args.seed)
        text = "\n".join(
            [
                f"{robot.name}: {report.samples} configurations (seed {report.seed}), "
                f"frames {', '.join(report.frames)}",
                "",
                _check_table(report),
                "",
                "passed" if report.passed else "FAILED",
            ]
        )
        return report.to_dict(), text, 0 if report.passed else 1
    reports, skipped = [], []
    entries = (*BUNDLED, *EXAMPLE_ROBOT_DATA)
    for i, entry in enumerate(entries):
        _progress(args, f"check {entry.name} ({i + 1}/{len(entries)})")
        try:
            reports.append(check(load(entry.name), samples=args.samples, seed=args.seed))
        except JacserveError as exc:
            skipped.append({"name": entry.name, "reason": str(exc)})
    _progress(args, None)
    skipped += [{"name": k, "reason": v} for k, v in NOT_ARMS.items()]
    passed = all(r.passed for r in reports)
    rows = []
    for r in reports:
        nat = max(q.max_abs_error for q in r.quantities if q.name != "jacobian_fd")
        fd = next(q.max_abs_error for q in r.quantities if q.name == "jacobian_fd")
        rows.append(
            [
                r.model,
                str(len(r.frames)),
                str(r.samples),
                f"{nat:.1e}",
                f"{fd:.1e}",
                "ok" if r.passed else "FAILED",
            ]
        )
    text = "\n".join(
        [
            render.table(
                ["model", "frames", "samples", "max err vs native", "max err vs FD", ""],
                rows,
                align_right=False,
            ),
            "",
            f"skipped ({len(skipped)}): "
            + "; ".join(f"{s['name']}: {s['reason']}" for s in skipped[:3])
            + (" …" if len(skipped) > 3 else ""),
            f"{sum(r.passed for r in reports)}/{len(reports)} models passed"
            f" (tolerance 1e-9 vs native, 1e-6 vs finite differences, scaled)",
        ]
    )
    data = {
        "passed": passed,
        "models": [r.to_dict() for r in reports],
        "skipped": skipped,
        "samples": args.samples,
        "seed": args.seed,
    }
    return data, text, 0 if passed else 1


def _progress(args, message: str | None) -> None:
    """A one-line progress display on a terminal; silent under --json or a pipe."""
    if getattr(args, "json", False) or not sys.stderr.isatty():
        return
    sys.stderr.write("\r\033[K" + (message or ""))
    sys.stderr.flush()


def _crosscheck_line(result) -> str:
    """The text line of an attached native residual (``--crosscheck``), or nothing."""
    c = getattr(result, "crosscheck", None)
    if c is None:
        return ""
    return (
        f"\ncross-check vs native: max abs error {c.max_abs_error:.2e} "
        f"(tolerance {c.tolerance:.0e} scaled) {'ok' if c.passed else 'FAILED'}"
    )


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


COMMANDS: dict[str, Callable[[argparse.Namespace], tuple[dict, str]]] = {
    "models": cmd_models,
    "info": cmd_info,
    "jacobian": cmd_jacobian,
    "velocity": cmd_velocity,
    "statics": cmd_statics,
    "transform": cmd_transform,
    "check": cmd_check,
    "inverse-velocity": cmd_inverse_velocity,
    "singularity": cmd_singularity,
    "analyze": cmd_analyze,
    "sweep": cmd_sweep,
    "bench": cmd_bench,
}


def _model_args(p: argparse.ArgumentParser, q: bool = True) -> None:
    p.add_argument("model", metavar="MODEL", help="URDF path, bundled model name or example-robot-data name")
    if q:
        p.add_argument(
            "--q", help="joint positions [rad|m], comma-separated, model joint order (default: neutral)"
        )
        p.add_argument("--frame", help="end-effector frame (default: the model's tip)")
    p.add_argument("--json", action="store_true", help="machine-readable JSON on stdout")


def get_argument_parser() -> argparse.ArgumentParser:
    """The full ``jacserve`` parser (subcommands in :data:`COMMANDS`)."""
    parser = _Parser(prog="jacserve", description="Velocity and static-force analysis of URDF arms.")
    parser.add_argument("--version", action="version", version=f"jacserve {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("models", help="bundled and example-robot-data models")
    p.add_argument("--json", action="store_true", help="machine-readable JSON on stdout")

    p = sub.add_parser("info", help="joints (name, type, axis, limits), frames, n")
    _model_args(p, q=False)

    p = sub.add_parser("jacobian", help="the Jacobian in a chosen form and frame")
    _model_args(p)
    p.add_argument(
        "--form",
        default="conventional",
        choices=["conventional", "screw", "body"],
        help="conventional [v; ω] (default), screw [ω; v_o], body [ω_b; v_b]",
    )
    p.add_argument(
        "--expressed-in", help="conventional form only: frame whose axes the rows use (Craig's ^kJ)"
    )
    p.add_argument("--rows", help="task rows, e.g. vx,vy (or all, linear, angular, planar)")
    p.add_argument("--crosscheck", action="store_true", help="attach the native implementation's residual")

    p = sub.add_parser("velocity", help="direct velocity problem: twist = J q̇ and every link's velocity")
    _model_args(p)
    p.add_argument("--qdot", required=True, help="joint rates [rad/s|m/s], comma-separated")
    p.add_argument("--form", default="conventional", choices=["conventional", "screw", "body"])
    p.add_argument("--crosscheck", action="store_true", help="attach the native implementation's residual")

    p = sub.add_parser("inverse-velocity", help="joint rates for a commanded twist, by m-vs-n case")
    _model_args(p)
    p.add_argument(
        "--twist", required=True, help="the commanded twist, one value per selected row, in --form"
    )
    p.add_argument("--form", default="conventional", choices=["conventional", "screw", "body"])
    p.add_argument("--rows", help="task rows, e.g. vx,vy (default all six)")
    p.add_argument("--expressed-in", help="conventional form only: frame whose axes the rows use")
    p.add_argument(
        "--method",
        default="auto",
        choices=["auto", "exact", "pinv", "dls"],
        help="auto (default): exact / minimum-norm / least-squares by case, damped near a singularity",
    )
    p.add_argument("--damping", type=float, help="damping λ for damped least squares (default: from σ_min)")
    p.add_argument("--secondary", help="a joint motion to project into the null space (redundant arms)")
    p.add_argument("--tol", type=float, help="rank tolerance on singular values (default 1e-8·max(1, σ_max))")

    p = sub.add_parser("singularity", help="rank, measures, lost directions, boundary vs interior; --scan")
    _model_args(p)
    p.add_argument("--rows", help="task rows, e.g. vx,vy (default all six)")
    p.add_argument("--expressed-in", help="frame whose axes the rows use (default the base)")
    p.add_argument("--tol", type=float, help="rank tolerance on singular values (default 1e-8·max(1, σ_max))")
    p.add_argument(
        "--scan",
        type=int,
        nargs="?",
        const=2000,
        metavar="N",
        help="search N random configurations (default 2000) for singular ones",
    )
    p.add_argument("--grid", metavar="J1,J2", help="search a grid over two joints (the others held at --q)")
    p.add_argument("--steps", type=int, default=121, help="grid points per joint (default 121)")
    p.add_argument("--seed", type=int, default=0, help="random seed for --scan (default 0)")
    p.add_argument("--max-points", type=int, default=12, help="distinct singular configurations to report")
    p.add_argument("--plot", metavar="FILE.png", help="write a manipulability map (and, planar, ellipses)")

    p = sub.add_parser("statics", help="tau = JᵀF for a wrench the end effector exerts")
    _model_args(p)
    p.add_argument(
        "--wrench",
        help="fx,fy,fz,nx,ny,nz [N, N·m] in base axes, moment about the frame origin "
        "(screw pairing: mx,my,mz,fx,fy,fz, moment about the base origin)",
    )
    p.add_argument("--tau", help="inverse statics: the tip wrench these joint torques balance")
    p.add_argument("--rows", help="with --tau: wrench components, named by their twist rows (vx <-> fx)")
    p.add_argument(
        "--wrench-frame", help="the wrench is given at this frame of the same body (its axes, origin)"
    )
    p.add_argument("--point", help="the force acts at this point x,y,z [m] of --frame")
    p.add_argument("--pairing", default="conventional", choices=["conventional", "screw"])
    p.add_argument("--gravity", action="store_true", help="also report gravity torques, separately")
    p.add_argument("--crosscheck", action="store_true", help="attach the native implementation's residual")

    p = sub.add_parser("check", help="Pinocchio vs native vs finite differences (regression tests)")
    p.add_argument("model", metavar="MODEL", nargs="?", help="a model, or use --all")
    p.add_argument("--all", action="store_true", help="every bundled and example-robot-data arm")
    p.add_argument("--samples", type=int, default=20, help="random configurations per model (default 20)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--json", action="store_true", help="machine-readable JSON on stdout")

    p = sub.add_parser("analyze", help="the main job: everything at one configuration, --report FILE.html")
    p.add_argument("model", metavar="MODEL", help="URDF path, bundled model name or example-robot-data name")
    p.add_argument("--q", help="joint positions, or random[:SEED] (default: neutral)")
    p.add_argument("--frame", help="end-effector frame (default: the model's tip)")
    p.add_argument("--rows", help="task rows for the singularity analysis (default: the model's)")
    p.add_argument("--qdot", help="joint rates for the velocity section")
    p.add_argument("--wrench", help="tip wrench fx,fy,fz,nx,ny,nz (default: a unit force along each axis)")
    p.add_argument("--report", metavar="FILE.html", help="write a self-contained HTML report with plots")
    p.add_argument("--map", metavar="J1,J2", help="joints of the report's manipulability map")
    p.add_argument("--json", action="store_true", help="machine-readable JSON on stdout")

    p = sub.add_parser("sweep", help="Jacobian measures over a joint grid or random samples, chunked, Dask")
    p.add_argument("model", metavar="MODEL", help="URDF path, bundled model name or example-robot-data name")
    p.add_argument("--frame", help="end-effector frame (default: the model's tip)")
    p.add_argument("--rows", help="task rows (default: the model's)")
    p.add_argument("--q", help="where the joints not swept are held (default: neutral)")
    p.add_argument(
        "--grid", help="JOINT=start:stop:count,… (pi allowed), e.g. joint1=-pi:pi:121,joint2=-pi:pi:121"
    )
    p.add_argument("--samples", type=int, help="N random configurations within the limits")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument(
        "--measure",
        default="manipulability,sigma_min,condition,rank",
        help="comma-separated: manipulability, sigma_min, sigma_max, condition, inverse_condition, "
        "rank, det, manipulability_translation, manipulability_rotation",
    )
    p.add_argument("--out", required=True, help="RESULT.npz or RESULT.parquet")
    p.add_argument("--chunk", type=int, default=10_000, help="configurations per chunk (default 10000)")
    p.add_argument("--scheduler", help="run on a Dask cluster: tcp://HOST:PORT")
    p.add_argument("--cluster", help="run on a local Dask cluster: local or local:WORKERS")
    p.add_argument("--resume", action="store_true", help="continue an interrupted sweep from OUT.parts")
    p.add_argument("--keep-parts", action="store_true", help="keep OUT.parts after writing OUT")
    p.add_argument("--json", action="store_true", help="machine-readable JSON on stdout")

    from ..verify import bench  # cheap: neither numba nor pinocchio at import

    p = sub.add_parser(
        "bench", help="Jacobian throughput of every path (Pinocchio, native, fast), one process"
    )
    bench.add_arguments(p)

    from ..service.server import add_arguments as add_serve_arguments  # cheap: no FastAPI at import

    p = sub.add_parser("serve", help="the HTTP service (FastAPI + uvicorn), models kept in SQLite")
    add_serve_arguments(p)

    p = sub.add_parser("transform", help="6×6 twist/wrench transform from a pose T_a_b")
    p.add_argument("--pose", help="x,y,z,roll,pitch,yaw of frame b in frame a [m, rad] (URDF rpy)")
    p.add_argument("--matrix", help="the 4×4 T_a_b, 16 numbers row-major")
    p.add_argument("--twist", help="a twist of frame b, 6 numbers in --order")
    p.add_argument("--wrench", help="a wrench at frame b, 6 numbers in --order (force first if linear-first)")
    p.add_argument("--order", default="linear-first", choices=["linear-first", "angular-first"])
    p.add_argument("--json", action="store_true", help="machine-readable JSON on stdout")
    return parser


def _join_vector_values(argv: Sequence[str]) -> list[str]:
    """Let ``--q -1,2`` through argparse (which takes ``-1,2`` for an option) as ``--q=-1,2``."""
    out: list[str] = []
    it = iter(range(len(argv)))
    for i in it:
        arg = argv[i]
        if arg in _VECTOR_OPTIONS and i + 1 < len(argv) and argv[i + 1].startswith("-"):
            out.append(f"{arg}={argv[i + 1]}")
            next(it, None)
        else:
            out.append(arg)
    return out


def _in_cli_words(exc: JacserveError) -> str:
    """The error's one line, led by the flag it is about (the library names the argument, not the flag)."""
    message = str(exc)
    flag = _FLAGS.get(exc.field or "")
    if flag is None or message.startswith(flag):
        return message
    return f"{flag}: {message}"


#: Python API argument name -> the CLI flag that sets it.
_FLAGS = {
    name: "--" + name.replace("_", "-")
    for name in (
        "q", "qdot", "twist", "wrench", "tau", "rows", "frame", "form", "expressed_in", "method", "damping",
        "secondary", "tol", "samples", "seed", "grid", "steps", "point", "wrench_frame", "pairing", "pose",
        "matrix", "order", "chunk", "measure",
    )
}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; return the exit code."""
    argv = _join_vector_values(list(sys.argv[1:] if argv is None else argv))
    parser = get_argument_parser()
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
    try:
        data, text, *code = COMMANDS[args.command](args)
        out = json.dumps(jsonable(data), indent=2) if getattr(args, "json", False) else text
        sys.stdout.write(out + "\n")
        sys.stdout.flush()
        if code and code[0]:
            return code[0]
    except JacserveError as exc:
        sys.stderr.write(f"jacserve {args.command}: error: {_in_cli_words(exc)}\n")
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
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
