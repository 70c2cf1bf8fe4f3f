"""Regression tests against Pinocchio: Pinocchio vs the native reimplementation vs finite differences.

On seeded random configurations within the joint limits, for every chosen frame, :func:`check`
compares

* ``fk``: every link pose, Pinocchio ``oMf`` vs native forward kinematics;
* ``jacobian_<form>``: the Jacobian in the conventional, screw and body forms and the conventional
  form expressed in {n}, Pinocchio vs native;
* ``jacobian_fd``: the conventional Jacobian vs central finite differences of Pinocchio's forward
  kinematics (position for v, the SO(3) log map for w), at a looser stated tolerance;
* ``batch``: batched Jacobians vs one-at-a-time ones;
* ``link_velocities``: Pinocchio ``getFrameVelocity`` vs Craig's native outward iteration;
* ``statics_native``, ``statics_rnea``: ``tau = J^T F`` vs the native inward iteration and vs
  Pinocchio's RNEA with the reaction as an external force; ``link_forces`` the per-link wrenches;
* ``jacobian_dot_<form>``: ``J̇`` along random joint rates in the three forms and the conventional
  form in {n}, Pinocchio (from ``WORLD``'s ``dJ``) vs the native column-derivative formulas;
  ``jacobian_dot_fd``: the conventional ``J̇`` vs central differences of Pinocchio's J along q̇;
* ``acceleration``: ``J q̈ + J̇ q̇`` vs Pinocchio's ``getFrameClassicalAcceleration`` after
  ``forwardKinematics(q, q̇, q̈)`` (a different algorithm: the recursive accelerations).
* ``manipulability_gradient``, ``capacity_lp``: the analytic ``∂w/∂q`` vs finite differences of w, and
  the force capacity vs linear programs on the native Jacobian, solved through their duals
  (:mod:`jacserve.verify.derived`, :mod:`jacserve.verify.polytope_lp`).

Tolerances: ``1e-9`` between Pinocchio and the native code, ``1e-6`` against finite differences
(step ``1e-6``), each scaled by ``max(1, |reference|)``; the finite differences also by their
round-off at the configuration (:func:`jacserve.core.numerics.fd_scale`: ``|q|``, ``|J|``, the
characteristic length), so that a large but legal q cannot fail by round-off alone.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..analysis.statics import link_forces, rnea_torques
from ..analysis.velocity import link_velocities
from ..core import numerics
from ..core.conventions import Form, parse_form, select_rows
from ..core.errors import InputError
from ..core.results import (
    CapacityResult,
    CheckReport,
    JacobianResult,
    Quantity,
    StaticsResult,
    VelocityResult,
)
from ..core.spatial import log3
from ..kinematics.jacobian import batch_jacobians, jacobian_matrix
from ..kinematics.jacobian_dot import jacobian_dot_matrix
from . import derived
from .reference import native_model

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.model import KinematicModel

__all__ = [
    "FD_QUANTITIES",
    "FD_STEP",
    "FD_TOLERANCE",
    "MAX_SAMPLES",
    "NATIVE_QUANTITIES",
    "TOLERANCE",
    "CheckReport",
    "Quantity",
    "check",
    "check_frames",
    "finite_difference_jacobian",
    "finite_difference_jacobian_dot",
    "verify",
]

MAX_SAMPLES = 100_000
TOLERANCE = numerics.CROSSCHECK_RTOL
FD_TOLERANCE = numerics.FD_RTOL
FD_STEP = numerics.FD_STEP


def finite_difference_jacobian(
    robot: KinematicModel, q: np.ndarray, frame: str, h: float = FD_STEP
) -> np.ndarray:
    """Conventional ``[v; w]`` Jacobian in {0} by central differences of Pinocchio's FK.

    Linear rows: ``(p(q + h e_i) - p(q - h e_i)) / 2h``; angular rows:
    ``log(R(q + h e_i) R(q - h e_i)^T) / 2h`` (the rotation vector in {0} axes). ``2h`` is the
    step actually taken, ``(q + h e_i)_i - (q - h e_i)_i``: at a large ``q_i`` (a continuous joint
    at 1e4 rad) the rounded ``q_i ± h`` are not exactly ``2h`` apart.
    """
    J = np.zeros((6, robot.n))
    for i in range(robot.n):
        plus, minus = np.array(q, dtype=float), np.array(q, dtype=float)
        plus[i] += h
        minus[i] -= h
        step = plus[i] - minus[i]  # exact (Sterbenz): the two are within a factor 2
        Tp, Tm = robot.pose(plus, frame), robot.pose(minus, frame)
        J[:3, i] = (Tp.p - Tm.p) / step
        J[3:, i] = log3(Tp.R @ Tm.R.T) / step
    return J


def finite_difference_jacobian_dot(
    robot: KinematicModel, q: np.ndarray, qdot: np.ndarray, frame: str, form: Form, h: float = FD_STEP
) -> np.ndarray:
    """``J̇`` of ``form`` by central differences of Pinocchio's J along ``qdot`` (step ``h`` [s]).

    ``(J(q + h q̇) - J(q - h q̇)) / 2h``.
    """
    plus = jacobian_matrix(robot.state(q + h * qdot), frame, form)
    minus = jacobian_matrix(robot.state(q - h * qdot), frame, form)
    return (plus - minus) / (2 * h)


def check_frames(robot: KinematicModel) -> tuple[str, ...]:
    """The frames a check covers: the default end-effector frame, or every leaf of a tree."""
    return (robot.default_frame,) if robot.default_frame else robot.leaf_frames()


_QUANTITIES = (
    ("fk", "Pinocchio oMf vs native FK, every link", TOLERANCE),
    ("jacobian_conventional", "Pinocchio vs native", TOLERANCE),
    ("jacobian_screw", "Pinocchio vs native", TOLERANCE),
    ("jacobian_body", "Pinocchio vs native", TOLERANCE),
    ("jacobian_local", "Pinocchio vs native, conventional expressed in {n}", TOLERANCE),
    ("jacobian_fd", "Pinocchio vs central finite differences of FK", FD_TOLERANCE),
    ("batch", "batched vs single Jacobians", TOLERANCE),
    ("link_velocities", "Pinocchio getFrameVelocity vs native outward iteration", TOLERANCE),
    ("statics_native", "J^T F vs native inward iteration", TOLERANCE),
    ("statics_rnea", "J^T F vs Pinocchio RNEA with external force", TOLERANCE),
    ("link_forces", "Pinocchio RNEA data.f vs native inward iteration", TOLERANCE),
    ("jacobian_dot_conventional", "Pinocchio vs native column derivatives", TOLERANCE),
    ("jacobian_dot_screw", "Pinocchio vs native column derivatives", TOLERANCE),
    ("jacobian_dot_body", "Pinocchio vs native column derivatives", TOLERANCE),
    ("jacobian_dot_local", "Pinocchio vs native, conventional expressed in {n}", TOLERANCE),
    ("jacobian_dot_fd", "Pinocchio vs central finite differences of J along qdot", FD_TOLERANCE),
    ("acceleration", "J qdd + Jdot qd vs Pinocchio getFrameClassicalAcceleration", TOLERANCE),
)


#: The quantities that compare Pinocchio with the native reimplementation (tolerance 1e-9).
NATIVE_QUANTITIES = (
    "fk",
    "jacobian_conventional",
    "jacobian_screw",
    "jacobian_body",
    "jacobian_local",
    "link_velocities",
    "statics_native",
    "link_forces",
    "jacobian_dot_conventional",
    "jacobian_dot_screw",
    "jacobian_dot_body",
    "jacobian_dot_local",
)
#: The quantities that compare against central finite differences (tolerance 1e-6, scaled by
#: their round-off as well): J of forward kinematics, J̇ of J along q̇, ``∂w/∂q`` of w.
FD_QUANTITIES = ("jacobian_fd", "jacobian_dot_fd", "manipulability_gradient")


def _jacobian_fd_scale(robot, st, frame: str, J: np.ndarray) -> float:
    """The scale of the FD Jacobian comparison (:func:`jacserve.core.numerics.fd_scale`).

    Forward kinematics errs by about ``eps (|p| + L)`` [m] (positions summed along the chain) and
    ``eps`` [rad], and by the rounding ``eps |q_i|`` of the differenced joint's value (a mimic's
    ``multiplier q + offset``) times its column, at most ``|J|``.
    """
    J_peak = float(np.max(np.abs(J)))
    value = _position_scale(robot, st, frame)
    return numerics.fd_scale(J_peak, float(np.max(np.abs(st.q))), J_peak, value, FD_STEP)


def _jacobian_dot_fd_scale(robot, st, frame: str, J: np.ndarray, J_dot: np.ndarray) -> float:
    """The scale of the FD ``J̇`` comparison (:func:`jacserve.core.numerics.fd_scale`).

    The difference is of J at ``q ± h q̇``: rounding every ``q_i`` by ``eps |q_i|`` moves J by
    ``|∂J/∂q_i|`` times that, at most ``max(1, |J|)`` per joint (a column turned about a unit
    axis, or an angular entry), ``n max(1, |J|)`` in all; J itself errs by ``eps (|p| + L)``.
    """
    slope = robot.n * max(1.0, float(np.max(np.abs(J))))
    value = _position_scale(robot, st, frame)
    return numerics.fd_scale(float(np.max(np.abs(J_dot))), float(np.max(np.abs(st.q))), slope, value, FD_STEP)


def _position_scale(robot, st, frame: str) -> float:
    """``|p| + L`` [m]: the size of the positions forward kinematics sums to reach ``frame``."""
    return float(np.max(np.abs(st.pose(frame).p))) + robot.characteristic_length(frame)


def _check_second_order(robot, st, frame, qd, qdd, qs: dict) -> None:
    """Fold one configuration's J̇ and acceleration comparisons at ``frame`` into ``qs``."""
    native, q = native_model(robot), st.q
    for form in (Form.CONVENTIONAL, Form.SCREW, Form.BODY):
        J_dot = jacobian_dot_matrix(st, frame, qd, form)
        qs[f"jacobian_dot_{form.value}"].add(native.jacobian_dot(q, qd, frame, form.value), J_dot)
        if form is Form.CONVENTIONAL:
            J = jacobian_matrix(st, frame, form)
            fd = finite_difference_jacobian_dot(robot, q, qd, frame, form)
            qs["jacobian_dot_fd"].add(fd, J_dot, _jacobian_dot_fd_scale(robot, st, frame, J, J_dot))
            acc = J @ qdd + J_dot @ qd
    local = jacobian_dot_matrix(st, frame, qd, Form.CONVENTIONAL, frame)
    qs["jacobian_dot_local"].add(native.jacobian_dot(q, qd, frame, "conventional", frame), local)
    pm, data = robot.model, robot.model.createData()
    pin.forwardKinematics(pm, data, st.q_pin, qd, qdd)
    pin.updateFramePlacements(pm, data)
    classical = pin.getFrameClassicalAcceleration(pm, data, robot.frame_id(frame), pin.LOCAL_WORLD_ALIGNED)
    qs["acceleration"].add(classical.vector, acc)


