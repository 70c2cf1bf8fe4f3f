"""The second-order commands: ``jacobian-dot``, ``acceleration`` and ``inverse-acceleration``.

Each parser builder (``add_*``) is registered in :mod:`jacserve.cli.main` beside the others; each
``cmd_*`` parses the vectors, calls the use case of the same name and presents its result.
"""

from __future__ import annotations

from ..core.parsing import parse_vector
from ..present import text as render
from ..usecases import commands
from .arguments import model_args
from .common import angle_unit, angles, header, joint_positions, joint_rates, load_model, shown

__all__ = [
    "add_acceleration",
    "add_inverse_acceleration",
    "add_jacobian_dot",
    "cmd_acceleration",
    "cmd_inverse_acceleration",
    "cmd_jacobian_dot",
]

_DEG_HELP = "angles in degrees: --q, --qdot (deg/s) and --qddot (deg/s²) read and shown; JSON stays in rad"
_FORMS = ["conventional", "screw", "body", "analytical"]
_ORDER = {"conventional": "[v; ω]", "screw": "[ω; v_o]", "body": "[ω_b; v_b]", "analytical": "[v; φ̇]"}


def _common(p, qdot_help: str) -> None:
    model_args(p, deg_help=_DEG_HELP)
    p.add_argument("--qdot", required=True, help=qdot_help)


def add_jacobian_dot(sub) -> None:
    """The ``jacobian-dot`` subcommand."""
    p = sub.add_parser("jacobian-dot", help="J̇ = d/dt J(q + t q̇): the Jacobian's rate along the joint rates")
    _common(p, "joint rates [rad/s|m/s] J̇ is taken along, comma-separated")
    p.add_argument(
        "--form", default="conventional", choices=_FORMS, help="as for jacobian (default conventional)"
    )
    p.add_argument("--expressed-in", help="conventional form only: frame whose axes the rows use")
    p.add_argument("--rows", help="task rows, e.g. vx,vy (or all, linear, angular, planar)")
    p.add_argument("--point", help="a point fixed on --frame, x,y,z [m] in its coordinates")
    p.add_argument(
        "--orientation",
        choices=["rpy", "quaternion", "exponential"],
        help="with --form analytical: the orientation whose rates the angular rows give",
    )


def add_acceleration(sub) -> None:
    """The ``acceleration`` subcommand."""
    p = sub.add_parser("acceleration", help="[a; α] = J q̈ + J̇ q̇: classical acceleration of the frame origin")
    _common(p, "joint rates [rad/s|m/s], comma-separated")
    p.add_argument("--qddot", required=True, help="joint accelerations [rad/s²|m/s²], comma-separated")
    p.add_argument("--expressed-in", help="frame whose axes the result uses (default the base)")
    p.add_argument("--rows", help="components, e.g. ax,ay,alphaz (or vx,vy,wz; all, linear, angular, planar)")
    p.add_argument("--point", help="a point fixed on --frame, x,y,z [m] in its coordinates")


def add_inverse_acceleration(sub) -> None:
    """The ``inverse-acceleration`` subcommand."""
    p = sub.add_parser(
        "inverse-acceleration", help="joint accelerations for a commanded [a; α], by m-vs-n case"
    )
    _common(p, "joint rates [rad/s|m/s], comma-separated")
    p.add_argument(
        "--acceleration",
        required=True,
        help="the commanded [a; α], one value per selected row [m/s², rad/s²]",
    )
    p.add_argument("--rows", help="components, e.g. ax,ay (default all six, or the model's default rows)")
    p.add_argument("--expressed-in", help="frame whose axes the commanded acceleration uses")
    p.add_argument(
        "--method", default="auto", choices=["auto", "exact", "pinv", "dls"], help="as inverse-velocity"
    )
    p.add_argument("--damping", type=float, help="damping λ for damped least squares (default: from σ_min)")
    p.add_argument("--tol", type=float, help="rank tolerance on the scaled singular values")
    p.add_argument(
        "--point", help="the acceleration is of this point fixed on --frame, x,y,z [m] in its coordinates"
    )


