"""The native reimplementation: independence, agreement with Pinocchio, batching, and the hard cases."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import jacserve
from jacserve.cli import main
from jacserve.crosscheck import check, finite_difference_jacobian, verify
from jacserve.native import NativeModel

from helpers import BUNDLED, ERD_ARMS, assert_close

TREES = ("baxter", "allegro_right_hand")


def test_native_imports_neither_pinocchio_nor_the_pinocchio_layer():
    code = (
        "import sys, jacserve.native as n, jacserve.native.chain, jacserve.native.kinematics, "
        "jacserve.native.propagation\n"
        "bad = [m for m in sys.modules if m.split('.')[0] == 'pinocchio' or m in "
        "('jacserve.robot', 'jacserve.state', 'jacserve.forms', 'jacserve.statics', 'jacserve.velocity',"
        " 'jacserve.crosscheck')]\n"
        "print(','.join(bad))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"native pulled in: {out.stdout}"


@pytest.mark.parametrize("name", BUNDLED + ERD_ARMS + TREES)
def test_regression_suite_against_pinocchio(robot, name):
    report = check(robot(name), samples=6, seed=7)
    failed = [q.to_dict() for q in report.quantities if not q.passed]
    assert report.passed, failed
    assert {q.name for q in report.quantities} >= {"fk", "jacobian_screw", "statics_rnea", "link_forces"}
    against_native = [q for q in report.quantities if q.name not in NOT_AGAINST_NATIVE]
    assert all(q.max_abs_error < 1e-9 for q in against_native)


#: The check's quantities compared with finite differences or linear programs, at their own tolerances.
NOT_AGAINST_NATIVE = ("jacobian_fd", "manipulability_gradient", "capacity_lp")


@pytest.mark.parametrize("name", ["ur5", "panda", "kinova", "cylindrical-rpp"])
def test_native_batched_equals_single(robot, rng, name):
    r = robot(name)
    nat = r.native
    Q = r.random_configurations(6, rng)
    for form in ("conventional", "screw", "body"):
        batch = nat.jacobian(Q, r.default_frame, form)
        assert batch.shape == (6, 6, r.n)
        for k in range(6):
            assert_close(batch[k], nat.jacobian(Q[k], r.default_frame, form), 1e-15, form)
    F = rng.normal(size=(6, 6))
    Qd = rng.normal(size=Q.shape)
    tau = nat.joint_torques(Q, F, r.default_frame)
    vel = nat.link_velocities(Q, Qd, r.default_frame)
    for k in range(6):
        assert_close(tau[k], nat.joint_torques(Q[k], F[k], r.default_frame), 1e-15)
        one = nat.link_velocities(Q[k], Qd[k], r.default_frame)
        for link, (v, w) in one.items():
            assert_close(vel[link][0][k], v, 1e-15)
            assert_close(vel[link][1][k], w, 1e-15)


def test_native_joint_order_matches_pinocchio_for_every_model(robot):
    for name in BUNDLED + ERD_ARMS + TREES:
        r = robot(name)
        assert r.native.joint_names == r.joint_names, name


def _chain(j1_axis="0 0 1", j1_type="revolute", extra=""):
    return (
        "<robot name='t'><link name='a'/><link name='b'/><link name='c'/><link name='d'/>"
        f"<joint name='j1' type='{j1_type}'><parent link='a'/><child link='b'/><axis xyz='{j1_axis}'/>"
        "<origin xyz='0.1 0 0.2' rpy='0.3 0 0'/><limit lower='-1' upper='1' effort='1' velocity='1'/></joint>"
        "<joint name='j2' type='revolute'><parent link='b'/><child link='c'/><axis xyz='0 1 0'/>"
        f"<origin xyz='0.4 0 0'/><limit lower='-2' upper='2' effort='1' velocity='1'/>{extra}</joint>"
        "<joint name='j3' type='continuous'><parent link='c'/><child link='d'/><axis xyz='1 0 0'/>"
        "<origin xyz='0 0.3 0' rpy='0 0.2 0.1'/></joint></robot>"
    )


def test_non_unit_prismatic_axis_agrees_on_both_paths():
    r = jacserve.load_urdf(_chain(j1_axis="0 0 5", j1_type="prismatic"))
    assert check(r, samples=5).passed


def test_mimic_with_offset_agrees_on_both_paths():
    r = jacserve.load_urdf(_chain(extra="<mimic joint='j1' multiplier='-0.7' offset='0.2'/>"))
    assert r.n == 2 and r.native.n == 2
    report = check(r, samples=5)
    assert report.passed, [q.to_dict() for q in report.quantities if not q.passed]


def test_continuous_joint_takes_one_angle_on_both_paths():
    r = jacserve.load_urdf(_chain())
    assert r.model.nq == 4 and r.n == 3  # Pinocchio stores (cos, sin); public q has one angle
    assert check(r, samples=5).passed


@pytest.mark.parametrize(
    "mutate",
    [
        lambda t: t.replace("0.4 0 0", "0.4 nan 0"),  # NaN origin: yourdfpy alone would accept it
        lambda t: t[: len(t) // 2],  # truncated: yourdfpy's recovery would drop joints
        lambda t: t.replace("<axis xyz='0 1 0'/>", "<axis xyz='0 0 0'/>"),  # zero axis
        lambda t: t.replace("<parent link='c'/><child link='d'/>", "<parent link='c'/><child link='b'/>"),
        lambda t: "<!DOCTYPE r [<!ENTITY e 'x'>]>" + t,
    ],
)
def test_inputs_the_parsers_disagree_on_are_refused_before_either_sees_them(mutate):
    with pytest.raises(jacserve.URDFError):
        jacserve.load_urdf(mutate(_chain()))


def test_native_reads_only_the_canonical_text(robot):
    r = robot("ur5")
    nat = NativeModel(r.urdf.xml)
    assert nat.joint_names == r.joint_names  # no path, no package://, no mesh: text only


def test_finite_differences_are_a_third_source(robot, rng):
    r = robot("spherical-wrist-6r")
    for q in r.random_configurations(3, rng):
        fd = finite_difference_jacobian(r, q, "tool0")
        assert_close(fd, r.native.jacobian(q, "tool0"), 1e-6, "FD vs native")


def test_verify_attaches_a_residual(robot):
    r = robot("panda")
    q = r.neutral()
    for res in (
        r.jacobian(q, form="body", rows="wz,vx"),
        r.velocity(q, np.ones(7)),
        r.statics(q, np.arange(6.0), pairing="screw"),
        r.jacobian(q, expressed_in="panda_link3"),
    ):
        c = verify(r, res)
        assert c["passed"] and c["max_abs_error"] < 1e-12


def test_check_cli_json_and_exit_code(capsys):
    assert main(["check", "planar-2r", "--samples", "3", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["passed"] and data["samples"] == 3 and "jacobian_screw" in data["max_abs_error"]
    assert main(["jacobian", "ur5", "--crosscheck", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["crosscheck"]["passed"]


def test_check_all_lists_skipped_models(capsys):
    assert main(["check", "--all", "--samples", "1", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    checked = {m["model"] for m in data["models"]}
    assert set(BUNDLED + ERD_ARMS) <= checked
    assert any(s["name"] == "anymal" and "floating" in s["reason"] for s in data["skipped"])
