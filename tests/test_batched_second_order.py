"""Batched second order: ``robot.jacobians_dot(Q, Qdot, …)`` and ``robot.accelerations(Q, Qdot, Qddot, …)``.

Expected values come from elsewhere: Pinocchio called here one configuration at a time
(``computeJointJacobiansTimeVariation`` + ``getFrameJacobianTimeVariation`` in the reference frame
of each form, ``getFrameClassicalAcceleration``), the single-configuration ``robot.jacobian_dot`` /
``robot.acceleration``, and central finite differences of the batched Jacobians and poses along the
joint motion. Both backends run: the numba kernel and its NumPy twin (what ``JACSERVE_DISABLE_NUMBA=1``
runs), and the twin's module is also called directly.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import jacserve
from jacserve import fast
from jacserve.core.conventions import Form
from jacserve.core.errors import ConfigurationError, FrameError, InputError
from jacserve.kinematics import _dotnumpy, fast_dot

from helpers import assert_close

FIXTURES = Path(__file__).resolve().parent / "fixtures"

TOL = 1e-12
FD_TOL = 1e-7  # central differences with Richardson extrapolation (error O(h^4), h = 1e-3)
_ANGULAR_FIRST = [3, 4, 5, 0, 1, 2]  # our angular-first rows, as rows of Pinocchio's [v; w]
POINT = (0.07, -0.11, 0.05)

# A prismatic joint mimicked by nothing, a revolute j4 that mimics j2 with a multiplier and offset.
MIMIC = """<robot name="mimic-chain">
  <link name="base"/><link name="a"/><link name="b"/><link name="c"/><link name="tip"/><link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0.4 0 0" rpy="0.3 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j3" type="prismatic"><parent link="b"/><child link="c"/><origin xyz="0.3 0.1 0"/>
    <axis xyz="1 0 1"/><limit lower="-0.5" upper="0.5" effort="1" velocity="1"/></joint>
  <joint name="j4" type="revolute"><parent link="c"/><child link="tip"/><origin xyz="0.2 0 0.05"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/>
    <mimic joint="j2" multiplier="-0.7" offset="0.2"/></joint>
  <joint name="j5" type="prismatic"><parent link="tip"/><child link="tool"/>
    <origin xyz="0 0.1 0" rpy="0.2 0.1 0"/>
    <axis xyz="0 0 1"/><limit lower="0" upper="0.1" effort="1" velocity="1"/>
    <mimic joint="j3" multiplier="1.5" offset="0.01"/></joint>
