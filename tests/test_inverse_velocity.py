"""Inverse velocity for every m-vs-n case, against closed forms and independent linear algebra."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from jacserve import InputError, SingularError

from helpers import assert_close

L1, L2 = 0.5, 0.3


def seed_inverse(t1, t2):
    """Seed 001: J^-1 = 1/(l1 l2 s2) [[l2 c12, l2 s12], [-l1 c1 - l2 c12, -l1 s1 - l2 s12]]."""
    s1, c1, s12, c12, s2 = np.sin(t1), np.cos(t1), np.sin(t1 + t2), np.cos(t1 + t2), np.sin(t2)
    return np.array([[L2 * c12, L2 * s12], [-L1 * c1 - L2 * c12, -L1 * s1 - L2 * s12]]) / (L1 * L2 * s2)


@pytest.mark.parametrize("q", [(0.3, 0.9), (-1.0, 2.2), (2.0, -0.7)])
def test_planar_2r_inverse_equals_closed_form(robot, q):
    xd = np.array([0.12, -0.05])
    res = robot("planar-2r").inverse_velocity(q, xd, rows="vx,vy")
    assert res.case == "iso-constrained" and res.method.startswith("exact")
    assert_close(res.qdot, seed_inverse(*q) @ xd, 1e-12)
    assert res.residual_norm < 1e-14


def test_planar_2r_joint_rates_blow_up_like_one_over_sin_theta2(robot):
    r = robot("planar-2r")
    xd = np.array([0.0, 0.1])  # along the radial direction at theta1 = pi/2: the lost one at theta2 = 0
    products = []
    for t2 in (1e-1, 1e-2, 1e-3, 1e-4):
        res = r.inverse_velocity((np.pi / 2, t2), xd, rows="vx,vy", method="exact")
        assert_close(res.qdot, seed_inverse(np.pi / 2, t2) @ xd, 1e-9)
        products.append(np.linalg.norm(res.qdot) * np.sin(t2))
    assert np.linalg.norm(products[-1]) > 0
    assert max(products) / min(products) < 1.02  # |q̇| sin θ2 stays constant: |q̇| ~ 1/sin θ2


def test_damped_solution_stays_bounded_and_reports_its_residual(robot):
    r = robot("planar-2r")
    L = 0.5 + 0.3  # the seed arm's characteristic length: l1 + l2 [m]
    assert r.characteristic_length("tip") == pytest.approx(L, abs=1e-15)
    xd = np.array([0.0, 0.1])
    norms = []
    for t2 in (1e-2, 1e-4, 1e-8, 0.0):
        res = r.inverse_velocity((np.pi / 2, t2), xd, rows="vx,vy")
        assert "damped" in res.method and res.damping > 0
        J = r.jacobian((np.pi / 2, t2), rows="vx,vy").matrix
        lam = res.damping
        # Damped least squares on the dimensionless J_s = J / L (linear rows over L), ẋ_s = ẋ / L.
        Js, xs = J / L, xd / L
        expected = Js.T @ np.linalg.solve(Js @ Js.T + lam**2 * np.eye(2), xs)
        assert_close(res.qdot, expected, 1e-9, "DLS formula")
        assert_close(res.residual, xd - J @ res.qdot, 1e-14, "residual")
        norms.append(np.linalg.norm(res.qdot))
    assert max(norms) <= np.linalg.norm(xd) / L / (2 * res.damping) + 1e-9  # |q̇| <= |ẋ_s| / 2λ
    with pytest.raises(SingularError, match="singular"):
        r.inverse_velocity((0.3, 0.0), xd, rows="vx,vy", method="exact")
    fixed = r.inverse_velocity((0.3, 0.0), xd, rows="vx,vy", damping=0.05)
    assert fixed.damping == 0.05 and "given" in fixed.method


def test_panda_minimum_norm_and_secondary_motion(robot, rng):
    r = robot("panda")
    q = r.random_configurations(1, rng)[0]
    xd = rng.normal(size=6)
    J = r.jacobian(q).matrix
    res = r.inverse_velocity(q, xd)
    assert res.case == "redundant" and "minimum-norm" in res.method and res.null_space.shape == (1, 7)
    assert_close(J @ res.qdot, xd, 1e-12, "J q̇ = ẋ")
    _, _, Vt = np.linalg.svd(J)
    n = Vt[-1]  # the null space, computed independently
    assert abs(res.qdot @ n) < 1e-12  # minimum norm: orthogonal to the null space
    assert_close(res.qdot, np.linalg.pinv(J) @ xd, 1e-10)
    q0 = rng.normal(size=7)
    sec = r.inverse_velocity(q, xd, secondary=q0)
    assert "secondary" in sec.method and sec.secondary is not None
    assert_close(J @ sec.qdot, xd, 1e-12, "task kept")
    assert_close(sec.qdot - res.qdot, (np.eye(7) - np.linalg.pinv(J) @ J) @ q0, 1e-10, "projected secondary")


def test_planar_3r_redundant_in_the_plane(robot):
    r = robot("planar-3r")
    q = np.array([0.2, 0.7, -0.4])
    xd = np.array([0.05, 0.1])
    res = r.inverse_velocity(q, xd, rows="vx,vy")
    J = r.jacobian(q, rows="vx,vy").matrix
    assert res.case == "redundant" and res.null_space.shape == (1, 3)
    assert_close(J @ res.null_space[0], [0, 0], 1e-12, "null motion moves nothing")
    assert_close(res.qdot, np.linalg.pinv(J) @ xd, 1e-12)


def test_planar_2r_with_three_rows_is_deficient(robot):
    r = robot("planar-2r")
    q = np.array([0.4, 1.1])
    xd = np.array([0.1, 0.2, 0.3])  # vx, vy, wz: three task rows for two joints
    res = r.inverse_velocity(q, xd, rows="vx,vy,wz")
    J = r.jacobian(q, rows="vx,vy,wz").matrix
    assert res.case == "deficient" and "least-squares" in res.method
    # Least squares in the dimensionless rows: vx, vy over the arm's length l1 + l2, wz as it is.
    w = np.array([1 / 0.8, 1 / 0.8, 1.0])
    assert_close(res.qdot, np.linalg.lstsq(w[:, None] * J, w * xd, rcond=None)[0], 1e-12)
    assert_close(res.residual, xd - J @ res.qdot, 1e-14)
    assert res.residual_norm > 1e-3
    assert_close(res.unreachable, res.residual, 1e-12)  # least squares: the residual is the unreachable part


def test_inverse_velocity_in_other_forms(robot, rng):
    r = robot("ur5")
    q = r.random_configurations(1, rng)[0]
    qd = rng.normal(size=6)
    for form in ("screw", "body"):
        twist = r.velocity(q, qd, form=form).twist
        assert_close(r.inverse_velocity(q, twist, form=form).qdot, qd, 1e-9, form)


def test_bad_twist_is_refused(robot):
    with pytest.raises(InputError, match="needs 2 finite values"):
        robot("planar-2r").inverse_velocity((0.3, 0.9), [1, 2, 3], rows="vx,vy")
    with pytest.raises(InputError, match="square"):
        robot("panda").inverse_velocity(robot("panda").neutral(), np.ones(6), method="exact")


def test_a_secondary_motion_outside_the_null_space_is_said_to_add_nothing(robot):
    r = robot("panda")
    q = r.neutral()  # joints 1 and 3 collinear: the null space is θ1' = -θ3'
    res = r.inverse_velocity(q, [0.1, 0, 0, 0, 0, 0.2], secondary=[1, 0, 1, 0, 0, 0, 0])
    assert any("adds nothing" in n for n in res.notes)


# ------------------------------------------------------------------ issue 23, part C
# An R-R-R-P-P-P chain with a large length scale (L = 60.5 m by construction, see the fixture): the
# scaled metric multiplies prismatic rates by 1/L, so a minimum in it is far from the plain one.
RRRPPP = Path(__file__).parent / "fixtures" / "rrrppp_large.urdf"
Q6 = np.array([0.3, -0.4, 0.7, 0.5, -1.0, 0.8])


@pytest.fixture(scope="module")
def rrrppp():
    import jacserve

    r = jacserve.load(RRRPPP)
    assert r.characteristic_length("tip") == pytest.approx(60.5, abs=1e-12)  # the fixture's sum
    return r


def _scaled_minimum(J, xd, rows, L):
    """The minimum of |S_c⁻¹ q̇| (what inverse velocity gave before): S_c pinv(S_r J S_c) S_r ẋ."""
    S_r = np.array([1 / L if r.startswith("v") else 1.0 for r in rows])
    S_c = np.array([1.0, 1.0, 1.0, L, L, L])
    return S_c * (np.linalg.pinv(S_r[:, None] * J * S_c) @ (S_r * xd))


@pytest.mark.parametrize("rows", ["vx,vy,vz", "vx,vy,vz,wz", "vx,wy", "wx,wy,wz"])
def test_minimum_norm_is_numpy_pinv_on_a_large_prismatic_chain(rrrppp, rng, rows):
    labels = rows.split(",")
    xd = rng.normal(size=len(labels))
    J = rrrppp.jacobian(Q6, rows=rows).matrix
    res = rrrppp.inverse_velocity(Q6, xd, rows=rows)
    assert res.case == "redundant" and res.method == "minimum-norm J^+ ẋ", res.method
    expected = np.linalg.pinv(J) @ xd
    assert_close(res.qdot, expected, 1e-10, f"q̇ = pinv(J) ẋ, rows {rows}")
    assert_close(J @ res.qdot, xd, 1e-10, "J q̇ = ẋ")
    if any(label.startswith("v") for label in labels):  # the scaled minimum is another answer here
        other = _scaled_minimum(J, xd, labels, 60.5)
        assert np.linalg.norm(other - expected) > 1e-3 * np.linalg.norm(expected)
        assert np.linalg.norm(res.qdot) < np.linalg.norm(other)  # and a larger plain norm
    same = rrrppp.inverse_velocity(Q6, xd, rows=rows, method="pinv")
    assert_close(same.qdot, res.qdot, 0, "auto is pinv here")


def test_secondary_motion_is_projected_beside_the_plain_minimum(rrrppp, rng):
    xd, q0 = rng.normal(size=3), rng.normal(size=6)
    J = rrrppp.jacobian(Q6, rows="vx,vy,vz").matrix
    res = rrrppp.inverse_velocity(Q6, xd, rows="vx,vy,vz", secondary=q0)
    P = np.eye(6) - np.linalg.pinv(J) @ J
    assert_close(res.qdot, np.linalg.pinv(J) @ xd + P @ q0, 1e-10, "J^+ ẋ + (I - J^+ J) q̇_0")
    assert res.method.startswith("minimum-norm J^+ ẋ + (I - J^+ J) q̇_0")


def test_least_squares_weighs_the_residual_in_the_scaled_rows_and_says_so(rrrppp, rng):
    """Frame link3: only joints 1-3 move it (L = 30 m up to there), six rows: deficient."""
    xd = rng.normal(size=6)
    J = rrrppp.jacobian(Q6, frame="link3").matrix
    res = rrrppp.inverse_velocity(Q6, xd, frame="link3", method="pinv")
    assert res.case == "deficient"
    assert res.method == (
        "least-squares (S_r J)^+ S_r ẋ (residual weighted by S_r: linear rows over L, angular rows 1)"
    )
    w = np.array([1 / 30.0] * 3 + [1.0] * 3)  # S_r: the fixture's L up to link3 is 10 + 20 m
    expected = np.linalg.lstsq(w[:, None] * J[:, :3], w * xd, rcond=None)[0]
    assert_close(res.qdot, np.r_[expected, 0, 0, 0], 1e-10, "weighted least squares")
    # Rows all angular: the weights are equal, the answer is the plain pinv(J) ẋ and named so.
    ang = rrrppp.inverse_velocity(Q6, xd[3:], frame="link2", rows="angular", method="pinv")
    J2 = rrrppp.jacobian(Q6, frame="link2", rows="angular").matrix
    assert ang.case == "deficient" and ang.rank == 2 and ang.method == "least-squares J^+ ẋ", ang.method
    assert_close(ang.qdot, np.linalg.pinv(J2) @ xd[3:], 1e-10, "plain least squares")


def test_at_a_singularity_pinv_is_the_least_plain_norm_of_the_least_squares_solutions(rrrppp, rng):
    """θ2 = π/2: joints 1 and 3 both turn about the base z axis (gimbal lock): rank 3 of rows wx,wy,wz,vx."""
    q = np.array([0.3, np.pi / 2, 0.7, 0.5, -1.0, 0.8])
    xd = rng.normal(size=4)
    rows = "wx,wy,wz,vx"
    J = rrrppp.jacobian(q, rows=rows).matrix
    res = rrrppp.inverse_velocity(q, xd, rows=rows, method="pinv")
    assert res.rank == 3 and res.method.startswith("minimum-norm least-squares (S_r J)^+ S_r ẋ"), res.method
    w = np.array([1.0, 1.0, 1.0, 1 / 60.5])
    assert_close(res.qdot, np.linalg.pinv(w[:, None] * J, rcond=1e-9) @ (w * xd), 1e-9, "(S_r J)^+ S_r ẋ")


def test_inverse_acceleration_minimum_norm_is_numpy_pinv(rrrppp, rng):
    import pinocchio as pin

    qd, a = rng.normal(size=6), rng.normal(size=3)
    res = rrrppp.inverse_acceleration(Q6, qd, a, rows="linear")
    assert res.case == "redundant" and res.method == "minimum-norm J^+ (a - J̇ q̇)", res.method
    # The bias J̇ q̇ from Pinocchio's recursive classical acceleration at q̈ = 0, not jacserve's J̇.
    m = rrrppp.model
    d = m.createData()
    pin.forwardKinematics(m, d, rrrppp.to_pinocchio(Q6), qd, np.zeros(6))
    pin.updateFramePlacements(m, d)
    bias = pin.getFrameClassicalAcceleration(m, d, rrrppp.frame_id("tip"), pin.LOCAL_WORLD_ALIGNED).linear
    J = rrrppp.jacobian(Q6, rows="linear").matrix
    assert_close(res.qddot, np.linalg.pinv(J) @ (a - bias), 1e-10, "q̈ = pinv(J) (a - J̇ q̇)")
