r"""Spatial vocabulary shared by every layer: poses, skew matrices, 6×6 twist/wrench transforms.

No robot here, and no Pinocchio: pure NumPy. Notation (see :mod:`jacserve.core.conventions`):
``T_a_b = (R_a_b, p_a_b)`` is the pose of frame b in frame a.

For two rigidly attached frames {a}, {b} with ``T_a_b = (R, p)``:

* twist, linear-first ``[v; w]``:  ``T_v(a<-b) = [[R, [p]x R], [0, R]]``  (Pinocchio ``SE3.action``)
* twist, angular-first ``[w; v]``: ``[[R, 0], [[p]x R, R]]``              (Modern Robotics ``Adjoint``)
* wrench, force-first ``[f; n]``:  ``T_f(a<-b) = [[R, 0], [[p]x R, R]]``   (Pinocchio ``SE3.dualAction``)
* wrench, moment-first ``[n; f]``: ``[[R, [p]x R], [0, R]]``
* always ``T_f(a<-b) = T_v(a<-b)^{-T} = T_v(b<-a)^T``, so power ``twist . wrench`` is preserved.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .conventions import Order, parse_order
from .errors import InputError

__all__ = [
    "GIMBAL_LOCK_COS",
    "Pose",
    "as_pose",
    "log3",
    "matrix_to_rpy",
    "rpy_to_matrix",
    "skew",
    "twist_transform",
    "wrench_transform",
]


#: ``|cos pitch|`` [-] at or below which :func:`matrix_to_rpy` treats a rotation as exactly at gimbal
#: lock (pitch = ±π/2) and sets yaw to 0: rounding level, so that choice costs under ~1e-15.
GIMBAL_LOCK_COS = 4.0 * float(np.finfo(float).eps)


def skew(p: np.ndarray) -> np.ndarray:
    """Return ``[p]x``, the 3×3 matrix with ``[p]x @ w == np.cross(p, w)``."""
    x, y, z = np.asarray(p, dtype=float).reshape(3)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw [rad] to a rotation: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    r, p, y = np.asarray(rpy, dtype=float).reshape(3)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_to_rpy(R: np.ndarray) -> np.ndarray:
    """Inverse of :func:`rpy_to_matrix`: URDF (roll, pitch, yaw) [rad] of a rotation matrix.

    Ranges: pitch in [-π/2, π/2], roll and yaw in [-π, π]. Pitch comes from
    ``atan2(-R[2, 0], hypot(R[0, 0], R[1, 0]))`` and yaw from the first column; roll is then read
    from ``Rz(yaw)^T R = Ry(pitch) Rx(roll)``, whose middle row is ``(0, cos roll, -sin roll)``:
    entries of size 1 whatever the pitch, so roll is consistent with the yaw chosen and
    ``rpy_to_matrix(matrix_to_rpy(R))`` reproduces ``R`` to rounding (~1e-15) even next to gimbal
    lock. There roll and yaw are each ill-conditioned (only ``yaw ∓ roll`` is determined at
    pitch = ±π/2), as for any Euler-angle extraction.

    Gimbal lock: when ``|cos pitch|`` is at rounding level (``<=`` :data:`GIMBAL_LOCK_COS`), yaw is
    set to 0 and the whole rotation about the vertical axis is put in roll.

    Args:
        R: a 3×3 rotation matrix [-].

    Returns:
        ``[roll, pitch, yaw]`` [rad] with ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``.
    """
    R = np.asarray(R, dtype=float)
    cos_pitch = float(np.hypot(R[0, 0], R[1, 0]))
    pitch = float(np.arctan2(-R[2, 0], cos_pitch))
    yaw = float(np.arctan2(R[1, 0], R[0, 0])) if cos_pitch > GIMBAL_LOCK_COS else 0.0
    cy, sy = np.cos(yaw), np.sin(yaw)
    # Middle row of Rz(yaw)^T R: (-sy R0 + cy R1) = (0, cos roll, -sin roll).
    roll = float(np.arctan2(sy * R[0, 2] - cy * R[1, 2], cy * R[1, 1] - sy * R[0, 1]))
    return np.array([roll, pitch, yaw])


def log3(R: np.ndarray) -> np.ndarray:
    """Rotation vector ``theta * axis`` [rad] of a rotation matrix (the SO(3) log map).

    Computed through the unit quaternion ``(w, v)`` of ``R``, taken by Shepperd's method from the
    largest of ``1 + trace`` and ``1 + 2 R[k, k] - trace`` (so no division by a small number),
    then ``theta = 2 atan2(|v|, w)`` with ``w >= 0``. Unlike ``arccos((trace - 1) / 2)``, which
    loses half the digits near 0 and π, this is accurate to rounding (~1e-15 rad) at every angle.

    Args:
        R: a 3×3 rotation matrix [-].

    Returns:
        The rotation vector [rad], of norm ``theta`` in [0, π]. At θ = π exactly both ``±π axis``
        are logs of ``R``; the sign returned is that of the skew part of ``R`` (arbitrary when that
        is rounding noise).
    """
    R = np.asarray(R, dtype=float)
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    k = int(np.argmax(np.diag(R)))
    if trace >= R[k, k]:  # 1 + trace is the largest: w is not small
        s = 2.0 * np.sqrt(1.0 + trace)  # = 4 w
        w = 0.25 * s
        v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / s
    else:  # |v_k| is the largest component: (i, j, k) cyclic from k
        i, j = (k + 1) % 3, (k + 2) % 3
        s = 2.0 * np.sqrt(1.0 + 2.0 * R[k, k] - trace)  # = 4 |v_k|
        v = np.empty(3)
        v[k] = 0.25 * s
        v[i] = (R[k, i] + R[i, k]) / s
        v[j] = (R[k, j] + R[j, k]) / s
        w = (R[j, i] - R[i, j]) / s
        if w < 0.0:  # q and -q are the same rotation: take w >= 0, so theta <= π
            w, v = -w, -v
    n = float(np.linalg.norm(v))
    if n == 0.0:
        return np.zeros(3)
    return (2.0 * np.arctan2(n, w) / n) * v


@dataclass(frozen=True)
class Pose:
    """A rigid pose ``T_a_b``: rotation ``R`` (3×3) and translation ``p`` [m] of b in a."""

    R: np.ndarray
    p: np.ndarray

    @classmethod
    def identity(cls) -> Pose:
        """The identity pose."""
        return cls(np.eye(3), np.zeros(3))

    @classmethod
    def from_xyz_rpy(cls, xyz, rpy) -> Pose:
        """Pose from a URDF ``<origin xyz rpy>``: translation [m] and roll-pitch-yaw [rad]."""
        return cls(rpy_to_matrix(rpy), np.asarray(xyz, dtype=float).reshape(3).copy())

    @classmethod
    def from_matrix(cls, T: np.ndarray) -> Pose:
        """Pose from a 4×4 homogeneous matrix (rotation part checked orthonormal)."""
        T = np.asarray(T, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InputError("a pose matrix must be 4×4 with finite entries")
        R = T[:3, :3].copy()
        off = np.max(np.abs(R.T @ R - np.eye(3)))
        if off > 1e-5 or np.linalg.det(R) < 0:
            raise InputError("the rotation block of the pose matrix is not a proper rotation")
        if np.max(np.abs(T[3] - [0.0, 0.0, 0.0, 1.0])) > 1e-12:
            raise InputError("the last row of a homogeneous pose matrix must be 0 0 0 1")
        if off > 1e-12:  # typed with a few decimals (off by ~1e-6): take the nearest rotation
            U, _, Vt = np.linalg.svd(R)
            R = U @ Vt
        return cls(R, T[:3, 3].copy())

    def matrix(self) -> np.ndarray:
        """The 4×4 homogeneous matrix."""
        T = np.eye(4)
        T[:3, :3] = self.R
        T[:3, 3] = self.p
        return T

    def inverse(self) -> Pose:
        """``T_b_a`` from ``T_a_b``."""
        return Pose(self.R.T, -self.R.T @ self.p)

    def __matmul__(self, other: Pose) -> Pose:
        """Compose ``T_a_b @ T_b_c = T_a_c``."""
        return Pose(self.R @ other.R, self.R @ other.p + self.p)

    def xyz_rpy(self) -> tuple[np.ndarray, np.ndarray]:
        """Translation [m] and URDF roll-pitch-yaw [rad]."""
        return self.p.copy(), matrix_to_rpy(self.R)


def as_pose(T) -> Pose:
    """Accept a :class:`Pose`, a 4×4 matrix, an ``(R, p)`` pair or 6 numbers ``x,y,z,roll,pitch,yaw``."""
    if isinstance(T, Pose):
        return T
    if isinstance(T, tuple) and len(T) == 2:
        R, p = (np.asarray(x, dtype=float) for x in T)
        return Pose.from_matrix(np.block([[R, p.reshape(3, 1)], [np.zeros((1, 3)), np.ones((1, 1))]]))
    arr = np.asarray(T, dtype=float)
    if arr.shape == (4, 4):
        return Pose.from_matrix(arr)
    if arr.shape == (6,):
        if not np.all(np.isfinite(arr)):
            raise InputError("pose x,y,z,roll,pitch,yaw must be finite numbers")
        return Pose.from_xyz_rpy(arr[:3], arr[3:])
    raise InputError("a pose is a 4×4 matrix, an (R, p) pair or 6 numbers x,y,z,roll,pitch,yaw [m, rad]")


def twist_transform(T_a_b, order: str | Order = Order.LINEAR_FIRST) -> np.ndarray:
    """6×6 map of a twist of a body seen from {b} into the same twist seen from {a}.

    Args:
        T_a_b: pose of b in a (anything :func:`as_pose` accepts).
        order: ``linear-first`` for ``[v; w]`` (= Pinocchio ``SE3.action``) or
            ``angular-first`` for ``[w; v]`` (= Modern Robotics ``Adjoint``).

    Returns:
        ``X`` with ``twist_a = X @ twist_b``; the linear part is re-referenced from the origin of
        {b} to the origin of {a} and both parts re-expressed in {a}'s axes.
    """
    pose = as_pose(T_a_b)
    R, pxR = pose.R, skew(pose.p) @ pose.R
    Z = np.zeros((3, 3))
    if parse_order(order) is Order.LINEAR_FIRST:
        return np.block([[R, pxR], [Z, R]])  # [v_a; w_a] = [[R, [p]x R], [0, R]] [v_b; w_b]
    return np.block([[R, Z], [pxR, R]])  # [w_a; v_a] = [[R, 0], [[p]x R, R]] [w_b; v_b]


def wrench_transform(T_a_b, order: str | Order = Order.LINEAR_FIRST) -> np.ndarray:
    """6×6 map of a wrench given at {b} into the equivalent wrench at {a}.

    Args:
        T_a_b: pose of b in a.
        order: ``linear-first`` for force-first ``[f; n]`` (= Pinocchio ``SE3.dualAction``) or
            ``angular-first`` for moment-first ``[n; f]``.

    Returns:
        ``X`` with ``wrench_a = X @ wrench_b``; moments are re-taken about the origin of {a}.
        Equals ``twist_transform(T_a_b, order)^{-T}`` so power is preserved.
    """
    pose = as_pose(T_a_b)
    R, pxR = pose.R, skew(pose.p) @ pose.R
    Z = np.zeros((3, 3))
    if parse_order(order) is Order.LINEAR_FIRST:
        return np.block([[R, Z], [pxR, R]])  # [f_a; n_a] = [[R, 0], [[p]x R, R]] [f_b; n_b]
    return np.block([[R, pxR], [Z, R]])  # [n_a; f_a] = [[R, [p]x R], [0, R]] [n_b; f_b]
