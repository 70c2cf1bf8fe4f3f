r"""The Jacobian in the three forms of docs/conventions.md, computed through Pinocchio.

Pinocchio's frame Jacobians are linear-first ``[v; w]``:

* ``LOCAL_WORLD_ALIGNED``: v of the frame origin, both blocks in {0} axes -> our *conventional*
  ``J_0_conv`` as it is; expressed in another frame {k} by rotating both blocks with ``R_k_0``.
* ``WORLD``: v of the body point at the origin of {0}, in {0} -> our *screw* form after swapping
  the blocks to ``[w; v_o]``.
* ``LOCAL``: v of the frame origin, both in {n} -> our *body* form after swapping to ``[w_b; v_b]``.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..core.conventions import Form, natural_frame, parse_form, reference_point, select_rows
from ..core.errors import InputError
from ..core.results import JacobianResult
from .buffers import check_out

if TYPE_CHECKING:  # pragma: no cover
    from .model import KinematicModel
    from .state import KinematicState

__all__ = [
    "BATCH_METHODS",
    "FAST_COLD_BATCH",
    "FAST_MIN_BATCH",
    "JacobianSpec",
    "batch_jacobians",
    "batch_method",
    "batch_poses",
    "check_out",
    "jacobian",
    "jacobian_matrix",
    "jacobian_spec",
    "jacobians",
    "natural_frame",
    "pinocchio_matrix",
    "short_lived",
]

_PIN_REFERENCE = {
    Form.CONVENTIONAL: pin.LOCAL_WORLD_ALIGNED,
    Form.SCREW: pin.WORLD,
    Form.BODY: pin.LOCAL,
}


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
    model = state.model
    natural = natural_frame(form, frame, model.base_frame, expressed_in)
    J = state.pinocchio_jacobian(frame, _PIN_REFERENCE[form])
    R_k_0 = None
    if form is Form.CONVENTIONAL and natural != model.base_frame:
        R_k_0 = state.pose(natural).R.T  # R_k_0 = R_0_k^T
    return _from_pinocchio(J, form, R_k_0)


def jacobian(
    state: KinematicState, frame: str, form, expressed_in: str | None = None, rows=None
) -> JacobianResult:
    """The labelled Jacobian (see :meth:`jacserve.Robot.jacobian`)."""
    form = parse_form(form)
    model = state.model
    natural = natural_frame(form, frame, model.base_frame, expressed_in)
    model.frame_id(natural)
    idx, labels = select_rows(rows, form)
    J = jacobian_matrix(state, frame, form, expressed_in)
    return JacobianResult(
        matrix=J[list(idx)],
        rows=labels,
        joints=model.joint_names,
        form=form.value,
        frame=frame,
        expressed_in=natural,
        reference_point=reference_point(form, frame, model.base_frame),
        q=state.q.copy(),
        model=model.name,
    )


def jacobians(
    model: KinematicModel,
    Q: np.ndarray,
    frame: str,
    form,
    expressed_in: str | None = None,
    rows=None,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Batched Jacobians ``(N, m, n)`` through Pinocchio, one ``computeFrameJacobian`` per row of ``Q``.

    The reference loop beside the batched kernel of :mod:`jacserve.kinematics.fast`
    (``robot.jacobians(..., method="pinocchio")``).
    """
    spec = jacobian_spec(model, frame, form, expressed_in, rows)
    N = Q.shape[0]
    out = check_out(out, (N, len(spec.rows), model.n))
    data = model.data()
    Q_pin = model.to_pinocchio(Q)
    for i in range(N):
        out[i] = pinocchio_matrix(model, data, Q_pin[i], spec)
    return out


