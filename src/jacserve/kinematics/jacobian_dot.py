r"""``J̇``: the time derivative of a Jacobian along the joint rates, ``J̇ = d/dt J_form(q + t q̇)`` at t = 0.

What Pinocchio gives. ``computeJointJacobiansTimeVariation(q, q̇)`` fills ``data.dJ``, and
``getFrameJacobianTimeVariation(frame, reference)`` returns, linear rows first:

* ``WORLD``: ``d/dt`` of the ``WORLD`` Jacobian ``[v_o; ω]`` (the joint screws in {0}): column i is
  ``V_i x S_i``, the spatial cross product of joint i's carrying-body twist with its screw;
* ``LOCAL``: ``d/dt`` of the ``LOCAL`` Jacobian, i.e. ``Ad(T_n_0) dJ_world - ad(V_n) J_local``;
* ``LOCAL_WORLD_ALIGNED``: the derivative of the LWA matrix as well, in the installed version
  (``tests/test_jacobian_dot.py`` checks each reference against finite differences). What it is
  *not*: ``getFrameAcceleration(LOCAL_WORLD_ALIGNED)`` at ``q̈ = 0``. That one is the *spatial*
  acceleration, whose linear part is the classical ``p̈_n`` minus ``ω x v_n``; the classical
  acceleration is ``J̇_lwa q̇ + J_lwa q̈`` (:mod:`jacserve.analysis.acceleration`).

With mimic joints, though, ``LOCAL`` and ``LOCAL_WORLD_ALIGNED`` are wrong by O(1) in Pinocchio 4.1
(measured against finite differences), while ``WORLD`` stays exact. So jacserve builds every form
from ``WORLD``'s ``dJ_w`` (and ``J_w``) alone, by differentiating each form's definition. For a point P on {n}
(``p_0_P``, :mod:`.point`; the origin of {n} without one), with ``ω_n = J_w,ω q̇`` and
``ṗ_0_P = v_P = J_0,v q̇``:

* conventional in {0}: ``J_0 = [J_w,v - [p]x J_w,ω; J_w,ω]``, so
  ``J̇_0 = [dJ_w,v - [p]x dJ_w,ω - [ṗ]x J_w,ω; dJ_w,ω]``;
* conventional in {k}: ``J_k = R_k_0 J_0`` (both blocks) and ``Ṙ_k_0 = -R_k_0 [ω_k]x``, so
  ``J̇_k = R_k_0 (J̇_0 - [ω_k]x J_0)`` blockwise, ``ω_k`` the angular velocity of {k};
* screw: ``J_screw`` is ``J_w`` with its blocks swapped, so ``J̇_screw`` is ``dJ_w`` swapped (the
  point does not enter);
* body: ``J_body`` is ``J_n`` (the conventional form in {n}) swapped: the {k} rule with k = n.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..core.conventions import Form, natural_frame, parse_form, reference_point, select_rows
from ..core.results import JacobianDotResult
from ..core.spatial import skew
from .point import parse_point, point_words

if TYPE_CHECKING:  # pragma: no cover
    from .state import KinematicState

__all__ = ["conventional_dot", "jacobian_dot", "jacobian_dot_matrix"]


def _rotate_dot(J: np.ndarray, J_dot: np.ndarray, R_k_0: np.ndarray, w_k: np.ndarray) -> np.ndarray:
    """``d/dt (R_k_0 J)`` blockwise, with ``Ṙ_k_0 = -R_k_0 [ω_k]x`` (``ω_k`` in {0} axes [rad/s])."""
    W = skew(w_k)
    return np.vstack((R_k_0 @ (J_dot[:3] - W @ J[:3]), R_k_0 @ (J_dot[3:] - W @ J[3:])))


def _world(state: KinematicState, frame: str, qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio's ``WORLD`` ``J_w`` and ``dJ_w`` of ``frame`` along ``qdot`` (both ``[v_o; ω]``, 6×n)."""
    model = state.model
    # On the thread's scratch Data, not the state's: it gets the placements and J at q, dJ and v for qdot.
    pm, data = model.model, model.data()
    pin.computeJointJacobiansTimeVariation(pm, data, state.q_pin, qdot)
    fid = model.frame_id(frame)
    J_w = pin.getFrameJacobian(pm, data, fid, pin.WORLD).reshape(6, -1)
    dJ_w = pin.getFrameJacobianTimeVariation(pm, data, fid, pin.WORLD).reshape(6, -1)
    return J_w, dJ_w


