r"""Cross-checks of the derived analyses: the manipulability gradient and the force capacity.

* ``manipulability_gradient``: the analytic ``∂w/∂q`` (:mod:`jacserve.analysis.manipulability`, from
  the kinematic Hessian) vs central finite differences of w itself (the SVD of Pinocchio's
  Jacobian at ``q ± h e_i``), at the finite-difference tolerance; configurations where w is not
  differentiable (singular) are left out.
* ``capacity_lp``: the force capacity (:mod:`jacserve.analysis.capacity`, from Pinocchio's J and
  the polytope's vertices) vs linear programs on the native implementation's Jacobian, solved
  exactly through their duals (:mod:`jacserve.verify.polytope_lp`: no vertex is listed, no solver
  is needed): the largest force along a random direction (``max s`` subject to
  ``|s J_vᵀ d| <= tau_max``) and the polytope's support ``max cᵀ f`` subject to
  ``|J_vᵀ f| <= tau_max`` vs the best vertex. Only on the frames whose chain has effort limits (the
  others are named in the report's warnings), and only what exists: the force where it is
  bounded, the support where the polytope has vertices.

Both are scale-aware: the differences divide by the step actually taken, and the tolerances are
scaled by the magnitudes involved (:func:`jacserve.core.numerics.fd_scale`; the force's own size for
the linear programs), so a large but legal q cannot fail on round-off.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..analysis.capacity import force_capacity
from ..analysis.manipulability import manipulability_gradient
from ..core import numerics
from ..core.conventions import Form, select_rows
from ..core.errors import JacserveError
from ..core.results import Quantity
from ..kinematics.jacobian import jacobian_matrix
from . import polytope_lp
from .reference import native_model

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.model import KinematicModel
    from ..kinematics.state import KinematicState

__all__ = [
    "capacity_quantity",
    "check_capacity",
    "check_gradient",
    "gradient_quantity",
    "lp_max_force",
    "lp_support",
    "native_capacity",
]


def gradient_quantity() -> Quantity:
    """The (empty) quantity the gradient comparisons fold into."""
    return Quantity("manipulability_gradient", "analytic ∂w/∂q vs central differences of w", numerics.FD_RTOL)


def capacity_quantity() -> Quantity:
    """The (empty) quantity the capacity comparisons fold into."""
    return Quantity("capacity_lp", "force capacity vs linear programs on the native J", numerics.LP_RTOL)


def check_gradient(robot: KinematicModel, st: KinematicState, frame: str, quantity: Quantity) -> None:
    """Fold the analytic gradient at ``st.q`` vs central differences of w into ``quantity``.

    Each difference divides by the step actually taken, ``(q + h e_i)_i - (q - h e_i)_i`` (at a
    large q the rounded ``q ± h`` is not ``2h`` apart), and the comparison is scaled by
    :func:`~jacserve.core.numerics.fd_scale`: the round-off of w (about ``eps (|J|_F + |p| + L) / s_i``
    relative, summed over the singular values) and of the argument ``|q|``.
    """
    rows = robot.default_rows
    w0, grad, singular = manipulability_gradient(st, frame, rows)
    if singular:
        return
    idx = list(select_rows(rows, Form.CONVENTIONAL)[0])

    def w(q: np.ndarray) -> float:  # the product of the singular values of Pinocchio's task J
        J = jacobian_matrix(robot.state(q), frame, Form.CONVENTIONAL)[idx]
        return float(np.prod(np.linalg.svd(J, compute_uv=False)[: min(J.shape)]))

    h, q = numerics.FD_STEP, st.q
    fd = np.zeros(robot.n)
    for i in range(robot.n):
        plus, minus = q.copy(), q.copy()
        plus[i] += h
        minus[i] -= h
        fd[i] = (w(plus) - w(minus)) / (plus[i] - minus[i])
    J = jacobian_matrix(st, frame, Form.CONVENTIONAL)[idx]
    s = np.linalg.svd(J, compute_uv=False)[: min(J.shape)]
    # J's entries err by ~eps (|J|_F + |p| + L) (each column is an axis times a difference of
    # positions), so w errs by that over each s_i, relative (not singular here: every s_i > 0).
    entries = float(np.linalg.norm(J)) + _peak(st.pose(frame).p) + robot.characteristic_length(frame)
    conditioning = float(np.sum(entries / s))
    scale = numerics.fd_scale(_peak(grad), _peak(q), _peak(grad), abs(float(w0)) * conditioning, h)
    quantity.add(grad, fd, scale)


def _peak(x) -> float:
    """The largest magnitude in ``x`` (0 for an empty one)."""
    x = np.asarray(x, dtype=float)
    return float(np.max(np.abs(x))) if x.size else 0.0


def lp_max_force(A: np.ndarray, tau_max: np.ndarray, d: np.ndarray) -> float:
    """``max s`` subject to ``|s A d| <= tau_max``, ``s >= 0`` (:func:`.polytope_lp.max_force_along`).

    Returns:
        The optimum [N]; ``inf`` when the LP is unbounded (no joint resists ``d``).
    """
    return polytope_lp.max_force_along(A, tau_max, d)


def lp_support(A: np.ndarray, tau_max: np.ndarray, c: np.ndarray) -> float:
    """``max cᵀ f`` subject to ``|A f| <= tau_max`` (f free), by its dual (:func:`.polytope_lp.support`).

    The rows are divided by their norms first (``|â_i f| <= tau_max_i / |a_i|``: unit face normals
    and their distances [N]), so that one joint's row dwarfing another's (a mobile base far from
    its rotation axis) changes nothing; rows that resist nothing are left out. ``inf`` when the LP
    is unbounded.
    """
    return polytope_lp.support(A, tau_max, c)


def check_capacity(
    robot: KinematicModel, st: KinematicState, frame: str, rng: np.random.Generator, quantity: Quantity
) -> bool:
    """Fold the capacity at ``st.q`` vs the linear programs into ``quantity``.

    What exists is compared: the force along a random direction where it is bounded, and the
    polytope's support where it has vertices (an unbounded polytope has none: nothing to compare).
    Each is scaled by its own size: the force, and ``|c| max |v|`` for the support along ``c``.

    Returns:
        False where the chain to ``frame`` has no effort limits (nothing compared), else True.
    """
    d = rng.normal(size=3)
    try:
        along = force_capacity(st, frame, direction=d)
    except JacserveError:  # no effort limits (or no linear rows): nothing to compare
        return False
    held = np.isfinite(along.effort_limits)  # the joints on the chain (the others hold nothing)
    Jv = native_model(robot).jacobian(st.q, frame, "conventional")[:3, held]  # the native J, not Pinocchio's
    tau_max = along.effort_limits[held]
    if np.isfinite(along.max_force):
        quantity.add(along.max_force, lp_max_force(Jv.T, tau_max, along.direction))
    V = along.polytope_vertices
    if V is not None and len(V):
        idx = [i for i in select_rows(robot.default_rows, Form.CONVENTIONAL)[0] if i < 3]
        c = rng.normal(size=len(idx))
        best = float(np.max(V @ c))
        size = float(np.linalg.norm(c)) * float(np.max(np.linalg.norm(V, axis=1)))  # [N]
        quantity.add(best, lp_support(Jv[idx].T, tau_max, c), size)
    return True


def native_capacity(robot: KinematicModel, result) -> tuple[np.ndarray, np.ndarray]:
    """``(reference, value)``: a capacity result's force and torques vs those of the native J_v.

    The largest force along ``result.direction``, ``min_i tau_max_i / |(J_vᵀ d)_i|``, and the joint
    torques there, with ``J_v`` from the native implementation (only where the force is bounded).
    """
    held = np.isfinite(result.effort_limits)
    Jv = native_model(robot).jacobian(np.asarray(result.q), result.frame, "conventional")[:3]
    a = np.abs(Jv.T @ result.direction)[held]
    if not np.isfinite(result.max_force):
        return np.zeros(0), np.zeros(0)
    s = float(np.min(result.effort_limits[held][a > 0] / a[a > 0]))
    reference = np.r_[result.max_force, result.tau_at_max]
    return reference, np.r_[s, Jv.T @ (result.direction * s)]
