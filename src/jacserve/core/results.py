"""Labelled result objects: every matrix or 6-vector travels with its conventions.

Each result is a frozen dataclass whose field names are the CLI's JSON field names
(DESIGN.md); :meth:`to_dict` gives the JSON-ready form (NumPy arrays become lists).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

__all__ = [
    "InverseStaticsResult",
    "InverseVelocityResult",
    "JacobianResult",
    "LinkForce",
    "LinkVelocity",
    "StaticsResult",
    "VelocityResult",
    "jsonable",
]


def jsonable(value: Any) -> Any:
    """Convert NumPy arrays and scalars, tuples and nested dataclasses into JSON-ready values."""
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
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if hasattr(value, "to_dict"):
        return value.to_dict()
    if hasattr(value, "value") and hasattr(type(value), "__members__"):  # an Enum
        return value.value
    return value


class _Result:
    @classmethod
    def _build(cls, **values: Any):
        """Construct without the frozen dataclass ``__init__``.

        One dict update instead of one ``object.__setattr__`` per field (~1.5 µs saved on the
        single-call path). Every field must be given; the instance is as frozen as one built by
        ``__init__``.
        """
        obj = object.__new__(cls)
        obj.__dict__.update(values)
        return obj

    def to_dict(self) -> dict[str, Any]:
        """The JSON-ready form: field name -> value, arrays as nested lists."""
        return {f.name: jsonable(getattr(self, f.name)) for f in fields(self)}  # type: ignore[arg-type]


@dataclass(frozen=True)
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
    """

    matrix: np.ndarray
    rows: tuple[str, ...]
    joints: tuple[str, ...]
    form: str
    frame: str
    expressed_in: str
    reference_point: str
    q: np.ndarray
    model: str = ""


@dataclass(frozen=True)
class LinkVelocity(_Result):
    """One link's velocity: origin linear velocity ``v`` [m/s] and angular velocity ``w`` [rad/s].

    ``v``/``w`` are expressed in the link's own frame (Craig's ``^i v_i``, ``^i w_i``);
    ``v_base``/``w_base`` are the same vectors in the base frame's axes.
    """

    name: str
    v: np.ndarray
    w: np.ndarray
    v_base: np.ndarray
    w_base: np.ndarray
    expressed_in: str


@dataclass(frozen=True)
class VelocityResult(_Result):
    """The direct velocity problem: the end-effector twist ``J q̇`` and every link's velocity."""

    twist: np.ndarray
    rows: tuple[str, ...]
    form: str
    frame: str
    expressed_in: str
    reference_point: str
    q: np.ndarray
    qdot: np.ndarray
    joints: tuple[str, ...]
    links: tuple[LinkVelocity, ...] = field(default=())
    model: str = ""


@dataclass(frozen=True)
class LinkForce(_Result):
    """The wrench link i-1 exerts on link i across joint i (Craig's ``f_i``, ``n_i``).

    ``f`` [N] and ``n`` [N·m] (moment about the link frame's origin) are in the link's own
    frame; ``f_base``/``n_base`` the same vectors in base axes. ``tau`` is the joint's share:
    ``n · z`` for a revolute joint [N·m], ``f · z`` for a prismatic one [N].
    """

    name: str
    joint: str
    f: np.ndarray
    n: np.ndarray
    f_base: np.ndarray
    n_base: np.ndarray
    tau: float


@dataclass(frozen=True)
class StaticsResult(_Result):
    """Static joint torques ``tau = J^T F`` balancing a tip wrench (gravity excluded).

    Attributes:
        tau: joint torques [N·m] (revolute) and forces [N] (prismatic), in ``joints`` order.
        wrench: the wrench as given, components labelled by ``wrench_labels``.
        pairing: ``conventional`` (``[f; n]``, moment about the frame origin, in base axes) or
            ``screw`` (``[m_o; f]``, moment about the base origin).
        links: the inward link-by-link trace.
        gravity_tau: generalized gravity torques, reported apart, when asked for.
    """

    tau: np.ndarray
    joints: tuple[str, ...]
    wrench: np.ndarray
    wrench_labels: tuple[str, ...]
    pairing: str
    frame: str
    expressed_in: str
    moment_about: str
    q: np.ndarray
    links: tuple[LinkForce, ...] = field(default=())
    gravity_tau: np.ndarray | None = None
    model: str = ""


@dataclass(frozen=True)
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
        amplification: ``|q̇| / |twist|`` for this command; ``max_amplification`` is ``1/sigma_min``.
    """

    qdot: np.ndarray
    joints: tuple[str, ...]
    twist: np.ndarray
    rows: tuple[str, ...]
    residual: np.ndarray
    residual_norm: float
    unreachable: np.ndarray
    method: str
    case: str
    condition_number: float
    singular_values: np.ndarray
    rank: int
    damping: float
    amplification: float
    max_amplification: float
    null_space: np.ndarray
    secondary: np.ndarray | None
    form: str
    frame: str
    expressed_in: str
    reference_point: str
    q: np.ndarray
    notes: tuple[str, ...] = field(default=())
    model: str = ""


@dataclass(frozen=True)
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

    wrench: np.ndarray
    wrench_labels: tuple[str, ...]
    tau: np.ndarray
    joints: tuple[str, ...]
    unbalanced_tau: np.ndarray
    unbalanced_norm: float
    rank: int
    case: str
    structural_wrenches: np.ndarray
    frame: str
    expressed_in: str
    moment_about: str
    q: np.ndarray
    model: str = ""
