r"""Jacobians of a point fixed on a link: ``--point x,y,z`` (coordinates in the link's frame {n}) [m].

The point P is the origin of a frame {P} attached to link {n}, with {n}'s axes and
``p_n_P = r`` (the given coordinates). In {0}: ``p_0_P = p_0_n + R_0_n r``. Each form of P's
Jacobian follows from the conventional one ``J_0_P = [v_P; ω]`` in {0}:

* conventional: ``v_P = v_n + ω x (R_0_n r)``, so ``J_0_P = [[I, -[R_0_n r]x], [0, I]] J_0_conv``;
  expressed in {k}: both blocks rotated by ``R_k_0``;
* screw: ``[ω; v_o]`` with ``v_o = v_P - ω x p_0_P``: the same as {n}'s (a body's screw twist does
  not depend on the point it is read at);
* body: ``[ω; v_P]`` in {P}'s axes, which are {n}'s: both blocks rotated by ``R_n_0``, swapped.

Pinocchio reaches the same numbers by a frame added to its model at ``(R = I, p = r)`` on {n}'s
joint; the tests check that, and finite differences of ``p_0_P``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..core.conventions import Form, parse_form, reference_point, select_rows
from ..core.errors import InputError
from ..core.results import JacobianResult
from ..core.spatial import skew
from .jacobian import natural_frame

if TYPE_CHECKING:  # pragma: no cover
    from .state import KinematicState

__all__ = [
    "conventional_at",
    "from_conventional",
    "parse_point",
    "point_jacobian",
    "point_matrix",
    "point_words",
]


def parse_point(point) -> np.ndarray | None:
    """``point`` as 3 finite coordinates [m] (``None`` stays ``None``); :class:`InputError` if not."""
    if point is None:
        return None
    try:
        r = np.array(point, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError("a point is 3 numbers x,y,z [m] in the link's frame", field="point") from None
    if r.shape != (3,) or not np.all(np.isfinite(r)):
        raise InputError(f"a point is 3 finite numbers x,y,z [m], got {r.size}", field="point")
    return r


def point_words(frame: str, point: np.ndarray) -> str:
    """The reference point in words: ``point (x, y, z) m of LINK, in LINK's frame``."""
    x, y, z = (float(c) for c in point)
    return f"point ({x:.6g}, {y:.6g}, {z:.6g}) m of {frame}, in {frame}'s frame"


def conventional_at(
    state: KinematicState, frame: str, point: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``J_0_P`` (conventional ``[v_P; ω]`` in {0}), ``p_0_P`` [m] and ``R_0_n`` at the state's q.

    Without a point, P is the origin of ``frame`` and ``J_0_P`` is Pinocchio's ``LOCAL_WORLD_ALIGNED``.
    """
    J = state.pinocchio_jacobian(frame, pin.LOCAL_WORLD_ALIGNED)
    T = state.pose(frame)
    if point is None:
        return J, T.p, T.R
    r_0 = T.R @ point  # the offset n -> P, rotated from {n}'s axes into {0}'s
    # Move the reference point from the origin of {n} to P: v_P = v_n + ω x r = v_n - [r]x ω.
    J_P = np.vstack((J[:3] - skew(r_0) @ J[3:], J[3:]))
    return J_P, T.p + r_0, T.R


def from_conventional(
    J_0: np.ndarray, p_0_P: np.ndarray, R_0_n: np.ndarray, form: Form, R_k_0: np.ndarray | None
) -> np.ndarray:
    """The 6×n matrix of ``form`` from ``J_0 = [v_P; ω]`` in {0} (module docstring).

    Args:
        J_0: conventional Jacobian of P in {0}.
        p_0_P: P in {0} [m] (the screw form's shift to the origin of {0}).
        R_0_n: the axes of {P} (those of its link).
        form: the form wanted.
        R_k_0: for the conventional form, the rotation into {k}'s axes (``None``: stay in {0}).
    """
    lin, ang = J_0[:3], J_0[3:]
    if form is Form.SCREW:
        # v_o = v_P - ω x p_0_P = v_P + [p_0_P]x ω; angular first.
        return np.vstack((ang, lin + skew(p_0_P) @ ang))
    if form is Form.BODY:
        R_n_0 = R_0_n.T
        # Both blocks from {0}'s axes into {n}'s (= {P}'s), angular first: [ω_b; v_b].
        return np.vstack((R_n_0 @ ang, R_n_0 @ lin))
    if R_k_0 is None:
        return J_0
    # Re-express both blocks in {k}'s axes; the reference point stays P.
    return np.vstack((R_k_0 @ lin, R_k_0 @ ang))


def point_matrix(
    state: KinematicState, frame: str, point: np.ndarray, form: Form, expressed_in: str | None = None
) -> np.ndarray:
    """The full 6×n matrix of ``form`` for the point ``point`` [m] (parsed) fixed on ``frame``."""
    model = state.model
    natural = natural_frame(form, frame, model.base_frame, expressed_in)
    J_0, p_0_P, R_0_n = conventional_at(state, frame, point)
    R_k_0 = None
    if form is Form.CONVENTIONAL and natural != model.base_frame:
        R_k_0 = state.pose(natural).R.T  # R_k_0 = R_0_k^T
    return from_conventional(J_0, p_0_P, R_0_n, form, R_k_0)


def point_jacobian(
    state: KinematicState, frame: str, point, form, expressed_in: str | None = None, rows=None
) -> JacobianResult:
    """The labelled Jacobian of the point ``point`` [m] (in ``frame``'s coordinates) fixed on ``frame``."""
    form = parse_form(form)
    r = parse_point(point)
    model = state.model
    natural = natural_frame(form, frame, model.base_frame, expressed_in)
    idx, labels = select_rows(rows, form)
    J = point_matrix(state, frame, r, form, expressed_in)
    words = reference_point(form, frame, model.base_frame) if form is Form.SCREW else point_words(frame, r)
    return JacobianResult(
        matrix=J[list(idx)],
        rows=labels,
        joints=model.joint_names,
        form=form.value,
        frame=frame,
        expressed_in=natural,
        reference_point=words,
        q=state.q.copy(),
        model=model.name,
        point=r,
    )
