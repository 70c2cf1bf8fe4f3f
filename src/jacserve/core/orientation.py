r"""Orientation representations of ``R_0_n`` and the maps ``E(φ)`` from the angular velocity to their rates.

The analytical Jacobian (:mod:`jacserve.kinematics.analytical`) replaces the angular rows ``ω`` (in
{0} axes) of the conventional form by the rates ``φ̇ = E(φ) ω`` of a representation ``φ`` of
``R_0_n``. Three representations, each with its row labels:

``rpy``
    URDF roll, pitch, yaw [rad]: ``R = Rz(yaw) Ry(pitch) Rx(roll)``
    (:func:`jacserve.core.spatial.matrix_to_rpy`, pitch in [-π/2, π/2]). With ``ω = B(φ) φ̇``,
    ``B = [[cy cp, -sy, 0], [sy cp, cy, 0], [-sp, 0, 1]]`` (columns: roll, pitch, yaw),
    ``det B = cos pitch``, so

        ``roll_dot  = (cy ωx + sy ωy) / cp``
        ``pitch_dot = -sy ωx + cy ωy``
        ``yaw_dot   = ωz + sp (cy ωx + sy ωy) / cp``

    Singular at pitch = ±π/2 (gimbal lock): there only ``yaw ∓ roll`` is defined.
``quaternion``
    The unit quaternion ``(w, x, y, z)`` of ``R``, sign chosen so that ``w >= 0``. With ``ω`` in {0}
    (``Ṙ = [ω]x R``), ``q̇ = ½ (0, ω) ⊗ q``: ``ẇ = -½ v·ω`` and ``v̇ = ½ (w ω + ω x v)``, ``v = (x, y, z)``.
    No singularity (the sign choice only flips the whole quaternion where ``w`` crosses 0).
``exponential``
    The rotation vector ``φ = θ a = log(R)`` [rad], θ in [0, π] (:func:`jacserve.core.spatial.log3`).
    ``ω = J_l(φ) φ̇`` with the left Jacobian of SO(3), so
    ``φ̇ = J_l(φ)^-1 ω``, ``J_l^-1 = I - ½ [φ]x + (1/θ² - (1 + cos θ) / (2 θ sin θ)) [φ]x²``.
    Singular at θ = π: ``log`` jumps there between ``±π a`` (the two rotation vectors of one rotation),
    so the representation has no derivative.

Along a motion with angular velocity ``ω``, ``d/dt E(φ)`` (:func:`rate_map_dot`, for the analytical
``J̇``) follows from ``φ̇ = E ω``: for the quaternion ``E`` is linear in ``q`` (so ``Ė = E(q̇)``); for
rpy it is ``∂E/∂pitch · pitch_dot + ∂E/∂yaw · yaw_dot``; for the rotation vector
``Ė = -½ [φ̇]x + ċ [φ]x² + c ([φ̇]x [φ]x + [φ]x [φ̇]x)`` with ``c(θ)`` the coefficient above.

These are singularities of the description, not of the arm: the arm moves freely there, only the
chosen angles cannot follow. Within :data:`REPRESENTATION_SINGULAR_TOL` of one, :func:`rate_map`
raises a one-line :class:`~jacserve.core.errors.SingularError` naming it and the quaternion, which has none.
"""

from __future__ import annotations

from enum import Enum

import numpy as np

from .errors import InputError, SingularError
from .spatial import log3, matrix_to_rpy, skew

__all__ = [
    "ORIENTATION_LABELS",
    "REPRESENTATION_SINGULAR_TOL",
    "Orientation",
    "matrix_to_quaternion",
    "orientation_of",
    "parse_orientation",
    "rate_map",
    "rate_map_dot",
]

#: How close [rad] to a representation singularity counts as at it: ``|cos pitch| <= tol`` for rpy
#: (pitch within ~tol of ±π/2), ``π - θ <= tol`` for the rotation vector. There ``E(φ)`` has entries of
#: size ``1/tol`` or the representation jumps: the rates would be meaningless.
REPRESENTATION_SINGULAR_TOL = 1e-6


