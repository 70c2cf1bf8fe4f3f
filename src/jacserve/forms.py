r"""The Jacobian in the three forms of CONVENTIONS.md, computed through Pinocchio.

Pinocchio's frame Jacobians are linear-first ``[v; w]``:

* ``LOCAL_WORLD_ALIGNED``: v of the frame origin, both blocks in {0} axes -> our *conventional*
  ``J_0_conv`` as it is; expressed in another frame {k} by rotating both blocks with ``R_k_0``.
* ``WORLD``: v of the body point at the origin of {0}, in {0} -> our *screw* form after swapping
  the blocks to ``[w; v_o]``.
* ``LOCAL``: v of the frame origin, both in {n} -> our *body* form after swapping to ``[w_b; v_b]``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .conventions import Form, parse_form, reference_point, select_rows
from .errors import InputError
from .results import JacobianResult

if TYPE_CHECKING:  # pragma: no cover
    from .robot import Robot
    from .state import KinematicState

__all__ = ["jacobian", "jacobian_matrix", "jacobians", "natural_frame"]

_PIN_REFERENCE = {
    Form.CONVENTIONAL: pin.LOCAL_WORLD_ALIGNED,
    Form.SCREW: pin.WORLD,
    Form.BODY: pin.LOCAL,
}


def natural_frame(form: Form, frame: str, base: str, expressed_in: str | None) -> str:
    """The expressed-in frame of ``form``; only the conventional form accepts another one."""
    if form is Form.CONVENTIONAL:
        return base if expressed_in is None else expressed_in
    natural = base if form is Form.SCREW else frame
    if expressed_in is not None and expressed_in != natural:
        raise InputError(
            f"the {form.value} form is expressed in {natural!r} by definition; --expressed-in "
            f"applies to the conventional form only"
        )
    return natural


def _from_pinocchio(J: np.ndarray, form: Form, R_k_0: np.ndarray | None) -> np.ndarray:
    """Pinocchio's ``[v; w]`` Jacobian (in its reference for ``form``) to ``form``'s layout."""
    if form is Form.CONVENTIONAL:
        if R_k_0 is None:
            return J
        # Re-express both blocks in {k}'s axes; the reference point stays the origin of {n}.
        return np.vstack((R_k_0 @ J[:3], R_k_0 @ J[3:]))
    # WORLD -> screw [w; v_o]; LOCAL -> body [w_b; v_b]: swap the two 3-row blocks.
    return np.vstack((J[3:], J[:3]))


def jacobian_matrix(
    state: KinematicState, frame: str, form: Form, expressed_in: str | None = None
) -> np.ndarray:
    """The full 6×n Jacobian of ``frame`` in ``form`` at the state's q."""
    robot = state.robot
    natural = natural_frame(form, frame, robot.base_frame, expressed_in)
    J = state.pinocchio_jacobian(frame, _PIN_REFERENCE[form])
    R_k_0 = None
    if form is Form.CONVENTIONAL and natural != robot.base_frame:
        R_k_0 = state.pose(natural).R.T  # R_k_0 = R_0_k^T
    return _from_pinocchio(J, form, R_k_0)


def jacobian(
    state: KinematicState, frame: str, form, expressed_in: str | None = None, rows=None
) -> JacobianResult:
    """The labelled Jacobian (see :meth:`jacserve.Robot.jacobian`)."""
    form = parse_form(form)
    robot = state.robot
    natural = natural_frame(form, frame, robot.base_frame, expressed_in)
    robot.frame_id(natural)
    idx, labels = select_rows(rows, form)
    J = jacobian_matrix(state, frame, form, expressed_in)
    return JacobianResult(
        matrix=J[list(idx)],
        rows=labels,
        joints=robot.joint_names,
        form=form.value,
        frame=frame,
        expressed_in=natural,
        reference_point=reference_point(form, frame, robot.base_frame),
        q=state.q.copy(),
        model=robot.name,
    )


def jacobians(
    robot: Robot,
    Q: np.ndarray,
    frame: str,
    form,
    expressed_in: str | None = None,
    rows=None,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Batched Jacobians ``(N, m, n)`` through Pinocchio, one ``computeFrameJacobian`` per row of ``Q``."""
    form = parse_form(form)
    natural = natural_frame(form, frame, robot.base_frame, expressed_in)
    idx = list(select_rows(rows, form)[0])
    fid = robot.frame_id(frame)
    kid = robot.frame_id(natural) if form is Form.CONVENTIONAL and natural != robot.base_frame else None
    N = Q.shape[0]
    shape = (N, len(idx), robot.n)
    if out is None:
        out = np.empty(shape)
    elif out.shape != shape or out.dtype != np.float64:
        raise InputError(f"out must be a float64 array of shape {shape}, got {out.dtype} {out.shape}")
    model, data = robot.model, robot._data()
    reference = _PIN_REFERENCE[form]
    Q_pin = robot.to_pinocchio(Q)
    for i in range(N):
        J = pin.computeFrameJacobian(model, data, Q_pin[i], fid, reference).reshape(6, -1)
        R_k_0 = None
        if kid is not None:
            R_k_0 = pin.updateFramePlacement(model, data, kid).rotation.T
        out[i] = _from_pinocchio(J, form, R_k_0)[idx]
    return out
