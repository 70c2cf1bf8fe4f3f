"""Analytical Jacobians against finite differences of each representation (computed by Pinocchio, not by
jacserve), representation singularities; point Jacobians against finite differences of the point's
position and against Pinocchio with a frame added at the point."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

import jacserve
from jacserve.cli import main
from jacserve.core.errors import InputError, SingularError

from helpers import assert_close

SERIAL = ("ur5", "panda", "spherical-wrist-6r", "cylindrical-rpp", "kinova")


def representation(R, orientation):
    """φ(R) by Pinocchio's own primitives: rpy, quaternion (w, x, y, z) with w >= 0, log3."""
    if orientation == "rpy":
        return pin.rpy.matrixToRpy(R)
    if orientation == "exponential":
        return pin.log3(R)
    quat = pin.Quaternion(R)
    q = np.array([quat.w, quat.x, quat.y, quat.z])
    return -q if q[0] < 0 else q


def far_from_singular(R, orientation) -> bool:
    """Samples where the central differences stay on one branch of the representation."""
    if orientation == "rpy":
        return abs(np.cos(pin.rpy.matrixToRpy(R)[1])) > 0.1
    if orientation == "exponential":
        return np.linalg.norm(pin.log3(R)) < np.pi - 0.1
    return abs(representation(R, "quaternion")[0]) > 0.1


@pytest.mark.parametrize("orientation", ("rpy", "quaternion", "exponential"))
@pytest.mark.parametrize("name", SERIAL)
def test_analytical_rows_are_the_rates_of_the_representation(robot, rng, name, orientation):
    r = robot(name)
    h, tested = 1e-6, 0
    for q in r.random_configurations(12, rng):
        if not far_from_singular(r.pose(q).R, orientation):
            continue
        JA = r.jacobian(q, form="analytical", orientation=orientation)
        fd = np.zeros((3 + (4 if orientation == "quaternion" else 3), r.n))
        for i in range(r.n):
            e = np.zeros(r.n)
            e[i] = h
            Tp, Tm = r.pose(q + e), r.pose(q - e)
            fd[:3, i] = (Tp.p - Tm.p) / (2 * h)
            fd[3:, i] = (representation(Tp.R, orientation) - representation(Tm.R, orientation)) / (2 * h)
        assert_close(JA.matrix, fd, 1e-6, f"{name} analytical {orientation} vs FD")
        assert_close(JA.matrix[:3], r.jacobian(q).matrix[:3], 1e-14, "linear rows are the conventional")
        tested += 1
    assert tested >= 3


def test_rows_are_labelled_per_representation(robot):
    r = robot("ur5")
    q = np.array([0.1, -1.0, 1.2, -0.3, 0.8, 0.2])
    expected = {
        "rpy": ("roll_dot", "pitch_dot", "yaw_dot"),
        "quaternion": ("qw_dot", "qx_dot", "qy_dot", "qz_dot"),
        "exponential": ("rx_dot", "ry_dot", "rz_dot"),
    }
    for orientation, labels in expected.items():
        JA = r.jacobian(q, form="analytical", orientation=orientation)
        assert JA.rows == ("vx", "vy", "vz", *labels) and JA.orientation == orientation
        assert JA.to_dict()["orientation"] == orientation and JA.form == "analytical"
    sub = r.jacobian(q, form="analytical", orientation="rpy", rows="yaw_dot,vx")
    assert sub.rows == ("yaw_dot", "vx")
    with pytest.raises(InputError, match="valid rows: vx, vy, vz, roll_dot"):
        r.jacobian(q, form="analytical", orientation="rpy", rows="wx")
    with pytest.raises(InputError, match="needs an orientation"):
        r.jacobian(q, form="analytical")
    with pytest.raises(InputError, match="analytical form only"):
        r.jacobian(q, orientation="rpy")


PITCH_ARM = """<robot name="pitch"><link name="base"/><link name="tip"/>
<joint name="j" type="revolute"><parent link="base"/><child link="tip"/><origin xyz="0 0 0.5"/>
<axis xyz="0 1 0"/><limit lower="-4" upper="4" effort="10" velocity="1"/></joint></robot>"""


def test_representation_singularities_are_one_line_errors_naming_the_alternative():
    """R = Ry(θ): rpy is singular at θ = π/2 (pitch), the rotation vector at θ = π; the arm is not."""
    r = jacserve.load_urdf(PITCH_ARM, name="pitch")
    for theta in (np.pi / 2, np.pi / 2 + 5e-7, -np.pi / 2):
        with pytest.raises(SingularError, match=r"rpy.*gimbal lock.*not of the arm.*quaternion") as exc:
            r.jacobian([theta], form="analytical", orientation="rpy")
        assert "\n" not in str(exc.value)
    for theta in (np.pi, np.pi - 5e-7):
        with pytest.raises(SingularError, match=r"exponential.*π.*not of the arm.*quaternion"):
            r.jacobian([theta], form="analytical", orientation="exponential")
    # The arm is not singular there, and the quaternion is fine at both.
    for theta in (np.pi / 2, np.pi):
        assert r.singularity([theta], rows="wy").rank == 1
        JA = r.jacobian([theta], form="analytical", orientation="quaternion").matrix
        assert_close(JA[3:, 0], 0.5 * np.array([-np.sin(theta / 2), 0, np.cos(theta / 2), 0]), 1e-12, "q̇")
    # Just outside the documented tolerance (1e-6 rad), the rates are finite and right: pitch_dot = 1.
    near = r.jacobian([np.pi / 2 - 1e-4], form="analytical", orientation="rpy").matrix
    assert_close(near[4, 0], 1.0, 1e-12, "pitch_dot near gimbal lock")


