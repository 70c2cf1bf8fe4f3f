r"""Force capacity from the URDF effort limits: the largest tip force, its limiting joint, the polytope.

A pure force ``f`` [N] applied by the end effector at the origin of {n} (no moment), in base
axes, is held by the joint torques ``tau = J_vᵀ f`` (``J_v``: the linear rows of the conventional
Jacobian in {0}, docs/conventions.md). With the effort limits ``tau_max`` [N·m | N] of the URDF's
``<limit effort>``, the arm can hold ``f`` while ``|tau_i| <= tau_max_i`` for every joint i:

* **along a direction** ``d`` (unit, base axes): ``f = s d`` needs ``tau = s J_vᵀ d``, so the
  largest ``s = min_i tau_max_i / |(J_vᵀ d)_i|`` over the joints with ``(J_vᵀ d)_i ≠ 0``, and the
  joint reaching the minimum limits it. When no joint torque resists ``d`` the structure bears
  it: ``s`` is infinite (a singular direction).
* **without a direction**, the weakest one: ``min over d of s(d) = min_i tau_max_i / |a_i|`` with
  ``a_i`` joint i's row of ``J_vᵀ`` (in the force components), reached at ``d = a_i / |a_i|``:
  the force the arm can exert in every direction (the distance from the origin to the nearest
  face of the polytope).
* **the force polytope** ``{f : |J_vᵀ f| <= tau_max}`` in the force components of the linear
  task rows (``fx, fy`` for a planar arm): each vertex is where as many constraints as there are
  components hold with equality, so the vertices are enumerated over those subsets and signs and
  kept where every other constraint holds. It is unbounded when ``J_vᵀ`` loses rank there.
* **the effort-weighted force ellipsoid** ``{f : fᵀ J_v W⁻² J_vᵀ f <= 1}``, ``W = diag(tau_max)``:
  axes the eigenvectors of ``M = J_v W⁻² J_vᵀ``, semi-axes ``1/sqrt(λ_i)``. Every ``f`` in it has
  ``|W⁻¹ tau|₂ <= 1``, so it lies inside the polytope.

A mimic joint is driven through its primary: the primary's effort limit bounds the primary's
generalized force (the column includes the mimic's share); the mimic's own limit is not used.
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import numpy as np

from ..core.conventions import Form, select_rows
from ..core.errors import InputError, UnsupportedModelError
from ..core.results import CapacityResult, Ellipsoid
from ..kinematics.jacobian import jacobian_matrix

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.model import KinematicModel
    from ..kinematics.state import KinematicState

__all__ = ["MAX_VERTEX_CANDIDATES", "effort_limits", "force_capacity", "force_rows", "polytope_vertices"]

#: Most (subset, sign) candidates the vertex enumeration tries; beyond, the vertices are not reported.
MAX_VERTEX_CANDIDATES = 200_000
_ZERO_RTOL = 1e-12  # a torque coefficient below this (relative to the largest) resists nothing
_FEASIBLE_RTOL = 1e-9  # a vertex may pass a face by this fraction of its own size (rounding)
_PARALLEL_TOL = 1e-12  # |det| of d unit face normals below this: the faces do not meet in a point
_FORCE = {"vx": "fx", "vy": "fy", "vz": "fz"}


def effort_limits(model: KinematicModel, frame: str) -> np.ndarray:
    """``tau_max`` per joint [N·m | N]; joints off the chain to ``frame`` get ``inf`` (they hold nothing).

    Raises:
        UnsupportedModelError: a joint on the chain has no positive ``<limit effort>``; names them all.
    """
    chain = {j.name for j in model.chain_joints(frame)}
    limits, missing = np.full(model.n, np.inf), []
    for i, joint in enumerate(model.joints):
        if joint.name not in chain and not chain.intersection(joint.mimics):
            continue
        effort = model.urdf.joint(joint.name).effort
        if effort is None or not np.isfinite(effort) or effort <= 0:
            missing.append(joint.name)
        else:
            limits[i] = float(effort)
    if missing:
        raise UnsupportedModelError(
            f"force capacity needs the effort limits of the joints on the chain to {frame!r}; "
            f"{', '.join(missing)} {'has' if len(missing) == 1 else 'have'} no positive <limit effort>",
            field="capacity",
        )
    return limits


def polytope_vertices(A: np.ndarray, tau_max: np.ndarray) -> np.ndarray | None:
    """The vertices of ``{f : |A f| <= tau_max}`` (``A`` n×d, one constraint pair per row).

    Each row is first divided by its norm (with its limit): ``|â_i f| <= tau_max_i / |a_i|``, the
    faces' unit normals and their distances from the origin [N]. Every decision is then geometric
    and independent of how much one joint's row dwarfs another's (a mobile base 1e3 m from its
    rotation axis next to a wrist 0.1 m from the tip): faces meet in a point when their normals'
    determinant is not negligible, and a vertex is feasible when no face is exceeded by more than
    a fraction of the vertex's own size. A zero row (a joint that resists no force here) bounds
    nothing and is left out.

    Returns:
        ``(k, d)`` vertices, for d = 2 in counter-clockwise order; ``None`` when the polytope is
        unbounded (rank of ``A`` below d), has too many candidates to enumerate, or no face
        subset meets in a point (numerically unbounded).
    """
    d = A.shape[1]
    keep = np.isfinite(tau_max)
    A, tau_max = A[keep], tau_max[keep]
    norms = np.linalg.norm(A, axis=1)
    resists = norms > _ZERO_RTOL * max(float(np.max(norms, initial=0.0)), np.finfo(float).tiny)
    A_hat, dist = A[resists] / norms[resists, None], tau_max[resists] / norms[resists]  # unit normals, [N]
    if d == 0 or not len(A_hat) or np.linalg.matrix_rank(A_hat) < d:
        return None
    subsets = list(itertools.combinations(range(A_hat.shape[0]), d))
    if len(subsets) * 2**d > MAX_VERTEX_CANDIDATES:
        return None
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=d)))
    found = []
    for subset in subsets:
        As = A_hat[list(subset)]
        if abs(np.linalg.det(As)) < _PARALLEL_TOL:
            continue  # these faces do not meet in a point
        F = np.linalg.solve(As, (signs * dist[list(subset)]).T).T  # one candidate per sign pattern
        slack = _FEASIBLE_RTOL * np.max(np.abs(F), axis=1, keepdims=True)  # [N], the vertex's own size
        ok = np.all(np.abs(F @ A_hat.T) <= dist + slack, axis=1)
        found.extend(F[ok])
    if not found:
        return None
    V = _unique(np.array(found).reshape(-1, d))
    if d == 2:
        V = V[np.argsort(np.arctan2(V[:, 1], V[:, 0]))]  # counter-clockwise about the origin
    return V


def _unique(V: np.ndarray) -> np.ndarray:
    """Rows of ``V`` without near-duplicates (several subsets meeting at one vertex)."""
    if not len(V):
        return V
    tol = 1e-9 * float(np.max(np.abs(V)))  # relative to the polytope's size, whatever its unit
    out: list[np.ndarray] = []
    for v in V:
        if not any(np.max(np.abs(v - u)) <= tol for u in out):
            out.append(v)
    return np.array(out)


def _ellipsoid(A: np.ndarray, tau_max: np.ndarray, labels) -> Ellipsoid:
    """The effort-weighted force ellipsoid ``{f : |W⁻¹ A f| <= 1}``: axes and semi-axes [N]."""
    Aw = A / tau_max[:, None]  # W⁻¹ J_vᵀ (rows off the chain: inf limit, zero row)
    lam, vecs = np.linalg.eigh(Aw.T @ Aw)
    top = max(1.0, float(np.max(np.abs(lam)))) if lam.size else 1.0
    with np.errstate(divide="ignore"):
        lengths = np.where(lam > 1e-14 * top, 1.0 / np.sqrt(np.where(lam > 0, lam, 1.0)), np.inf)
    return Ellipsoid(tuple(labels), vecs.T.copy(), lengths)


def _along(a: np.ndarray, tau_max: np.ndarray) -> tuple[float, int | None]:
    """``min_i tau_max_i / |a_i|`` over the joints that resist (``inf``, ``None`` when none does)."""
    mag = np.abs(a)
    resist = mag > _ZERO_RTOL * max(1.0, float(np.max(mag)) if mag.size else 1.0)
    if not np.any(resist & np.isfinite(tau_max)):
        return float("inf"), None
    ratios = np.where(resist, tau_max / np.where(resist, mag, 1.0), np.inf)
    i = int(np.argmin(ratios))
    return float(ratios[i]), i


def _unit_direction(direction) -> np.ndarray:
    try:
        d = np.array(direction, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError("a direction is 3 numbers dx,dy,dz (base axes)", field="direction") from None
    if d.shape != (3,) or not np.all(np.isfinite(d)) or not np.linalg.norm(d) > 0:
        raise InputError(
            "a direction is 3 finite numbers dx,dy,dz, not all zero (base axes)", field="direction"
        )
    return d / np.linalg.norm(d)


def force_rows(rows) -> tuple[str, ...]:
    """The linear part (``vx vy vz``) of task rows: the force components a pure force at the origin has.

    A caller holding task rows (a report, a snapshot) passes these, since :func:`force_capacity`
    refuses angular rows asked for.
    """
    return tuple(label for label in select_rows(rows, Form.CONVENTIONAL)[1] if label.startswith("v"))


def force_capacity(state: KinematicState, frame: str, direction=None, rows=None) -> CapacityResult:
    """The force capacity of ``frame`` at the state's q (see the module docstring).

    Args:
        state: kinematics at q.
        frame: the end-effector frame {n}; the force acts at its origin.
        direction: ``(dx, dy, dz)`` in base axes (normalised here), or ``None``: the weakest direction
            within the force components.
        rows: task rows whose linear labels (``vx vy vz``) are the force components of the polytope,
            the ellipsoid and the weakest direction (default: the model's default rows).
    """
    model = state.model
    idx, labels = select_rows(model.default_rows if rows is None else rows, Form.CONVENTIONAL)
    linear = [i for i in idx if i < 3]
    angular = [lab for i, lab in zip(idx, labels) if i >= 3]
    if rows is not None and angular:  # asked for: never dropped in silence (the default's are)
        raise InputError(
            f"force capacity is of a pure force at the frame origin: its rows are linear (vx, vy, vz), "
            f"not {', '.join(angular)}",
            field="rows",
        )
    if not linear:
        raise InputError("force capacity needs linear task rows (vx, vy, vz)", field="rows")
    force_labels = tuple(_FORCE[lab] for lab in labels if lab in _FORCE)
    tau_max = effort_limits(model, frame)
    Jv = jacobian_matrix(state, frame, Form.CONVENTIONAL)[:3]  # linear rows, base axes, origin of {n}
    A = Jv[linear].T  # n × d: tau = A f for f in the force components
    notes = []
    if direction is not None:
        d = _unit_direction(direction)
        s, i = _along(Jv.T @ d, tau_max)
        along = "given"
    else:
        s, i, d = float("inf"), None, np.zeros(3)
        along = "weakest"
        norms = np.linalg.norm(A, axis=1)
        if np.any(norms > 0):
            s, i = _along(norms, tau_max)
            if i is not None:
                d[linear] = A[i] / norms[i]
    if i is None:
        notes.append("no joint torque resists this force: the structure bears it (max_force unbounded)")
    V = polytope_vertices(A, tau_max)
    if V is None:
        notes.append("the force polytope is unbounded here (J_vᵀ loses rank): no vertices")
    return CapacityResult(
        max_force=s,
        limiting_joint=None if i is None else model.joint_names[i],
        direction=d,
        along=along,
        tau_at_max=Jv.T @ (d * s) if np.isfinite(s) else np.full(model.n, np.nan),
        force_labels=force_labels,
        polytope_vertices=V,
        ellipsoid=_ellipsoid(A, tau_max, force_labels),
        effort_limits=tau_max,
        joints=model.joint_names,
        frame=frame,
        expressed_in=model.base_frame,
        q=state.q.copy(),
        notes=tuple(notes),
        model=model.name,
        reference_point=f"origin of {frame}",
    )
