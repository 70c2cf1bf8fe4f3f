"""Every result type of jacserve, defined once: each matrix or 6-vector travels with its conventions.

Each result is a frozen dataclass whose field names are the JSON field names of the CLI's
``--json`` and of the HTTP service; :meth:`to_dict` gives that JSON form (NumPy arrays become
lists, infinities ``null``), and the service's OpenAPI schema is generated from these same
definitions (:mod:`jacserve.service.schemas`). Array fields say their shape in their type:
:data:`Vector` (a list of numbers) or :data:`Matrix` (a list of lists); optional extras whose
metadata says ``omit_none`` are left out of the JSON when unset (``crosscheck``, ``wrench_given``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Annotated, Any

import numpy as np

from .display import Table
from .tables import table_of

__all__ = [
    "OMIT_NONE",
    "AccelerationResult",
    "AnalyzeResult",
    "Audit",
    "CapacityResult",
    "CheckReport",
    "ClosestToSingular",
    "CrosscheckSection",
    "Direction",
    "Ellipsoid",
    "FrameDiff",
    "InverseAccelerationResult",
    "InverseStaticsResult",
    "InverseVelocityResult",
    "JacobianDotResult",
    "JacobianResult",
    "JointChange",
    "LinkForce",
    "LinkVelocity",
    "Matrix",
    "Measures",
    "ModelChanges",
    "ModelDiffResult",
    "NearestSingular",
    "Quantity",
    "RegressCheck",
    "RegressReport",
    "Residual",
    "Result",
    "ScanResult",
    "SecondOrder",
    "SingularPoint",
    "SingularityResult",
    "SnapshotResult",
    "StaticsResult",
    "StaticsSection",
    "SweepSummary",
    "TransformResult",
    "Vector",
    "VelocityResult",
    "WorkspaceDiff",
    "WrenchGiven",
    "jsonable",
]

#: A 1-D float array; JSON: a list of numbers (``null`` for an infinite entry).
Vector = Annotated[np.ndarray, "vector"]
#: A 2-D float array; JSON: a list of rows.
Matrix = Annotated[np.ndarray, "matrix"]
#: Field metadata: leave the field out of the JSON while it is ``None``.
OMIT_NONE = {"omit_none": True}


def jsonable(value: Any, nested: bool = False) -> Any:
    """Convert NumPy arrays and scalars, tuples and nested dataclasses into JSON-ready values.

    ``nested``: ``value`` is part of a result (a field of one), whose own parts show their
    ``warnings`` only when they have some; a result itself always shows them.
    """
    if isinstance(value, np.ndarray):
        return (
            jsonable(value.tolist())
            if value.dtype.kind == "f" and not np.all(np.isfinite(value))
            else value.tolist()
        )
    if isinstance(value, float) and not np.isfinite(value):
        return None  # JSON has no inf/nan: null means infinite (e.g. the condition number at a singularity)
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return jsonable(value.item())
    if isinstance(value, dict):
        return {k: jsonable(v, nested) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v, nested) for v in value]
    if isinstance(value, _Result) and nested:  # a part of a result: its warnings only when it has some
        out = value.to_dict()
        if not out.get("warnings"):
            out.pop("warnings", None)
        return out
    if hasattr(value, "to_dict"):
        return value.to_dict()
    if hasattr(value, "value") and hasattr(type(value), "__members__"):  # an Enum
        return value.value
    return value


class _Shown:
    """How a result shows itself (:mod:`jacserve.core.tables`): ``print``, IPython, notebooks, pandas."""

    def as_table(self) -> Table:
        """The result as a labelled table: title with its conventions, row and column labels."""
        return table_of(self)

    def __str__(self) -> str:
        """The labelled table as text (``print(robot.jacobian(q))``)."""
        return self.as_table().text()

    def _repr_pretty_(self, p, cycle: bool) -> None:
        """IPython's pretty printer: the labelled table."""
        p.text(f"{type(self).__name__}(...)" if cycle else str(self))

    def _repr_html_(self) -> str:
        """A notebook's rich display: the labelled table as HTML."""
        return self.as_table().html()

    def to_dataframe(self):
        """The labelled table as a pandas DataFrame (needs the extra ``jacserve[pandas]``)."""
        return self.as_table().dataframe()


class _Warnings:
    """The ``warnings`` field of every result: a tuple of lines, or, until first read, their recipe.

    A result may hold, in place of the tuple, a callable that computes the lines from the result
    itself (``recipe(result) -> lines``): the single Jacobian calls leave their warnings so
    (:mod:`jacserve.kinematics.single`), to keep the cost out of a call whose warnings are rarely
    read. The first read computes them and keeps the tuple; :meth:`_Result.to_dict`, ``==``,
    ``repr``, pickling and :func:`dataclasses.replace` all read the field, so they see the lines.
    """

    def __get__(self, result, owner=None):
        if result is None:  # the class's attribute: the field's default (none)
            return ()
        values = result.__dict__
        lines = values.get("warnings", ())
        if type(lines) is not tuple:  # a recipe: computed once, kept
            lines = values["warnings"] = tuple(lines(result))
        return lines

    def __set__(self, result, lines) -> None:
        result.__dict__["warnings"] = lines  # only the dataclass __init__ gets here: results are frozen


