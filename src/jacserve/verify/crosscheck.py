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
  Pinocchio's RNEA with the reaction as an external force; ``link_forces`` the per-link wrenches.

Tolerances: ``1e-9`` between Pinocchio and the native code, ``1e-6`` against finite differences
(step ``1e-6``), each scaled by ``max(1, |reference|)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..analysis.statics import link_forces, rnea_torques
from ..core.conventions import parse_form, select_rows
from ..core.errors import InputError
from ..core.results import jsonable
from ..core.spatial import log3
from ..robot import Robot

__all__ = [
    "FD_STEP",
    "FD_TOLERANCE",
    "MAX_SAMPLES",
    "TOLERANCE",
    "CheckReport",
    "Quantity",
    "check",
    "check_frames",
    "finite_difference_jacobian",
    "verify",
]

MAX_SAMPLES = 100_000
TOLERANCE = 1e-9
FD_TOLERANCE = 1e-6
FD_STEP = 1e-6


@dataclass
class Quantity:
    """One compared quantity: the largest error seen, against its (scaled) tolerance."""

    name: str
    compared: str
    tolerance: float
    max_abs_error: float = 0.0
    max_scaled_error: float = 0.0

    def add(self, actual, reference) -> None:
        """Fold in one comparison."""
        actual, reference = np.asarray(actual, dtype=float), np.asarray(reference, dtype=float)
        err = float(np.max(np.abs(actual - reference))) if actual.size else 0.0
        scale = max(1.0, float(np.max(np.abs(reference))) if reference.size else 1.0)
        self.max_abs_error = max(self.max_abs_error, err)
        self.max_scaled_error = max(self.max_scaled_error, err / scale)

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
class CheckReport:
    """The outcome of :func:`check` for one model."""

    model: str
    frames: tuple[str, ...]
    samples: int
    seed: int
    quantities: list[Quantity] = field(default_factory=list)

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
        }


def finite_difference_jacobian(robot: Robot, q: np.ndarray, frame: str, h: float = FD_STEP) -> np.ndarray:
    """Conventional ``[v; w]`` Jacobian in {0} by central differences of Pinocchio's FK.

    Linear rows: ``(p(q + h e_i) - p(q - h e_i)) / 2h``; angular rows:
    ``log(R(q + h e_i) R(q - h e_i)^T) / 2h`` (the rotation vector in {0} axes).
    """
    J = np.zeros((6, robot.n))
    for i in range(robot.n):
        e = np.zeros(robot.n)
        e[i] = h
        Tp, Tm = robot.pose(q + e, frame), robot.pose(q - e, frame)
        J[:3, i] = (Tp.p - Tm.p) / (2 * h)
        J[3:, i] = log3(Tp.R @ Tm.R.T) / (2 * h)
    return J


def check_frames(robot: Robot) -> tuple[str, ...]:
    """The frames a check covers: the default end-effector frame, or every leaf of a tree."""
    return (robot.default_frame,) if robot.default_frame else robot.leaf_frames()


def check(
    robot: Robot, samples: int = 20, seed: int = 0, frames: tuple[str, ...] | None = None
) -> CheckReport:
    """Cross-check ``robot`` on ``samples`` seeded random configurations (see the module docstring)."""
    if not 1 <= samples <= MAX_SAMPLES:
        raise InputError(f"--samples must be between 1 and {MAX_SAMPLES} (each sample is a full check)")
    frames = frames or check_frames(robot)
    native = robot.native
    rng = np.random.default_rng(seed)
    Q = robot.random_configurations(samples, rng)
    Qd = rng.normal(size=Q.shape)
    F = rng.normal(size=(samples, 6)) * np.array([10.0, 10.0, 10.0, 1.0, 1.0, 1.0])
    names = [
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
    ]
    qs = {name: Quantity(name, what, tol) for name, what, tol in names}
    links = [link.name for link in robot.urdf.links]
    native_poses = native.poses(Q)
    for k, q in enumerate(Q):
        st = robot.state(q)
        for link in links:
            T = st.pose(link)
            R_n, p_n = native_poses[link]
            qs["fk"].add(np.hstack((R_n[k], p_n[k][:, None])), np.hstack((T.R, T.p[:, None])))
        for frame in frames:
            J_conv = robot.jacobian(q, frame).matrix
            for form in ("conventional", "screw", "body"):
                J = J_conv if form == "conventional" else robot.jacobian(q, frame, form).matrix
                qs[f"jacobian_{form}"].add(native.jacobian(q, frame, form), J)
            J_local = robot.jacobian(q, frame, expressed_in=frame).matrix
            qs["jacobian_local"].add(native.jacobian(q, frame, "conventional", frame), J_local)
            qs["jacobian_fd"].add(finite_difference_jacobian(robot, q, frame), J_conv)
            vel = robot.velocity(q, Qd[k], frame)
            nat_v = native.link_velocities(q, Qd[k], frame)
            for lv in vel.links:
                if lv.name in nat_v:
                    qs["link_velocities"].add(np.r_[nat_v[lv.name][0], nat_v[lv.name][1]], np.r_[lv.v, lv.w])
            tau = J_conv.T @ F[k]
            qs["statics_native"].add(native.joint_torques(q, F[k], frame), tau)
            qs["statics_rnea"].add(rnea_torques(st, F[k], frame), tau)
            nat_f = {rec["joint"]: rec for rec in native.inward_forces(q, F[k], frame)}
            for lf in link_forces(st, F[k], frame):
                rec = nat_f[lf.joint]
                qs["link_forces"].add(np.r_[rec["f"], rec["n"]], np.r_[lf.f, lf.n])
    for frame in frames:
        batch = robot.jacobians(Q, frame)
        for k, q in enumerate(Q):
            qs["batch"].add(batch[k], robot.jacobian(q, frame).matrix)
    return CheckReport(robot.name, tuple(frames), samples, seed, list(qs.values()))


def verify(robot: Robot, result) -> dict:
    """The native residual of one Jacobian, velocity or statics result (``--crosscheck``)."""
    native = robot.native
    q = np.asarray(result.q)
    kind = type(result).__name__
    if kind == "JacobianResult":
        form = result.form
        rotated = form == "conventional" and result.expressed_in != robot.base_frame
        expressed = result.expressed_in if rotated else None
        J = native.jacobian(q, result.frame, form, expressed)
        idx = list(select_rows(list(result.rows), parse_form(form))[0])
        reference, value = result.matrix, J[idx]
    elif kind == "VelocityResult":
        nat = native.link_velocities(q, np.asarray(result.qdot), result.frame)
        reference = np.array([np.r_[lv.v, lv.w] for lv in result.links if lv.name in nat])
        value = np.array([np.r_[nat[lv.name][0], nat[lv.name][1]] for lv in result.links if lv.name in nat])
        J = native.jacobian(q, result.frame, result.form)
        reference = np.r_[reference.ravel(), result.twist]
        value = np.r_[value.ravel(), J @ np.asarray(result.qdot)]
    elif kind == "StaticsResult":
        F = np.asarray(result.wrench)
        if result.pairing == "screw":  # the native iteration takes [f; n] about the frame origin
            p = native.pose(q, result.frame)[1]
            F = np.r_[F[3:], F[:3] - np.cross(p, F[3:])]
        reference, value = np.asarray(result.tau), native.joint_torques(q, F, result.frame)
    else:  # pragma: no cover - programming error
        raise TypeError(f"cannot cross-check a {kind}")
    quantity = Quantity(kind, "Pinocchio vs native", TOLERANCE)
    quantity.add(value, reference)
    return jsonable(quantity.to_dict())
