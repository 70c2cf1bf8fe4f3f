"""Request and response bodies of the HTTP API (pydantic), with the CLI's JSON field names.

Requests are strict: unknown fields are refused (a misspelt ``expresed_in`` is a 422, not a
silently ignored option), types are not coerced (``"seed": false`` or ``"q": ["1"]`` is a 422),
numbers must be finite and within sane bounds (joint values and rates within ±1e6 [rad, m,
rad/s, m/s], wrench components within ±1e9 [N, N·m]), so that no answer can overflow.

``q`` is one configuration (a list of n numbers) or a batch (a list of lists); in a batch every
other per-configuration vector (``qdot``, ``twist``, ``wrench``, ``tau``) is either one vector,
used for every configuration, or a list of the same length. The hard bounds here
(:data:`HARD_MAX_BATCH`, :data:`HARD_MAX_DOF`) are the schema's; the server's settings may set
tighter ones (``max_batch``, ``max_dof``, ``max_check_samples``) and answer 422 past them.

Responses are documented by the ``*Out`` models; the handlers return the analyses' JSON exactly
as the CLI's ``--json`` prints it (``result.to_dict()`` through :func:`jacserve.results.jsonable`),
so these models describe rather than reshape it. ``null`` stands for an infinite value (e.g. the
condition number at a singularity). Every matrix or 6-vector carries its labels (``rows``,
``joints``, ``wrench_labels``), its frame, expressed-in frame and reference point.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

__all__ = [
    "HARD_MAX_BATCH",
    "HARD_MAX_DOF",
    "CheckOut",
    "CheckRequest",
    "ErrorOut",
    "HealthOut",
    "InverseStaticsOut",
    "InverseVelocityOut",
    "InverseVelocityRequest",
    "JacobianOut",
    "JacobianRequest",
    "ModelCreate",
    "ModelList",
    "ModelOut",
    "RegistryOut",
    "SingularityOut",
    "SingularityRequest",
    "StaticsOut",
    "StaticsRequest",
    "TransformOut",
    "TransformRequest",
    "VelocityOut",
    "VelocityRequest",
    "batch_size",
]

#: Most configurations one batched request may carry (the settings may allow fewer).
HARD_MAX_BATCH = 1000
#: Most joint variables a vector may have (the settings' ``max_dof`` may allow fewer).
HARD_MAX_DOF = 1000

_Q_BOUND = 1e6
_WRENCH_BOUND = 1e9

Joint = Annotated[float, Field(allow_inf_nan=False, ge=-_Q_BOUND, le=_Q_BOUND)]
Force = Annotated[float, Field(allow_inf_nan=False, ge=-_WRENCH_BOUND, le=_WRENCH_BOUND)]
Metres = Annotated[float, Field(allow_inf_nan=False, ge=-_Q_BOUND, le=_Q_BOUND)]
JointVector = Annotated[list[Joint], Field(min_length=1, max_length=HARD_MAX_DOF)]
JointVectors = JointVector | Annotated[list[JointVector], Field(min_length=1, max_length=HARD_MAX_BATCH)]
TwistVector = Annotated[list[Joint], Field(min_length=1, max_length=6)]
Twists = TwistVector | Annotated[list[TwistVector], Field(min_length=1, max_length=HARD_MAX_BATCH)]
Wrench = Annotated[list[Force], Field(min_length=6, max_length=6)]
Wrenches = Wrench | Annotated[list[Wrench], Field(min_length=1, max_length=HARD_MAX_BATCH)]
Torques = Annotated[list[Force], Field(min_length=1, max_length=HARD_MAX_DOF)]
TorqueVectors = Torques | Annotated[list[Torques], Field(min_length=1, max_length=HARD_MAX_BATCH)]
Name = Annotated[str, Field(min_length=1, max_length=256)]
Rows = (
    Annotated[str, Field(max_length=64)]
    | Annotated[list[Annotated[str, Field(max_length=8)]], Field(max_length=6)]
)
Tolerance = Annotated[float, Field(allow_inf_nan=False, gt=0, le=1e6)]
FormName = Literal["conventional", "screw", "body"]

_FRAME = "end-effector frame {n} (default: the model's default frame)"
_ROWS = "task rows, e.g. 'vx,vy', a group (all, linear, angular, planar) or a list of labels"
_EXPRESSED = "conventional form only: frame whose axes the rows use (Craig's ^kJ; default the base)"
_Q = "joint positions [rad | m], model joint order; a list of lists is a batch"


def batch_size(value: Any) -> int | None:
    """Number of configurations if ``value`` is a batch (a list of lists), else ``None``."""
    if isinstance(value, list) and value and isinstance(value[0], list):
        return len(value)
    return None


class _Request(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, protected_namespaces=())


class _Out(BaseModel):
    model_config = ConfigDict(protected_namespaces=())


# ---------------------------------------------------------------------------------------- requests
class ModelCreate(_Request):
    """Upload a URDF, or name a bundled or example-robot-data model: exactly one of ``urdf``, ``name``."""

    urdf: str | None = Field(
        None,
        description="URDF text (untrusted: no DOCTYPE or entities; size, link and depth caps apply; "
        "geometry is dropped)",
    )
    name: str | None = Field(
        None,
        min_length=1,
        max_length=100,
        pattern=r"^[A-Za-z0-9_.\-]+$",
        description="a bundled or example-robot-data model name (GET /v1/registry lists them)",
    )
    frame: Name | None = Field(None, description="default end-effector frame (default: the model's tip)")
    lock: dict[Annotated[str, Field(max_length=256)], Joint] | None = Field(
        None, max_length=100, description="joints to hold fixed, name -> value [rad | m]"
    )

    @model_validator(mode="after")
    def _one_source(self) -> ModelCreate:
        if (self.urdf is None) == (self.name is None):
            raise ValueError("give exactly one of 'urdf' (URDF text) or 'name' (a model name)")
        return self


class JacobianRequest(_Request):
    """The Jacobian in a chosen form, frame and expressed-in frame."""

    q: JointVectors = Field(description=_Q)
    frame: Name | None = Field(None, description=_FRAME)
    form: FormName = Field("conventional", description="conventional [v; w], screw [w; v_o], body [w_b; v_b]")
    rows: Rows | None = Field(None, description=_ROWS)
    expressed_in: Name | None = Field(None, description=_EXPRESSED)
    crosscheck: bool = Field(False, description="attach the native implementation's residual")


class VelocityRequest(_Request):
    """The direct velocity problem: twist = J q̇ and every link's velocity."""

    q: JointVectors = Field(description=_Q)
    qdot: JointVectors = Field(description="joint rates [rad/s | m/s]")
    frame: Name | None = Field(None, description=_FRAME)
    form: FormName = "conventional"
    crosscheck: bool = False