@dataclass(frozen=True)
class JacobianSpec:
    """A Jacobian request resolved once: Pinocchio ids, reference frame and row mapping.

    Attributes:
        frame: the end-effector frame {n}.
        form: the form.
        expressed_in: the frame whose axes the rows use (:func:`natural_frame`).
        fid: Pinocchio frame id of {n}.
        reference: the Pinocchio reference frame computing ``form`` (see the module docstring).
        kid: Pinocchio frame id of {k} for the conventional form in a frame {k} other than {0}.
        rows: indices of the selected rows in the form's 6 rows.
        labels: their labels.
        pin_rows: the selected rows as indices into Pinocchio's ``[v; w]`` (after the {k} rotation),
            ``None`` when they are all six in Pinocchio's order.
        reference_point: the point whose linear velocity the v rows give, in words.
        bare: Pinocchio's 6×n matrix is the answer as it is (conventional in {0}, all rows, n > 1).
    """

    frame: str
    form: Form
    expressed_in: str
    fid: int
    reference: pin.ReferenceFrame
    kid: int | None
    rows: tuple[int, ...]
    labels: tuple[str, ...]
    pin_rows: np.ndarray | None
    reference_point: str
    bare: bool


_SWAP = (3, 4, 5, 0, 1, 2)  # our angular-first row r is Pinocchio's linear-first row _SWAP[r]


def jacobian_spec(
    model: KinematicModel, frame: str, form, expressed_in: str | None = None, rows=None
) -> JacobianSpec:
    """Resolve (and check) a Jacobian request; raise :class:`InputError`/``FrameError`` listing choices."""
    form = parse_form(form)
    natural = natural_frame(form, frame, model.base_frame, expressed_in)
    kid = model.frame_id(natural) if form is Form.CONVENTIONAL and natural != model.base_frame else None
    idx, labels = select_rows(rows, form)
    pin_rows = idx if form is Form.CONVENTIONAL else tuple(_SWAP[i] for i in idx)
    return JacobianSpec(
        frame=frame,
        form=form,
        expressed_in=natural,
        fid=model.frame_id(frame),
        reference=_PIN_REFERENCE[form],
        kid=kid,
        rows=idx,
        labels=labels,
        pin_rows=None if pin_rows == tuple(range(6)) else np.asarray(pin_rows),
        reference_point=reference_point(form, frame, model.base_frame),
        bare=kid is None and pin_rows == tuple(range(6)) and model.n > 1,
    )


def pinocchio_matrix(
    model: KinematicModel, data: pin.Data, q_pin: np.ndarray, spec: JacobianSpec
) -> np.ndarray:
    """One ``computeFrameJacobian`` on ``data`` at Pinocchio's ``q_pin``, in ``spec``'s form and rows."""
    pm = model.model
    J = pin.computeFrameJacobian(pm, data, q_pin, spec.fid, spec.reference)
    if J.ndim == 1:
        J = J.reshape(6, 1)  # Eigen's 6×1 comes back as a vector for one-joint models
    if spec.kid is not None:
        # computeFrameJacobian only updates the joints supporting {n}: place {k} from a full pass.
        pin.forwardKinematics(pm, data, q_pin)
        R_k_0 = pin.updateFramePlacement(pm, data, spec.kid).rotation.T
        # Re-express both blocks in {k}'s axes; the reference point stays the origin of {n}.
        J = (R_k_0 @ J.reshape(2, 3, -1)).reshape(6, -1)
    # WORLD -> screw [w; v_o]; LOCAL -> body [w_b; v_b]: the two blocks swap in pin_rows.
    return J if spec.pin_rows is None else J[spec.pin_rows]


#: ``method="auto"`` runs the batched kernel from this many configurations on (by measurement: below
#: it, the kernel's fixed cost per call, a few microseconds, exceeds the Pinocchio loop's).
FAST_MIN_BATCH = 16
#: ``method="auto"`` inside :func:`short_lived` runs the batched kernel only from this many configurations
#: on, until the process has loaded it: loading it (numba's import and its cached kernels, about 0.5 s
#: and 120 MB on a 2-core machine) costs more than it saves on a smaller batch, which the Pinocchio loop
#: computes at about 1 µs a configuration (UR5).
FAST_COLD_BATCH = 200_000
_SHORT_LIVED: ContextVar[bool] = ContextVar("jacserve_short_lived", default=False)
#: The batched paths: ``auto``, ``fast`` (the compiled kernel), ``native`` (the independent NumPy
#: reimplementation: ``Robot.jacobians`` runs it through :mod:`jacserve.verify.reference`, never this
#: module), ``pinocchio`` (a loop).
BATCH_METHODS = ("auto", "fast", "native", "pinocchio")


