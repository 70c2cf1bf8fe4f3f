"""Bad input on models the CLI was not tuned on: one line on stderr, led by the flag the user gave.

The library names the argument an error is about (``frame`` for every frame); the CLI maps it to
the flag that was given (``--expressed-in``, ``--wrench-frame``), and flags that do not apply to
the problem asked (``--point`` with ``--capacity``) are refused rather than ignored.
"""

from __future__ import annotations

import json

import pytest

from helpers import run_cli

run = run_cli


@pytest.mark.parametrize(
    "argv,flag",
    [
        (["jacobian", "kinova", "--expressed-in", "nope"], "--expressed-in"),
        (["statics", "ur10", "--wrench", "1,0,0,0,0,0", "--wrench-frame", "nope"], "--wrench-frame"),
        (["jacobian", "ur10", "--frame", "nope"], "--frame"),
        (["singularity", "ur10", "--rows", "vq"], "--rows"),
        (["statics", "ur5", "--capacity", "--point", "0,0,0.1"], "--point"),
        (["statics", "ur5", "--capacity", "--wrench-frame", "wrist_3_link"], "--wrench-frame"),
        (["statics", "xarm7", "--wrench", "1,0,0,0,0,0", "--direction", "1,0,0"], "--direction"),
        (["sweep", "z1", "--deg", "--grid", "joint9=0:90:3", "--out", "x.npz"], "--grid"),
        (["analyze", "ur10", "--report", "r.pdf"], "--report"),
        (
            ["acceleration", "ur10", "--qdot", "0,0,0,0,0,0", "--qddot", "0,0,0,0,0,0", "--rows", "bx"],
            "--rows",
        ),
    ],
)
def test_errors_name_the_flag_given(capsys, argv, flag):
    code, out, err = run(capsys, *argv)
    assert code == 1 and out == ""
    assert err.count("\n") == 1 and err.split(": error: ")[1].startswith(flag), err


@pytest.mark.parametrize(
    "argv",
    [
        ["jacobian-dot", "planar-2r", "--q", "4,0.5", "--qdot", "1,0"],
        ["acceleration", "planar-2r", "--q", "4,0.5", "--qdot", "1,0", "--qddot", "0,0"],
        ["inverse-acceleration", "planar-2r", "--q", "4,0.5", "--qdot", "1,0", "--acceleration", "1,0"],
        ["jacobian", "planar-2r", "--q", "4,0.5"],
        ["analyze", "planar-2r", "--q", "4,0.5"],
    ],
)
def test_q_outside_the_limits_is_one_warning_on_stderr(capsys, argv):
    # planar-2r's joints are limited to ±π: joint1 = 4 rad is outside.
    code, out, err = run(capsys, *argv)
    assert code == 0, err
    assert err.count("q outside the joint limits: joint1 = 4") == 1
    assert "outside" not in out.split("== model audit")[0]  # said once, on stderr, not again on stdout
    code, out, _ = run(capsys, *argv, "--json")
    assert any(w.startswith("q outside the joint limits") for w in json.loads(out)["warnings"])


def test_a_jacobian_dot_at_a_singularity_warns_from_j_not_from_its_own_matrix(capsys):
    # At θ2 = 0 the 2R arm is singular (det J = l1 l2 sin θ2); J̇ there is regular, and must not decide.
    code, _, err = run(
        capsys, "jacobian-dot", "planar-2r", "--q", "0.3,0", "--qdot", "1,0", "--rows", "vx,vy"
    )
    assert code == 0 and "at a singularity" in err
    code, _, err = run(
        capsys, "jacobian-dot", "planar-2r", "--q", "0.3,0.9", "--qdot", "1,0", "--rows", "vx,vy"
    )
    assert code == 0 and err == ""