class InverseVelocityRequest(_Request):
    """Joint rates for a commanded twist, by the m-vs-n case."""

    q: JointVectors = Field(description=_Q)
    twist: Twists = Field(description="the commanded twist, one value per selected row, in the form's order")
    frame: Name | None = Field(None, description=_FRAME)
    form: FormName = "conventional"
    rows: Rows | None = Field(None, description=_ROWS + " (default: the model's default rows)")
    expressed_in: Name | None = Field(None, description=_EXPRESSED)
    method: Literal["auto", "exact", "pinv", "dls"] = Field(
        "auto", description="auto: exact / minimum-norm / least-squares by case, damped near a singularity"
    )
    damping: Annotated[float, Field(allow_inf_nan=False, ge=0, le=1e6)] | None = Field(
        None, description="damping λ of damped least squares (default: from σ_min)"
    )
    secondary: JointVector | None = Field(None, description="a joint motion projected into the null space")
    tol: Tolerance | None = Field(None, description="rank tolerance on singular values")


class StaticsRequest(_Request):
    """Joint torques τ = JᵀF for a tip wrench, or (``tau``) the tip wrench a torque vector balances."""

    q: JointVectors = Field(description=_Q)
    wrench: Wrenches | None = Field(
        None,
        description="conventional pairing: fx,fy,fz,nx,ny,nz [N, N·m] in base axes, moment about the "
        "frame origin; screw pairing: mx,my,mz,fx,fy,fz, moment about the base origin",
    )
    tau: TorqueVectors | None = Field(None, description="inverse statics: joint torques [N·m | N]")
    frame: Name | None = Field(None, description=_FRAME)
    pairing: Literal["conventional", "screw"] = "conventional"
    gravity: bool = Field(False, description="also report the gravity torques, separately")
    wrench_frame: Name | None = Field(None, description="the wrench is given at this frame of the same body")
    point: Annotated[list[Metres], Field(min_length=3, max_length=3)] | None = Field(
        None, description="the force acts at this point x,y,z [m] of the frame"
    )
    rows: Rows | None = Field(None, description="with tau: wrench components, named by their twist rows")
    crosscheck: bool = False

    @model_validator(mode="after")
    def _one_load(self) -> StaticsRequest:
        if (self.wrench is None) == (self.tau is None):
            raise ValueError("give 'wrench' (torques for a tip wrench) or 'tau' (the wrench they balance)")
        return self


