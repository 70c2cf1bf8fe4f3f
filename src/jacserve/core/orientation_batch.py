r"""Batched rate maps: ``E(φ)`` and ``d/dt E(φ)`` of N rotations ``R_0_n`` at once.

The whole-array twins of :func:`jacserve.core.orientation.rate_map` and
:func:`~jacserve.core.orientation.rate_map_dot` (the same formulas, see that module's docstring),
for the batched analytical ``J̇`` (:func:`jacserve.kinematics.fast_dot.analytical_jacobians_dot`):
``R`` is ``(N, 3, 3)``, ``ω`` ``(N, 3)`` [rad/s] in {0} axes, and ``E``, ``Ė`` are ``(N, 3, 3)``
(rpy, rotation vector) or ``(N, 4, 3)`` (quaternion). The representations are read from ``R`` as
:func:`jacserve.core.spatial.matrix_to_rpy`, :func:`~jacserve.core.orientation.matrix_to_quaternion`
(Shepperd's method, ``w >= 0``) and :func:`jacserve.core.spatial.log3` read them. A configuration
within :data:`~jacserve.core.orientation.REPRESENTATION_SINGULAR_TOL` of its representation's
singularity raises a one-line :class:`~jacserve.core.errors.SingularError` naming the first one.
"""

from __future__ import annotations

import numpy as np

from .errors import SingularError
from .orientation import REPRESENTATION_SINGULAR_TOL, Orientation, parse_orientation
from .spatial import GIMBAL_LOCK_COS

__all__ = ["quaternions", "rate_maps", "rate_maps_dot", "rotation_vectors"]