def conventional_dot(
    state: KinematicState, frame: str, qdot: np.ndarray, point: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``J_0`` and ``J̇_0`` of the conventional form ``[v_P; ω]`` in {0} (module docstring)."""
    J_w, dJ_w = _world(state, frame, qdot)
    T = state.pose(frame)
    p = T.p if point is None else T.p + T.R @ point  # P in {0}
    P = skew(p)
    # v_P = v_o + ω x p = v_o - [p]x ω: the reference point moves from the origin of {0} to P.
    J_0 = np.vstack((J_w[:3] - P @ J_w[3:], J_w[3:]))
    p_dot = J_0[:3] @ qdot
    J_0_dot = np.vstack((dJ_w[:3] - P @ dJ_w[3:] - skew(p_dot) @ J_w[3:], dJ_w[3:]))
    return J_0, J_0_dot


def jacobian_dot_matrix(
    state: KinematicState,
    frame: str,
    qdot: np.ndarray,
    form: Form,
    expressed_in: str | None = None,
    point: np.ndarray | None = None,
) -> np.ndarray:
    """The full 6×n ``J̇`` of ``frame`` (or of ``point`` on it) in ``form`` along ``qdot``."""
    model = state.model
    natural = natural_frame(form, frame, model.base_frame, expressed_in)
    if form is Form.SCREW:
        _, dJ_w = _world(state, frame, qdot)
        return np.vstack((dJ_w[3:], dJ_w[:3]))  # [v_o; ω] -> [ω; v_o]
    J_0, J_0_dot = conventional_dot(state, frame, qdot, point)
    if form is Form.CONVENTIONAL and natural == model.base_frame:
        return J_0_dot
    R_0_k = state.pose(natural).R  # {k}, or {n} itself for the body form
    w_k = state.pinocchio_jacobian(natural, pin.WORLD)  # its angular rows give ω_k = J_w,ω(k) q̇
    J_k_dot = _rotate_dot(J_0, J_0_dot, R_0_k.T, w_k[3:] @ qdot)
    if form is Form.BODY:
        return np.vstack((J_k_dot[3:], J_k_dot[:3]))  # J_n [v_b; ω_b] -> body [ω_b; v_b]
    return J_k_dot


def jacobian_dot(
    state: KinematicState,
    frame: str,
    qdot: np.ndarray,
    form="conventional",
    expressed_in: str | None = None,
    rows=None,
    point=None,
) -> JacobianDotResult:
    """The labelled ``J̇`` (see :meth:`jacserve.Robot.jacobian_dot`)."""
    form = parse_form(form)
    model = state.model
    qdot = model.configuration(qdot, what="qdot")
    r = parse_point(point)
    natural = natural_frame(form, frame, model.base_frame, expressed_in)
    model.frame_id(natural)
    idx, labels = select_rows(rows, form)
    # A point moves the reference point of the conventional and body forms, not the screw form's.
    at_point = r is not None and form is not Form.SCREW
    words = point_words(frame, r) if at_point else reference_point(form, frame, model.base_frame)
    J_dot = jacobian_dot_matrix(state, frame, qdot, form, expressed_in, r)
    return JacobianDotResult(
        matrix=J_dot[list(idx)],
        rows=labels,
        joints=model.joint_names,
        form=form.value,
        frame=frame,
        expressed_in=natural,
        reference_point=words,
        q=state.q.copy(),
        qdot=np.array(qdot, dtype=float),
        model=model.name,
        point=r,
    )