def _same(a: Any, b: Any) -> bool:
    """Value equality of two field values (see :meth:`_Result.__eq__`)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        if not (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)) or a.shape != b.shape:
            return False
        nan_aware = a.dtype.kind in "fc" and b.dtype.kind in "fc"
        return bool(np.array_equal(a, b, equal_nan=nan_aware))
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return type(a) is type(b) and len(a) == len(b) and all(map(_same, a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, float) and isinstance(b, float) and a != a and b != b:
        return True  # NaN equals NaN here, as in the arrays
    return bool(a == b)


def _shape(array: np.ndarray) -> str:
    return "×".join(str(size) for size in array.shape) or "scalar"


def _labels(names: tuple) -> str:
    """Row or joint labels, short: ``vx,vy`` or ``vx..wz``."""
    return ",".join(names) if len(names) <= 3 else f"{names[0]}..{names[-1]}"


def _summary(name: str, value: Any) -> str | None:
    """One field of :meth:`_Result.__repr__`: an array shape, a short string, labels, a scalar (or None)."""
    if isinstance(value, np.ndarray):
        return f"{name} {_shape(value)}"
    if isinstance(value, str):
        return f"{name} {value!r}" if len(value) <= 40 else None
    if isinstance(value, tuple) and value and all(isinstance(v, str) and len(v) <= 40 for v in value):
        return f"{name} {_labels(value)}"  # labels (rows, joints), not sentences (notes)
    if isinstance(value, (bool, np.bool_)):
        return f"{name} {bool(value)}"
    if isinstance(value, (int, float, np.integer, np.floating)):  # the scalars that matter most
        return (
            f"{name} {float(value):.6g}"
            if isinstance(value, (float, np.floating))
            else f"{name} {int(value)}"
        )
    return None


@dataclass(frozen=True, kw_only=True, eq=False, repr=False)
class _Result(_Shown):
    """The base of every result: the fields below come after each result's own, by keyword only.

    Results are values: ``==`` compares the type and every field by value (arrays by shape and
    element by element, exactly; NaN equals NaN at the same place, so that a result equals its
    copy and its pickled round trip; nested results and tuples recursively). They hold arrays, so
    they are not hashable: ``hash(result)`` raises ``TypeError``, as for a list. ``repr`` is a short
    summary (the type, each array's shape, the short fields and the scalars); ``print`` shows the
    labelled table.
    Every result pickles and copies by its fields (its warnings computed first).

    Attributes:
        warnings: one-line warnings about the result (q outside the joint limits, near a
            singularity, damping applied, …); empty when there is none. In the JSON of a top-level
            result always; in a nested part only when it has some. (See :class:`_Warnings`.)
    """

    warnings: tuple[str, ...] = _Warnings()  # type: ignore[assignment]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """Every result type compares, hashes and shows itself as :class:`_Result` does.

        Set before the ``@dataclass`` decorator runs, which then leaves them alone (it writes its
        own ``__eq__``, ``__hash__`` and ``__repr__`` only where the class has none). The result types
        here are declared ``@dataclass(frozen=True, eq=False, repr=False)``: the decorator would compile
        an ``__eq__`` and a ``__repr__`` only to discard them, a third of its work at import.
        """
        super().__init_subclass__(**kwargs)
        for name in ("__eq__", "__hash__", "__repr__"):
            if name not in cls.__dict__:
                setattr(cls, name, getattr(_Result, name))

    def __eq__(self, other: object) -> bool:
        """Same type and every field equal by value (see the class docstring)."""
        if type(other) is not type(self):
            return NotImplemented
        return all(_same(getattr(self, f.name), getattr(other, f.name)) for f in fields(self))

    def __hash__(self) -> int:
        """Results are not hashable (they hold arrays): ``TypeError``."""
        raise TypeError(f"unhashable type: {type(self).__name__!r} (a result holds arrays)")

    def __repr__(self) -> str:
        """A short summary: the type, each array's shape, the short strings and labels, the warnings.

        E.g. ``JacobianResult(matrix 6×6, rows vx..wz, joints shoulder_pan_joint..wrist_3_joint, form
        'conventional', frame 'tool0', …)``; ``print`` gives the numbers in a labelled table.
        """
        parts = [
            part
            for f in fields(self)
            if f.name != "warnings" and (part := _summary(f.name, getattr(self, f.name))) is not None
        ]
        count = len(self.warnings)
        if count:
            parts.append(f"{count} warning{'s' if count > 1 else ''}")
        return f"{type(self).__name__}({', '.join(parts)})"

    def __getstate__(self) -> dict[str, Any]:
        """The fields by name, warnings computed (what pickle and :mod:`copy` keep)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def to_dict(self) -> dict[str, Any]:
        """The JSON-ready form: field name -> value, arrays as nested lists (``warnings`` last)."""
        out = {}
        for f in fields(self):  # type: ignore[arg-type]
            if f.name == "warnings":
                continue
            value = getattr(self, f.name)
            if value is None and f.metadata.get("omit_none"):
                continue
            out[f.name] = jsonable(value, nested=True)
        out["warnings"] = list(self.warnings)
        return out

    def with_warnings(self, *lines: str):
        """A copy with ``lines`` added to its warnings (each once, in order)."""
        merged = tuple(dict.fromkeys((*self.warnings, *(line for line in lines if line))))
        return self if merged == self.warnings else self.with_(warnings=merged)

    def __getitem__(self, name: str) -> Any:
        """Field access by name (``result["kind"]``), as for the JSON dicts these results replaced."""
        if name not in self.__dataclass_fields__:  # type: ignore[attr-defined]
            raise KeyError(name)
        return getattr(self, name)

    def with_(self, **changes: Any):
        """A copy with some fields replaced (the result itself stays frozen)."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}  # type: ignore[arg-type]
        values.update(changes)
        return type(self)(**values)


@dataclass(frozen=True, eq=False, repr=False)
class JacobianResult(_Result):
    """A Jacobian with its conventions.

    Attributes:
        matrix: ``(m, n)`` array; row i is the twist component ``rows[i]`` per unit rate of each joint.
        rows: row labels (``vx`` … ``wz``) in the order of ``matrix``'s rows.
        joints: column labels, the model's joint order.
        form: ``conventional``, ``screw`` or ``body``.
        frame: the end-effector frame {n}.
        expressed_in: the frame whose axes the rows are expressed in.
        reference_point: the point whose linear velocity the v rows give.
        q: the configuration [rad or m], one value per joint.
        model: the model's name.
        point: for a point Jacobian (``--point``), the point's coordinates in ``frame`` [m].
        orientation: for the analytical form, the representation whose rates the angular rows give
            (``rpy``, ``quaternion`` or ``exponential``).
    """

    matrix: Matrix
    rows: tuple[str, ...]
    joints: tuple[str, ...]
    form: str
    frame: str
    expressed_in: str
    reference_point: str
    q: Vector
    model: str = ""
    crosscheck: Quantity | None = field(default=None, metadata=OMIT_NONE)
    point: Vector | None = field(default=None, metadata=OMIT_NONE)
    orientation: str | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True, eq=False, repr=False)
class LinkVelocity(_Result):
    """One link's velocity: origin linear velocity ``v`` [m/s] and angular velocity ``w`` [rad/s].

    ``v``/``w`` are expressed in the link's own frame (Craig's ``^i v_i``, ``^i w_i``);
    ``v_base``/``w_base`` are the same vectors in the base frame's axes.
    """

    name: str
    v: Vector
    w: Vector
    v_base: Vector
    w_base: Vector
    expressed_in: str


@dataclass(frozen=True, eq=False, repr=False)
class VelocityResult(_Result):
    """The direct velocity problem: the end-effector twist ``J q̇`` and every link's velocity."""

    twist: Vector
    rows: tuple[str, ...]
    form: str
    frame: str
    expressed_in: str
    reference_point: str
    q: Vector
    qdot: Vector
    joints: tuple[str, ...]
    links: tuple[LinkVelocity, ...] = field(default=())
    model: str = ""
    crosscheck: Quantity | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True, eq=False, repr=False)