def _check_frame(robot, st, frame, qd, F, qs: dict, qdd: np.ndarray) -> np.ndarray:
    """Fold one configuration's comparisons at ``frame`` into ``qs``; return the conventional J."""
    native, q = native_model(robot), st.q
    J_conv = jacobian_matrix(st, frame, Form.CONVENTIONAL)
    for form in (Form.CONVENTIONAL, Form.SCREW, Form.BODY):
        J = J_conv if form is Form.CONVENTIONAL else jacobian_matrix(st, frame, form)
        qs[f"jacobian_{form.value}"].add(native.jacobian(q, frame, form.value), J)
    J_local = jacobian_matrix(st, frame, Form.CONVENTIONAL, frame)
    qs["jacobian_local"].add(native.jacobian(q, frame, "conventional", frame), J_local)
    qs["jacobian_fd"].add(
        finite_difference_jacobian(robot, q, frame), J_conv, _jacobian_fd_scale(robot, st, frame, J_conv)
    )
    nat_v = native.link_velocities(q, qd, frame)
    for lv in link_velocities(st, qd, frame):
        if lv.name in nat_v:
            qs["link_velocities"].add(np.r_[nat_v[lv.name][0], nat_v[lv.name][1]], np.r_[lv.v, lv.w])
    tau = J_conv.T @ F
    qs["statics_native"].add(native.joint_torques(q, F, frame), tau)
    qs["statics_rnea"].add(rnea_torques(st, F, frame), tau)
    nat_f = {rec["joint"]: rec for rec in native.inward_forces(q, F, frame)}
    for lf in link_forces(st, F, frame):
        rec = nat_f[lf.joint]
        qs["link_forces"].add(np.r_[rec["f"], rec["n"]], np.r_[lf.f, lf.n])
    _check_second_order(robot, st, frame, qd, qdd, qs)
    return J_conv


