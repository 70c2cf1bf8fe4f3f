"""Precision of the rotation conversions where the textbook formulas lose digits.

``matrix_to_rpy`` near pitch = ±π/2 (gimbal lock) and ``log3`` near θ = π (and near 0), against
Pinocchio's ``rpy.matrixToRpy`` / ``log3`` and against round trips through Pinocchio's
``rpy.rpyToMatrix`` / ``exp3``. Inputs are built with rounding in every entry (``(R0 @ Q) @ Q^T``
for a random rotation Q), as a composed pose such as a locked joint's origin has: a matrix built
entry by entry from sines and cosines has exact zeros and relative accuracy that real inputs lack.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from jacserve.spatial import log3, matrix_to_rpy, rpy_to_matrix

from helpers import assert_close

#: Distances from the singular value (pitch = ±π/2, θ = π) and from 0 that the tests visit [rad].
NEAR = (1e-3, 1e-5, 1e-7, 1e-9)
TOL = 1e-12


def _random_rotation(rng) -> np.ndarray:
    w = rng.normal(size=3)
    return pin.exp3(w / np.linalg.norm(w) * rng.uniform(0.1, 3.0))


def _with_rounding(R0: np.ndarray, rng) -> np.ndarray:
    """``R0`` recomputed as ``(R0 @ Q) @ Q^T``: the same rotation with rounding in every entry."""
    Q = _random_rotation(rng)
    return (R0 @ Q) @ Q.T


def _unit(rng) -> np.ndarray:
    a = rng.normal(size=3)
    return a / np.linalg.norm(a)


def _wrap(angle: float) -> float:
    """An angle [rad] wrapped into (-π, π]."""
    return float(np.angle(np.exp(1j * angle)))


def _check_rpy(R: np.ndarray) -> np.ndarray:
    rpy = matrix_to_rpy(R)
    assert rpy.shape == (3,)
    roll, pitch, yaw = rpy
    assert -np.pi / 2 <= pitch <= np.pi / 2, pitch
    assert -np.pi <= roll <= np.pi and -np.pi <= yaw <= np.pi, rpy
    assert_close(pin.rpy.rpyToMatrix(*rpy), R, TOL, "rpy round trip")
    return rpy


# ---------------------------------------------------------------------------------------- matrix_to_rpy
def test_matrix_to_rpy_equals_pinocchio_on_random_rotations(rng):
    for _ in range(200):
        R = _random_rotation(rng)
        expected = pin.rpy.matrixToRpy(R)
        assert abs(abs(expected[1]) - np.pi / 2) > 1e-3  # away from gimbal lock: the angles are unique
        assert_close(_check_rpy(R), expected, TOL, "rpy")


def test_matrix_to_rpy_near_identity_equals_pinocchio(rng):
    for eps in (0.0, *NEAR, 1e-12):
        R = _with_rounding(pin.rpy.rpyToMatrix(*(eps * _unit(rng))), rng)
        assert_close(_check_rpy(R), pin.rpy.matrixToRpy(R), TOL, f"rpy at {eps:g} rad")


@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["pitch+pi/2", "pitch-pi/2"])
@pytest.mark.parametrize("distance", NEAR)
def test_matrix_to_rpy_round_trips_near_gimbal_lock(rng, sign, distance):
    for _ in range(50):
        roll, yaw = rng.uniform(-np.pi, np.pi, 2)
        pitch = sign * (np.pi / 2 - distance)
        R = _with_rounding(pin.rpy.rpyToMatrix(roll, pitch, yaw), rng)
        rpy = _check_rpy(R)
        ref = pin.rpy.matrixToRpy(R)
        # Roll and yaw are individually ill-conditioned here (error ~ 1e-16 / distance), but pitch
        # and yaw - sign * roll (the rotation about the vertical axis) are not.
        assert_close(rpy[1], ref[1], TOL, "pitch")
        assert abs(_wrap((rpy[2] - sign * rpy[0]) - (ref[2] - sign * ref[0]))) <= TOL


@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["pitch+pi/2", "pitch-pi/2"])
def test_matrix_to_rpy_at_exact_gimbal_lock_puts_the_rotation_in_roll(rng, sign):
    for phi in rng.uniform(-np.pi, np.pi, 20):
        c, s = np.cos(phi), np.sin(phi)
        # Rz(yaw) Ry(±π/2) Rx(roll) with exact zeros: it depends only on phi = yaw ∓ roll.
        R = np.array([[0.0, -s, sign * c], [0.0, c, sign * s], [-sign, 0.0, 0.0]])
        rpy = _check_rpy(R)
        assert rpy[1] == sign * np.pi / 2 and rpy[2] == 0.0  # documented: yaw = 0, all of it in roll
        assert abs(_wrap(-sign * rpy[0] - phi)) <= TOL
        ref = pin.rpy.matrixToRpy(R)
        assert abs(_wrap((rpy[2] - sign * rpy[0]) - (ref[2] - sign * ref[0]))) <= TOL
    for sign_rounded in (1.0, -1.0):  # rpyToMatrix(., ±π/2, .) has cos(π/2) = 6e-17, not 0
        _check_rpy(_with_rounding(pin.rpy.rpyToMatrix(0.4, sign_rounded * np.pi / 2, -1.1), rng))


# ------------------------------------------------------------------------------------------------ log3
def test_log3_equals_pinocchio_on_random_rotations(rng):
    for _ in range(200):
        R = _random_rotation(rng)
        w = log3(R)
        assert_close(w, pin.log3(R), TOL, "log3")
        assert_close(pin.exp3(w), R, TOL, "exp(log3(R))")


@pytest.mark.parametrize("distance", NEAR)
def test_log3_near_pi_equals_pinocchio(rng, distance):
    for _ in range(50):
        R = _with_rounding(pin.exp3((np.pi - distance) * _unit(rng)), rng)
        w = log3(R)
        assert_close(w, pin.log3(R), TOL, "log3")  # θ < π by ≫ 1e-16: the log is unique
        assert_close(np.linalg.norm(w), np.pi - distance, TOL, "angle")
        assert_close(pin.exp3(w), R, TOL, "exp(log3(R))")


def test_log3_at_exactly_pi(rng):
    axes = [np.eye(3)[k] for k in range(3)] + [_unit(rng) for _ in range(30)]
    for a in axes:
        for R in (2.0 * np.outer(a, a) - np.eye(3), _with_rounding(pin.exp3(np.pi * a), rng)):
            w = log3(R)
            assert_close(np.linalg.norm(w), np.pi, TOL, "angle")
            assert_close(pin.exp3(w), R, TOL, "exp(log3(R))")
            assert min(np.max(np.abs(w - np.pi * a)), np.max(np.abs(w + np.pi * a))) <= TOL * np.pi


@pytest.mark.parametrize("theta", [0.0, 1e-15, 1e-12, *NEAR])
def test_log3_near_zero_equals_pinocchio(rng, theta):
    for _ in range(20):
        R = _with_rounding(pin.exp3(theta * _unit(rng)), rng)
        w = log3(R)
        assert_close(w, pin.log3(R), TOL, "log3")
        assert_close(pin.exp3(w), R, TOL, "exp(log3(R))")
    assert np.array_equal(log3(np.eye(3)), np.zeros(3))


def test_rpy_to_matrix_is_pinocchios(rng):
    for _ in range(50):
        rpy = rng.uniform(-np.pi, np.pi, 3)
        assert_close(rpy_to_matrix(rpy), pin.rpy.rpyToMatrix(*rpy), 1e-15, "rpy_to_matrix")