</robot>"""

#: model -> (tip frame, a middle frame to express in and to take J̇ of)
MODELS = {
    "ur5": ("tool0", "wrist_1_link"),
    "panda": ("panda_hand", "panda_link4"),
    "cylindrical-rpp": (None, "carriage"),
    "mimic": ("tool", "b"),
}


def load(robot, name):
    return jacserve.load_urdf(MIMIC, name="mimic", frame="tool") if name == "mimic" else robot(name)


@pytest.fixture(params=["numba", "numpy"])
def backend(request, monkeypatch):
    """Run the test on the compiled kernel, then on its NumPy twin (numba unavailable)."""
    if request.param == "numpy":
        monkeypatch.setitem(fast._state, "kernels", None)
        monkeypatch.setitem(fast._state, "reason", "numba is not available (test)")
    elif fast.backend() != "numba":  # JACSERVE_DISABLE_NUMBA=1, or numba missing: the twin runs alone
        pytest.skip(f"the compiled kernel does not run here: {fast.status()['reason']}")
    yield request.param
    assert fast_dot.status()["backend"] == request.param


def _data(r, q, qd, qdd=None):
    """Pinocchio data after the time variation at (q, qd) (and forward kinematics with qdd)."""
    data = r.model.createData()
    q_pin = r.to_pinocchio(q)
    pin.computeJointJacobiansTimeVariation(r.model, data, q_pin, qd)
    pin.updateFramePlacements(r.model, data)
    if qdd is not None:
        pin.forwardKinematics(r.model, data, q_pin, qd, qdd)
        pin.updateFramePlacements(r.model, data)
    return data


def pin_jacobian_dot(r, q, qd, frame, form, expressed_in=None):
    """Pinocchio's J̇ of ``frame`` in our ``form`` (CONVENTIONS.md): LWA, WORLD or LOCAL, blocks swapped."""
    data = _data(r, q, qd)
    fid = r.frame_id(frame)
    if form == "screw":
        return pin.getFrameJacobianTimeVariation(r.model, data, fid, pin.WORLD)[_ANGULAR_FIRST]
    if form == "body":
        return pin.getFrameJacobianTimeVariation(r.model, data, fid, pin.LOCAL)[_ANGULAR_FIRST]
    Jd = pin.getFrameJacobianTimeVariation(r.model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    if expressed_in is None:
        return Jd
    # d/dt (R_k_0 J_0) = R_k_0 (J̇_0 - [ω_k]x J_0), ω_k from Pinocchio's own frame velocity.
    J = pin.getFrameJacobian(r.model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    k = r.frame_id(expressed_in)
    R_k_0 = data.oMf[k].rotation.T
    w = pin.getFrameVelocity(r.model, data, k, pin.LOCAL_WORLD_ALIGNED).angular
    W = pin.skew(w)
    return np.vstack((R_k_0 @ (Jd[:3] - W @ J[:3]), R_k_0 @ (Jd[3:] - W @ J[3:])))


def richardson(f, h: float = 1e-3) -> np.ndarray:
    """d/dt f(t) at 0: central differences at h and h/2, extrapolated (error O(h^4))."""

    def central(step):
        return (f(step) - f(-step)) / (2 * step)

    return (4 * central(h / 2) - central(h)) / 3


def _cases(r, name):
    tip, mid = MODELS[name]
    tip = tip or r.default_frame
    return (
        tip,
        mid,
        [
            {"form": "conventional"},
            {"form": "screw"},
            {"form": "body"},
            {"form": "conventional", "expressed_in": mid},
            {"form": "conventional", "expressed_in": tip},
        ],
    )


def _batch(r, rng, N):
    Q = r.random_configurations(N, rng)
    return Q, rng.normal(size=Q.shape), rng.normal(size=Q.shape)


# ------------------------------------------------------------------------------------------------ J̇
@pytest.mark.parametrize("name", ["ur5", "panda", "cylindrical-rpp"])
def test_jacobians_dot_equal_pinocchio_in_every_form(robot, rng, backend, name):
    r = load(robot, name)
    tip, mid, cases = _cases(r, name)
    Q, Qd, _ = _batch(r, rng, 40)
    for frame in (tip, mid):
        for kw in cases:
            got = r.jacobians_dot(Q, Qd, frame, **kw)
            ref = np.array([pin_jacobian_dot(r, Q[i], Qd[i], frame, **kw) for i in range(len(Q))])
            assert_close(got, ref, TOL, f"{name} {frame} {kw}")


@pytest.mark.parametrize("name", list(MODELS))
def test_jacobians_dot_equal_the_single_configuration_jacobian_dot(robot, rng, backend, name):
    """Every form, frames and a point, against ``robot.jacobian_dot`` (Pinocchio WORLD, differentiated)."""
    r = load(robot, name)
    tip, mid, cases = _cases(r, name)
    Q, Qd, _ = _batch(r, rng, 30)
    for frame in (tip, mid):
        for kw in cases + [{**c, "point": POINT} for c in cases]:
            got = r.jacobians_dot(Q, Qd, frame, **kw)
            ref = np.array([r.jacobian_dot(Q[i], Qd[i], frame, **kw).matrix for i in range(len(Q))])
            assert_close(got, ref, TOL, f"{name} {frame} {kw}")


@pytest.mark.parametrize("name", list(MODELS))
def test_jacobians_dot_are_central_differences_of_the_batched_jacobians(robot, rng, backend, name):
    r = load(robot, name)
    tip, mid, cases = _cases(r, name)
    Q, Qd, _ = _batch(r, rng, 20)
    for frame in (tip, mid):
        for kw in cases:
            fd = richardson(lambda t, f=frame, kw=kw: r.jacobians(Q + t * Qd, f, method="fast", **kw))
            assert_close(r.jacobians_dot(Q, Qd, frame, **kw), fd, FD_TOL, f"{name} {frame} {kw}")

        # A point P on the frame: J_P = J_n with v_P = v_n + ω x (R_0_n r), from the batched poses.
        def at_point(t, f=frame):
            Qt = Q + t * Qd
            J = r.jacobians(Qt, f, method="fast")
            R, _ = r.poses(Qt, f, method="fast")
            arm = R @ np.asarray(POINT)
            return np.concatenate((J[:, :3] - np.cross(arm[:, :, None], J[:, 3:], axis=1), J[:, 3:]), axis=1)

        got = r.jacobians_dot(Q, Qd, frame, point=POINT)
        assert_close(got, richardson(at_point), FD_TOL, f"{name} point")


def test_tree_branches_and_the_base_frame(rng, backend):
    """A mobile manipulator (a 5 km rail, a mimic finger): frames expressed in another branch's frame."""
    r = jacserve.load(str(FIXTURES / "mobile_gripper.urdf"))
    Q, Qd, Qdd = _batch(r, rng, 20)
    for frame, k in (
        ("right_finger", "camera_link"),
        ("camera_link", "left_finger"),
        ("base_footprint", "hand"),
    ):
        for form, kw in (("conventional", {"expressed_in": k}), ("body", {}), ("screw", {})):
            got = r.jacobians_dot(Q, Qd, frame, form=form, point=POINT, **kw)
            ref = [r.jacobian_dot(Q[i], Qd[i], frame, form=form, point=POINT, **kw).matrix for i in range(20)]
            assert_close(got, np.array(ref), TOL, f"{frame} {form} {kw}")
        got = r.accelerations(Q, Qd, Qdd, frame, expressed_in=k)
        ref = [r.acceleration(Q[i], Qd[i], Qdd[i], frame, expressed_in=k).acceleration for i in range(20)]
        assert_close(got, np.array(ref), TOL, f"{frame} accelerations in {k}")
    assert not r.jacobians_dot(Q, Qd, "base_footprint").any()  # no joint moves the base


def test_mimic_rates_follow_the_primary(rng, backend):
    """A mimic joint's rate is multiplier x its primary's: a zero primary rate leaves the column unmoved."""
    r = load(None, "mimic")
    Q, Qd, _ = _batch(r, rng, 10)
    Qd[:, [0, 1]] = 0.0  # only j3 (and its mimic j5) move: prismatic slides do not turn anything
    got = r.jacobians_dot(Q, Qd, "tool", form="screw")
    assert_close(got[:, :3], np.zeros_like(got[:, :3]), TOL, "no rotation: the angular rows stay")
    ref = np.array([r.jacobian_dot(Q[i], Qd[i], "tool", form="screw").matrix for i in range(10)])
    assert_close(got, ref, TOL, "screw")


def test_rows_out_and_odd_inputs(robot, rng, backend):
    r = robot("ur5")
    Q, Qd, _ = _batch(r, rng, 70)
    full = r.jacobians_dot(Q, Qd, form="body")
    sub = r.jacobians_dot(Q, Qd, form="body", rows="vz,wx")
    assert_close(sub, full[:, [5, 0]], 0, "rows vz (row 5), wx (row 0) of the body form")
    out = np.full((70, 2, 6), np.nan)
    assert r.jacobians_dot(Q, Qd, form="body", rows="vz,wx", out=out) is out
    assert_close(out, sub, 0, "out=")
    strided = np.empty((70, 6, 12))[:, :, ::2]  # not C-contiguous: written through a scratch block
    assert r.jacobians_dot(Q, Qd, form="body", out=strided) is strided
    assert_close(strided, full, 0, "strided out=")
    assert_close(r.jacobians_dot(np.asfortranarray(Q), Qd.tolist(), form="body"), full, 0, "other layouts")
    assert_close(r.jacobians_dot(Q[3], Qd[3], form="body"), full[3:4], 0, "one configuration")
    assert r.jacobians_dot(Q[:0], Qd[:0]).shape == (0, 6, 6)


def test_the_numpy_twin_called_directly_equals_the_kernel(robot, rng):
    r = robot("panda")
    Q, Qd, Qdd = _batch(r, rng, 5000)  # more than one block of the twin
    frame, mid = MODELS["panda"]
    chain, k_chain = fast.plan(r, frame), fast.plan(r, mid)
    idx = np.arange(6)
    variants = ((0, "conventional", None), (1, "screw", None), (2, "body", None), (3, "conventional", mid))
    for variant, form, k in variants:
        out = np.empty((5000, 6, 7))
        twin = _dotnumpy.jacobians_dot(Q, Qd, chain, k_chain, variant, idx, np.asarray(POINT), out)
        ref = r.jacobians_dot(Q, Qd, frame, form=form, expressed_in=k, point=POINT)
        assert_close(twin, ref, TOL, f"twin variant {variant}")
    out = np.empty((5000, 6))
    twin = _dotnumpy.accelerations(Q, Qd, Qdd, chain, k_chain, True, idx, None, out)
    assert_close(twin, r.accelerations(Q, Qd, Qdd, frame, expressed_in=mid), TOL, "twin accelerations")


@pytest.mark.parametrize("name", list(MODELS))
@pytest.mark.parametrize("orientation", ["rpy", "quaternion", "exponential"])
def test_analytical_jacobians_dot_equal_the_single_configuration_ones(robot, rng, backend, name, orientation):
    r = load(robot, name)
    tip, mid, _ = _cases(r, name)
    Q, Qd, _ = _batch(r, rng, 25)
    last = {"rpy": "yaw_dot", "quaternion": "qz_dot", "exponential": "rx_dot"}[orientation]
    for frame, kw in ((tip, {}), (mid, {"point": POINT}), (tip, {"rows": f"{last},vx"})):
        got = r.jacobians_dot(Q, Qd, frame, form="analytical", orientation=orientation, **kw)
        ref = np.array(
            [
                r.jacobian_dot(Q[i], Qd[i], frame, form="analytical", orientation=orientation, **kw).matrix
                for i in range(len(Q))
            ]
        )
        assert_close(got, ref, TOL, f"{name} {frame} {orientation} {kw}")
    # and the derivative of the batched analytical Jacobians' matrices along q̇ (none exists batched:
    # each from the single call, at shifted configurations)
    fd = richardson(
        lambda t: np.array(
            [
                r.jacobian(Q[i] + t * Qd[i], tip, form="analytical", orientation=orientation).matrix
                for i in range(5)
            ]
        )
    )
    got = r.jacobians_dot(Q[:5], Qd[:5], tip, form="analytical", orientation=orientation)
    assert_close(got, fd, FD_TOL, f"{name} analytical {orientation} vs differences")


PITCH_ARM = """<robot name="pitch"><link name="base"/><link name="a"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="tip"/><origin xyz="0.3 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint></robot>"""


def test_analytical_at_a_representation_singularity_names_the_configuration(robot, rng):
    """rpy: pitch = π/2 (a turn of π/2 about y); the rotation vector: a half turn (UR5 at q = 0)."""
    r = jacserve.load_urdf(PITCH_ARM, frame="tip")
    Q, Qd = np.array([[0.1, 0.2], [0.3, -0.4], [np.pi / 2, 0.0]]), np.ones((3, 2))
    with pytest.raises(jacserve.SingularError) as info:
        r.jacobians_dot(Q, Qd, form="analytical", orientation="rpy")
    assert "configuration 2" in _one_line_text(info.value) and "gimbal lock" in str(info.value)
    with pytest.raises(jacserve.SingularError):  # the single call agrees
        r.jacobian_dot(Q[2], Qd[2], form="analytical", orientation="rpy")
    r.jacobians_dot(Q[:2], Qd[:2], form="analytical", orientation="rpy")  # away from it: fine
    ur5 = robot("ur5")
    Q, Qd, _ = _batch(ur5, rng, 4)
    Q[1] = 0.0
    with pytest.raises(jacserve.SingularError) as info:
        ur5.jacobians_dot(Q, Qd, "tool0", form="analytical", orientation="exponential")
    assert "configuration 1" in _one_line_text(info.value) and "quaternion" in str(info.value)
    with pytest.raises(jacserve.SingularError):
        ur5.jacobian_dot(Q[1], Qd[1], "tool0", form="analytical", orientation="exponential")
    ur5.jacobians_dot(Q, Qd, "tool0", form="analytical", orientation="quaternion")  # none there


def _one_line_text(exc) -> str:
    text = str(exc)
    assert "\n" not in text and text, text
    return text


# ------------------------------------------------------------------------------------- accelerations
@pytest.mark.parametrize("name", list(MODELS))
def test_accelerations_equal_pinocchio_classical_acceleration(robot, rng, backend, name):
    r = load(robot, name)
    tip, mid, _ = _cases(r, name)
    Q, Qd, Qdd = _batch(r, rng, 30)
    for frame in (tip, mid):
        got = r.accelerations(Q, Qd, Qdd, frame)
        in_mid = r.accelerations(Q, Qd, Qdd, frame, expressed_in=mid)
        for i in range(len(Q)):
            data = _data(r, Q[i], Qd[i], Qdd[i])
            a = pin.getFrameClassicalAcceleration(r.model, data, r.frame_id(frame), pin.LOCAL_WORLD_ALIGNED)
            assert_close(got[i], a.vector, TOL, f"{name} {frame} {i}")
            R_k_0 = data.oMf[r.frame_id(mid)].rotation.T
            assert_close(in_mid[i], np.r_[R_k_0 @ a.linear, R_k_0 @ a.angular], TOL, f"{name} in {mid}")


@pytest.mark.parametrize("name", list(MODELS))
def test_accelerations_equal_the_single_configuration_acceleration(robot, rng, backend, name):
    r = load(robot, name)
    tip, mid, _ = _cases(r, name)
    Q, Qd, Qdd = _batch(r, rng, 20)
    every = {"point": POINT, "expressed_in": mid, "rows": "alphaz,ax"}
    for kw in ({}, {"expressed_in": mid}, {"point": POINT}, every):
        got = r.accelerations(Q, Qd, Qdd, tip, **kw)
        ref = np.array([r.acceleration(Q[i], Qd[i], Qdd[i], tip, **kw).acceleration for i in range(len(Q))])
        assert_close(got, ref, TOL, f"{name} {kw}")


@pytest.mark.parametrize("name", ["ur5", "mimic"])
def test_a_point_acceleration_is_the_second_difference_of_its_position(robot, rng, backend, name):
    """q(t) = q + t q̇ + t²/2 q̈: a = d²/dt² (p_0_n + R_0_n r), α = d/dt (J_ω(q(t)) q̇(t))."""
    r = load(robot, name)
    tip = MODELS[name][0]
    Q, Qd, Qdd = _batch(r, rng, 20)

    def path(t):
        return Q + t * Qd + 0.5 * t * t * Qdd

    def position(t):
        R, p = r.poses(path(t), tip, method="fast")
        return p + R @ np.asarray(POINT)

    h = 1e-3
    a = (position(h) - 2 * position(0.0) + position(-h)) / h**2

    def omega(t):
        return np.einsum("nij,nj->ni", r.jacobians(path(t), tip, method="fast")[:, 3:], Qd + t * Qdd)

    got = r.accelerations(Q, Qd, Qdd, tip, point=POINT)
    assert_close(got[:, :3], a, 1e-5, f"{name} a")
    assert_close(got[:, 3:], richardson(omega), FD_TOL, f"{name} alpha")


# ------------------------------------------------------------------------------------------ bad input
def _one_line(exc_info) -> str:
    text = str(exc_info.value)
    assert "\n" not in text and text, text
    return text


@pytest.mark.parametrize("backend_name", ["numba", "numpy"])
def test_bad_input_gets_one_line_errors(robot, rng, monkeypatch, backend_name):
    if backend_name == "numpy":
        monkeypatch.setitem(fast._state, "kernels", None)
        monkeypatch.setitem(fast._state, "reason", "numba is not available (test)")
    r = robot("ur5")
    Q, Qd, Qdd = _batch(r, rng, 300)
    cases = [
        (lambda: r.jacobians_dot(Q[:, :5], Qd), ConfigurationError, "Q must have shape (N, 6)"),
        (lambda: r.jacobians_dot(Q, Qd[:, :5]), ConfigurationError, "Qdot must have shape (N, 6)"),
        (lambda: r.jacobians_dot(Q, Qd[:299]), ConfigurationError, "Qdot has 299 rows and Q has 300"),
        (lambda: r.accelerations(Q, Qd, Qdd[:7]), ConfigurationError, "Qddot has 7 rows and Q has 300"),
        (lambda: r.accelerations(Q, Qd, "x"), ConfigurationError, "Qddot"),
        (lambda: r.jacobians_dot(Q, Qd, form="polar"), InputError, "unknown form 'polar'"),
        (lambda: r.jacobians_dot(Q, Qd, form="analytical"), InputError, "needs one"),
        (lambda: r.jacobians_dot(Q, Qd, orientation="rpy"), InputError, "goes with the analytical form"),
        (lambda: r.jacobians_dot(Q, Qd, form="analytical", orientation="euler"), InputError, "euler"),
        (
            lambda: r.jacobians_dot(Q, Qd, form="analytical", orientation="rpy", expressed_in="tool0"),
            InputError,
            "expressed_in applies to the conventional form",
        ),
        (lambda: r.jacobians_dot(Q, Qd, form="analytical", orientation="rpy", rows="wx"), InputError, "wx"),
        (lambda: r.jacobians_dot(Q, Qd, frame="nope"), FrameError, "unknown frame 'nope'"),
        (lambda: r.jacobians_dot(Q, Qd, form="screw", expressed_in="tool0"), InputError, "conventional"),
        (lambda: r.jacobians_dot(Q, Qd, rows="vx,zz"), InputError, "zz"),
        (lambda: r.jacobians_dot(Q, Qd, point=(1, 2)), InputError, "a point is 3"),
        (lambda: r.jacobians_dot(Q, Qd, out=np.empty((300, 6, 5))), InputError, "out"),
        (lambda: r.accelerations(Q, Qd, Qdd, rows="bx"), InputError, "bx"),
        (lambda: r.accelerations(Q, Qd, Qdd, expressed_in="nope"), FrameError, "nope"),
    ]
    for call, kind, words in cases:
        with pytest.raises(kind) as info:
            call()
        assert words in _one_line(info), (words, str(info.value))
    for what, arrays in (("Q", (Q, Qd, Qdd)), ("Qdot", (Q, Qd, Qdd)), ("Qddot", (Q, Qd, Qdd))):
        bad = [a.copy() for a in arrays]
        i = ("Q", "Qdot", "Qddot").index(what)
        bad[i][217, 4] = np.inf if i else np.nan  # the kernel path: float64 (N, n) arrays unchecked
        if what != "Qddot":
            with pytest.raises(ConfigurationError) as info:
                r.jacobians_dot(bad[0], bad[1])
            assert f"{what} contains non-finite values" in _one_line(info) and "row 217" in str(info.value)
        with pytest.raises(ConfigurationError) as info:
            r.accelerations(*bad)
        assert f"{what} contains non-finite values" in _one_line(info) and "row 217" in str(info.value)


def test_form_objects_and_names_agree(robot, rng):
    r = robot("ur5")
    Q, Qd, _ = _batch(r, rng, 5)
    assert_close(r.jacobians_dot(Q, Qd, form=Form.SCREW), r.jacobians_dot(Q, Qd, form="screw"), 0, "Form")
