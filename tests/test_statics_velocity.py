"""Statics against Pinocchio's RNEA with an external force; twists against getFrameVelocity."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from helpers import assert_close

MODELS = ("ur5", "panda", "cylindrical-rpp", "spherical-wrist-6r", "kinova", "planar-3r")


def rnea_reference(r, q, F, frame):
    """tau balancing F (exerted by the tip, [f; n] about the tip origin, base axes): RNEA, gravity off."""
    model = r.model.copy()
    model.gravity = pin.Motion.Zero()
    data = model.createData()
    qp = r.to_pinocchio(q)
    pin.framesForwardKinematics(model, data, qp)
    fid = model.getFrameId(frame)
    oMf = data.oMf[fid]
    # The environment exerts -F on the tip. Express it in the world frame about the world origin,
    # then in the parent joint frame via oMi^-1 (dual action).
    f_world = pin.SE3(np.eye(3), oMf.translation).act(pin.Force(-F[:3], -F[3:]))
    jid = model.frames[fid].parentJoint
    fext = [pin.Force.Zero() for _ in range(model.njoints)]
    fext[jid] = data.oMi[jid].actInv(f_world)
    return pin.rnea(model, data, qp, np.zeros(model.nv), np.zeros(model.nv), fext)


@pytest.mark.parametrize("name", MODELS)
def test_tau_equals_rnea_with_external_force(robot, rng, name):
    r = robot(name)
    for q in r.random_configurations(3, rng):
        F = rng.normal(size=6) * [10, 10, 10, 1, 1, 1]
        res = r.statics(q, F)
        assert_close(res.tau, rnea_reference(r, q, F, r.default_frame), 1e-10, f"{name} JᵀF vs RNEA")
        # The per-joint shares of the inward trace are the joint torques (no mimic joints here).
        assert_close([lf.tau for lf in res.links], res.tau, 1e-10, "trace shares")


@pytest.mark.parametrize("name", MODELS)
def test_screw_pairing_gives_the_same_tau(robot, rng, name):
    r = robot(name)
    q = r.random_configurations(1, rng)[0]
    f, n = rng.normal(size=3), rng.normal(size=3)
    p = r.pose(q).p
    m_o = n + np.cross(p, f)  # the same physical wrench, moment about the base origin
    conv = r.statics(q, np.r_[f, n])
    screw = r.statics(q, np.r_[m_o, f], pairing="screw")
    assert screw.wrench_labels == ("nx", "ny", "nz", "fx", "fy", "fz")
    assert_close(screw.tau, conv.tau, 1e-12)
    assert_close([lf.tau for lf in screw.links], conv.tau, 1e-10)


@pytest.mark.parametrize("name", MODELS)
def test_power_balance(robot, rng, name):
    r = robot(name)
    q, qd = r.random_configurations(1, rng)[0], rng.normal(size=r.n)
    F = rng.normal(size=6)
    tau = r.statics(q, F).tau
    twist = r.velocity(q, qd).twist
    assert tau @ qd == pytest.approx(F @ twist, abs=1e-12 * max(1, np.abs(F).max()))


@pytest.mark.parametrize("name", MODELS)
def test_twist_matches_get_frame_velocity(robot, rng, name):
    r = robot(name)
    q, qd = r.random_configurations(1, rng)[0], rng.normal(size=r.n)
    model = r.model
    data = model.createData()
    pin.forwardKinematics(model, data, r.to_pinocchio(q), qd)
    fid = model.getFrameId(r.default_frame)
    lwa = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).vector
    world = pin.getFrameVelocity(model, data, fid, pin.WORLD).vector
    local = pin.getFrameVelocity(model, data, fid, pin.LOCAL).vector
    assert_close(r.velocity(q, qd).twist, lwa, 1e-12, "conventional")
    assert_close(r.velocity(q, qd, form="screw").twist, np.r_[world[3:], world[:3]], 1e-12, "screw")
    assert_close(r.velocity(q, qd, form="body").twist, np.r_[local[3:], local[:3]], 1e-12, "body")


def test_link_velocities_follow_craig_propagation(robot, rng):
    """Each link's v, w in its own frame from the outward iteration written here (seed 001)."""
    r = robot("spherical-wrist-6r")
    q, qd = r.random_configurations(1, rng)[0], rng.normal(size=r.n)
    res = r.velocity(q, qd)
    by_name = {lv.name: lv for lv in res.links}
    w, v = np.zeros(3), np.zeros(3)
    for j in r.urdf.joints:
        T = np.eye(4)
        T[:3, :3] = pin.rpy.rpyToMatrix(*j.rpy)
        T[:3, 3] = j.xyz
        if j.moving:
            k = r.joint_names.index(j.name)
            T[:3, :3] = T[:3, :3] @ pin.exp3(np.asarray(j.axis) * q[k])
        R_i_ip1 = T[:3, :3]
        p = T[:3, 3]
        # w_{i+1} = R_{i+1}_i w_i + θ'_{i+1} z ; v_{i+1} = R_{i+1}_i (v_i + w_i x p_i_{i+1})
        v = R_i_ip1.T @ (v + np.cross(w, p))
        w = R_i_ip1.T @ w
        if j.moving:
            w = w + qd[r.joint_names.index(j.name)] * np.asarray(j.axis)
        assert_close(by_name[j.child].w, w, 1e-12, f"w {j.child}")
        assert_close(by_name[j.child].v, v, 1e-12, f"v {j.child}")
        R_0 = r.pose(q, j.child).R
        assert_close(by_name[j.child].v_base, R_0 @ v, 1e-12)


def test_gravity_torques_are_reported_apart(robot):
    r = robot("ur5")
    q = np.array([0.1, -1.0, 1.2, -0.3, 0.8, 0.2])
    F = np.zeros(6)
    res = r.statics(q, F, gravity=True)
    assert_close(res.tau, np.zeros(6), 0.0)
    zero = np.zeros(r.n)  # RNEA at rest is g(q): a second Pinocchio algorithm
    g = pin.rnea(r.model, r.model.createData(), r.to_pinocchio(q), zero, zero)
    assert_close(res.gravity_tau, g, 1e-12)
    assert np.abs(res.gravity_tau).max() > 1.0
    assert r.statics(q, F).gravity_tau is None