def check(
    robot: KinematicModel, samples: int = 20, seed: int = 0, frames: tuple[str, ...] | None = None
) -> CheckReport:
    """Cross-check ``robot`` on ``samples`` seeded random configurations (see the module docstring)."""
    if not 1 <= samples <= MAX_SAMPLES:
        raise InputError(
            f"a check takes between 1 and {MAX_SAMPLES} samples (each sample is a full check)",
            field="samples",
        )
    frames = frames or check_frames(robot)
    rng = np.random.default_rng(seed)
    Q = robot.random_configurations(samples, rng)
    Qd = rng.normal(size=Q.shape)
    F = rng.normal(size=(samples, 6)) * np.array([10.0, 10.0, 10.0, 1.0, 1.0, 1.0])
    Qdd = rng.normal(size=Q.shape)  # drawn last: the earlier draws stay those of previous versions
    qs = {name: Quantity(name, what, tol) for name, what, tol in _QUANTITIES}
    links = [link.name for link in robot.urdf.links]
    native_poses = native_model(robot).poses(Q)
    singles = {frame: [] for frame in frames}
    for k, q in enumerate(Q):
        st = robot.state(q)
        for link in links:
            T = st.pose(link)
            R_n, p_n = native_poses[link]
            qs["fk"].add(np.hstack((R_n[k], p_n[k][:, None])), np.hstack((T.R, T.p[:, None])))
        for frame in frames:
            singles[frame].append(_check_frame(robot, st, frame, Qd[k], F[k], qs, Qdd[k]))
    for frame in frames:
        batch = batch_jacobians(robot, Q, frame, Form.CONVENTIONAL, None, None, None, "auto")
        for k in range(samples):
            qs["batch"].add(batch[k], singles[frame][k])
    report = CheckReport(robot.name, tuple(frames), samples, seed, list(qs.values()))
    _check_derived(robot, Q, frames, rng, report)
    return report


