"""6×6 transforms against Pinocchio's SE3 action / dualAction and the identities they obey."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from jacserve import InputError, Pose, twist_transform, wrench_transform
from jacserve.spatial import as_pose, log3, matrix_to_rpy, rpy_to_matrix

from helpers import adjoint, assert_close


def random_pose(rng) -> pin.SE3:
    return pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))


def test_rpy_matches_pinocchio(rng):
    for _ in range(20):
        rpy = rng.uniform(-np.pi, np.pi, 3) * np.array([1, 0.5, 1])
        assert_close(rpy_to_matrix(rpy), pin.rpy.rpyToMatrix(*rpy), 1e-14)
        assert_close(rpy_to_matrix(matrix_to_rpy(rpy_to_matrix(rpy))), rpy_to_matrix(rpy), 1e-12)


def test_log3_matches_pinocchio(rng):
    for theta in (1e-9, 1e-3, 1.0, 3.0, np.pi - 1e-9):
        w = rng.normal(size=3)
        w *= theta / np.linalg.norm(w)
        R = pin.exp3(w)
        assert_close(log3(R), pin.log3(R), 1e-12)


def test_twist_transform_linear_first_is_se3_action(rng):
    for _ in range(10):
        M = random_pose(rng)
        X = twist_transform(M.homogeneous)
        assert_close(X, M.action, 1e-14)
        v = rng.normal(size=6)
        assert_close(X @ v, M.act(pin.Motion(v)).vector, 1e-13)


def test_twist_transform_angular_first_is_modern_robotics_adjoint(rng):
    M = random_pose(rng)
    assert_close(twist_transform(M.homogeneous, "angular-first"), adjoint(M.homogeneous), 1e-14)


def test_wrench_transform_is_dual_action(rng):
    for _ in range(10):
        M = random_pose(rng)
        F = wrench_transform(M.homogeneous)
        assert_close(F, M.dualAction, 1e-14)
        f = rng.normal(size=6)
        assert_close(F @ f, M.act(pin.Force(f)).vector, 1e-13)


@pytest.mark.parametrize("order", ["linear-first", "angular-first"])
def test_force_transform_is_inverse_transpose_and_preserves_power(rng, order):
    T = random_pose(rng).homogeneous
    Xv, Xf = twist_transform(T, order), wrench_transform(T, order)
    assert_close(Xf, np.linalg.inv(Xv).T, 1e-12, "T_f = T_v^-T")
    T_inv = np.linalg.inv(T)
    assert_close(Xf, twist_transform(T_inv, order).T, 1e-12, "T_f(a<-b) = T_v(b<-a)^T")
    twist_b, wrench_b = rng.normal(size=6), rng.normal(size=6)
    assert (Xv @ twist_b) @ (Xf @ wrench_b) == pytest.approx(twist_b @ wrench_b, rel=1e-12)


def test_pose_from_six_numbers_and_matrix_agree(rng):
    xyz, rpy = rng.normal(size=3), rng.uniform(-1, 1, 3)
    a = as_pose(np.r_[xyz, rpy])
    b = Pose.from_matrix(a.matrix())
    assert_close(a.matrix(), b.matrix(), 0.0)
    assert_close((a @ a.inverse()).matrix(), np.eye(4), 1e-14)


@pytest.mark.parametrize("bad", [np.eye(3), np.full((4, 4), np.nan), [1, 2, 3], np.diag([1, 1, -1, 1])])
def test_bad_poses_are_refused(bad):
    with pytest.raises(InputError):
        twist_transform(bad)


def test_a_rotation_typed_with_six_decimals_is_accepted_as_the_nearest_rotation():
    R = np.round(pin.rpy.rpyToMatrix(0.3, -0.7, 1.1), 6)
    T = np.eye(4)
    T[:3, :3] = R
    pose = Pose.from_matrix(T)
    assert_close(pose.R.T @ pose.R, np.eye(3), 1e-14)
    assert_close(pose.R, R, 2e-6)