class LinkForce(_Result):
    """The wrench link i-1 exerts on link i across joint i (Craig's ``f_i``, ``n_i``).

    ``f`` [N] and ``n`` [N·m] (moment about the link frame's origin) are in the link's own
    frame; ``f_base``/``n_base`` the same vectors in base axes. ``tau`` is the joint's share:
    ``n · z`` for a revolute joint [N·m], ``f · z`` for a prismatic one [N].
    """

    name: str
    joint: str
    f: Vector
    n: Vector
    f_base: Vector
    n_base: Vector
    tau: float


@dataclass(frozen=True, eq=False, repr=False)
class StaticsResult(_Result):
    """Static joint torques ``tau = J^T F`` balancing a tip wrench (gravity excluded).

    Attributes:
        tau: joint torques [N·m] (revolute) and forces [N] (prismatic), in ``joints`` order.
        wrench: the wrench as given, components labelled by ``wrench_labels``.
        pairing: ``conventional`` (``[f; n]``, moment about the frame origin, in base axes) or
            ``screw`` (``[m_o; f]``, moment about the base origin).
        links: the inward link-by-link trace.
        gravity_tau: generalized gravity torques, reported apart, when asked for.
        gravity_vector: the gravity acceleration ``gravity_tau`` is for [m/s², base axes], when asked for.
    """

    tau: Vector
    joints: tuple[str, ...]
    wrench: Vector
    wrench_labels: tuple[str, ...]
    pairing: str
    frame: str
    expressed_in: str
    moment_about: str
    q: Vector
    links: tuple[LinkForce, ...] = field(default=())
    gravity_tau: Vector | None = None
    model: str = ""
    wrench_given: WrenchGiven | None = field(default=None, metadata=OMIT_NONE)
    crosscheck: Quantity | None = field(default=None, metadata=OMIT_NONE)
    gravity_vector: Vector | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True, eq=False, repr=False)
class InverseVelocityResult(_Result):
    """The inverse velocity problem: joint rates ``q̇`` for a commanded twist.

    Attributes:
        qdot: joint rates [rad/s or m/s], in ``joints`` order.
        twist: the commanded twist (selected ``rows`` of ``form``).
        residual: ``twist - J q̇``; ``residual_norm`` its norm.
        unreachable: the part of the twist outside the range of J (cannot be produced at this q).
        method: how q̇ was computed, with the damping when damped least squares was used.
        case: ``iso-constrained``, ``redundant`` or ``deficient``.
        null_space: joint motions that move nothing (basis vectors, labelled by ``joints``).
        amplification: ``|q̇| / |twist|`` for this command; ``max_amplification`` is ``1/sigma_min``
            (``inf`` where J is rank deficient, as ``condition_number``; ``null`` in the JSON).
        secondary_objective: what the secondary motion pursues when it is not a given joint motion:
            ``manipulability`` (``gain · ∂w/∂q``, climbing the manipulability of the task rows).
    """

    qdot: Vector
    joints: tuple[str, ...]
    twist: Vector
    rows: tuple[str, ...]
    residual: Vector
    residual_norm: float
    unreachable: Vector
    method: str
    case: str
    condition_number: float
    singular_values: Vector
    rank: int
    damping: float
    amplification: float
    max_amplification: float
    null_space: Matrix
    secondary: Vector | None
    form: str
    frame: str
    expressed_in: str
    reference_point: str
    q: Vector
    notes: tuple[str, ...] = field(default=())
    model: str = ""
    secondary_objective: str | None = field(default=None, metadata=OMIT_NONE)
    #: The joints that can move ``frame`` (its chain; all of them on a serial arm): the n of ``case``.
    moving_joints: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False, repr=False)
class InverseStaticsResult(_Result):
    """Which tip wrench a joint torque vector balances: least squares ``J^T F = tau``.

    Attributes:
        wrench: the (minimum-norm) balancing wrench, components ``wrench_labels`` (conventional
            pairing: force then moment about the frame origin, base axes).
        unbalanced_tau: ``tau - J^T F``: the torques no tip wrench can balance (non-zero when J^T is
            not onto, e.g. a redundant arm); ``unbalanced_norm`` its norm.
        structural_wrenches: wrench directions that need no joint torque (borne by the structure;
            the lost directions at a singularity).
    """

    wrench: Vector
    wrench_labels: tuple[str, ...]
    tau: Vector
    joints: tuple[str, ...]
    unbalanced_tau: Vector
    unbalanced_norm: float
    rank: int
    case: str
    structural_wrenches: Matrix
    frame: str
    expressed_in: str
    moment_about: str
    q: Vector
    model: str = ""

    @property
    def task_rows(self) -> tuple[str, ...]:
        """The twist rows that pair with the selected wrench components (fx <-> vx, nz <-> wz).

        (Its task rows: what the warnings judge.)
        """
        return _twist_rows(self.wrench_labels)


def _twist_rows(labels) -> tuple[str, ...]:
    """The conventional twist rows that pair with wrench or force labels (power: twistᵀ·wrench)."""
    return tuple(_TWIST_OF_WRENCH[label] for label in labels)


_TWIST_OF_WRENCH = {"fx": "vx", "fy": "vy", "fz": "vz", "nx": "wx", "ny": "wy", "nz": "wz"}


