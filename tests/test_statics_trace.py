"""Statics beyond JᵀF: the inward trace, wrenches at other frames and points, inverse statics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from helpers import assert_close


@pytest.mark.parametrize("name", ["ur5", "panda", "cylindrical-rpp"])
def test_inward_trace_follows_craig_and_sums_to_tau(robot, rng, name):
    """Each link's f, n from the inward iteration written here (seed 001), and its joint share."""
    r = robot(name)
    q = r.random_configurations(1, rng)[0]
    F = rng.normal(size=6) * [5, 5, 5, 1, 1, 1]
    res = r.statics(q, F)
    frame = r.default_frame
    T_0_n = r.pose(q, frame)
    f, n = T_0_n.R.T @ F[:3], T_0_n.R.T @ F[3:]  # the tip wrench in {n}
    by_joint = {lf.joint: lf for lf in res.links}
    chain = r.chain(frame)
    link = r.link_of(frame)
    for j in reversed(r.urdf.joints):
        if j.child != link:
            continue
        # Craig: f_i = R f_{i+1}, n_i = R n_{i+1} + p x f_i, stepping from link j.child to j.parent.
        if j.moving:
            lf = by_joint[j.name]
            assert_close(lf.f, f, 1e-10, f"f at {j.child}")
            assert_close(lf.n, n, 1e-10, f"n at {j.child}")
            share = f @ np.asarray(j.axis) if j.type == "prismatic" else n @ np.asarray(j.axis)
            assert lf.tau == pytest.approx(share, abs=1e-10)
        T = np.eye(4)
        T[:3, :3] = pin.rpy.rpyToMatrix(*j.rpy)
        T[:3, 3] = j.xyz
        if j.moving:
            k = r.joint_names.index(j.name)
            if j.type == "prismatic":
                T[:3, 3] += T[:3, :3] @ (np.asarray(j.axis) * q[k])
            else:
                T[:3, :3] = T[:3, :3] @ pin.exp3(np.asarray(j.axis) * q[k])
        f = T[:3, :3] @ f
        n = T[:3, :3] @ n + np.cross(T[:3, 3], f)
        link = j.parent
    assert link == chain[0]
    assert_close([lf.tau for lf in res.links], res.tau, 1e-10, "shares = tau")


@pytest.mark.parametrize("name", ["ur5", "panda", "cylindrical-rpp"])
def test_virtual_work(robot, rng, name):
    r = robot(name)
    for q in r.random_configurations(3, rng):
        F, qd = rng.normal(size=6), rng.normal(size=r.n)
        tau = r.statics(q, F).tau
        J = r.jacobian(q).matrix
        scale = max(1.0, np.abs(F).max() * np.abs(J).max() * np.abs(qd).max())
        assert abs(tau @ qd - F @ (J @ qd)) <= 1e-12 * scale


def test_wrench_at_another_frame_of_the_same_body(robot, rng):
    r = robot("ur5")
    q = r.random_configurations(1, rng)[0]
    Fk = rng.normal(size=6)  # [f; n] in ee_link's axes, about its origin (ee_link rides on wrist_3)
    res = r.statics(q, Fk, frame="tool0", wrench_frame="ee_link")
    # Independent: the same wrench through the Jacobian of ee_link expressed in ee_link (Craig's ^kJ).
    J_k = r.jacobian(q, frame="ee_link", expressed_in="ee_link").matrix
    assert_close(res.tau, J_k.T @ Fk, 1e-12)
    with pytest.raises(Exception, match="same body"):
        r.statics(q, Fk, frame="tool0", wrench_frame="forearm_link")


def test_force_at_a_point(robot, rng):
    r = robot("panda")
    q = r.random_configurations(1, rng)[0]
    f, point = rng.normal(size=3), np.array([0.0, 0.05, 0.1])
    res = r.statics(q, np.r_[f, 0, 0, 0], point=point)
    T = r.pose(q)
    p_point = T.p + T.R @ point
    # Independent: the translational Jacobian of the point p, J_v + [p_n - p]x J_w applied to f.
    J = r.jacobian(q).matrix
    Jp = J[:3] - np.cross(p_point - T.p, J[3:].T).T
    assert_close(res.tau, Jp.T @ f, 1e-12)


def test_inverse_statics_recovers_the_wrench_and_reports_what_cannot_be_balanced(robot, rng):
    ur5 = robot("ur5")
    q = ur5.random_configurations(1, rng)[0]
    F = rng.normal(size=6)
    inv = ur5.inverse_statics(q, ur5.statics(q, F).tau)
    assert_close(inv.wrench, F, 1e-9)
    assert inv.unbalanced_norm < 1e-10
    r3 = robot("planar-3r")
    q3 = np.array([0.2, 0.5, -0.3])
    tau = np.array([1.0, -0.5, 0.25])
    inv3 = r3.inverse_statics(q3, tau, rows="vx,vy")
    J = r3.jacobian(q3, rows="vx,vy").matrix
    F_ls = np.linalg.lstsq(J.T, tau, rcond=None)[0]
    assert inv3.wrench_labels == ("fx", "fy") and inv3.case == "redundant"
    assert_close(inv3.wrench, F_ls, 1e-12)
    assert_close(inv3.unbalanced_tau, tau - J.T @ F_ls, 1e-12)
    assert inv3.unbalanced_norm > 1e-3  # a redundant arm: some torques balance no tip force


def test_singular_inverse_statics_names_the_structural_wrench(robot):
    r = robot("planar-2r")
    inv = r.inverse_statics((0.3, 0.0), [1.0, 0.5], rows="vx,vy")
    assert inv.rank == 1 and inv.structural_wrenches.shape == (1, 2)
    radial = np.array([np.cos(0.3), np.sin(0.3)])
    assert abs(abs(inv.structural_wrenches[0] @ radial) - 1) < 1e-12  # a radial push needs no torque


def test_link_velocities_against_pinocchio_on_every_link(robot, rng):
    for name in ("ur5", "panda"):
        r = robot(name)
        q, qd = r.random_configurations(1, rng)[0], rng.normal(size=r.n)
        res = r.velocity(q, qd)
        data = r.model.createData()
        pin.forwardKinematics(r.model, data, r.to_pinocchio(q), qd)
        pin.updateFramePlacements(r.model, data)
        for lv in res.links:
            fid = r.model.getFrameId(lv.name)
            local = pin.getFrameVelocity(r.model, data, fid, pin.LOCAL)
            assert_close(np.r_[lv.v, lv.w], local.vector, 1e-12, lv.name)
            R = data.oMf[fid].rotation
            assert_close(np.r_[lv.v_base, lv.w_base], np.r_[R @ local.linear, R @ local.angular], 1e-12)
