"""The built-in analyses, each declared once (:mod:`jacserve.usecases.declarations`).

The CLI subcommands, the HTTP routes with their request and response schemas, the worker's
dispatch and warm-up are all derived from the declarations below; the use cases they name are
:mod:`jacserve.usecases.commands`, the texts :mod:`jacserve.present.texts`.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping

from ..core import conventions, numerics, results
from ..core.errors import InputError
from ..core.orientation import Orientation
from ..present import texts
from . import commands
from .declarations import (
    ENTRY_POINT_GROUP,
    EXPRESSED_IN,
    FRAME,
    POINT,
    ROWS,
    Analysis,
    Kind,
    Param,
    Q,
    register,
    registered,
)
from .plugin_scan import may_declare

__all__ = ["BUILT_IN", "analyses", "get"]


def _jacobian_batch(robot, params: dict):
    """A JSON batch of plain Jacobians as one batch (:mod:`jacserve.usecases.jacobian_batch`).

    Imported on use: the service's server process reads the declarations but never loads Pinocchio.
    """
    from .jacobian_batch import batch_documents

    return batch_documents(robot, params)


# Each choice list is the one its parser checks against (so the errors and the CLI list the same).
_FORMS = conventions.FORMS
_ORIENTATIONS = tuple(o.value for o in Orientation)
_METHODS = numerics.INVERSE_METHODS

_FORM = Param(
    "form",
    Kind.CHOICE,
    "conventional [v; ω], screw [ω; v_o] (about the base origin), body [ω_b; v_b]",
    default="conventional",
    choices=_FORMS,
)
_FORM_ANALYTICAL = _FORM.but(
    help="conventional [v; ω], screw [ω; v_o], body [ω_b; v_b], analytical [v; φ̇] (rates of {orientation})",
    choices=conventions.JACOBIAN_FORMS,
)
_ORIENTATION = Param(
    "orientation",
    Kind.CHOICE,
    "with {form} analytical: the orientation whose rates the angular rows give: URDF rpy, the unit "
    "quaternion (w, x, y, z) or the rotation vector log(R)",
    choices=_ORIENTATIONS,
    default_text="none; required by the analytical form",
)
_CROSSCHECK = Param("crosscheck", Kind.FLAG, "attach the native implementation's residual", default=False)
_QDOT = Param("qdot", Kind.JOINT_RATES, "joint rates [rad/s | m/s]", required=True)
_TOL = Param(
    "tol",
    Kind.NUMBER,
    "rank tolerance on the scaled, dimensionless singular values",
    low=0.0,
    low_open=True,
    high=1e6,
    default_text="1e-8·max(1, σ_max)",
)
_METHOD = Param(
    "method",
    Kind.CHOICE,
    "auto: exact / minimum-norm / least-squares by the m-vs-n case, damped near a singularity",
    default="auto",
    choices=_METHODS,
)
_DAMPING = Param(
    "damping",
    Kind.NUMBER,
    "damping λ of damped least squares",
    low=0.0,
    high=1e6,
    default_text="from σ_min near a singularity, else 0",
)
_ACC_ROWS = ROWS.but(
    help="components, e.g. ax,ay,alphaz (or the twist labels vx,vy,wz; all, linear, angular)"
)

JACOBIAN = Analysis(
    "jacobian",
    "the Jacobian in a chosen form and frame",
    commands.jacobian,
    (
        Q,
        FRAME,
        _FORM_ANALYTICAL,
        EXPRESSED_IN,
        ROWS.but(default_text="all six"),
        _ORIENTATION,
        POINT.but(help="the Jacobian of this point fixed on the frame, x,y,z [m] in its coordinates"),
        _CROSSCHECK,
    ),
    (results.JacobianResult,),
    description="The m×n Jacobian with its row and column labels, form, frame, expressed-in frame "
    "and reference point.",
    text=texts.jacobian_text,
    batch=_jacobian_batch,
    warm_up=(
        {"form": "screw", "crosscheck": True},
        {"form": "analytical", "orientation": "rpy"},
        {"point": (0.1, 0.0, 0.0)},
        {},  # a plain batch: computed as one batch
    ),
)

VELOCITY = Analysis(
    "velocity",
    "direct velocity problem: twist = J q̇ and every link's velocity",
    commands.velocity,
    (Q, _QDOT, FRAME, _FORM, _CROSSCHECK),
    (results.VelocityResult,),
    description="The end-effector twist and every link's velocity.",
    text=texts.velocity_text,
    warm_up=({"qdot": (1.0, 0.5), "crosscheck": True},),
)

INVERSE_VELOCITY = Analysis(
    "inverse-velocity",
    "joint rates for a commanded twist, by m-vs-n case",
    commands.inverse_velocity,
    (
        Q,
        Param(
            "twist",
            Kind.TASK_VECTOR,
            "the commanded twist, one value per selected row, in the form's order",
            required=True,
        ),
        FRAME,
        _FORM,
        ROWS,
        EXPRESSED_IN,
        _METHOD,
        _DAMPING,
        Param(
            "secondary",
            Kind.JOINT_RATES,
            "a joint motion to project into the null space (redundant arms), or manipulability: "
            "climb w along gain·∂w/∂q",
            words=("manipulability",),
            default_text="none",
        ),
        Param(
            "gain",
            Kind.NUMBER,
            "with {secondary} manipulability: the gain k",
            low=0.0,
            low_open=True,
            high=1e6,
            default_text="1",
        ),
        _TOL,
    ),
    (results.InverseVelocityResult,),
    description="By the m-vs-n case, damped near a singularity.",
    text=texts.inverse_velocity_text,
    cost_exponent=3,
    warm_up=({"twist": (0.1, 0.2), "rows": "vx,vy"},),
)

STATICS = Analysis(
    "statics",
    "tau = JᵀF for a wrench the end effector exerts; with {tau}: the wrench it balances; "
    "with {capacity}: the force capacity",
    commands.statics_problem,
    (
        Q,
        Param(
            "wrench",
            Kind.WRENCH,
            "fx,fy,fz,nx,ny,nz [N, N·m] in base axes, moment about the frame origin "
            "(screw pairing: mx,my,mz,fx,fy,fz, moment about the base origin)",
            length=6,
        ),
        Param(
            "tau", Kind.JOINT_EFFORTS, "inverse statics: the tip wrench these joint torques [N·m|N] balance"
        ),
        FRAME,
        ROWS.but(
            help="with {tau}: wrench components, named by their twist rows (vx <-> fx); with {capacity}: "
            "the force components",
            default_text="all six",
        ),
        Param(
            "wrench_frame",
            Kind.FRAME,
            "the wrench is given at this frame of the same body (its axes, origin)",
            default_text="the end-effector frame",
        ),
        POINT.but(help="the force acts at this point x,y,z [m] of the frame"),
        Param(
            "pairing",
            Kind.CHOICE,
            "the wrench's ordering",
            default="conventional",
            choices=conventions.PAIRINGS,
        ),
        Param("gravity", Kind.FLAG, "also report gravity torques, separately", default=False),
        Param(
            "gravity_vector",
            Kind.VECTOR3,
            "the gravity of {gravity} [m/s², base axes] (implies {gravity})",
            metavar="GX,GY,GZ",
            default_text="0,0,-9.81",
        ),
        Param(
            "capacity",
            Kind.FLAG,
            "force capacity from the URDF effort limits: largest tip force, limiting joint, polytope",
            default=False,
        ),
        Param(
            "direction",
            Kind.VECTOR3,
            "with {capacity}: the force direction (base axes)",
            metavar="DX,DY,DZ",
            default_text="every direction: the polytope",
        ),
        _CROSSCHECK,
    ),
    (results.StaticsResult, results.InverseStaticsResult, results.CapacityResult),
    description="τ for a tip wrench, the wrench a τ balances, or (capacity) the force capacity.",
    text=texts.statics_text,
    validate=commands.check_statics_request,
    warm_up=(
        {"wrench": (1, 2, 0, 0, 0, 0.5), "gravity": True, "crosscheck": True},
        {"q": (0.3, 0.4), "tau": (1, 0.5)},
        {"q": (0.3, 0.4), "capacity": True},
    ),
)

SINGULARITY = Analysis(
    "singularity",
    "rank, measures, lost directions, boundary vs interior",
    commands.singularity,
    (
        Q,
        FRAME,
        ROWS,
        EXPRESSED_IN.but(help="the frame whose axes the rows use"),
        _TOL,
        Param("gradient", Kind.FLAG, "add ∂w/∂q, the manipulability gradient (analytic)", default=False),
        Param(
            "scan",
            Kind.INTEGER,
            "search N random configurations for singular ones ({scan} alone: 2000)",
            const=2000,  # its bounds are the scan's (analysis/scan.py), which words them
            metavar="N",
            http=False,
            argument=False,
            default_text="no scan",
        ),
        Param(
            "grid",
            Kind.TEXT,
            "search a grid over two joints (the others held at {q})",
            metavar="J1,J2",
            http=False,
            argument=False,
            default_text="no grid",
        ),
        Param(
            "steps",
            Kind.INTEGER,
            "grid points per joint (3 to 1001)",
            default=121,
            http=False,
            argument=False,
        ),
        Param("seed", Kind.INTEGER, "random seed for {scan}", default=0, low=0, http=False, argument=False),
        Param(
            "max_points",
            Kind.INTEGER,
            "distinct singular configurations to report",
            default=12,
            low=1,
            http=False,
            argument=False,
        ),
        Param(
            "plot",
            Kind.TEXT,
            "write a manipulability map (and, planar, ellipses)",
            metavar="FILE.png",
            http=False,
            argument=False,
            default_text="no plot",
        ),
    ),
    (results.SingularityResult,),
    description="Rank, measures, lost directions, null motions, boundary or interior.",
    cost_exponent=3,
    warm_up=({"q": (0.3, 0.0), "rows": "vx,vy", "gradient": True},),
)

JACOBIAN_DOT = Analysis(
    "jacobian-dot",
    "J̇ = d/dt J(q + t q̇): the Jacobian's rate along the joint rates",
    commands.jacobian_dot,
    (
        Q,
        _QDOT.but(help="joint rates [rad/s | m/s] J̇ is taken along"),
        FRAME,
        _FORM_ANALYTICAL,
        EXPRESSED_IN,
        ROWS.but(default_text="all six"),
        POINT.but(help="a point fixed on the frame, x,y,z [m] in its coordinates: its J̇"),
        _ORIENTATION,
    ),
    (results.JacobianDotResult,),
    description="J̇ = d/dt J_form(q + t q̇) with the Jacobian's labels.",
    text=texts.jacobian_dot_text,
    warm_up=({"qdot": (1.0, 0.5), "form": "body", "point": (0.1, 0.0, 0.0)},),
)

ACCELERATION = Analysis(
    "acceleration",
    "[a; α] = J q̈ + J̇ q̇: classical acceleration of the frame origin",
    commands.acceleration,
    (
        Q,
        _QDOT,
        Param("qddot", Kind.JOINT_RATES, "joint accelerations [rad/s² | m/s²]", required=True),
        FRAME,
        EXPRESSED_IN.but(help="the frame whose axes the result uses"),
        _ACC_ROWS.but(default_text="all six"),
        POINT.but(help="a point fixed on the frame, x,y,z [m] in its coordinates: its acceleration"),
    ),
    (results.AccelerationResult,),
    description="The classical acceleration of the frame origin and the angular one.",
    text=texts.acceleration_text,
    warm_up=({"qdot": (1.0, 0.5), "qddot": (0.2, 0.1), "expressed_in": "tip"},),
)

INVERSE_ACCELERATION = Analysis(
    "inverse-acceleration",
    "joint accelerations for a commanded [a; α], by m-vs-n case",
    commands.inverse_acceleration,
    (
        Q,
        _QDOT,
        Param(
            "acceleration",
            Kind.TASK_VECTOR,
            "the commanded [a; α], one value per selected row [m/s², rad/s²]",
            required=True,
        ),
        FRAME,
        _ACC_ROWS,
        EXPRESSED_IN.but(help="the frame whose axes the commanded acceleration uses"),
        _METHOD,
        _DAMPING,
        _TOL,
        POINT.but(help="the acceleration is of this point fixed on the frame, x,y,z [m] in its coordinates"),
    ),
    (results.InverseAccelerationResult,),
    description="J q̈ = [a; α] - J̇ q̇ by the m-vs-n case.",
    text=texts.inverse_acceleration_text,
    cost_exponent=3,
    warm_up=({"qdot": (1.0, 0.5), "acceleration": (0.1, 0.2), "rows": "ax,ay"},),
)

#: The built-in analyses, in the order ``jacserve --help`` lists them.
BUILT_IN = tuple(
    register(a)
    for a in (
        JACOBIAN,
        VELOCITY,
        INVERSE_VELOCITY,
        SINGULARITY,
        STATICS,
        JACOBIAN_DOT,
        ACCELERATION,
        INVERSE_ACCELERATION,
    )
)

_LOADED = False
_LOCK = threading.Lock()


def _load_plugins() -> None:
    """The analyses of installed packages (entry points in ``jacserve.analyses``), once.

    importlib.metadata is imported only where a distribution may declare one
    (:func:`~jacserve.usecases.plugin_scan.may_declare`): most installs have no plug-in, and its
    import and scan are a large part of a CLI command's start-up.
    """
    global _LOADED
    with _LOCK:
        if _LOADED:
            return
        points = ()
        if may_declare(ENTRY_POINT_GROUP):
            from importlib.metadata import entry_points

            points = entry_points(group=ENTRY_POINT_GROUP)
        for point in points:
            try:
                loaded = point.load()  # a module that registers its analyses, or an Analysis
            except Exception as exc:  # a broken plug-in must not take the tool down
                import logging  # on use: a command that loads no broken plug-in never logs

                logging.getLogger(__name__).warning(
                    "analysis plug-in %s could not be loaded: %s", point.value, exc
                )
                continue
            if isinstance(loaded, Analysis):
                register(loaded)
        _LOADED = True


def analyses() -> Mapping[str, Analysis]:
    """Every declared analysis by name: the built-in ones, then the plug-ins', in declaration order."""
    if not _LOADED:
        _load_plugins()
    return registered()


def get(name: str) -> Analysis:
    """The analysis ``name``; :class:`InputError` listing the declared names if there is none."""
    found = analyses().get(name)
    if found is None:
        raise InputError(f"unknown analysis {name!r}; analyses: {', '.join(analyses())}", field="analysis")
    return found