@dataclass(frozen=True, eq=False, repr=False)
class WrenchGiven(_Result):
    """A wrench as the user gave it, before it was moved to the end-effector frame.

    Attributes:
        wrench: ``[f; n]`` [N, N·m] as given.
        at_frame: the frame it was given at (its axes, moment about its origin), or ``None``.
        point: the point of the end-effector frame the force acts at [m], or ``None``.
    """

    wrench: Vector
    at_frame: str | None
    point: Vector | None


# ---------------------------------------------------------------------------------------- singularity
@dataclass(frozen=True, eq=False, repr=False)
class Direction(_Result):
    """A labelled unit direction: a task direction (``labels`` = rows) or a joint motion (joints)."""

    vector: Vector
    labels: tuple[str, ...]
    sigma: float
    text: str

    @property
    def components(self) -> dict[str, float]:
        """The direction as a labelled vector, ``{"vx": 0.96, "vy": 0.30, ...}`` (every label)."""
        return {name: float(x) for name, x in zip(self.labels, self.vector)}


@dataclass(frozen=True, eq=False, repr=False)
class Ellipsoid(_Result):
    """Principal axes (unit vectors, one per row of ``axes``) and semi-axis lengths (``null``: infinite)."""

    rows: tuple[str, ...]
    axes: Matrix
    lengths: Vector


@dataclass(frozen=True, eq=False, repr=False)
class Measures(_Result):
    """SVD measures of a block of rows (all rows, translation rows or rotation rows)."""

    rows: tuple[str, ...]
    singular_values: Vector
    rank: int
    manipulability: float
    condition_number: float
    inverse_condition: float
    velocity_ellipsoid: Ellipsoid
    force_ellipsoid: Ellipsoid


@dataclass(frozen=True, eq=False, repr=False)
class SecondOrder(_Result):
    """The second-order test along one lost direction: eigenvalues of ``N^T H_u N`` and the verdict.

    ``verdict`` is ``semidefinite`` (one-sided: boundary), ``indefinite`` or ``zero`` (interior).
    The eigenvalues are of the scaled task (dimensionless, see :mod:`jacserve.core.numerics`).
    """

    direction: str
    eigenvalues: Vector
    verdict: str


@dataclass(frozen=True, eq=False, repr=False)
class SingularityResult(_Result):
    """The singularity report (definitions in :mod:`jacserve.analysis.singularity`).

    ``singular_values``, ``det``, ``manipulability`` and ``condition_number`` are those of the
    Jacobian itself (its own units); ``condition_number`` is ``inf`` wherever J is rank deficient
    (``rank`` below its size), ``null`` in the JSON, whatever round-off σ_min holds; ``rank``
    counts the ``scaled_singular_values`` (of the dimensionless ``J_s``,
    :mod:`jacserve.core.numerics`, with ``length_scale`` L [m]) above ``tolerance``.
    ``manipulability_gradient`` (when asked for) is ``∂w/∂q``, one entry per joint of
    ``joints`` [w per rad or m], analytic (:mod:`jacserve.analysis.manipulability`); ``null``
    entries at a singularity, where w is not differentiable.
    """

    rank: int
    singular: bool
    kind: str | None
    singular_values: Vector
    det: float | None
    manipulability: float
    condition_number: float
    inverse_condition: float
    case: str
    tolerance: float
    rows: tuple[str, ...]
    joints: tuple[str, ...]
    frame: str
    expressed_in: str
    q: Vector
    form: str = "conventional"
    reference_point: str = ""
    lost_directions: tuple[Direction, ...] = ()
    null_motions: tuple[Direction, ...] = ()
    second_order: tuple[SecondOrder, ...] = ()
    collinear_axes: tuple[tuple[str, str], ...] = ()
    parallel_axes: tuple[tuple[str, str], ...] = ()
    translation: Measures | None = None
    rotation: Measures | None = None
    velocity_ellipsoid: Ellipsoid | None = None
    force_ellipsoid: Ellipsoid | None = None
    kind_method: str = "second-order change of u_lost·x(q) along the null-space motions"
    notes: tuple[str, ...] = field(default=())
    model: str = ""
    length_scale: float = 1.0
    scaled_singular_values: Vector | None = None
    manipulability_gradient: Vector | None = field(default=None, metadata=OMIT_NONE)
    #: ``wrist``, ``elbow`` or ``shoulder`` (see :func:`jacserve.analysis.singularity.location`), or
    #: ``None`` (not singular, or no such name applies).
    location: str | None = None
    #: The smallest set of joints whose axes (Jacobian columns) are dependent here and not at every q.
    dependent_joints: tuple[str, ...] = ()
    #: The joints that can move ``frame`` (its chain; all of them on a serial arm): the n of ``case``.
    moving_joints: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False, repr=False)
class SingularPoint(_Result):
    """One singular configuration found by a scan, refined and classified.

    Attributes:
        q: the refined configuration [rad or m].
        sigma_min: the smallest scaled singular value there (dimensionless).
        iterations: Newton steps the refinement took.
        kind: ``boundary`` or ``interior``.
        lost_direction, null_motion: the first lost task direction and joint motion, in words.
        collinear_axes: pairs of joints whose axes are collinear there.
        location: ``wrist``, ``elbow`` or ``shoulder`` (``None``: no such name applies).
        dependent_joints: the smallest set of joints whose axes are dependent there.
        lost_direction_vector: the lost task direction as a labelled vector ``{"vx": …, …}``.
        null_motion_vector: the joint motion as a labelled vector ``{"joint1": …, …}`` [unit norm].
    """

    q: Vector
    sigma_min: float
    iterations: int
    kind: str | None
    lost_direction: str
    null_motion: str
    collinear_axes: tuple[tuple[str, str], ...]
    location: str | None = None
    dependent_joints: tuple[str, ...] = ()
    lost_direction_vector: dict | None = None
    null_motion_vector: dict | None = None


@dataclass(frozen=True, eq=False, repr=False)
class ScanResult(_Result):
    """Singular configurations found by a scan, refined and classified.

    Attributes:
        mode: ``grid`` (two joints swept, the others held at ``q``) or ``samples`` (random q).
        points: one record per distinct singular configuration.
        grid: for a grid scan, the swept joints and values and where manipulability is smallest;
            the full fields (``sigma_min``, ``manipulability``, ``det``) are kept on the object,
            not in JSON.
    """

    mode: str
    frame: str
    rows: tuple[str, ...]
    joints: tuple[str, ...]
    threshold: float
    candidates: int
    points: tuple[SingularPoint, ...]
    grid: dict | None = None
    samples: int = 0
    seed: int = 0
    model: str = ""

    def to_dict(self) -> dict:
        """JSON form (without the full grid fields)."""
        out = super().to_dict()
        if out.get("grid"):
            out["grid"] = {
                k: v for k, v in out["grid"].items() if k not in ("sigma_min", "manipulability", "det")
            }
        return out


