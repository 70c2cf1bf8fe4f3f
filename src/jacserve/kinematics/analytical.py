r"""The analytical Jacobian: linear rows of the conventional form, then the rates of an orientation of R_0_n.

``J_A = [[I, 0], [0, E(φ)]] J_0_conv``: rows 0:3 the linear velocity of the origin of {n} (or of a
point on it, :mod:`.point`) in {0}, then ``φ̇ = E(φ) ω`` for the representation ``φ`` of ``R_0_n``
named by ``orientation`` (:mod:`jacserve.core.orientation`: URDF rpy, the unit quaternion, the
rotation vector). Its rows: ``vx vy vz`` then ``roll_dot pitch_dot yaw_dot``, ``qw_dot qx_dot qy_dot
qz_dot`` or ``rx_dot ry_dot rz_dot``. Always in {0}: the representation is of ``R_0_n``.

Its time derivative along ``q̇``: ``J̇_A = [J̇_0,v; Ė(φ) J_0,ω + E(φ) J̇_0,ω]``, with ``J̇_0`` from
:mod:`.jacobian_dot` and ``Ė`` from :func:`jacserve.core.orientation.rate_map_dot`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..core.conventions import ANALYTICAL as _ANALYTICAL
from ..core.conventions import ROW_GROUPS
from ..core.errors import InputError
from ..core.orientation import ORIENTATION_LABELS, parse_orientation, rate_map, rate_map_dot
from ..core.results import JacobianDotResult, JacobianResult
from .jacobian_dot import conventional_dot
from .point import conventional_at, parse_point, point_words

if TYPE_CHECKING:  # pragma: no cover
    from .state import KinematicState

__all__ = ["ANALYTICAL", "analytical_jacobian", "analytical_jacobian_dot", "analytical_rows"]

#: The form name of the analytical Jacobian (beside the three of :class:`jacserve.core.conventions.Form`).
ANALYTICAL = _ANALYTICAL  # the form's name (core/conventions.py)
_LINEAR = ("vx", "vy", "vz")


def analytical_rows(rows, labels: tuple[str, ...]) -> tuple[tuple[int, ...], tuple[str, ...]]:
    """Indices and labels of the selected rows of an analytical Jacobian whose rows are ``labels``.

    ``rows``: ``None`` (all), a comma-separated string or a sequence of labels; the groups ``all``
    and ``linear`` are understood.
    """
    if rows is None:
        return tuple(range(len(labels))), labels
    tokens = rows.split(",") if isinstance(rows, str) else [str(r) for r in rows]
    wanted: list[str] = []
    for token in (t.strip().lower() for t in tokens):
        if token == "all":
            wanted.extend(labels)
        elif token == "linear":
            wanted.extend(ROW_GROUPS["linear"])
        elif token:
            wanted.append(token)
    unknown = [r for r in wanted if r not in labels]
    if not wanted or unknown:
        what = f"unknown task row {unknown[0]!r}" if unknown else "no task rows selected"
        raise InputError(f"{what}; valid rows: {', '.join(labels)} (or all, linear)", field="rows")
    if len(set(wanted)) != len(wanted):
        raise InputError(f"task row repeated in {','.join(wanted)}; name each row once", field="rows")
    return tuple(labels.index(r) for r in wanted), tuple(wanted)


def _request(state: KinematicState, orientation, rows, point, expressed_in):
    """The checked representation, point, and row selection of an analytical request."""
    orientation = parse_orientation(orientation)
    base = state.model.base_frame
    if expressed_in is not None and expressed_in != base:
        raise InputError(
            f"the analytical form is in {base!r} by definition (the orientation is of R_0_n); "
            "expressed_in applies to the conventional form",
            field="expressed_in",
        )
    idx, selected = analytical_rows(rows, _LINEAR + ORIENTATION_LABELS[orientation])
    return orientation, parse_point(point), idx, selected


def analytical_jacobian(
    state: KinematicState,
    frame: str,
    orientation,
    rows=None,
    point=None,
    expressed_in: str | None = None,
) -> JacobianResult:
    """The labelled analytical Jacobian of ``frame`` (or of ``point`` on it) for ``orientation``.

    Raises:
        SingularError: at (or within the tolerance of) a singularity of the representation.
    """
    orientation, r, idx, selected = _request(state, orientation, rows, point, expressed_in)
    model = state.model
    J_0, _, R_0_n = conventional_at(state, frame, r)
    E = rate_map(R_0_n, orientation)  # φ̇ = E(φ) ω, ω in {0}
    J_A = np.vstack((J_0[:3], E @ J_0[3:]))
    return JacobianResult(
        matrix=J_A[list(idx)],
        rows=selected,
        joints=model.joint_names,
        form=ANALYTICAL,
        frame=frame,
        expressed_in=model.base_frame,
        reference_point=f"origin of {frame}" if r is None else point_words(frame, r),
        q=state.q.copy(),
        model=model.name,
        point=r,
        orientation=orientation.value,
    )


def analytical_jacobian_dot(
    state: KinematicState,
    frame: str,
    qdot: np.ndarray,
    orientation,
    rows=None,
    point=None,
    expressed_in: str | None = None,
) -> JacobianDotResult:
    """``J̇_A`` of :func:`analytical_jacobian` along the joint rates ``qdot`` (module docstring)."""
    orientation, r, idx, selected = _request(state, orientation, rows, point, expressed_in)
    model = state.model
    J_0, J_0_dot = conventional_dot(state, frame, qdot, r)
    R_0_n = state.pose(frame).R
    E, E_dot = rate_map(R_0_n, orientation), rate_map_dot(R_0_n, orientation, J_0[3:] @ qdot)
    J_A_dot = np.vstack((J_0_dot[:3], E_dot @ J_0[3:] + E @ J_0_dot[3:]))
    return JacobianDotResult(
        matrix=J_A_dot[list(idx)],
        rows=selected,
        joints=model.joint_names,
        form=ANALYTICAL,
        frame=frame,
        expressed_in=model.base_frame,
        reference_point=f"origin of {frame}" if r is None else point_words(frame, r),
        q=state.q.copy(),
        qdot=np.array(qdot, dtype=float),
        model=model.name,
        point=r,
        orientation=orientation.value,
    )