class SingularityRequest(_Request):
    """Rank, measures, lost directions, null motions, boundary or interior."""

    q: JointVectors = Field(description=_Q)
    frame: Name | None = Field(None, description=_FRAME)
    rows: Rows | None = Field(None, description=_ROWS + " (default: the model's default rows)")
    expressed_in: Name | None = Field(None, description="frame whose axes the rows use (default the base)")
    tol: Tolerance | None = Field(None, description="rank tolerance on singular values")


class CheckRequest(_Request):
    """Pinocchio vs the native reimplementation vs finite differences, on seeded random configurations."""

    samples: int = Field(20, ge=1, le=200, description="random configurations (the server may allow fewer)")
    seed: int = Field(0, ge=0, le=2**32 - 1, description="random seed")


class TransformRequest(_Request):
    """The 6×6 twist or wrench transform of a pose ``T_a_b`` (pose of b in a), optionally applied."""

    pose: Annotated[list[Metres], Field(min_length=6, max_length=6)] | None = Field(
        None, description="x, y, z [m], roll, pitch, yaw [rad] (URDF rpy) of frame b in frame a"
    )
    matrix: (
        Annotated[
            list[Annotated[list[Metres], Field(min_length=4, max_length=4)]],
            Field(min_length=4, max_length=4),
        ]
        | None
    ) = Field(None, description="the 4×4 homogeneous T_a_b, row by row")
    twist: Annotated[list[Joint], Field(min_length=6, max_length=6)] | None = Field(
        None, description="a twist of frame b, in 'order'"
    )
    wrench: Wrench | None = Field(
        None, description="a wrench at frame b, in 'order' (force first if linear-first)"
    )
    order: Literal["linear-first", "angular-first"] = "linear-first"

    @model_validator(mode="after")
    def _one_each(self) -> TransformRequest:
        if (self.pose is None) == (self.matrix is None):
            raise ValueError("give the pose T_a_b as 'pose' (6 numbers) or 'matrix' (4×4), exactly one")
        if self.twist is not None and self.wrench is not None:
            raise ValueError("transform either a 'twist' or a 'wrench', not both")
        return self


# ---------------------------------------------------------------------------------------- responses
class ErrorDetail(_Out):
    """What went wrong: a stable ``code`` and a one-line ``message`` naming the problem."""

    code: str
    message: str
    field: str | None = Field(None, description="the request field the error is about, when one is")
    details: list[dict[str, Any]] | None = None


class ErrorOut(_Out):
    """Every error answer: ``{"error": {"code", "message"}}``."""

    error: ErrorDetail


class JointOut(_Out):
    """One joint velocity variable (a Jacobian column)."""

    name: str
    type: str
    axis: list[float]
    limits: list[float] | None
    parent: str
    child: str
    mimics: list[str]


class FrameOut(_Out):
    """A frame that can be chosen: ``link``, ``fixed-joint`` or ``joint``."""

    name: str
    kind: str


