"""The seeds' worked examples against their closed forms (seed 000 and seed 001)."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import assert_close

L1, L2 = 0.5, 0.3  # planar-2r link lengths, stated in models/README.md


def j0_closed_form(t1, t2):
    s1, c1, s12, c12 = np.sin(t1), np.cos(t1), np.sin(t1 + t2), np.cos(t1 + t2)
    return np.array([[-L1 * s1 - L2 * s12, -L2 * s12], [L1 * c1 + L2 * c12, L2 * c12]])


def j3_closed_form(t2):
    return np.array([[L1 * np.sin(t2), 0.0], [L1 * np.cos(t2) + L2, L2]])


@pytest.mark.parametrize("q", [(0.3, 0.9), (-1.2, 2.5), (2.0, -0.4), (0.0, 0.0), (1.0, np.pi)])
def test_planar_2r_jacobian_in_base_frame(robot, q):
    J = robot("planar-2r").jacobian(q, rows="vx,vy")
    assert J.rows == ("vx", "vy") and J.expressed_in == "base" and J.frame == "tip"
    assert_close(J.matrix, j0_closed_form(*q), 1e-12, "J_0")


@pytest.mark.parametrize("q", [(0.3, 0.9), (-1.2, 2.5), (2.0, -0.4)])
def test_planar_2r_jacobian_in_tip_frame(robot, q):
    J = robot("planar-2r").jacobian(q, rows="vx,vy", expressed_in="tip")
    assert J.expressed_in == "tip"
    assert_close(J.matrix, j3_closed_form(q[1]), 1e-12, "J_3")


def test_planar_2r_rotation_relates_the_two_frames(robot):
    # Seed 001: ^0J = R_0_3 ^3J, with R_0_3 a rotation by theta1 + theta2 about z.
    q = (0.7, -0.2)
    c, s = np.cos(sum(q)), np.sin(sum(q))
    R_0_3 = np.array([[c, -s], [s, c]])
    r = robot("planar-2r")
    assert_close(
        R_0_3 @ r.jacobian(q, rows="vx,vy", expressed_in="tip").matrix,
        r.jacobian(q, rows="vx,vy").matrix,
        1e-12,
    )


@pytest.mark.parametrize("t2", [0.9, -2.0, 1e-3, np.pi / 2])
def test_planar_2r_determinant(robot, t2):
    J = robot("planar-2r").jacobian((0.4, t2), rows="vx,vy").matrix
    assert np.linalg.det(J) == pytest.approx(L1 * L2 * np.sin(t2), abs=1e-14)


def test_planar_2r_angular_row_and_unselected_rows(robot):
    J = robot("planar-2r").jacobian((0.4, 0.1)).matrix
    assert_close(J[2], [0, 0], 1e-15, "vz")
    assert_close(J[3:], [[0, 0], [0, 0], [1, 1]], 1e-15, "w rows")


def test_planar_2r_tip_velocity_matches_seed_propagation(robot):
    # Seed 001: ^0v_3 = [-l1 s1 θ1' - l2 s12 (θ1' + θ2'), l1 c1 θ1' + l2 c12 (θ1' + θ2'), 0].
    q, qd = np.array([0.6, 1.1]), np.array([0.4, -0.9])
    s1, c1, s12, c12 = np.sin(q[0]), np.cos(q[0]), np.sin(q.sum()), np.cos(q.sum())
    expected = [-L1 * s1 * qd[0] - L2 * s12 * qd.sum(), L1 * c1 * qd[0] + L2 * c12 * qd.sum(), 0.0]
    res = robot("planar-2r").velocity(q, qd)
    assert_close(res.twist[:3], expected, 1e-12, "v")
    assert_close(res.twist[3:], [0, 0, qd.sum()], 1e-12, "w")
    tip = [lv for lv in res.links if lv.name == "tip"][0]
    # In frame {3}: ^3v_3 = [l1 s2 θ1', l1 c2 θ1' + l2 (θ1' + θ2'), 0] (seed 001).
    assert_close(tip.v, [L1 * np.sin(q[1]) * qd[0], L1 * np.cos(q[1]) * qd[0] + L2 * qd.sum(), 0], 1e-12)


# Cylindrical arm: theta1 about z, lift d2 along z (shoulder at 0.3 + d2), reach d3 along x.
@pytest.mark.parametrize("q", [(0.3, 0.1, 0.4), (-2.0, 0.45, 0.15), (1.2, 0.0, 0.6)])
def test_prismatic_arm_closed_form(robot, q):
    t1, d2, d3 = q
    s1, c1 = np.sin(t1), np.cos(t1)
    r = robot("cylindrical-rpp")
    expected = np.array(
        [
            [-d3 * s1, 0, c1],
            [d3 * c1, 0, s1],
            [0, 1, 0],
            [0, 0, 0],
            [0, 0, 0],
            [1, 0, 0],
        ]
    )
    assert_close(r.jacobian(q).matrix, expected, 1e-12, "conventional")
    assert_close(r.pose(q).p, [d3 * c1, d3 * s1, 0.3 + d2], 1e-12, "tip position")
    screw = r.jacobian(q, form="screw").matrix
    # Prismatic screw columns are [0; axis]; the revolute base axis passes through the origin: [z; 0].
    assert_close(screw[:, 1], [0, 0, 0, 0, 0, 1], 1e-12, "lift screw")
    assert_close(screw[:, 2], [0, 0, 0, c1, s1, 0], 1e-12, "reach screw")
    assert_close(screw[:, 0], [0, 0, 1, 0, 0, 0], 1e-12, "swing screw")


def test_prismatic_statics_are_forces(robot):
    # Pushing with force f along the reach axis needs joint force f on the reach joint,
    # and a vertical force f_z needs f_z on the lift joint; the base torque is (p x f)·z.
    t1, d2, d3 = 0.5, 0.2, 0.35
    r = robot("cylindrical-rpp")
    f = np.array([2.0, -1.0, 3.0])
    tau = r.statics((t1, d2, d3), np.r_[f, 0, 0, 0]).tau
    p = np.array([d3 * np.cos(t1), d3 * np.sin(t1), 0.3 + d2])
    assert_close(tau, [np.cross(p, f)[2], f[2], f @ [np.cos(t1), np.sin(t1), 0]], 1e-12)
