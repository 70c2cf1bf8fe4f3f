"""J̇ against Richardson-extrapolated central differences of each form's matrix, a closed form, Pinocchio
through its other reference frames, and the native column-derivative formulas."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import jacserve
from jacserve.cli import main
from jacserve.core.errors import ConfigurationError, InputError

from helpers import assert_close

MIMIC = """<robot name="mimic-chain">
  <link name="base"/><link name="a"/><link name="b"/><link name="c"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0.4 0 0" rpy="0.3 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j3" type="prismatic"><parent link="b"/><child link="c"/><origin xyz="0.3 0.1 0"/>
    <axis xyz="1 0 0"/><limit lower="-0.5" upper="0.5" effort="1" velocity="1"/></joint>
  <joint name="j4" type="revolute"><parent link="c"/><child link="tip"/><origin xyz="0.2 0 0.05"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/>
    <mimic joint="j2" multiplier="-0.7" offset="0.2"/></joint>
</robot>"""

MODELS = ("ur5", "panda", "cylindrical-rpp", "spherical-wrist-6r", "double_pendulum_continuous", "mimic")


def load(robot, name):
    return jacserve.load_urdf(MIMIC, name="mimic") if name == "mimic" else robot(name)


def richardson(f, h: float = 1e-3) -> np.ndarray:
    """d/dt f(t) at 0: central differences at h and h/2, extrapolated (error O(h^4))."""

    def central(step):
        return (f(step) - f(-step)) / (2 * step)

    return (4 * central(h / 2) - central(h)) / 3


def other_frame(r):
    """A moving frame other than the tip (the middle of the chain) to express J in."""
    chain = r.chain(r.default_frame)
    return chain[len(chain) // 2]


@pytest.mark.parametrize("name", MODELS)
def test_every_form_is_the_derivative_of_its_matrix(robot, rng, name):
    r = load(robot, name)
    k = other_frame(r)
    cases = [("conventional", None), ("screw", None), ("body", None), ("conventional", k)]
    cases.append(("conventional", r.default_frame))
    for q in r.random_configurations(3, rng):
        qd = rng.normal(size=r.n)
        for form, frame in cases:
            Jd = r.jacobian_dot(q, qd, form=form, expressed_in=frame)
            fd = richardson(
                lambda t, q=q, qd=qd, f=form, k=frame: r.jacobian(q + t * qd, form=f, expressed_in=k).matrix
            )
            assert_close(Jd.matrix, fd, 1e-8, f"{name} {form} in {frame}")
            assert Jd.rows == r.jacobian(q, form=form, expressed_in=frame).rows


def test_rows_select_and_label_like_the_jacobian(robot, rng):
    r = robot("ur5")
    q, qd = r.random_configurations(1, rng)[0], rng.normal(size=6)
    full = r.jacobian_dot(q, qd, form="screw").matrix
    sub = r.jacobian_dot(q, qd, form="screw", rows="vz,wx")
    assert sub.rows == ("vz", "wx")
    assert_close(sub.matrix, full[[5, 0]], 0, "screw rows vz (row 5), wx (row 0)")
    assert sub.to_dict()["qdot"] == list(qd) and sub.form == "screw"


def test_planar_2r_closed_form(robot):
    """By hand: J = [[-l1 s1 - l2 s12, -l2 s12], [l1 c1 + l2 c12, l2 c12]], differentiated in t."""
    r, l1, l2 = robot("planar-2r"), 0.5, 0.3
    for q, qd in (((0.3, 0.9), (0.5, -1.2)), ((-1.1, 2.0), (2.0, 0.7)), ((0.0, 0.0), (1.0, 1.0))):
        (t1, t2), (w1, w2) = q, qd
        c1, s1, c12, s12, w12 = np.cos(t1), np.sin(t1), np.cos(t1 + t2), np.sin(t1 + t2), w1 + w2
        expected = np.array(
            [
                [-l1 * c1 * w1 - l2 * c12 * w12, -l2 * c12 * w12],
                [-l1 * s1 * w1 - l2 * s12 * w12, -l2 * s12 * w12],
            ]
        )
        assert_close(r.jacobian_dot(q, qd, rows="vx,vy").matrix, expected, 1e-14, f"2R J̇ at {q}")
        # In the tip frame {3}: J_3 = [[l1 s2, 0], [l1 c2 + l2, l2]] only depends on θ2.
        tip = np.array([[l1 * np.cos(t2) * w2, 0.0], [-l1 * np.sin(t2) * w2, 0.0]])
        assert_close(r.jacobian_dot(q, qd, rows="vx,vy", expressed_in="tip").matrix, tip, 1e-14, "2R ^3J̇")


@pytest.mark.parametrize("name", MODELS)
def test_native_column_derivatives_agree_with_pinocchio(robot, rng, name):
    r = load(robot, name)
    Q = r.random_configurations(3, rng)
    Qd = rng.normal(size=Q.shape)
    for form, k in (
        ("conventional", None),
        ("screw", None),
        ("body", None),
        ("conventional", other_frame(r)),
    ):
        batch = r.native.jacobian_dot(Q, Qd, r.default_frame, form, k)
        for i in range(3):
            pin_path = r.jacobian_dot(Q[i], Qd[i], form=form, expressed_in=k).matrix
            assert_close(batch[i], pin_path, 1e-12, f"{name} {form} native vs Pinocchio")


@pytest.mark.parametrize("name", ("ur5", "panda", "mimic"))
def test_what_pinocchio_time_variation_returns_per_reference_frame(robot, rng, name):
    """WORLD's getFrameJacobianTimeVariation is d/dt of WORLD's getFrameJacobian on every model; LOCAL's
    and LOCAL_WORLD_ALIGNED's are too, except with mimic joints (Pinocchio 4.1: off by O(1) there,
    which is why jacserve derives every form from WORLD). The spatial
    getFrameAcceleration(LOCAL_WORLD_ALIGNED) at q̈ = 0 is not J̇_lwa q̇: it lacks ω x v."""
    r = load(robot, name)
    m, fid = r.model, r.frame_id(r.default_frame)
    q, qd = r.random_configurations(1, rng)[0], rng.normal(size=r.n)

    def J(qq, ref):
        return pin.computeFrameJacobian(m, m.createData(), r.to_pinocchio(qq), fid, ref)

    d = m.createData()
    pin.computeJointJacobiansTimeVariation(m, d, r.to_pinocchio(q), qd)
    pin.updateFramePlacements(m, d)
    refs = (pin.WORLD,) if name == "mimic" else (pin.WORLD, pin.LOCAL, pin.LOCAL_WORLD_ALIGNED)
    for ref in refs:
        dJ = pin.getFrameJacobianTimeVariation(m, d, fid, ref)
        assert_close(dJ, richardson(lambda t, ref=ref: J(q + t * qd, ref)), 1e-8, f"{name} {ref}")
    lwa = richardson(lambda t: J(q + t * qd, pin.LOCAL_WORLD_ALIGNED)) @ qd  # d/dt of J_lwa, times q̇
    pin.forwardKinematics(m, d, r.to_pinocchio(q), qd, np.zeros(r.n))
    spatial = pin.getFrameAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED).vector
    twist = pin.getFrameVelocity(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
    classical = spatial[:3] + np.cross(twist.angular, twist.linear)
    assert_close(classical, lwa[:3], 1e-8, "classical = spatial + ω x v")
    assert np.linalg.norm(spatial[:3] - lwa[:3]) > 1e-6  # the two really differ here


def test_point_jacobian_dot_is_the_derivative_of_the_point_jacobian(robot, rng):
    r = robot("panda")
    point = np.array([0.05, -0.02, 0.1])
    for q in r.random_configurations(2, rng):
        qd = rng.normal(size=r.n)
        for form in ("conventional", "screw", "body"):
            Jd = r.jacobian_dot(q, qd, form=form, point=point)
            fd = richardson(lambda t, q=q, qd=qd, f=form: r.jacobian(q + t * qd, form=f, point=point).matrix)
            assert_close(Jd.matrix, fd, 1e-8, f"point {form}")
        assert "point (0.05, -0.02, 0.1) m" in r.jacobian_dot(q, qd, point=point).reference_point


def test_bad_input_is_one_error(robot, capsys):
    r = robot("ur5")
    with pytest.raises(ConfigurationError, match="qdot has 2 values"):
        r.jacobian_dot(np.zeros(6), [1, 2])
    with pytest.raises(InputError, match="expressed in"):
        r.jacobian_dot(np.zeros(6), np.ones(6), form="body", expressed_in="world")
    code = main(["jacobian-dot", "ur5", "--qdot", "1,2"])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and "--qdot" in err


def test_cli_json_has_the_jacobian_fields_and_qdot(capsys):
    code = main(
        ["jacobian-dot", "planar-2r", "--q", "0.3,0.9", "--qdot", "0.5,-1.2", "--rows", "vx,vy", "--json"]
    )
    out = capsys.readouterr().out
    assert code == 0
    import json

    data = json.loads(out)
    for key in ("matrix", "rows", "joints", "form", "frame", "expressed_in", "reference_point", "q", "qdot"):
        assert key in data
    assert data["qdot"] == [0.5, -1.2] and data["rows"] == ["vx", "vy"]
    assert_close(data["matrix"][0][1], -0.3 * np.cos(1.2) * (0.5 - 1.2), 1e-14, "2R J̇[0,1]")


@pytest.mark.parametrize("orientation", ("rpy", "quaternion", "exponential"))
@pytest.mark.parametrize("name", ("ur5", "panda", "cylindrical-rpp"))
def test_analytical_jacobian_dot_is_the_derivative_of_the_analytical_jacobian(robot, rng, name, orientation):
    r = robot(name)
    point, tested = np.array([0.02, 0.0, 0.05]), 0
    for q in r.random_configurations(3, rng):
        qd = rng.normal(size=r.n)
        try:
            r.jacobian(q, form="analytical", orientation=orientation)
        except jacserve.SingularError:  # a random q at a representation singularity: nothing to compare
            continue
        tested += 1
        for at in (None, point):
            Jd = r.jacobian_dot(q, qd, form="analytical", orientation=orientation, point=at)

            def JA(t, q=q, qd=qd, at=at):
                return r.jacobian(q + t * qd, form="analytical", orientation=orientation, point=at).matrix

            assert_close(Jd.matrix, richardson(JA), 1e-7, f"{name} analytical {orientation} J̇")
            assert (
                Jd.orientation == orientation
                and Jd.rows == r.jacobian(q, form="analytical", orientation=orientation).rows
            )
    assert tested >= 2
    with pytest.raises(InputError, match="orientation"):
        r.jacobian_dot(q, qd, form="analytical")


@pytest.mark.parametrize("name", ("ur5", "mimic", "cylindrical-rpp"))
def test_check_covers_jacobian_dot_and_acceleration(robot, name):
    from jacserve.verify.crosscheck import check

    report = check(load(robot, name), samples=3, seed=2)
    by_name = {q.name: q for q in report.quantities}
    for quantity in ("conventional", "screw", "body", "local", "fd"):
        assert by_name[f"jacobian_dot_{quantity}"].passed, by_name[f"jacobian_dot_{quantity}"].to_dict()
    assert by_name["acceleration"].passed and report.passed
    assert by_name["jacobian_dot_conventional"].max_abs_error < 1e-12  # two independent derivations agree