class ModelOut(_Out):
    """A stored model: ``Robot.info()`` plus its id (the CLI's ``info`` JSON, ``source`` aside)."""

    id: str = Field(description="content hash of the canonical URDF, name and defaults")
    name: str
    model: str
    n: int
    joints: list[JointOut]
    mimic_joints: list[dict[str, Any]]
    frames: list[FrameOut]
    base_frame: str
    default_frame: str | None
    default_rows: str | None = None
    notes: list[str]
    source: Literal["upload", "registry"]
    urdf_sha256: str = Field(description="SHA-256 of the canonical URDF text")
    created_at: float = Field(description="when the model was first stored [s since the epoch]")


class ModelSummary(_Out):
    """One line of the model list."""

    id: str
    name: str
    n: int
    default_frame: str | None
    source: str
    created_at: float


class ModelList(_Out):
    """Stored models, oldest first."""

    models: list[ModelSummary]
    total: int
    limit: int
    offset: int


class RegistryEntryOut(_Out):
    """A model that can be named in ``POST /v1/models``."""

    name: str
    source: str
    summary: str
    default_frame: str | None


class RegistryOut(_Out):
    """Bundled and example-robot-data models, and the robots not served by name."""

    models: list[RegistryEntryOut]
    not_served: list[dict[str, str]]


class CrosscheckOut(_Out):
    """The native implementation's residual for one result."""

    name: str
    compared: str
    max_abs_error: float
    max_scaled_error: float
    tolerance: float
    passed: bool


class JacobianOut(_Out):
    """The CLI's ``jacobian`` JSON."""

    matrix: list[list[float]] = Field(
        description="m×n; row i is component rows[i] per unit rate of each joint"
    )
    rows: list[str]
    joints: list[str]
    form: str
    frame: str
    expressed_in: str
    reference_point: str
    q: list[float]
    model: str
    crosscheck: CrosscheckOut | None = None


class JacobianBatchOut(_Out):
    """One result per configuration of the batch, in order."""

    results: list[JacobianOut]


class LinkVelocityOut(_Out):
    """One link's velocity: v [m/s], w [rad/s] in its own frame, and in base axes."""

    name: str
    v: list[float]
    w: list[float]
    v_base: list[float]
    w_base: list[float]
    expressed_in: str


class VelocityOut(_Out):
    """The CLI's ``velocity`` JSON."""

    twist: list[float]
    rows: list[str]
    form: str
    frame: str
    expressed_in: str
    reference_point: str
    q: list[float]
    qdot: list[float]
    joints: list[str]
    links: list[LinkVelocityOut]
    model: str
    crosscheck: CrosscheckOut | None = None


class VelocityBatchOut(_Out):
    """One result per configuration of the batch, in order."""

    results: list[VelocityOut]


class InverseVelocityOut(_Out):
    """The CLI's ``inverse-velocity`` JSON (``null`` numbers are infinite)."""

    qdot: list[float]
    joints: list[str]
    twist: list[float]
    rows: list[str]
    residual: list[float]
    residual_norm: float
    unreachable: list[float]
    method: str
    case: str
    condition_number: float | None
    singular_values: list[float]
    rank: int
    damping: float
    amplification: float
    max_amplification: float | None
    null_space: list[list[float]]
    secondary: list[float] | None
    form: str
    frame: str
    expressed_in: str
    reference_point: str
    q: list[float]
    notes: list[str]
    model: str


class InverseVelocityBatchOut(_Out):
    """One result per configuration of the batch, in order."""

    results: list[InverseVelocityOut]


class LinkForceOut(_Out):
    """The wrench link i-1 exerts on link i: f [N], n [N·m] in the link frame, and in base axes."""

    name: str
    joint: str
    f: list[float]
    n: list[float]
    f_base: list[float]
    n_base: list[float]
    tau: float


class StaticsOut(_Out):
    """The CLI's ``statics`` JSON for a wrench: τ = JᵀF (gravity apart)."""

    tau: list[float]
    joints: list[str]
    wrench: list[float]
    wrench_labels: list[str]
    pairing: str
    frame: str
    expressed_in: str
    moment_about: str
    q: list[float]
    links: list[LinkForceOut]
    gravity_tau: list[float] | None
    model: str
    wrench_given: dict[str, Any] | None = None
    crosscheck: CrosscheckOut | None = None