class Orientation(str, Enum):
    """The orientation representations of the analytical Jacobian."""

    RPY = "rpy"
    QUATERNION = "quaternion"
    EXPONENTIAL = "exponential"


#: Row labels of each representation's rates, in the order of ``E(φ)``'s rows.
ORIENTATION_LABELS: dict[Orientation, tuple[str, ...]] = {
    Orientation.RPY: ("roll_dot", "pitch_dot", "yaw_dot"),
    Orientation.QUATERNION: ("qw_dot", "qx_dot", "qy_dot", "qz_dot"),
    Orientation.EXPONENTIAL: ("rx_dot", "ry_dot", "rz_dot"),
}


def parse_orientation(orientation) -> Orientation:
    """The :class:`Orientation` named by ``orientation``; :class:`InputError` listing the valid ones."""
    try:
        return Orientation(orientation)
    except ValueError:
        valid = ", ".join(o.value for o in Orientation)
        raise InputError(
            f"unknown orientation {orientation!r}; valid orientations: {valid}", field="orientation"
        ) from None


def matrix_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``(w, x, y, z)`` of a rotation matrix, ``w >= 0`` (Shepperd's method).

    The largest of ``1 + trace`` and ``1 + 2 R[k, k] - trace`` is taken under the square root, so no
    division by a small number.
    """
    R = np.asarray(R, dtype=float)
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    k = int(np.argmax(np.diag(R)))
    if trace >= R[k, k]:
        s = 2.0 * np.sqrt(1.0 + trace)  # = 4 w
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    else:
        i, j = (k + 1) % 3, (k + 2) % 3
        s = 2.0 * np.sqrt(1.0 + 2.0 * R[k, k] - trace)  # = 4 |v_k|
        q = np.empty(4)
        q[1 + k] = 0.25 * s
        q[1 + i] = (R[k, i] + R[i, k]) / s
        q[1 + j] = (R[k, j] + R[j, k]) / s
        q[0] = (R[j, i] - R[i, j]) / s
    if q[0] < 0.0:  # q and -q are the same rotation: take w >= 0
        q = -q
    return q / np.linalg.norm(q)


def orientation_of(R: np.ndarray, orientation) -> np.ndarray:
    """The representation ``φ`` of ``R``: rpy [rad], quaternion (``w >= 0``) or rotation vector [rad]."""
    orientation = parse_orientation(orientation)
    if orientation is Orientation.RPY:
        return matrix_to_rpy(R)
    if orientation is Orientation.QUATERNION:
        return matrix_to_quaternion(R)
    return log3(R)


def rate_map(R: np.ndarray, orientation) -> np.ndarray:
    """``E(φ)`` with ``φ̇ = E(φ) ω`` (``ω`` in {0} axes [rad/s]) at ``R = R_0_n``: ``(3, 3)`` or ``(4, 3)``.

    Raises:
        SingularError: within :data:`REPRESENTATION_SINGULAR_TOL` of the representation's singularity
            (see the module docstring), naming it and the representation that has none.
    """
    orientation = parse_orientation(orientation)
    if orientation is Orientation.RPY:
        return _rpy_rates(R)
    if orientation is Orientation.QUATERNION:
        w, x, y, z = matrix_to_quaternion(R)
        # q̇ = ½ (0, ω) ⊗ q: ẇ = -½ v·ω, v̇ = ½ (w ω + ω x v).
        return 0.5 * np.array([[-x, -y, -z], [w, z, -y], [-z, w, x], [y, -x, w]])
    return _exponential_rates(log3(R))


def _singular(what: str, orientation: str) -> SingularError:
    return SingularError(
        f"the {orientation} representation is singular here ({what}): a singularity of the "
        "description, not of the arm; use --orientation quaternion, which has none",
        field="orientation",
    )


def _rpy_rates(R: np.ndarray) -> np.ndarray:
    """``B(φ)^-1`` of the URDF rpy angles (module docstring), in closed form."""
    _, pitch, yaw = matrix_to_rpy(R)
    cp, sp, cy, sy = np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    if abs(cp) <= REPRESENTATION_SINGULAR_TOL:
        raise _singular(
            f"pitch = {pitch:.9g} rad, within {REPRESENTATION_SINGULAR_TOL:g} of ±π/2: gimbal lock", "rpy"
        )
    return np.array(
        [
            [cy / cp, sy / cp, 0.0],
            [-sy, cy, 0.0],
            [sp * cy / cp, sp * sy / cp, 1.0],
        ]
    )


def _exponential_rates(phi: np.ndarray) -> np.ndarray:
    """``J_l(φ)^-1``, the inverse left Jacobian of SO(3), at the rotation vector ``φ`` [rad]."""
    theta = float(np.linalg.norm(phi))
    if np.pi - theta <= REPRESENTATION_SINGULAR_TOL:
        raise _singular(
            f"rotation angle {theta:.9g} rad, within {REPRESENTATION_SINGULAR_TOL:g} of π, where log(R) "
            "jumps between ±π·axis",
            "exponential",
        )
    K = skew(phi)
    if theta < 1e-4:  # the series of 1/θ² - (1 + cos θ) / (2 θ sin θ): 1/12 + θ²/720 + O(θ⁴)
        c = 1.0 / 12.0 + theta**2 / 720.0
    else:
        c = 1.0 / theta**2 - (1.0 + np.cos(theta)) / (2.0 * theta * np.sin(theta))
    return np.eye(3) - 0.5 * K + c * (K @ K)


def rate_map_dot(R: np.ndarray, orientation, omega: np.ndarray) -> np.ndarray:
    """``d/dt E(φ)`` along a motion with angular velocity ``omega`` (in {0} axes [rad/s]) at ``R = R_0_n``.

    Raises:
        SingularError: as :func:`rate_map`, near the representation's singularity.
    """
    orientation = parse_orientation(orientation)
    E = rate_map(R, orientation)  # checks the singularity too
    phi_dot = E @ omega
    if orientation is Orientation.QUATERNION:
        w, x, y, z = phi_dot  # E is linear in q: its rate is E at q̇
        return 0.5 * np.array([[-x, -y, -z], [w, z, -y], [-z, w, x], [y, -x, w]])
    if orientation is Orientation.RPY:
        _, pitch, yaw = matrix_to_rpy(R)
        cp, sp, cy, sy = np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
        p_dot, y_dot = phi_dot[1], phi_dot[2]
        sec, tan = 1.0 / cp, sp / cp  # d sec/dp = sec tan, d tan/dp = sec²
        return np.array(
            [
                [-sy * sec * y_dot + cy * sec * tan * p_dot, cy * sec * y_dot + sy * sec * tan * p_dot, 0.0],
                [-cy * y_dot, -sy * y_dot, 0.0],
                [cy * sec**2 * p_dot - sy * tan * y_dot, sy * sec**2 * p_dot + cy * tan * y_dot, 0.0],
            ]
        )
    phi = log3(R)
    theta = float(np.linalg.norm(phi))
    K, K_dot = skew(phi), skew(phi_dot)
    if theta < 1e-4:
        c, c_prime_over_theta = 1.0 / 12.0 + theta**2 / 720.0, 1.0 / 360.0
    else:
        half = 0.5 * theta
        cot, csc2 = np.cos(half) / np.sin(half), 1.0 / np.sin(half) ** 2
        c = 1.0 / theta**2 - cot / (2.0 * theta)  # (1 + cos θ) / sin θ = cot(θ/2)
        c_prime = -2.0 / theta**3 + csc2 / (4.0 * theta) + cot / (2.0 * theta**2)
        c_prime_over_theta = c_prime / theta
    c_dot = c_prime_over_theta * float(phi @ phi_dot)  # ċ = c'(θ) θ̇, θ̇ = φ·φ̇ / θ
    return -0.5 * K_dot + c_dot * (K @ K) + c * (K_dot @ K + K @ K_dot)
