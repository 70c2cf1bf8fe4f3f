"""``jacserve sweep``, ``check`` and ``bench``: the commands over many configurations or models."""

from __future__ import annotations

import sys

from ..core.errors import InputError, JacserveError
from ..model.registry import BUNDLED, EXAMPLE_ROBOT_DATA, NOT_ARMS
from ..present import text as render
from .common import angle_unit, angles, joint_positions, load_model, progress, progress_enabled


def _bytes(n: float) -> str:
    """``1.2 GB``: a byte count in decimal units."""
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if abs(n) < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} PB"  # pragma: no cover


def _duration(seconds: float) -> str:
    """``3.2 h``: a duration in the largest unit that keeps it above 1."""
    for unit, size in (("days", 86400), ("h", 3600), ("min", 60)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.2g} s"


def _size_line(size: dict, where: str) -> str:
    return (
        f"{size['configurations']:,} configurations, output {_bytes(size['output_bytes'])} "
        f"(+ {_bytes(size['parts_bytes'])} of parts while it runs), about "
        f"{_duration(size['seconds'])} in {where}"
    )


def _confirm(args, size: dict, where: str) -> None:
    """Ask before a large sweep; off a terminal (or under --json) refuse without ``--yes``."""
    from ..analysis.sweep import CONFIRM_ABOVE, needs_confirmation

    if not needs_confirmation(size):
        return
    if args.yes:  # confirmed: still say once what is starting (the bar shows on a terminal only)
        if not args.json:
            sys.stderr.write(f"starting a large sweep: {_size_line(size, where)}\n")
        return
    limits = (
        f"{CONFIRM_ABOVE['configurations']:.0e} configurations, {_bytes(CONFIRM_ABOVE['bytes'])} "
        f"or {_duration(CONFIRM_ABOVE['seconds'])}"
    )
    message = f"a large sweep: {_size_line(size, where)} (above {limits})"
    if not (progress_enabled(args) and sys.stdin.isatty()):
        raise InputError(f"{message}; add --yes to run it, or sweep fewer points")
    sys.stderr.write(f"{message}.\nRun it? [y/N] ")
    sys.stderr.flush()
    if input().strip().lower() not in ("y", "yes"):
        raise InputError("sweep not started (answer y, or pass --yes)")


def cmd_sweep(args) -> tuple[dict, str]:
    """A joint-space sweep of Jacobian measures, chunked, locally or on Dask, resumable."""
    from ..kinematics.fast import idle_threads_sleep

    idle_threads_sleep()  # before pinocchio loads OpenMP: the writer thread needs the core idle kernels hold
    from ..analysis.sweep import make_spec, parse_grid, run_sweep

    robot = load_model(args)
    if (args.grid is None) == (args.samples is None):
        raise InputError("give --grid JOINT=start:stop:count,… or --samples N")
    deg = bool(getattr(args, "deg", False))
    grid = parse_grid(robot, args.grid, degrees=deg) if args.grid is not None else None
    q = None if args.q is None else joint_positions(args, robot)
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
    from ..analysis.sweep import estimate

    size = estimate(spec, out=args.out)
    _confirm(args, size, "one process")
    with progress(args, "sweep: chunks") as update:
        summary = run_sweep(
            spec,
            args.out,
            robot,
            resume=args.resume,
            scheduler=args.scheduler,
            cluster=args.cluster,
            progress=update,
            keep_parts=args.keep_parts,
        )
    return {**summary.to_dict(), "estimate": size}, _sweep_text(args, robot, spec, summary, size)


