"""Accelerations against Pinocchio's recursive classical acceleration, finite differences of the velocity
along a trajectory, second differences of a point's position; inverse acceleration by the m-vs-n case."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

import jacserve
from jacserve.cli import main
from jacserve.core.errors import ConfigurationError, InputError
from test_jacobian_dot import MIMIC, richardson

from helpers import assert_close

MODELS = ("ur5", "panda", "cylindrical-rpp", "planar-3r", "mimic")


def load(robot, name):
    return jacserve.load_urdf(MIMIC, name="mimic") if name == "mimic" else robot(name)


def pinocchio_classical(r, q, qd, qdd, frame):
    """Pinocchio's recursive accelerations (forwardKinematics with a), read as the classical acceleration."""
    m = r.model
    d = m.createData()
    pin.forwardKinematics(m, d, r.to_pinocchio(q), qd, qdd)
    pin.updateFramePlacements(m, d)
    return pin.getFrameClassicalAcceleration(m, d, r.frame_id(frame), pin.LOCAL_WORLD_ALIGNED).vector


@pytest.mark.parametrize("name", MODELS)
def test_acceleration_is_pinocchio_classical_acceleration(robot, rng, name):
    r = load(robot, name)
    for q in r.random_configurations(3, rng):
        qd, qdd = rng.normal(size=r.n), rng.normal(size=r.n)
        res = r.acceleration(q, qd, qdd)
        assert res.rows == ("ax", "ay", "az", "alphax", "alphay", "alphaz")
        assert_close(res.acceleration, pinocchio_classical(r, q, qd, qdd, r.default_frame), 1e-12, name)
        assert_close(res.bias, pinocchio_classical(r, q, qd, np.zeros(r.n), r.default_frame), 1e-12, "bias")


@pytest.mark.parametrize("name", MODELS)
def test_acceleration_is_the_derivative_of_the_velocity_along_a_trajectory(robot, rng, name):
    """q(t) = q + t q̇ + t²/2 q̈: d/dt of [v_n; ω](q(t), q̇(t)) at t = 0."""
    r = load(robot, name)
    for q in r.random_configurations(2, rng):
        qd, qdd = rng.normal(size=r.n), rng.normal(size=r.n)

        def twist(t, q=q, qd=qd, qdd=qdd):
            return r.jacobian(q + t * qd + 0.5 * t * t * qdd).matrix @ (qd + t * qdd)

        assert_close(r.acceleration(q, qd, qdd).acceleration, richardson(twist), 1e-8, name)


def test_expressed_in_another_frame_rotates_the_base_vectors(robot, rng):
    r = robot("ur5")
    k = "forearm_link"
    q, qd, qdd = r.random_configurations(1, rng)[0], rng.normal(size=6), rng.normal(size=6)
    base = r.acceleration(q, qd, qdd)
    there = r.acceleration(q, qd, qdd, expressed_in=k)
    R = r.pose(q, k).R.T  # R_k_0
    assert_close(
        there.acceleration, np.r_[R @ base.acceleration[:3], R @ base.acceleration[3:]], 1e-12, "{k}"
    )
    assert_close(there.bias, np.r_[R @ base.bias[:3], R @ base.bias[3:]], 1e-12, "bias in {k}")
    assert there.expressed_in == k


def test_point_acceleration_is_the_second_derivative_of_its_position(robot, rng):
    r = robot("panda")
    point = np.array([0.0, 0.1, 0.05])
    for q in r.random_configurations(2, rng):
        qd, qdd = rng.normal(size=r.n), rng.normal(size=r.n)

        def position(t, q=q, qd=qd, qdd=qdd):
            T = r.pose(q + t * qd + 0.5 * t * t * qdd)
            return T.p + T.R @ point

        h = 1e-3
        fd = (position(h) - 2 * position(0.0) + position(-h)) / h**2
        res = r.acceleration(q, qd, qdd, point=point)
        assert_close(res.acceleration[:3], fd, 1e-5, "point a vs second differences")
        assert "point (0, 0.1, 0.05) m" in res.reference_point


def test_rows_accept_acceleration_and_twist_labels(robot, rng):
    r = robot("ur5")
    q, qd, qdd = r.random_configurations(1, rng)[0], rng.normal(size=6), rng.normal(size=6)
    full = r.acceleration(q, qd, qdd).acceleration
    by_acc = r.acceleration(q, qd, qdd, rows="alphaz,ax")
    by_twist = r.acceleration(q, qd, qdd, rows="wz,vx")
    assert by_acc.rows == by_twist.rows == ("alphaz", "ax")
    assert_close(by_acc.acceleration, full[[5, 0]], 0, "rows")
    with pytest.raises(InputError, match="alphax"):
        r.acceleration(q, qd, qdd, rows="bx")


def _J(r, q, rows):
    return r.jacobian(q, rows=rows).matrix


def test_inverse_acceleration_iso_constrained_solves_exactly(robot, rng):
    r = robot("planar-2r")  # rows vx,vy by default: 2 x 2
    q, qd = np.array([0.3, 0.9]), np.array([0.5, -1.2])
    a = np.array([0.1, -0.2])
    res = r.inverse_acceleration(q, qd, a)
    assert res.case == "iso-constrained" and res.rows == ("ax", "ay")
    forward = r.acceleration(q, qd, res.qddot, rows="ax,ay").acceleration
    assert_close(forward, a, 1e-12, "J q̈ + J̇ q̇ = a")
    # By hand: q̈ = J⁻¹ (a - J̇ q̇) with the closed-form J of the 2R arm.
    assert_close(res.qddot, np.linalg.solve(_J(r, q, "vx,vy"), a - res.bias), 1e-12, "J⁻¹(a - bias)")


