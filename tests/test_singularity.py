"""Singularity analysis: the seeds' closed forms, boundary vs interior, the scan, ellipsoids."""

from __future__ import annotations

import numpy as np
import pytest

from jacserve.singularity import scan

from helpers import assert_close

L1, L2 = 0.5, 0.3


@pytest.mark.parametrize("t2", [0.9, -2.3, 1e-3])
def test_planar_2r_determinant_and_regularity(robot, t2):
    s = robot("planar-2r").singularity((0.4, t2), rows="vx,vy")
    assert s.det == pytest.approx(L1 * L2 * np.sin(t2), abs=1e-15)
    assert not s.singular and s.kind is None and s.rank == 2 and s.case == "iso-constrained"
    assert (s.form, s.rows, s.expressed_in, s.reference_point) == (
        "conventional",
        ("vx", "vy"),
        "base",
        "origin of tip",
    )
    assert s.manipulability == pytest.approx(abs(s.det), rel=1e-12)


@pytest.mark.parametrize("t1", [0.0, 0.3, 2.0])
def test_planar_2r_stretched_is_boundary_and_loses_the_radial_direction(robot, t1):
    s = robot("planar-2r").singularity((t1, 0.0), rows="vx,vy")
    assert s.singular and s.rank == 1 and s.kind == "boundary"
    u = s.lost_directions[0].vector
    assert u @ [np.cos(t1), np.sin(t1)] == pytest.approx(1.0, abs=1e-12)  # radial, outward: unreachable
    # The null motion moves nothing: J v = 0 (independent check with the Jacobian).
    J = robot("planar-2r").jacobian((t1, 0.0), rows="vx,vy").matrix
    assert_close(J @ s.null_motions[0].vector, [0, 0], 1e-12)
    assert s.second_order[0]["verdict"] == "semidefinite" and s.second_order[0]["eigenvalues"][0] < 0


def test_planar_2r_folded_is_boundary(robot):
    s = robot("planar-2r").singularity((0.3, np.pi), rows="vx,vy")
    assert s.singular and s.kind == "boundary"
    tip = robot("planar-2r").pose((0.3, np.pi)).p
    # Folded back: the tip cannot move further in, towards the base.
    assert s.lost_directions[0].vector @ tip[:2] == pytest.approx(-np.linalg.norm(tip), abs=1e-12)
    assert s.second_order[0]["eigenvalues"][0] < 0


WRIST = (0.3, 0.5, 0.8, 0.2, 0.0, -0.4)


def shoulder_q(t2=0.5):
    # Wrist centre on the joint-1 axis: 0.45 sin t2 + 0.4 sin(t2 + t3) = 0.
    return (0.3, t2, np.arcsin(-0.45 / 0.4 * np.sin(t2)) - t2, 0.2, 0.6, -0.4)


def test_spherical_wrist_singularities(robot):
    r = robot("spherical-wrist-6r")
    wrist = r.singularity(WRIST)
    assert wrist.singular and wrist.kind == "interior"
    assert ("joint4", "joint6") in wrist.collinear_axes
    null = wrist.null_motions[0].vector
    assert abs(abs(null[3]) - abs(null[5])) < 1e-9 and abs(null[3]) > 0.7  # θ4' = -θ6'
    elbow = r.singularity((0.3, 0.5, 0.0, 0.2, 0.6, -0.4))
    assert elbow.singular and elbow.kind == "boundary"
    shoulder = r.singularity(shoulder_q())
    st = r.state(np.array(shoulder_q()))
    assert np.hypot(*st.pose("link5").p[:2]) < 1e-12  # the wrist centre is on the joint-1 axis
    assert shoulder.singular and shoulder.kind == "interior"
    generic = r.singularity((0.3, 0.5, 0.8, 0.2, 0.6, -0.4))
    assert not generic.singular and generic.kind is None and generic.rank == 6


def test_translation_and_rotation_are_measured_apart(robot):
    s = robot("spherical-wrist-6r").singularity((0.3, 0.5, 0.8, 0.2, 0.6, -0.4))
    J = robot("spherical-wrist-6r").jacobian((0.3, 0.5, 0.8, 0.2, 0.6, -0.4)).matrix
    assert_close(s.translation.singular_values, np.linalg.svd(J[:3], compute_uv=False), 1e-12)
    assert_close(s.rotation.singular_values, np.linalg.svd(J[3:], compute_uv=False), 1e-12)
    assert s.translation.rows == ("vx", "vy", "vz") and s.rotation.rows == ("wx", "wy", "wz")