def _point(args):
    return None if args.point is None else parse_vector(args.point, "--point", 3)


def cmd_jacobian_dot(args) -> tuple[object, str]:
    """J̇ in a chosen form, frame and expressed-in frame."""
    robot = load_model(args)
    q = joint_positions(args, robot)
    qdot = joint_rates(args, robot, args.qdot)
    res = commands.jacobian_dot(
        robot, q, qdot, args.frame, args.form, args.expressed_in, args.rows, _point(args), args.orientation
    )
    form = res.form if res.orientation is None else f"{res.form} ({res.orientation})"
    text = "\n".join(
        [
            header(robot, q, f"J̇, {form} form {_ORDER[res.form]}", args),
            f"along qdot = {angles(args, robot, qdot)} [{angle_unit(args)}/s | m/s]",
            f"frame {res.frame} · expressed in {res.expressed_in} · reference point: {res.reference_point}",
            "",
            render.matrix_table(res.matrix, res.rows, res.joints),
        ]
    )
    return res, text


def cmd_acceleration(args) -> tuple[object, str]:
    """The direct acceleration problem."""
    robot = load_model(args)
    q = joint_positions(args, robot)
    qdot = joint_rates(args, robot, args.qdot)
    qddot = joint_rates(args, robot, args.qddot, "--qddot", "qddot")
    res = commands.acceleration(robot, q, qdot, qddot, args.frame, args.expressed_in, args.rows, _point(args))
    rows = [
        [label, render.fmt(a), render.fmt(b), render.fmt(a - b)]
        for label, a, b in zip(res.rows, res.acceleration, res.bias)
    ]
    text = "\n".join(
        [
            header(robot, q, "acceleration [a; α] = J q̈ + J̇ q̇ (a: classical, of the reference point)", args),
            f"qdot = {angles(args, robot, qdot)} [{angle_unit(args)}/s | m/s] · "
            f"qddot = {angles(args, robot, qddot)} [{angle_unit(args)}/s² | m/s²]",
            f"frame {res.frame} · expressed in {res.expressed_in} · reference point: {res.reference_point}",
            "",
            render.table(["row", "acceleration", "bias J̇ q̇", "J q̈"], rows),
            "",
            "units: a [m/s²], α [rad/s²]",
        ]
    )
    return res, text


def cmd_inverse_acceleration(args) -> tuple[object, str]:
    """Joint accelerations for a commanded acceleration."""
    robot = load_model(args)
    q = joint_positions(args, robot)
    qdot = joint_rates(args, robot, args.qdot)
    acc = parse_vector(args.acceleration, "--acceleration")
    res = commands.inverse_acceleration(
        robot,
        q,
        qdot,
        acc,
        frame=args.frame,
        rows=args.rows,
        expressed_in=args.expressed_in,
        method=args.method,
        damping=args.damping,
        tol=args.tol,
        point=_point(args),
    )
    text = [
        header(robot, q, f"inverse acceleration, rows {','.join(res.rows)}", args),
        f"frame {res.frame} · expressed in {res.expressed_in} · reference point: {res.reference_point}",
        f"case: {res.case} (m = {len(res.rows)}, n = {robot.n}) · rank {res.rank} · "
        f"condition number {render.condition(res.condition_number, 4)}",
        f"method: {res.method}",
        f"bias J̇ q̇ = {render.vector(res.bias)}",
        "",
        render.table(
            ["joint", f"qddot [{angle_unit(args)}/s² | m/s²]"],
            [[j, render.fmt(v)] for j, v in zip(res.joints, shown(args, robot, res.qddot))],
        ),
        "",
        f"residual a - (J q̈ + J̇ q̇): {render.vector(res.residual)} (norm {render.fmt(res.residual_norm, 3)})",
    ]
    text += [f"note: {n}" for n in res.notes]
    return res, "\n".join(text)