@dataclass(frozen=True, eq=False, repr=False)
class NearestSingular(_Result):
    """The nearest singular configuration along one joint alone (the others at q).

    ``at`` [rad or m] is the joint's value there, ``distance`` its signed distance from q;
    all ``None`` when the joint's range holds no singular configuration.
    """

    joint: str
    distance: float | None
    at: float | None
    sigma_min: float | None
    kind: str | None


# ---------------------------------------------------------------------------------------- force capacity
@dataclass(frozen=True, eq=False, repr=False)
class CapacityResult(_Result):
    """The force capacity of the tip from the URDF effort limits (:mod:`jacserve.analysis.capacity`).

    A pure force ``f`` [N] at the origin of ``frame`` (no moment), base axes, needs ``tau = J_vᵀ f``;
    the arm can hold it while ``|tau_i| <= effort_limits_i`` for every joint.

    Attributes:
        max_force: the largest pure force along ``direction`` [N] (``null``: unbounded, the
            structure bears it); ``s = min_i tau_max_i / |(J_vᵀ d)_i|``.
        limiting_joint: the joint whose effort limit sets ``max_force`` (``null`` when unbounded).
        direction: the unit direction ``d`` (base axes, ``fx, fy, fz``) of ``max_force``.
        along: ``given`` (the direction asked for) or ``weakest`` (none was given: the direction in
            the force components where the arm is weakest, so ``max_force`` is the force it can
            exert in every direction of them).
        tau_at_max: the joint torques [N·m | N] at ``max_force`` along ``direction``.
        force_labels: the force components of the polytope and the ellipsoid (the linear task rows:
            ``fx fy`` for a planar arm).
        polytope_vertices: the vertices [N] of the force polytope ``{f : |J_vᵀ f| <= tau_max}`` in
            ``force_labels``, one per row (a planar arm's in counter-clockwise order); ``null`` when
            it is unbounded (a singular configuration: the structure bears some forces).
        ellipsoid: the effort-weighted force ellipsoid ``{f : |W⁻¹ J_vᵀ f| <= 1}``, ``W = diag(tau_max)``
            (inscribed in the polytope), semi-axes [N].
        effort_limits: ``tau_max`` per joint [N·m | N], from the URDF ``<limit effort>``.
        reference_point: where the force acts (``origin of <frame>``).
    """

    max_force: float
    limiting_joint: str | None
    direction: Vector
    along: str
    tau_at_max: Vector
    force_labels: tuple[str, ...]
    polytope_vertices: Matrix | None
    ellipsoid: Ellipsoid
    effort_limits: Vector
    joints: tuple[str, ...]
    frame: str
    expressed_in: str
    q: Vector
    notes: tuple[str, ...] = field(default=())
    model: str = ""
    crosscheck: Quantity | None = field(default=None, metadata=OMIT_NONE)
    #: Where the pure force acts: the origin of ``frame`` (the statics pairing's reference point).
    reference_point: str = ""

    @property
    def task_rows(self) -> tuple[str, ...]:
        """The twist rows that pair with the force components (``fx`` <-> ``vx``): its task rows."""
        return _twist_rows(self.force_labels)


# ---------------------------------------------------------------------------------------- sweep
@dataclass(frozen=True, eq=False, repr=False)
class ClosestToSingular(_Result):
    """A swept configuration close to singular, refined onto the singularity nearby and classified.

    Attributes:
        index: its flat index in the sweep (the output file's ``index``).
        q: the swept configuration [rad or m]; ``sigma_min`` the smallest scaled singular value there.
        refined_q: the singular configuration refinement reached; ``refined_sigma_min`` its scaled σ_min.
        kind: ``boundary`` or ``interior`` at ``refined_q`` (``None``: not singular there).
        lost_direction: the lost task direction there, in words.
        lost_direction_vector: the same direction as a labelled vector ``{"vx": …, …}``.
        location: ``wrist``, ``elbow`` or ``shoulder`` at ``refined_q`` (``None``: no such name).
    """

    index: int
    q: Vector
    sigma_min: float
    refined_q: Vector
    refined_sigma_min: float
    kind: str | None
    lost_direction: str
    lost_direction_vector: dict | None = None
    location: str | None = None


@dataclass(frozen=True, eq=False, repr=False)
class SweepSummary(_Result):
    """A sweep's summary (:func:`jacserve.analysis.sweep.run_sweep`), read back from its parts.

    The measures are of the conventional Jacobian ``[v; w]`` of ``frame``, expressed in
    ``expressed_in``, task ``rows``. ``measures`` maps each measure to ``{"min", "max", "quantiles"}``
    (exact min/max; quantiles exact when ``quantiles_exact``, else from a seeded sample; ``inf``
    where a singular configuration reaches them, e.g. the condition number; ``None`` for a measure
    with no value, NaN everywhere). ``out`` is
    the file written.
    """

    model: str
    frame: str
    form: str
    expressed_in: str
    rows: tuple[str, ...]
    configurations: int
    chunks: int
    chunk: int
    measures: dict
    quantiles_exact: bool
    closest_to_singular: tuple[ClosestToSingular, ...]
    out: str | None = field(default=None, metadata=OMIT_NONE)


# ---------------------------------------------------------------------------------------- transform
@dataclass(frozen=True, eq=False, repr=False)
class TransformResult(_Result):
    """A 6×6 twist or wrench transform of a pose ``T_a_b`` (frame b's vector into frame a's).

    Attributes:
        pose: ``{"matrix": 4×4, "xyz": [m], "rpy": URDF roll-pitch-yaw [rad]}`` of b in a.
        order: ``linear-first`` or ``angular-first``.
        kind: ``twist`` or ``wrench``.
        rows: the component labels of ``matrix``'s rows and columns.
        matrix: ``X`` with ``twist_a = X twist_b`` (or ``wrench_a = X wrench_b``).
        input, result: the vector given and ``X @ input``, when one was given.
    """

    pose: dict
    order: str
    kind: str
    rows: tuple[str, ...]
    matrix: Matrix
    input: Vector | None = field(default=None, metadata=OMIT_NONE)
    result: Vector | None = field(default=None, metadata=OMIT_NONE)