class InverseStaticsOut(_Out):
    """The CLI's ``statics --tau`` JSON: the tip wrench a torque vector balances."""

    wrench: list[float]
    wrench_labels: list[str]
    tau: list[float]
    joints: list[str]
    unbalanced_tau: list[float]
    unbalanced_norm: float
    rank: int
    case: str
    structural_wrenches: list[list[float]]
    frame: str
    expressed_in: str
    moment_about: str
    q: list[float]
    model: str


class StaticsBatchOut(_Out):
    """One result per configuration of the batch, in order."""

    results: list[StaticsOut | InverseStaticsOut]


class DirectionOut(_Out):
    """A labelled unit direction (task direction or joint motion)."""

    vector: list[float]
    labels: list[str]
    sigma: float
    text: str


class EllipsoidOut(_Out):
    """Principal axes (rows of ``axes``) and semi-axis lengths (``null``: infinite)."""

    rows: list[str]
    axes: list[list[float]]
    lengths: list[float | None]


class MeasuresOut(_Out):
    """SVD measures of a block of rows."""

    rows: list[str]
    singular_values: list[float]
    rank: int
    manipulability: float
    condition_number: float | None
    inverse_condition: float
    velocity_ellipsoid: EllipsoidOut
    force_ellipsoid: EllipsoidOut


class SingularityOut(_Out):
    """The CLI's ``singularity`` JSON (without a scan)."""

    rank: int
    singular: bool
    kind: str | None
    singular_values: list[float]
    det: float | None
    manipulability: float
    condition_number: float | None
    inverse_condition: float
    case: str
    tolerance: float
    rows: list[str]
    joints: list[str]
    frame: str
    expressed_in: str
    q: list[float]
    form: str
    reference_point: str
    lost_directions: list[DirectionOut]
    null_motions: list[DirectionOut]
    second_order: list[dict[str, Any]]
    collinear_axes: list[list[str]]
    parallel_axes: list[list[str]]
    translation: MeasuresOut | None
    rotation: MeasuresOut | None
    velocity_ellipsoid: EllipsoidOut | None
    force_ellipsoid: EllipsoidOut | None
    kind_method: str
    notes: list[str]
    model: str


class SingularityBatchOut(_Out):
    """One result per configuration of the batch, in order."""

    results: list[SingularityOut]


class QuantityOut(_Out):
    """One compared quantity of a check."""

    name: str
    compared: str
    max_abs_error: float
    max_scaled_error: float
    tolerance: float
    passed: bool


class CheckOut(_Out):
    """The CLI's ``check`` JSON for one model."""

    model: str
    frames: list[str]
    samples: int
    seed: int
    passed: bool
    max_abs_error: dict[str, float]
    tolerance: dict[str, float]
    quantities: list[QuantityOut]


class PoseOut(_Out):
    """The pose T_a_b: 4×4 matrix, translation [m], URDF roll-pitch-yaw [rad]."""

    matrix: list[list[float]]
    xyz: list[float]
    rpy: list[float]


class TransformOut(_Out):
    """The CLI's ``transform`` JSON: ``X`` with ``twist_a = X twist_b`` (or the wrench map)."""

    pose: PoseOut
    order: str
    kind: Literal["twist", "wrench"]
    rows: list[str]
    matrix: list[list[float]]
    input: list[float] | None = None
    result: list[float] | None = None


class WorkersOut(_Out):
    """The worker pool: size, live processes, and what happened to them."""

    size: int
    pids: list[int]
    alive: int
    idle: int
    tasks: int
    restarts: int
    crashes: int
    timeouts: int
    last_failure: str | None
    sandbox_events: list[str] = Field(
        description="file, process or network access seen in a worker while it handled a request "
        "(expected empty; the first ones are kept)"
    )


class HealthOut(_Out):
    """Liveness and the counters operators watch."""

    status: Literal["ok"]
    version: str
    uptime_s: float
    models: int
    workers: WorkersOut