def _check_derived(robot, Q: np.ndarray, frames, rng: np.random.Generator, report: CheckReport) -> None:
    """Add the gradient and capacity quantities (:mod:`jacserve.verify.derived`) to ``report``."""
    grad, cap = derived.gradient_quantity(), derived.capacity_quantity()
    report.quantities.append(grad)
    checked, unlimited = False, []  # the frames whose chain has no effort limits are skipped
    for q in Q:
        st = robot.state(q)
        for frame in frames:
            derived.check_gradient(robot, st, frame, grad)
            if frame not in unlimited:
                if derived.check_capacity(robot, st, frame, rng, cap):
                    checked = True
                else:
                    unlimited.append(frame)
    if checked:
        report.quantities.append(cap)
        if unlimited:
            report.warnings.append(
                f"capacity_lp not checked at {', '.join(unlimited)}: no effort limits on the chain"
            )
    else:
        report.warnings.append("capacity_lp not checked: the model has no effort limits on its chain")


def verify(robot: KinematicModel, result) -> Quantity:
    """The native residual of one Jacobian, velocity, statics or capacity result (``--crosscheck``)."""
    native = native_model(robot)
    q = np.asarray(result.q)
    if isinstance(result, JacobianResult):
        form = result.form
        rotated = form == "conventional" and result.expressed_in != robot.base_frame
        J = native.jacobian(q, result.frame, form, result.expressed_in if rotated else None)
        idx = list(select_rows(list(result.rows), parse_form(form))[0])
        reference, value = result.matrix, J[idx]
    elif isinstance(result, VelocityResult):
        nat = native.link_velocities(q, np.asarray(result.qdot), result.frame)
        reference = np.array([np.r_[lv.v, lv.w] for lv in result.links if lv.name in nat])
        value = np.array([np.r_[nat[lv.name][0], nat[lv.name][1]] for lv in result.links if lv.name in nat])
        J = native.jacobian(q, result.frame, result.form)
        reference = np.r_[reference.ravel(), result.twist]
        value = np.r_[value.ravel(), J @ np.asarray(result.qdot)]
    elif isinstance(result, StaticsResult):
        F = np.asarray(result.wrench)
        if result.pairing == "screw":  # the native iteration takes [f; n] about the frame origin
            p = native.pose(q, result.frame)[1]
            F = np.r_[F[3:], F[:3] - np.cross(p, F[3:])]
        reference, value = np.asarray(result.tau), native.joint_torques(q, F, result.frame)
    elif isinstance(result, CapacityResult):  # the force along the direction, from the native J_v
        reference, value = derived.native_capacity(robot, result)
    else:  # pragma: no cover - programming error
        raise TypeError(f"cannot cross-check a {type(result).__name__}")
    quantity = Quantity(type(result).__name__, "Pinocchio vs native", TOLERANCE)
    quantity.add(value, reference)
    return quantity
