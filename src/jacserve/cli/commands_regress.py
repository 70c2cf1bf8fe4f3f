"""``jacserve snapshot``, ``regress`` and ``diff``: golden files, their comparison, two models compared.

The library does the work (:mod:`jacserve.verify.snapshot`, :mod:`jacserve.verify.regress`,
:mod:`jacserve.verify.modeldiff`); this module parses the flags, writes the files and presents the
results. The file format and the tolerances are in docs/snapshot-format.md.
"""

from __future__ import annotations

import shlex
from pathlib import Path

from ..core.errors import InputError
from ..core.tables import change_lines
from .arguments import xacro_args
from .common import load_model

__all__ = [
    "add_diff",
    "add_regress",
    "add_snapshot",
    "cmd_diff",
    "cmd_regress",
    "cmd_snapshot",
    "regress_cases",
    "write_junit",
]

_MODEL_HELP = (
    "URDF, .xacro or MJCF .xml path (a .xacro is expanded with --xacro-arg), bundled or "
    "example-robot-data name"
)


# ---------------------------------------------------------------------------------------- parsers
def add_snapshot(sub) -> None:
    """The ``snapshot`` subcommand."""
    p = sub.add_parser("snapshot", help="record a golden file: every quantity at seeded, corner, singular q")
    p.add_argument("model", metavar="MODEL", help=_MODEL_HELP)
    p.add_argument("--out", required=True, metavar="FILE.npz", help="the golden file to write (.npz)")
    p.add_argument(
        "--frame", action="append", help="a frame to record (repeatable; default: the model's tip)"
    )
    p.add_argument("--rows", help="task rows of the singular values and capacity (default: the model's)")
    p.add_argument("--samples", type=int, default=256, help="seeded random configurations (default 256)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--json", action="store_true", help="machine-readable JSON on stdout")
    xacro_args(p)


def add_regress(sub) -> None:
    """The ``regress`` subcommand."""
    p = sub.add_parser("regress", help="recompute a golden file and compare; exit 1 on a difference")
    p.add_argument("file", metavar="FILE", help="a golden file of jacserve snapshot")
    p.add_argument(
        "model",
        metavar="MODEL",
        nargs="?",
        help=f"the model to compare: {_MODEL_HELP} (default: the one the file recorded)",
    )
    p.add_argument(
        "--tol",
        action="append",
        metavar="QUANTITY=VALUE",
        help="a quantity's scaled tolerance, e.g. jacobian=1e-6 (repeatable; defaults: see the docs)",
    )
    p.add_argument(
        "--junit", metavar="FILE.xml", help="write a JUnit report: one test case per quantity and frame"
    )
    p.add_argument("--json", action="store_true", help="machine-readable JSON on stdout")
    xacro_args(p)


def add_diff(sub) -> None:
    """The ``diff`` subcommand."""
    p = sub.add_parser(
        "diff", help="two models joint by joint and over a sampled workspace; exit 1 if they differ"
    )
    p.add_argument("a", metavar="A", help=f"model A: {_MODEL_HELP}")
    p.add_argument("b", metavar="B", help="model B, as A")
    p.add_argument("--frame", action="append", help="a frame to compare (repeatable; default: A's tip)")
    p.add_argument("--samples", type=int, default=256, help="sampled configurations (default 256)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--json", action="store_true", help="machine-readable JSON on stdout")
    xacro_args(p)
    p.add_argument(
        "--xacro-arg-b",
        action="append",
        metavar="NAME:=VALUE",
        help="B's xacro argument (repeatable); without it --xacro-arg expands B too when B is a .xacro",
    )


# ---------------------------------------------------------------------------------------- JUnit
def regress_cases(report) -> list:
    """The JUnit cases of a regression report: one per quantity and frame, and one for the model."""
    from ..verify.junit import JUnitCase

    suite = f"jacserve.regress.{report.model}"
    cases = []
    if report.model_changes is not None or report.notes:
        changes = report.model_changes
        structural = changes is not None and changes.structural
        lines = [*(change_lines(changes) if changes is not None else ()), *report.notes]
        ok = not structural and not any("no frame" in n for n in report.notes)
        cases.append(JUnitCase("model structure", suite, ok, "; ".join(lines) or "unchanged"))
    for c in report.checks:
        where = f"configuration #{c.configuration} ({c.label}), q = {[round(x, 6) for x in c.q.tolist()]}"
        message = (
            f"{c.quantity} at {c.frame or 'the joints'}: scaled error {c.max_error:.3e} "
            f"(abs {c.max_abs_error:.3e} {c.unit}) vs tolerance {c.tolerance:.1e} at {where}"
        )
        cases.append(JUnitCase(f"{c.quantity} @ {c.frame or 'joints'}", suite, c.passed, message))
    return cases