# ---------------------------------------------------------------------------------------- cross-check
@dataclass
class Quantity:
    """One compared quantity: the largest error seen, against its (scaled) tolerance."""

    name: str
    compared: str
    tolerance: float
    max_abs_error: float = 0.0
    max_scaled_error: float = 0.0

    def add(self, actual, reference, scale: float = 1.0) -> None:
        """Fold in one comparison: ``|actual - reference|`` scaled by ``max(1, |reference|, scale)``.

        ``scale`` is the comparison's own magnitude where its round-off outgrows ``|reference|``
        (a finite difference at a large q: :func:`jacserve.core.numerics.fd_scale`). A NaN
        error stays NaN (and never passes).
        """
        actual, reference = np.asarray(actual, dtype=float), np.asarray(reference, dtype=float)
        err = float(np.max(np.abs(actual - reference))) if actual.size else 0.0
        scale = max(1.0, float(scale), float(np.max(np.abs(reference))) if reference.size else 1.0)
        if err != err:  # NaN: kept from here on (max(nan, x) is nan, max(x, nan) would drop it)
            self.max_abs_error = self.max_scaled_error = err
        self.max_abs_error = max(self.max_abs_error, err)
        self.max_scaled_error = max(self.max_scaled_error, err / scale)

    def __getitem__(self, name: str) -> Any:
        """Field access by name (``quantity["max_abs_error"]``), as for its JSON form."""
        return self.to_dict()[name]

    @property
    def passed(self) -> bool:
        """Whether every comparison was within tolerance (NaN never passes)."""
        return bool(self.max_scaled_error <= self.tolerance)

    def to_dict(self) -> dict:
        """JSON form."""
        return {
            "name": self.name,
            "compared": self.compared,
            "max_abs_error": self.max_abs_error,
            "max_scaled_error": self.max_scaled_error,
            "tolerance": self.tolerance,
            "passed": self.passed,
        }


@dataclass
class CheckReport(_Shown):
    """The outcome of a cross-check of one model (:func:`jacserve.verify.crosscheck.check`)."""

    model: str
    frames: tuple[str, ...]
    samples: int
    seed: int
    quantities: list[Quantity] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        """All quantities within tolerance."""
        return all(q.passed for q in self.quantities)

    def to_dict(self) -> dict:
        """JSON form: ``passed``, ``max_abs_error`` and ``tolerance`` per quantity, the details."""
        return {
            "model": self.model,
            "frames": list(self.frames),
            "samples": self.samples,
            "seed": self.seed,
            "passed": self.passed,
            "max_abs_error": {q.name: q.max_abs_error for q in self.quantities},
            "tolerance": {q.name: q.tolerance for q in self.quantities},
            "quantities": [q.to_dict() for q in self.quantities],
            "warnings": list(self.warnings),
        }


# ---------------------------------------------------------------------------------------- analyze
@dataclass(frozen=True, eq=False, repr=False)
class Audit(_Result):
    """The model audit of an analysis: structure, the chain to the frame, rows, anything unusual.

    Attributes:
        joints: each joint's JSON description (name, type, axis, limits, parent, child, mimics).
        fixed_frames: the fixed joints kept as frames (``joint``, ``parent``, ``child``).
        mimic_joints: the mimic joints (``name``, ``mimics``, ``multiplier``, ``offset``).
        chain: links from the base to the frame's link.
        task_rows: the rows the singularity analysis used; ``active_rows`` the rows the arm moves.
        unusual: notes on anything a careful reader should know (normalised axes, locks, limits).
    """

    joints: tuple[dict, ...]
    fixed_frames: tuple[dict, ...]
    mimic_joints: tuple[dict, ...]
    chain: tuple[str, ...]
    n: int
    base_frame: str
    frame: str
    task_rows: tuple[str, ...]
    active_rows: tuple[str, ...]
    unusual: tuple[str, ...]
    #: The joints that can move ``frame`` (on a tree, its branch): the n of the m-vs-n case.
    moving_joints: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False, repr=False)
class StaticsSection(_Result):
    """Statics in an analysis: the given wrench's result, or unit tip forces along the base axes.

    ``unit_forces`` maps ``fx``/``fy``/``fz`` to ``{"tau": τ for a 1 N force, "wrench": F}``;
    ``gravity_tau`` is the generalized gravity torque g(q) [N·m or N] (the torque that holds the arm
    still against gravity is +g(q)), reported apart, never added into τ.
    """

    wrench: StaticsResult | None
    unit_forces: dict | None
    joints: tuple[str, ...]
    gravity_tau: Vector | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True, eq=False, repr=False)
class Residual(_Result):
    """The native residual of one result of an analysis: ``of`` names the result."""

    of: str
    name: str
    compared: str
    max_abs_error: float
    max_scaled_error: float
    tolerance: float
    passed: bool


@dataclass(frozen=True, eq=False, repr=False)
class CrosscheckSection(_Result):
    """The analysis's cross-check: each result's native residual and a short check of the model."""

    results: tuple[Residual, ...]
    check: dict
    passed: bool


@dataclass(frozen=True, eq=False, repr=False)
class AnalyzeResult(_Result):
    """Everything at one configuration (:func:`jacserve.analysis.analyze.analyze`), typed.

    ``jacobians`` maps each form to its :class:`JacobianResult`; ``velocity`` is ``None`` without
    joint rates; ``report`` is the HTML report's path when one was written; ``end_effector`` is the
    pose ``T_0_n`` of the frame: ``{"xyz": p_0_n [m], "rpy": URDF roll-pitch-yaw [rad], "matrix": 4×4}``.
    """

    model: str
    q: Vector
    frame: str
    audit: Audit
    jacobians: dict[str, JacobianResult]
    singularity: SingularityResult
    nearest_singular: tuple[NearestSingular, ...]
    velocity: VelocityResult | None
    statics: StaticsSection
    crosscheck: CrosscheckSection
    report: str | None = field(default=None, metadata=OMIT_NONE)
    end_effector: dict | None = field(default=None, metadata=OMIT_NONE)