def test_cli_singular_representation_is_one_line(capsys, tmp_path):
    path = tmp_path / "pitch.urdf"
    path.write_text(PITCH_ARM)
    argv = ["jacobian", str(path), "--q", "pi/2", "--form", "analytical"]
    assert main([*argv, "--orientation", "rpy"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "gimbal lock" in err and "--orientation quaternion" in err
    assert main([*argv, "--orientation", "quaternion", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["rows"][3:] == ["qw_dot", "qx_dot", "qy_dot", "qz_dot"]
    assert main(["jacobian", "ur5", "--form", "analytical"]) == 1
    assert "--orientation" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------- point Jacobians
def pinocchio_with_point(r, frame, point):
    """A copy of the Pinocchio model with a frame at ``point`` on ``frame`` (same axes)."""
    m = r.model.copy()
    parent = m.frames[r.frame_id(frame)]
    placement = parent.placement * pin.SE3(np.eye(3), np.asarray(point, dtype=float))
    fid = m.addFrame(pin.Frame("P", parent.parentJoint, r.frame_id(frame), placement, pin.FrameType.OP_FRAME))
    return m, fid


@pytest.mark.parametrize("name", ("ur5", "panda", "cylindrical-rpp", "planar-2r"))
def test_point_jacobian_every_form_equals_pinocchio_with_an_added_frame(robot, rng, name):
    r = robot(name)
    frame = r.chain(r.default_frame)[-2]  # a link inside the chain, not only the tip
    point = np.array([0.12, -0.05, 0.3])
    m, fid = pinocchio_with_point(r, frame, point)
    kid = r.frame_id(r.default_frame)
    for q in r.random_configurations(3, rng):
        d = m.createData()
        qp = r.to_pinocchio(q)
        lwa = pin.computeFrameJacobian(m, d, qp, fid, pin.LOCAL_WORLD_ALIGNED)
        world = pin.computeFrameJacobian(m, d, qp, fid, pin.WORLD)
        local = pin.computeFrameJacobian(m, d, qp, fid, pin.LOCAL)
        assert_close(r.jacobian(q, frame, point=point).matrix, lwa, 1e-12, f"{name} conventional")
        assert_close(
            r.jacobian(q, frame, "screw", point=point).matrix, np.r_[world[3:], world[:3]], 1e-12, "screw"
        )
        assert_close(
            r.jacobian(q, frame, "body", point=point).matrix, np.r_[local[3:], local[:3]], 1e-12, "body"
        )
        pin.forwardKinematics(m, d, qp)
        R_k_0 = pin.updateFramePlacement(m, d, kid).rotation.T
        in_k = r.jacobian(q, frame, expressed_in=r.default_frame, point=point).matrix
        assert_close(in_k, np.r_[R_k_0 @ lwa[:3], R_k_0 @ lwa[3:]], 1e-12, "conventional in {k}")


@pytest.mark.parametrize("name", ("ur5", "panda", "cylindrical-rpp"))
def test_point_jacobian_linear_rows_are_finite_differences_of_its_position(robot, rng, name):
    r = robot(name)
    point, h = np.array([0.0, 0.2, -0.1]), 1e-6
    for q in r.random_configurations(3, rng):
        J = r.jacobian(q, point=point, rows="linear").matrix
        fd = np.zeros((3, r.n))
        for i in range(r.n):
            e = np.zeros(r.n)
            e[i] = h
            Tp, Tm = r.pose(q + e), r.pose(q - e)
            fd[:, i] = (Tp.p + Tp.R @ point - Tm.p - Tm.R @ point) / (2 * h)
        assert_close(J, fd, 1e-6, f"{name} point v rows vs FD")


def test_point_names_the_point_and_is_checked(robot, capsys):
    r = robot("ur5")
    q = np.zeros(6)
    J = r.jacobian(q, "wrist_3_link", point=[0, 0, 0.1])
    assert J.reference_point == "point (0, 0, 0.1) m of wrist_3_link, in wrist_3_link's frame"
    assert J.to_dict()["point"] == [0, 0, 0.1]
    # The screw form does not depend on the point it is read at: its reference point stays the base's.
    assert_close(
        r.jacobian(q, form="screw", point=[1, 2, 3]).matrix, r.jacobian(q, form="screw").matrix, 1e-14, ""
    )
    with pytest.raises(InputError, match="3 finite numbers"):
        r.jacobian(q, point=[0, 1])
    code = main(["jacobian", "ur5", "--point", "0,0"])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and "--point" in err
    assert main(["jacobian", "ur5", "--frame", "wrist_3_link", "--point", "0,0,0.1", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["reference_point"].startswith("point (0, 0, 0.1) m of wrist_3_link")
    assert main(["jacobian", "ur5", "--point", "0,0,0.1", "--crosscheck"]) == 1
    assert "--crosscheck" in capsys.readouterr().err