def write_junit(path: str, suite: str, cases) -> Path:
    """Write the JUnit XML of ``cases`` to ``path`` (its folder created)."""
    from ..verify.junit import junit_xml

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(junit_xml(suite, cases), encoding="utf-8")
    return out


# ---------------------------------------------------------------------------------------- commands
def _command_line(args) -> str:
    """The snapshot's command, spelled from its parsed arguments."""
    words = ["jacserve", "snapshot", args.model, "--out", args.out, "--samples", str(args.samples)]
    words += ["--seed", str(args.seed)]
    for frame in args.frame or ():
        words += ["--frame", frame]
    if args.rows:
        words += ["--rows", args.rows]
    for a in args.xacro_arg or ():
        words += ["--xacro-arg", a]
    for a in args.package_path or ():
        words += ["--package-path", a]
    return shlex.join(words)


def cmd_snapshot(args) -> tuple:
    """Record a golden file of MODEL (see docs/snapshot-format.md)."""
    from ..core.results import SnapshotResult
    from ..verify import snapshot

    robot = load_model(args)
    snap = snapshot.record(robot, args.frame, args.rows, args.samples, args.seed, _command_line(args))
    path = snapshot.save(snap, args.out)
    labels = snap.header["configurations"]
    counts = {label: labels.count(label) for label in snapshot.LABELS}
    result = SnapshotResult(
        path=str(path),
        model=robot.name,
        frames=tuple(snap.header["frames"]),
        rows=tuple(snap.header["rows"]),
        configurations=counts,
        quantities=tuple(snap.header["quantities"]),
        bytes=path.stat().st_size,
        canonical_sha256=snap.header["canonical_sha256"],
        seed=args.seed,
    )
    text = (
        f"wrote {path}: {robot.name}, {len(labels)} configurations ("
        + ", ".join(f"{v} {k}" for k, v in counts.items())
        + f"), {len(result.quantities)} quantities of {', '.join(result.frames)}, "
        f"{result.bytes / 1000:.0f} kB, canonical sha256 {result.canonical_sha256[:12]}…"
    )
    return result, text


def cmd_regress(args) -> tuple:
    """Recompute a golden file's quantities and compare; exit 1 on any failure."""
    from ..verify import regress, snapshot

    tolerances = regress.parse_tolerances(args.tol or ())
    snap = snapshot.load(args.file)
    robot = load_model(args) if args.model else None
    report = regress.compare(snap, robot, tolerances, name=args.file)
    if args.junit:
        write_junit(args.junit, f"jacserve regress {args.file}", regress_cases(report))
    return report, str(report), 0 if report.passed else 1


def _load(spec: str, xacro, package_paths):
    from ..model.xacro import is_xacro
    from ..robot import load

    if not is_xacro(spec):
        return load(spec)
    return load(spec, xacro_args=xacro, package_paths=package_paths)


def cmd_diff(args) -> tuple:
    """Two models compared joint by joint and over a sampled workspace; exit 1 when they differ."""
    from ..core.results import ModelDiffResult
    from ..verify import modeldiff

    if args.samples < 1:
        raise InputError(f"--samples must be at least 1, got {args.samples}", field="samples")
    b_args = args.xacro_arg_b if args.xacro_arg_b is not None else args.xacro_arg
    a = _load(args.a, args.xacro_arg, args.package_path)
    b = _load(args.b, b_args, args.package_path)
    if args.frame:
        for frame in args.frame:
            a.require_frame(frame)
    changes = modeldiff.structure_diff(a, b)
    workspace = modeldiff.workspace_diff(a, b, args.frame, args.samples, args.seed)
    same = all(
        f.max_position_error == 0 and f.max_rotation_error == 0 and f.max_jacobian_error == 0
        for f in workspace.frames
    )
    identical = bool(changes.identical and same)
    result = ModelDiffResult(
        model_a=args.a, model_b=args.b, identical=identical, changes=changes, workspace=workspace
    )
    return result, "\n\n".join((str(result), str(workspace))), 0 if identical else 1
