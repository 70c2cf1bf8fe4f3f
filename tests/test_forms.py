"""Screw and body forms against product-of-exponentials; linear rows against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import adjoint, assert_close, exp_se3, skew

SERIAL = ("ur5", "panda", "kinova", "spherical-wrist-6r", "cylindrical-rpp", "z1", "xarm7")


def poe_data(r):
    """Home screw axes S_i = [w_i; v_i] (angular first) and home pose M, read off FK at q = 0."""
    q0 = np.zeros(r.n)
    st = r.state(q0)
    S = []
    for j in r.joints:
        T = st.pose(j.child)  # the joint frame is the child link frame
        z = T.R @ np.asarray(j.axis)
        S.append(np.r_[np.zeros(3), z] if j.type == "prismatic" else np.r_[z, -np.cross(z, T.p)])
    return np.array(S), st.pose(r.default_frame).matrix()


def poe(S, M, q):
    """Modern Robotics FKinSpace and JacobianSpace."""
    T = np.eye(4)
    Js = np.zeros((6, len(q)))
    for i, (Si, qi) in enumerate(zip(S, q)):
        Js[:, i] = adjoint(T) @ Si
        T = T @ exp_se3(Si, qi)
    return T @ M, Js


@pytest.mark.parametrize("name", SERIAL)
def test_screw_and_body_forms_equal_product_of_exponentials(robot, rng, name):
    r = robot(name)
    S, M = poe_data(r)
    for q in r.random_configurations(4, rng):
        T, Js = poe(S, M, q)
        assert_close(r.pose(q).matrix(), T, 1e-10, f"{name} FK by PoE")
        assert_close(r.jacobian(q, form="screw").matrix, Js, 1e-10, f"{name} screw = space Jacobian")
        Jb = adjoint(np.linalg.inv(T)) @ Js
        assert_close(r.jacobian(q, form="body").matrix, Jb, 1e-10, f"{name} body")


@pytest.mark.parametrize("name", SERIAL)
def test_conventional_form_relations(robot, rng, name):
    r = robot(name)
    for q in r.random_configurations(3, rng):
        conv = r.jacobian(q).matrix
        screw = r.jacobian(q, form="screw").matrix
        T = r.pose(q)
        # J_screw = [[0, I], [I, [p_0_n]x]] J_conv  (CONVENTIONS.md), built here from independent pieces.
        Z, I = np.zeros((3, 3)), np.eye(3)
        assert_close(screw, np.block([[Z, I], [I, skew(T.p)]]) @ conv, 1e-12, "screw from conv")
        # ^nJ: both blocks rotated into the tip's axes.
        local = r.jacobian(q, expressed_in=r.default_frame).matrix
        assert_close(local, np.vstack((T.R.T @ conv[:3], T.R.T @ conv[3:])), 1e-12, "^nJ")
        body = r.jacobian(q, form="body").matrix
        assert_close(body, np.vstack((local[3:], local[:3])), 1e-12, "body = swapped ^nJ")


@pytest.mark.parametrize("name", SERIAL + ("planar-3r", "double_pendulum_continuous"))
def test_conventional_form_against_finite_differences(robot, rng, name):
    """Central differences of FK: position for v rows, the log map of R for w rows (tol 1e-6)."""
    r = robot(name)
    h = 1e-6
    for q in r.random_configurations(3, rng):
        J = r.jacobian(q).matrix
        fd = np.zeros_like(J)
        for i in range(r.n):
            e = np.zeros(r.n)
            e[i] = h
            Tp, Tm = r.pose(q + e), r.pose(q - e)
            fd[:3, i] = (Tp.p - Tm.p) / (2 * h)
            dR = Tp.R @ Tm.R.T
            fd[3:, i] = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]]) / (4 * h)
        assert_close(J, fd, 1e-6, f"{name} J vs FD")


def test_expressed_in_intermediate_frame(robot):
    r = robot("ur5")
    q = np.array([0.1, -1.0, 1.2, -0.3, 0.8, 0.2])
    R_0_k = r.pose(q, "forearm_link").R
    J0 = r.jacobian(q).matrix
    Jk = r.jacobian(q, expressed_in="forearm_link")
    assert Jk.expressed_in == "forearm_link" and Jk.reference_point == "origin of tool0"
    assert_close(np.vstack((R_0_k @ Jk.matrix[:3], R_0_k @ Jk.matrix[3:])), J0, 1e-12)


def test_row_selection_keeps_labels_and_order(robot):
    r = robot("ur5")
    q = np.array([0.1, -1.0, 1.2, -0.3, 0.8, 0.2])
    full = r.jacobian(q, form="screw")
    sel = r.jacobian(q, form="screw", rows="vz,wx")
    assert sel.rows == ("vz", "wx")
    assert_close(sel.matrix, full.matrix[[5, 0]], 0.0)
    assert r.jacobian(q, rows="linear").rows == ("vx", "vy", "vz")


def test_batched_jacobians_equal_single_calls(robot, rng):
    r = robot("panda")
    Q = r.random_configurations(5, rng)
    for form in ("conventional", "screw", "body"):
        batch = r.jacobians(Q, form=form)
        for i in range(len(Q)):
            assert_close(batch[i], r.jacobian(Q[i], form=form).matrix, 1e-14, form)
    batch = r.jacobians(Q, expressed_in="panda_link4", rows="vx,wz")
    assert batch.shape == (5, 2, 7)
    assert_close(batch[2], r.jacobian(Q[2], expressed_in="panda_link4", rows="vx,wz").matrix, 1e-14)