def _sweep_text(args, robot, spec, summary, size: dict) -> str:
    """The sweep's summary as text: the measures, then the configurations closest to singular."""
    where = args.scheduler or (f"Dask {args.cluster}" if args.cluster else "this process")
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
            angles(args, robot, c["q"], 4),
            f"{c['sigma_min']:.2e}",
            angles(args, robot, c["refined_q"], 4),
            ", ".join(x for x in (c["kind"] or "regular", c["location"]) if x),
        ]
        for c in summary["closest_to_singular"]
    ]
    lost = [[str(c["index"]), c["lost_direction"] or "-"] for c in summary["closest_to_singular"]]
    return "\n".join(
        [
            render.prose(
                f"{robot.name} · sweep of {summary['configurations']} configurations in {summary['chunks']} "
                f"chunks of {summary['chunk']} ({where}), frame {spec.frame}, rows {spec.rows or 'all'}"
            ),
            render.prose(f"estimated beforehand: {_size_line(size, 'one process')}"),
            "",
            render.table(["measure", "min", "q05", "median", "q95", "max"], rows),
            "(quantiles exact)"
            if summary["quantiles_exact"]
            else "(quantiles from a seeded sample of 200,000)",
            "",
            render.prose(
                "closest to singular: the sampled configurations, each refined onto the nearby "
                "singularity, which is classified:"
            ),
            render.table(
                [
                    "index",
                    f"sampled q [{angle_unit(args)}|m]",
                    "scaled σ_min there",
                    f"refined q [{angle_unit(args)}|m]",
                    "kind",
                ],
                near,
                align_right=False,
            ),
            "",
            render.table(["index", "lost task direction at the refined q"], lost, align_right=False),
            "",
            render.prose(
                f"results written to {summary['out']}: index, q per joint "
                f"({', '.join(robot.joint_names)}) and the measures; the grid order and the columns "
                "are in its metadata"
            ),
        ]
    )


def cmd_bench(args) -> tuple[dict, str]:
    """Jacobian throughput of every path, in one process (see :mod:`jacserve.cli.bench`)."""
    from . import bench

    return bench.run(args)


def _check_table(report) -> str:
    rows = [
        [q.name, q.compared, f"{q.max_abs_error:.2e}", f"{q.tolerance:.0e}", "ok" if q.passed else "FAILED"]
        for q in report.quantities
    ]
    return render.table(
        ["quantity", "compared", "max abs error", "tolerance (scaled)", ""], rows, align_right=False
    )


def _worst(report, names: tuple[str, ...]) -> float:
    """The largest absolute error [the quantities' units] among ``names`` in ``report`` (0 if none)."""
    return max((q.max_abs_error for q in report.quantities if q.name in names), default=0.0)


def _check_all_row(report) -> list[str]:
    """One model's row of ``check --all``: the worst error vs the native code, and vs FD apart."""
    from ..verify.crosscheck import FD_QUANTITIES, NATIVE_QUANTITIES

    return [
        report.model,
        str(len(report.frames)),
        str(report.samples),
        f"{_worst(report, NATIVE_QUANTITIES):.1e}",
        f"{_worst(report, FD_QUANTITIES):.1e}",
        "ok" if report.passed else "FAILED",
    ]


def _check_cases(report) -> list:
    """The JUnit cases of one model's cross-check: one per quantity."""
    from ..verify.junit import JUnitCase

    return [
        JUnitCase(
            q.name,
            f"jacserve.check.{report.model}",
            q.passed,
            f"{q.compared}: max abs error {q.max_abs_error:.3e}, scaled {q.max_scaled_error:.3e} "
            f"vs tolerance {q.tolerance:.1e} ({report.samples} samples, seed {report.seed})",
        )
        for q in report.quantities
    ]


def _write_check_junit(args, reports) -> None:
    """``--junit FILE.xml``: the cross-check of every model as JUnit test cases."""
    if getattr(args, "junit", None):
        from .commands_regress import write_junit

        write_junit(args.junit, "jacserve check", [c for r in reports for c in _check_cases(r)])


def cmd_check(args) -> tuple[dict, str, int]:
    """Pinocchio vs native vs finite differences on seeded random configurations."""
    from ..robot import load
    from ..verify.crosscheck import check

    if (args.model is None) == (not args.all):
        raise InputError("give a MODEL or --all")
    if not args.all:
        robot = load_model(args)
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
        _write_check_junit(args, [report])
        return report.to_dict(), text, 0 if report.passed else 1
    reports, skipped = [], []
    entries = (*BUNDLED, *EXAMPLE_ROBOT_DATA)
    with progress(args, "check --all") as update:
        for i, entry in enumerate(entries):
            update(i, len(entries), entry.name)
            try:
                reports.append(check(load(entry.name), samples=args.samples, seed=args.seed))
            except JacserveError as exc:
                skipped.append({"name": entry.name, "reason": str(exc)})
        update(len(entries), len(entries))
    skipped += [{"name": k, "reason": v} for k, v in NOT_ARMS.items()]
    passed = all(r.passed for r in reports)
    _write_check_junit(args, reports)
    rows = [_check_all_row(r) for r in reports]
    text = "\n".join(
        [
            render.table(
                ["model", "frames", "samples", "max err vs native", "max err vs finite differences", ""],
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