def test_cases_redundant_and_deficient(robot):
    panda = robot("panda")
    assert panda.singularity(panda.neutral()).case == "redundant"
    assert robot("planar-2r").singularity((0.3, 0.9), rows="vx,vy,wz").case == "deficient"
    assert robot("planar-3r").singularity((0.1, 0.2, 0.3), rows="vx,vy").case == "redundant"


def test_planar_3r_stretched_is_boundary(robot):
    s = robot("planar-3r").singularity((0.4, 0.0, 0.0), rows="vx,vy")
    assert s.singular and s.kind == "boundary" and len(s.null_motions) == 2


def test_ellipsoid_axes_are_the_singular_vectors(robot, rng):
    r = robot("ur5")
    q = r.random_configurations(1, rng)[0]
    J = r.jacobian(q).matrix
    U, sv, _ = np.linalg.svd(J)
    s = r.singularity(q)
    for k in range(6):
        assert abs(abs(s.velocity_ellipsoid.axes[k] @ U[:, k]) - 1) < 1e-10
    assert_close(s.velocity_ellipsoid.lengths, sv, 1e-12)
    assert_close(s.force_ellipsoid.lengths, 1 / sv, 1e-9)
    Jv = J[:3]
    assert_close(s.translation.velocity_ellipsoid.lengths, np.linalg.svd(Jv, compute_uv=False), 1e-12)
    assert_close(s.translation.force_ellipsoid.lengths, 1 / np.linalg.svd(Jv, compute_uv=False), 1e-9)


def test_grid_scan_finds_theta2_zero_and_pi_on_the_seed_arm(robot):
    r = robot("planar-2r")
    res = scan(r, np.zeros(2), "tip", rows="vx,vy", grid=("joint1", "joint2"), steps=61, max_points=20)
    assert res.points and all(p["kind"] == "boundary" for p in res.points)
    t2 = np.array([p["q"][1] for p in res.points])
    assert np.all(np.minimum(np.abs(t2), np.abs(np.abs(t2) - np.pi)) < 1e-9)
    assert np.any(np.abs(t2) < 1e-9) and np.any(np.abs(np.abs(t2) - np.pi) < 1e-9)
    # The manipulability map's minimum lies on a singular line of the seed arm.
    _, b = res.grid["min_manipulability_at"]
    assert min(abs(b), abs(abs(b) - np.pi)) < 1e-12


def test_ur5_scan_finds_and_classifies_its_three_singularities(robot):
    r = robot("ur5")
    res = scan(r, r.neutral(), "tool0", samples=3000, seed=1, max_points=20)
    kinds = {"wrist": set(), "elbow": set(), "shoulder": set()}
    d4 = 0.13585 - 0.1197 + 0.093  # UR5 lateral offsets of the URDF: the shoulder cylinder radius
    for p in res.points:
        q = p["q"]
        assert r.singularity(q).singular
        if abs(np.sin(q[4])) < 1e-6:
            kinds["wrist"].add(p["kind"])  # wrist_2 = 0 or pi: axes of wrist 1 and wrist 3 parallel
        elif abs(np.sin(q[2])) < 1e-6:
            kinds["elbow"].add(p["kind"])  # elbow stretched or folded
        else:
            rho = np.hypot(*r.state(q).pose("wrist_3_link").p[:2])
            assert abs(rho - d4) < 1e-6  # the wrist point on the inner cylinder around joint 1
            kinds["shoulder"].add(p["kind"])
    assert kinds["wrist"] == {"interior"}
    assert kinds["elbow"] == {"boundary"}
    # With its shoulder offset the UR5's shoulder singularity is the workspace's inner cylindrical
    # boundary: the wrist point cannot get closer to the joint-1 axis than d4.
    assert kinds["shoulder"] == {"boundary"}


def test_scan_cli_and_plot(tmp_path, capsys):
    from jacserve.cli import main

    out = tmp_path / "map.png"
    code = main(
        [
            "singularity",
            "planar-2r",
            "--q",
            "0.3,0.9",
            "--rows",
            "vx,vy",
            "--grid",
            "joint1,joint2",
            "--steps",
            "41",
            "--plot",
            str(out),
            "--json",
        ]
    )
    assert code == 0
    data = __import__("json").loads(capsys.readouterr().out)
    assert data["scan"]["points"] and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert data["singular"] is False and data["condition_number"] > 1


@pytest.mark.parametrize("q", [(0.0, -np.pi), (np.pi, 0.0), (3.1, 0.0), (0.3, 0.0), (0.3, np.pi)])
def test_a_boundary_direction_is_shown_with_its_sign(robot, q):
    d = robot("planar-2r").singularity(q).lost_directions[0]
    name, value = d.text.split(",")[0].split()
    k = d.labels.index(name)
    assert float(value) == pytest.approx(d.vector[k], abs=5e-3)  # the text is the vector, sign included