def batch_method(method: str, N: int) -> str:
    """The batched path ``method`` names for a batch of ``N``.

    ``auto``: the kernel from :data:`FAST_MIN_BATCH` configurations on, the Pinocchio loop below; in a
    short-lived process (:func:`short_lived`) whose kernels are not loaded yet, from
    :data:`FAST_COLD_BATCH` on.
    """
    if method not in BATCH_METHODS:
        raise InputError(
            f"unknown batched method {method!r}; valid methods: {', '.join(BATCH_METHODS)}", field="method"
        )
    if method == "auto":
        if N < FAST_MIN_BATCH:
            return "pinocchio"
        if N < FAST_COLD_BATCH and _SHORT_LIVED.get():
            from . import fast  # cheap: numba is imported when a kernel first runs, not here

            if not fast.loaded():
                return "pinocchio"
        return "fast"
    return method


@contextmanager
def short_lived() -> Iterator[None]:
    """Within the ``with`` block (this thread, this context), the process is short-lived: one command.

    ``method="auto"`` then keeps to the Pinocchio loop below :data:`FAST_COLD_BATCH` configurations as
    long as the compiled kernels are not loaded (a larger batch, or ``method="fast"``, loads them; from
    then on :data:`FAST_MIN_BATCH` rules again). What the CLI's commands at one configuration run in:
    their batches (an audit's samples, joint sweeps, a report's figures, a scan of a few thousand
    configurations) are small. Outside it (a long-running process: the service, a notebook), the kernels
    are loaded once and every batch from :data:`FAST_MIN_BATCH` on gains.
    """
    token = _SHORT_LIVED.set(True)
    try:
        yield
    finally:
        _SHORT_LIVED.reset(token)


def _kinematic_method(method: str, N: int) -> str:
    """:func:`batch_method`, for the paths of this layer: ``fast`` or ``pinocchio``."""
    method = batch_method(method, N)
    if method == "native":
        raise InputError(
            "method 'native' is the independent reimplementation, run by Robot.jacobians / Robot.poses "
            "(jacserve.verify.reference), not by the kinematics layer; valid here: auto, fast, pinocchio",
            field="method",
        )
    return method


def batch_jacobians(
    model: KinematicModel,
    Q: np.ndarray,
    frame: str,
    form,
    expressed_in,
    rows,
    out,
    method: str,
    checked: bool = True,
) -> np.ndarray:
    """Batched Jacobians ``(N, m, n)`` of ``Q`` by the path that ``method`` names.

    ``checked``: whether ``Q`` (float64 ``(N, n)``) was checked finite; if not, the batched kernel
    checks it as it runs and every other path first (:meth:`KinematicModel.shaped_configurations`).
    """
    method = _kinematic_method(method, Q.shape[0])
    if method == "pinocchio":
        Q = Q if checked else model.configurations(Q)
        return jacobians(model, Q, frame, form, expressed_in, rows, out)
    from . import fast

    return fast.jacobians(model, Q, frame, form, expressed_in, rows, out, checked=checked)


def batch_poses(
    model: KinematicModel, Q: np.ndarray, frame: str, method: str
) -> tuple[np.ndarray, np.ndarray]:
    """Batched ``T_0_frame`` of checked ``Q``: ``R_0_n`` ``(N, 3, 3)``, ``p_0_n`` ``(N, 3)`` [m]."""
    if _kinematic_method(method, Q.shape[0]) == "fast":
        from . import fast

        return fast.poses(model, Q, frame)
    pm, data, fid = model.model, model.data(), model.frame_id(frame)
    R, p = np.empty((Q.shape[0], 3, 3)), np.empty((Q.shape[0], 3))
    for i, q_pin in enumerate(model.to_pinocchio(Q)):
        pin.forwardKinematics(pm, data, q_pin)
        oMf = pin.updateFramePlacement(pm, data, fid)  # T_0_frame
        R[i], p[i] = oMf.rotation, oMf.translation
    return R, p