# ---------------------------------------------------------------------------------------- second order
@dataclass(frozen=True, eq=False, repr=False)
class JacobianDotResult(_Result):
    """The time derivative ``J̇ = d/dt J_form(q + t q̇)`` at t = 0 of a Jacobian, with its conventions.

    Attributes:
        matrix: ``(m, n)`` array J̇ [the units of J per second]; row i is the rate of row ``rows[i]``.
        rows: row labels, as for the Jacobian of the same form.
        joints: column labels, the model's joint order.
        form: ``conventional``, ``screw``, ``body`` or ``analytical``.
        frame: the end-effector frame {n} (for a point Jacobian, the link the point is fixed on).
        expressed_in: the frame whose axes the rows are expressed in.
        reference_point: the point whose linear velocity the v rows give.
        q: the configuration [rad or m]; qdot: the joint rates [rad/s or m/s] J̇ is taken along.
        model: the model's name.
        point: for a point Jacobian, the point's coordinates in ``frame`` [m].
        orientation: for the analytical form, the representation (``rpy``, ``quaternion``, ``exponential``).
    """

    matrix: Matrix
    rows: tuple[str, ...]
    joints: tuple[str, ...]
    form: str
    frame: str
    expressed_in: str
    reference_point: str
    q: Vector
    qdot: Vector
    model: str = ""
    point: Vector | None = field(default=None, metadata=OMIT_NONE)
    orientation: str | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True, eq=False, repr=False)
class AccelerationResult(_Result):
    """The end-effector acceleration ``[a; α] = J q̈ + J̇ q̇`` (conventional form).

    Attributes:
        acceleration: ``a`` [m/s²], the classical (second time derivative) acceleration of the
            reference point, and ``α`` [rad/s²], the angular acceleration; components ``rows``.
        rows: labels ``ax ay az alphax alphay alphaz`` (or the selected ones).
        bias: the velocity-product part ``J̇ q̇`` (the acceleration at ``q̈ = 0``), same rows; in a
            frame {k} other than the base it is ``R_k_0 J̇_0 q̇``, the base's bias re-expressed.
        frame: the end-effector frame {n}; expressed_in: the frame whose axes the rows use.
        reference_point: the point whose acceleration ``a`` is.
        q, qdot, qddot: the configuration [rad or m], joint rates [/s] and accelerations [/s²].
        point: for a point on ``frame``, its coordinates there [m].
    """

    acceleration: Vector
    rows: tuple[str, ...]
    bias: Vector
    joints: tuple[str, ...]
    frame: str
    expressed_in: str
    reference_point: str
    q: Vector
    qdot: Vector
    qddot: Vector
    model: str = ""
    #: The Jacobian form the rows follow: always ``conventional`` (``[a; α]``, linear first, {0} axes or
    #: ``expressed_in``, the classical acceleration of ``reference_point``).
    form: str = "conventional"
    point: Vector | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True, eq=False, repr=False)
class InverseAccelerationResult(_Result):
    """Joint accelerations ``q̈`` for a commanded ``[a; α]``: ``J q̈ = [a; α] - J̇ q̇``, by the m-vs-n case.

    Attributes:
        qddot: joint accelerations [rad/s² or m/s²], in ``joints`` order.
        acceleration: the commanded acceleration (components ``rows``).
        bias: ``J̇ q̇`` in the same rows (the part of the acceleration the joint rates already give).
        residual: ``acceleration - (J q̈ + J̇ q̇)``; ``residual_norm`` its norm.
        method, case, rank, condition_number, damping, null_space, notes: as for inverse velocity
            (the same solver on ``J`` of the selected rows).
        point: for a point on ``frame``, its coordinates there [m] (``a`` is that point's).
    """

    qddot: Vector
    joints: tuple[str, ...]
    acceleration: Vector
    rows: tuple[str, ...]
    bias: Vector
    residual: Vector
    residual_norm: float
    method: str
    case: str
    rank: int
    condition_number: float
    damping: float
    null_space: Matrix
    frame: str
    expressed_in: str
    reference_point: str
    q: Vector
    qdot: Vector
    notes: tuple[str, ...] = field(default=())
    model: str = ""
    #: The Jacobian form the rows follow: always ``conventional`` (``[a; α]``, linear first, {0} axes or
    #: ``expressed_in``, the classical acceleration of ``reference_point``).
    form: str = "conventional"
    point: Vector | None = field(default=None, metadata=OMIT_NONE)


# ---------------------------------------------------------------------------------------- regression
@dataclass(frozen=True, eq=False, repr=False)
class JointChange(_Result):
    """One field of one joint that differs between model A and model B (:mod:`jacserve.verify.modeldiff`).

    Attributes:
        joint: the joint's name in B (in A for a renamed joint's old name, see ``ModelChanges``).
        field: ``type``, ``axis``, ``origin_xyz``, ``origin_rpy``, ``lower``, ``upper``, ``effort``,
            ``velocity``, ``mimic``, ``parent`` or ``child``.
        a: the value in A (JSON-ready: a number, a string, a list or ``None``).
        b: the value in B.
        delta: how far it moved: ``|Δxyz|`` [m] for ``origin_xyz``, the angle between the two
            [rad] for ``axis`` and ``origin_rpy`` (the origin rotations), ``b - a`` for a limit,
            an effort or a velocity; ``None`` where no number says it (type, mimic, links).
        unit: the unit of ``delta`` (``m``, ``rad``, ``rad or m``, ``N·m or N``, …; empty for none).
    """

    joint: str
    field: str
    a: Any
    b: Any
    delta: float | None = None
    unit: str = ""