def quaternions(R: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(w, x, y, z)`` ``(N, 4)`` of ``R`` ``(N, 3, 3)``, ``w >= 0`` (Shepperd's method)."""
    N = R.shape[0]
    d = np.stack((R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]), axis=1)
    trace = d.sum(axis=1)
    k = np.argmax(d, axis=1)
    case = np.where(trace >= d[np.arange(N), k], 0, k + 1)
    q = np.empty((N, 4))
    m = case == 0
    s = 2.0 * np.sqrt(1.0 + trace[m])  # = 4 w
    q[m] = np.stack(
        (
            0.25 * s,
            (R[m, 2, 1] - R[m, 1, 2]) / s,
            (R[m, 0, 2] - R[m, 2, 0]) / s,
            (R[m, 1, 0] - R[m, 0, 1]) / s,
        ),
        axis=1,
    )
    for kk in range(3):
        m = case == kk + 1
        i, j = (kk + 1) % 3, (kk + 2) % 3
        Rm = R[m]
        s = 2.0 * np.sqrt(1.0 + 2.0 * Rm[:, kk, kk] - trace[m])  # = 4 |v_k|
        q[m, 1 + kk] = 0.25 * s
        q[m, 1 + i] = (Rm[:, kk, i] + Rm[:, i, kk]) / s
        q[m, 1 + j] = (Rm[:, kk, j] + Rm[:, j, kk]) / s
        q[m, 0] = (Rm[:, j, i] - Rm[:, i, j]) / s
    q[q[:, 0] < 0.0] *= -1.0  # q and -q are the same rotation: take w >= 0
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def rotation_vectors(R: np.ndarray) -> np.ndarray:
    """Rotation vectors ``θ a`` [rad] ``(N, 3)``, θ in [0, π]: ``θ = 2 atan2(|v|, w)`` of the quaternion."""
    q = quaternions(R)
    norm = np.linalg.norm(q[:, 1:], axis=1)
    safe = np.where(norm == 0.0, 1.0, norm)
    return (2.0 * np.arctan2(norm, q[:, 0]) / safe)[:, None] * q[:, 1:]


def _skew(v: np.ndarray) -> np.ndarray:
    """``[v]x`` ``(N, 3, 3)`` of ``v`` ``(N, 3)``."""
    K = np.zeros((v.shape[0], 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    return K


def _singular(k: int, what: str, orientation: str) -> SingularError:
    return SingularError(
        f"the {orientation} representation is singular at configuration {k} ({what}): a singularity "
        "of the description, not of the arm; use orientation quaternion, which has none",
        field="orientation",
    )


def _pitch_yaw(R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """URDF pitch and yaw [rad] of each ``R`` (as :func:`jacserve.core.spatial.matrix_to_rpy`)."""
    cos_pitch = np.hypot(R[:, 0, 0], R[:, 1, 0])
    pitch = np.arctan2(-R[:, 2, 0], cos_pitch)
    yaw = np.where(cos_pitch > GIMBAL_LOCK_COS, np.arctan2(R[:, 1, 0], R[:, 0, 0]), 0.0)
    return pitch, yaw


def _quaternion_map(q: np.ndarray) -> np.ndarray:
    """``½ [[-x, -y, -z], [w, z, -y], [-z, w, x], [y, -x, w]]`` ``(N, 4, 3)`` of ``q`` ``(N, 4)``."""
    w, x, y, z = q.T
    rows = ((-x, -y, -z), (w, z, -y), (-z, w, x), (y, -x, w))
    return 0.5 * np.stack([np.stack(r, axis=1) for r in rows], axis=1)


def _rpy_parts(R: np.ndarray):
    pitch, yaw = _pitch_yaw(R)
    cp, sp, cy, sy = np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    bad = np.flatnonzero(np.abs(cp) <= REPRESENTATION_SINGULAR_TOL)
    if bad.size:
        k = int(bad[0])
        tol = REPRESENTATION_SINGULAR_TOL
        raise _singular(k, f"pitch = {pitch[k]:.9g} rad, within {tol:g} of ±π/2: gimbal lock", "rpy")
    return cp, sp, cy, sy


def _exponential_parts(R: np.ndarray):
    phi = rotation_vectors(R)
    theta = np.linalg.norm(phi, axis=1)
    bad = np.flatnonzero(np.pi - theta <= REPRESENTATION_SINGULAR_TOL)
    if bad.size:
        k = int(bad[0])
        what = f"rotation angle {theta[k]:.9g} rad, within {REPRESENTATION_SINGULAR_TOL:g} of π"
        raise _singular(k, what + ", where log(R) jumps between ±π·axis", "exponential")
    return phi, theta, _skew(phi)


def rate_maps(R: np.ndarray, orientation) -> np.ndarray:
    """``E(φ)`` of every ``R`` (``φ̇ = E ω``, ω in {0} axes [rad/s]): ``(N, 3, 3)`` or ``(N, 4, 3)``.

    Raises:
        SingularError: some configuration is at its representation's singularity (the first named).
    """
    orientation = parse_orientation(orientation)
    if orientation is Orientation.QUATERNION:
        return _quaternion_map(quaternions(R))
    if orientation is Orientation.RPY:
        cp, sp, cy, sy = _rpy_parts(R)
        E = np.zeros((R.shape[0], 3, 3))
        E[:, 0, 0], E[:, 0, 1] = cy / cp, sy / cp
        E[:, 1, 0], E[:, 1, 1] = -sy, cy
        E[:, 2, 0], E[:, 2, 1], E[:, 2, 2] = sp * cy / cp, sp * sy / cp, 1.0
        return E
    _, theta, K = _exponential_parts(R)
    small = theta < 1e-4  # the series of 1/θ² - (1 + cos θ) / (2 θ sin θ): 1/12 + θ²/720 + O(θ⁴)
    t = np.where(small, 1.0, theta)
    c = np.where(small, 1.0 / 12.0 + theta**2 / 720.0, 1.0 / t**2 - (1.0 + np.cos(t)) / (2.0 * t * np.sin(t)))
    return np.eye(3) - 0.5 * K + c[:, None, None] * (K @ K)


def rate_maps_dot(R: np.ndarray, orientation, omega: np.ndarray) -> np.ndarray:
    """``d/dt E(φ)`` of every ``R`` along its angular velocity ``omega`` ``(N, 3)`` [rad/s] in {0} axes.

    Raises:
        SingularError: as :func:`rate_maps`.
    """
    orientation = parse_orientation(orientation)
    phi_dot = np.einsum("nij,nj->ni", rate_maps(R, orientation), omega)
    if orientation is Orientation.QUATERNION:
        return _quaternion_map(phi_dot)  # E is linear in q: its rate is E at q̇
    if orientation is Orientation.RPY:
        cp, sp, cy, sy = _rpy_parts(R)
        p_dot, y_dot = phi_dot[:, 1], phi_dot[:, 2]
        sec, tan = 1.0 / cp, sp / cp
        Ed = np.zeros((R.shape[0], 3, 3))
        Ed[:, 0, 0] = -sy * sec * y_dot + cy * sec * tan * p_dot
        Ed[:, 0, 1] = cy * sec * y_dot + sy * sec * tan * p_dot
        Ed[:, 1, 0], Ed[:, 1, 1] = -cy * y_dot, -sy * y_dot
        Ed[:, 2, 0] = cy * sec**2 * p_dot - sy * tan * y_dot
        Ed[:, 2, 1] = sy * sec**2 * p_dot + cy * tan * y_dot
        return Ed
    phi, theta, K = _exponential_parts(R)
    small = theta < 1e-4
    t = np.where(small, 1.0, theta)
    half = 0.5 * t
    cot, csc2 = np.cos(half) / np.sin(half), 1.0 / np.sin(half) ** 2
    c = np.where(small, 1.0 / 12.0 + theta**2 / 720.0, 1.0 / t**2 - cot / (2.0 * t))
    c_prime = -2.0 / t**3 + csc2 / (4.0 * t) + cot / (2.0 * t**2)
    c_prime_over_theta = np.where(small, 1.0 / 360.0, c_prime / t)
    c_dot = c_prime_over_theta * np.einsum("ni,ni->n", phi, phi_dot)  # ċ = c'(θ) θ̇, θ̇ = φ·φ̇ / θ
    K_dot = _skew(phi_dot)
    c, c_dot = c[:, None, None], c_dot[:, None, None]
    return -0.5 * K_dot + c_dot * (K @ K) + c * (K_dot @ K + K @ K_dot)
