"""The command line: JSON fields, readable tables, and one-line errors with a non-zero exit."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from jacserve.cli import main

from helpers import assert_close

Q_UR5 = "0.1,-1.0,1.2,-0.3,0.8,0.2"


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def run_json(capsys, *argv):
    code, out, err = run(capsys, *argv, "--json")
    assert code == 0, err
    return json.loads(out)


def test_models_lists_names_with_n_and_default_frame(capsys):
    data = run_json(capsys, "models")
    by_name = {m["name"]: m for m in data["models"]}
    assert by_name["ur5"]["n"] == 6 and by_name["ur5"]["default_frame"] == "tool0"
    assert by_name["planar-2r"]["n"] == 2 and by_name["panda"]["n"] == 7
    assert any(m["name"] == "anymal" for m in data["not_served"])


def test_info_has_joints_and_frames(capsys):
    data = run_json(capsys, "info", "ur5")
    assert [j["name"] for j in data["joints"]][0] == "shoulder_pan_joint"
    assert {"name", "type", "axis", "limits"} <= set(data["joints"][0])
    assert "tool0" in [f["name"] for f in data["frames"]]


def test_jacobian_json_fields_and_values(capsys, robot):
    data = run_json(capsys, "jacobian", "ur5", "--q", Q_UR5, "--frame", "tool0", "--form", "screw")
    for key in ("matrix", "rows", "joints", "form", "frame", "expressed_in", "reference_point", "q"):
        assert key in data
    assert data["rows"] == ["wx", "wy", "wz", "vx", "vy", "vz"] and data["form"] == "screw"
    q = np.array([float(x) for x in Q_UR5.split(",")])
    assert_close(data["matrix"], robot("ur5").jacobian(q, form="screw").matrix, 1e-15)


def test_jacobian_planar_rows_and_expressed_in(capsys):
    data = run_json(
        capsys, "jacobian", "planar-2r", "--q", "0.3,0.9", "--rows", "vx,vy", "--expressed-in", "tip"
    )
    assert data["rows"] == ["vx", "vy"] and data["expressed_in"] == "tip"
    assert_close(data["matrix"], [[0.5 * np.sin(0.9), 0], [0.5 * np.cos(0.9) + 0.3, 0.3]], 1e-12)


def test_text_output_is_a_labelled_table(capsys):
    code, out, _ = run(capsys, "jacobian", "planar-2r", "--q", "0.3,0.9", "--rows", "vx,vy")
    assert code == 0
    assert "joint1" in out and "joint2" in out and "\nvx" in out and "reference point: origin of tip" in out


def test_negative_first_value_and_pi_expressions(capsys, robot):
    data = run_json(capsys, "jacobian", "planar-2r", "--q", "-pi/2,pi/4")
    assert_close(data["q"], [-np.pi / 2, np.pi / 4], 1e-15)


def test_velocity_and_statics_json(capsys, robot):
    v = run_json(capsys, "velocity", "ur5", "--q", Q_UR5, "--qdot", "0.1,0.2,-0.1,0.3,0.1,-0.2")
    assert v["rows"][0] == "vx" and len(v["twist"]) == 6 and v["links"][-1]["name"] == "tool0"
    s = run_json(capsys, "statics", "ur5", "--q", Q_UR5, "--wrench", "0,0,-10,0,0,0")
    q = np.array([float(x) for x in Q_UR5.split(",")])
    J = robot("ur5").jacobian(q).matrix
    assert_close(s["tau"], J.T @ [0, 0, -10, 0, 0, 0], 1e-12)
    assert s["joints"][0] == "shoulder_pan_joint" and s["links"]


def test_transform_angular_first_twist(capsys):
    data = run_json(
        capsys,
        "transform",
        "--pose",
        "0.1,0.2,0.3,0,0,1.5",
        "--twist",
        "1,0,0,0,0,1",
        "--order",
        "angular-first",
    )
    X = np.array(data["matrix"])
    assert X.shape == (6, 6) and data["rows"][0] == "wx"
    assert_close(data["result"], X @ [1, 0, 0, 0, 0, 1], 1e-15)


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["jacobian", "ur5", "--q", "1,2"], "needs 6"),
        (["jacobian", "ur5", "--q", "1,2,3,4,5,nan"], "not a finite number"),
        (["jacobian", "ur5", "--q", "1,2,3,4,5,abc"], "not a number"),
        (["jacobian", "ur5", "--frame", "nope"], "unknown frame 'nope'"),
        (["jacobian", "no_such_model"], "unknown model"),
        (["jacobian", "ur5", "--rows", "vx,foo"], "unknown task row"),
        (["jacobian", "ur5", "--form", "body", "--expressed-in", "world"], "conventional form only"),
        (["statics", "ur5", "--wrench", "1,2,3"], "expected 6 numbers"),
        (["transform", "--twist", "1,0,0,0,0,0"], "give the pose"),
        (["jacobian", "anymal"], "fixed-base arms"),
        (["jacobian", "ur5", "--form", "bogus"], "invalid choice"),
        (["jacobian", "ur5", "--q", "pi/0,0,0,0,0,0"], "divides by zero"),
        (["jacobian", "ur5", "--q", "0,,0,0,0,0"], "an empty value"),
        (
            ["statics", "ur5", "--wrench", "1,0,0,0,0,0", "--rows", "vx"],
            "--rows: rows selects the wrench components of inverse statics",
        ),
        (["singularity", "planar-2r", "--scan", "0"], "between 1 and 1000000"),
        (["singularity", "planar-2r", "--scan", "10", "--grid", "joint1,joint2"], "not both"),
        (
            ["singularity", "planar-2r", "--grid", "joint1,joint2", "--plot", "/nonexistent-dir/x.png"],
            "--plot /nonexistent-dir/x.png: folder /nonexistent-dir does not exist",
        ),
        (["check", "ur5", "--samples", "100000000"], "between 1 and 100000"),
        (["bench", "planar-2r", "--plot", "/nonexistent-dir/b.png"], "does not exist"),
    ],
)
def test_bad_input_is_one_line_on_stderr_and_non_zero(capsys, argv, needle):
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own usage errors
        code = exc.code
    out, err = capsys.readouterr()
    assert code != 0 and out == ""
    assert needle in err and err.count("\n") == 1, err


def test_console_script_runs_and_errors_without_traceback(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'>")
    proc = subprocess.run(
        [sys.executable, "-m", "jacserve", "info", str(bad)], capture_output=True, text=True
    )
    assert proc.returncode == 1 and "Traceback" not in proc.stderr and "malformed XML" in proc.stderr
    ok = subprocess.run(
        [sys.executable, "-m", "jacserve", "jacobian", "planar-2r", "--json"], capture_output=True, text=True
    )
    assert ok.returncode == 0 and json.loads(ok.stdout)["frame"] == "tip"