@dataclass(frozen=True, eq=False, repr=False)
class ModelChanges(_Result):
    """How model B differs from model A, joint by joint (:func:`jacserve.verify.modeldiff.structure_diff`).

    A joint of B is the same joint as one of A when it has the same name, or, *renamed*, when it
    has the same place in the chain (its parent joint is the same), type, axis and origin under a new
    name; the joints of A left over were removed, those of B added.

    Attributes:
        model_a, model_b: the two models' names.
        identical: no joint or frame differs in any field compared.
        joints_added: joints only in B; ``joints_removed``: only in A (every joint, fixed ones too).
        joints_renamed: ``{"from": name in A, "to": name in B}`` per renamed joint.
        joint_changes: the fields that differ in the joints both models have.
        frames_added, frames_removed: the frames (links, joint frames) only in B / only in A.
    """

    model_a: str
    model_b: str
    identical: bool
    joints_added: tuple[str, ...] = ()
    joints_removed: tuple[str, ...] = ()
    joints_renamed: tuple[dict, ...] = ()
    joint_changes: tuple[JointChange, ...] = ()
    frames_added: tuple[str, ...] = ()
    frames_removed: tuple[str, ...] = ()

    @property
    def structural(self) -> bool:
        """Whether joints were added, removed or renamed (the configurations no longer match by name)."""
        return bool(self.joints_added or self.joints_removed or self.joints_renamed)


@dataclass(frozen=True, eq=False, repr=False)
class RegressCheck(_Result):
    """One quantity at one frame recomputed against a golden snapshot (:mod:`jacserve.verify.regress`).

    Attributes:
        quantity: the quantity's name (``jacobian``, ``pose``, ``gravity``, …: the ``--tol`` names).
        frame: the frame it is of (``None`` for a quantity of the whole arm: the gravity torques).
        max_error: the worst scaled error over the configurations: ``|now - golden|`` (largest entry;
            for ``position`` the distance) divided by ``max(1, |golden|)`` at that configuration
            (dimensionless; see docs/snapshot-format.md).
        tolerance: the scaled error allowed (dimensionless).
        passed: ``max_error <= tolerance`` (NaN never passes).
        configuration: the index of the configuration where ``max_error`` occurs (into the snapshot's ``q``).
        q: that configuration [rad or m].
        label: its kind: ``seeded``, ``neutral``, ``corner`` or ``singular``.
        max_abs_error: the unscaled error there, in ``unit``.
        unit: the quantity's unit.
        key: the array's key in the snapshot file.
    """

    quantity: str
    frame: str | None
    max_error: float
    tolerance: float
    passed: bool
    configuration: int
    q: Vector
    label: str
    max_abs_error: float = 0.0
    unit: str = ""
    key: str = ""


@dataclass(frozen=True, eq=False, repr=False)
class RegressReport(_Result):
    """A golden snapshot recomputed and compared (:func:`jacserve.verify.regress.compare`).

    Attributes:
        passed: every check passed and no joint was added, removed or renamed.
        model: the model compared (its name).
        snapshot: the golden file (its path, or its model's name when it was made in memory).
        checks: one per quantity and frame, in the snapshot's order.
        model_changes: how the model compared differs from the snapshot's (``None``: the snapshot's own).
        versions: ``{"snapshot": {...}, "now": {...}}``: jacserve, Pinocchio, NumPy and Python then and now.
        notes: one-line notes (a frame the model lacks, numbers not compared because the joints differ, …).
    """

    passed: bool
    model: str
    snapshot: str
    checks: tuple[RegressCheck, ...]
    model_changes: ModelChanges | None
    versions: dict
    notes: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False, repr=False)
class SnapshotResult(_Result):
    """A golden snapshot written (:func:`jacserve.verify.snapshot.save`): what it holds.

    Attributes:
        path: the file written.
        model: the model's name.
        frames: the frames recorded.
        rows: the task rows of the singular values, manipulability and force capacity.
        configurations: how many configurations, by label (``seeded``, ``neutral``, ``corner``, ``singular``).
        quantities: the quantity keys recorded.
        bytes: the file's size [bytes].
        canonical_sha256: the sha256 of the canonical URDF text.
        seed: the random seed.
    """

    path: str
    model: str
    frames: tuple[str, ...]
    rows: tuple[str, ...]
    configurations: dict
    quantities: tuple[str, ...]
    bytes: int
    canonical_sha256: str
    seed: int


@dataclass(frozen=True, eq=False, repr=False)
class FrameDiff(_Result):
    """The largest differences of one frame between two models over a sampled workspace.

    Attributes:
        frame: the frame.
        max_position_error: the largest ``|p_B - p_A|`` of the frame's origin [m].
        position_configuration: the sample where it occurs; ``position_q`` that configuration [rad or m].
        max_rotation_error: the largest angle between the frame's orientations [rad].
        max_jacobian_error: the largest entry of ``|J_B - J_A|`` (conventional, {0}) [m/rad, rad/rad, …].
        jacobian_configuration: the sample where it occurs; ``jacobian_q`` that configuration.
        column_errors: the largest ``|J_B - J_A|`` of each column (joint), over the samples.
        cause: the joint that causes the differences: the changed joint (origin, axis or type)
            nearest the base on the frame's chain; ``None`` when no joint on it changed.
    """

    frame: str
    max_position_error: float
    position_configuration: int
    position_q: Vector
    max_rotation_error: float
    max_jacobian_error: float
    jacobian_configuration: int
    jacobian_q: Vector
    column_errors: Vector
    joints: tuple[str, ...]
    cause: str | None = None


@dataclass(frozen=True, eq=False, repr=False)
class WorkspaceDiff(_Result):
    """Two models' poses and Jacobians over one sampled workspace (:mod:`jacserve.verify.modeldiff`).

    Attributes:
        compared: whether they were compared (only when both have the same joint list).
        samples: the configurations sampled, uniform in the union of both models' sampling ranges.
        seed: the random seed.
        frames: one :class:`FrameDiff` per frame both models have (of those asked).
        note: why nothing was compared, or an empty string.
    """

    compared: bool
    samples: int
    seed: int
    frames: tuple[FrameDiff, ...] = ()
    note: str = ""


@dataclass(frozen=True, eq=False, repr=False)
class ModelDiffResult(_Result):
    """``jacserve diff A B``: two models joint by joint, then over a sampled workspace.

    Attributes:
        model_a, model_b: the names (or paths) of the two models.
        identical: no joint or frame differs and no sampled pose or Jacobian differs.
        changes: the joint-by-joint differences.
        workspace: the sampled differences (``compared`` false when the joint lists differ).
    """

    model_a: str
    model_b: str
    identical: bool
    changes: ModelChanges
    workspace: WorkspaceDiff


#: The base class of every result, for analyses declared outside jacserve (``warnings``, ``to_dict``,
#: the labelled table); a subclass is a frozen dataclass like the ones above.
Result = _Result