def test_inverse_acceleration_redundant_is_minimum_norm(robot, rng):
    r = robot("panda")
    q, qd = r.random_configurations(1, rng)[0], rng.normal(size=7)
    a = rng.normal(size=6)
    res = r.inverse_acceleration(q, qd, a)
    assert res.case == "redundant" and len(res.null_space) == 1
    assert_close(r.acceleration(q, qd, res.qddot).acceleration, a, 1e-10, "reaches a")
    assert abs(float(res.null_space[0] @ res.qddot)) < 1e-10  # no null-space component: minimum norm


def test_inverse_acceleration_deficient_is_least_squares(robot, rng):
    r = robot("planar-2r")
    q, qd = np.array([0.3, 0.9]), np.array([0.5, -1.2])
    a = np.array([0.1, -0.2, 0.3, 0.0, 0.0, 0.5])
    res = r.inverse_acceleration(q, qd, a, rows="all")
    assert res.case == "deficient"
    J = r.jacobian(q).matrix
    residual = a - (J @ res.qddot + res.bias)
    assert_close(res.residual, residual, 1e-12, "residual")
    # Least squares on the scaled rows (docs/conventions.md: linear rows over L = l1 + l2 = 0.8 m): the
    # weighted normal equations J^T W (a - J q̈ - bias) = 0 with W = diag(1/L² on v rows, 1 on ω rows).
    W = np.diag([1 / 0.8**2] * 3 + [1.0] * 3)
    assert np.abs(J.T @ W @ residual).max() < 1e-12
    assert res.residual_norm > 0.3


def test_inverse_acceleration_bad_input(robot):
    r = robot("ur5")
    with pytest.raises(InputError, match="needs 6 finite values"):
        r.inverse_acceleration(np.zeros(6), np.zeros(6), [1, 2])
    with pytest.raises(ConfigurationError, match="qddot"):
        r.acceleration(np.zeros(6), np.zeros(6), [1])


def test_cli_acceleration_and_inverse(capsys):
    q, qd = "0.1,-1.0,1.2,-0.3,0.8,0.2", "0.2,0.1,-0.3,0.4,0,0.1"
    assert main(["acceleration", "ur5", "--q", q, "--qdot", qd, "--qddot", "1,0,0,0,0,-1", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert {"acceleration", "rows", "bias"} <= set(data)
    assert data["rows"] == ["ax", "ay", "az", "alphax", "alphay", "alphaz"]
    argv = [
        "inverse-acceleration",
        "ur5",
        "--q",
        q,
        "--qdot",
        qd,
        "--acceleration",
        "-0.1,0,0,0,0,0",
        "--json",
    ]
    assert main(argv) == 0
    inv = json.loads(capsys.readouterr().out)
    assert {"qddot", "joints", "residual", "method", "case"} <= set(inv)
    assert inv["case"] == "iso-constrained" and max(abs(x) for x in inv["residual"]) < 1e-10
    assert main(["acceleration", "ur5", "--qdot", qd, "--qddot", "1,2"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--qddot" in err


def _point_second_difference(r, q, qd, qdd, point, h=1e-3):
    """d²/dt² of the point's position p_0_n + R_0_n r along q(t) = q + t q̇ + t²/2 q̈ (central differences)."""

    def position(t):
        T = r.pose(q + t * qd + 0.5 * t * t * qdd)
        return T.p + T.R @ point

    return (position(h) - 2 * position(0.0) + position(-h)) / h**2


def test_inverse_acceleration_of_a_point_reaches_it_by_second_differences(robot, rng):
    # UR5 with the three linear rows (deficient-free: 3 rows, 6 joints, redundant): the q̈ found for a
    # point's commanded acceleration must give that point, by finite differences of its position, that a.
    r = robot("ur5")
    point = np.array([0.05, -0.02, 0.12])
    for q in r.random_configurations(2, rng):
        qd, a = rng.normal(size=6), rng.normal(size=3)
        res = r.inverse_acceleration(q, qd, a, rows="linear", point=point)
        assert res.case == "redundant" and res.point is not None
        fd = _point_second_difference(r, q, qd, res.qddot, point)
        assert_close(fd, a, 1e-5, "the point's acceleration under the solved q̈")
        # Not the frame origin's: the origin's acceleration under the same q̈ differs.
        origin = r.acceleration(q, qd, res.qddot, rows="linear").acceleration
        assert np.abs(origin - a).max() > 1e-3
        assert "point (0.05, -0.02, 0.12) m" in res.reference_point


def test_cli_inverse_acceleration_point_and_its_errors(capsys):
    q, qd = "0.1,-1.0,1.2,-0.3,0.8,0.2", "0.2,0.1,-0.3,0.4,0,0.1"
    base = ["inverse-acceleration", "ur5", "--q", q, "--qdot", qd, "--acceleration", "0.1,0,0,0,0,0.2"]
    assert main([*base, "--point", "0,0,0.1", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["point"] == [0.0, 0.0, 0.1] and data["case"] == "iso-constrained"
    r = jacserve.load("ur5")
    qv, qdv = np.array([float(x) for x in q.split(",")]), np.array([float(x) for x in qd.split(",")])
    fd = _point_second_difference(r, qv, qdv, np.array(data["qddot"]), np.array([0.0, 0.0, 0.1]))
    assert_close(fd, [0.1, 0, 0], 1e-5, "CLI q̈ gives the point's commanded linear acceleration")
    for bad in ("1,2", "nan,0,0"):
        assert main([*base, "--point", bad]) == 1
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--point" in err
