"""Golden snapshots (jacserve snapshot) and their regression (jacserve regress), end to end.

Numbers come from closed forms of the planar 2R arm (l1 = 0.5 m, l2 = 0.3 m) and from Pinocchio
through another path (a KinematicState's pose), never from the snapshot code itself.
"""

from __future__ import annotations

import hashlib
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import jacserve

from helpers import run_cli

ROOT = Path(__file__).resolve().parents[1]
PLANAR = ROOT / "models" / "planar_2r.urdf"
L1, L2 = 0.5, 0.3


def _tip(q, l2=L2) -> np.ndarray:
    """The planar 2R tip position (closed form) [m] for q (N, 2)."""
    q = np.atleast_2d(q)
    c1, s1, c12, s12 = np.cos(q[:, 0]), np.sin(q[:, 0]), np.cos(q.sum(1)), np.sin(q.sum(1))
    return np.stack([L1 * c1 + l2 * c12, L1 * s1 + l2 * s12, np.zeros(len(q))], axis=1)


def _copy(tmp_path: Path, name: str, old: str, new: str) -> Path:
    text = PLANAR.read_text()
    assert old in text
    out = tmp_path / name
    out.write_text(text.replace(old, new))
    return out


@pytest.fixture(scope="module")
def planar_golden(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("golden") / "planar.npz"
    from jacserve.cli import main

    assert main(["snapshot", "planar-2r", "--out", str(path), "--samples", "12", "--seed", "3"]) == 0
    return path


def _regress_json(capsys, *argv):
    code, out, err = run_cli(capsys, "regress", *argv, "--json")
    return code, json.loads(out), err


def _checks(doc) -> dict:
    return {(c["quantity"], c["frame"]): c for c in doc["checks"]}


def test_the_header_reads_with_numpy_and_json_alone(planar_golden):
    with np.load(planar_golden, allow_pickle=False) as z:
        header = json.loads(str(z["header"]))
        position, q = z["f0.position"], z["q"]
    assert header["format"] == 1 and header["model"] == "planar-2r"
    assert hashlib.sha256(header["canonical_urdf"].encode()).hexdigest() == header["canonical_sha256"]
    assert header["source_sha256"] == hashlib.sha256(PLANAR.read_bytes()).hexdigest()
    assert {"jacserve", "pinocchio", "numpy", "python"} <= set(header["versions"])
    assert np.array_equal(q, np.array(header["q"]))
    labels = header["configurations"]
    assert labels.count("seeded") == 12 and labels.count("neutral") == 1 and labels.count("corner") == 4
    # The recorded tip positions are the closed form's.
    np.testing.assert_allclose(position, _tip(q), rtol=0, atol=1e-12)
    assert header["quantities"]["f0.position"]["frame"] == "tip"


def test_a_golden_made_now_passes_now(planar_golden, capsys):
    code, doc, _ = _regress_json(capsys, planar_golden)
    assert code == 0 and doc["passed"]
    assert doc["model_changes"] is None
    assert all(c["max_error"] == 0.0 for c in doc["checks"])


def test_l2_one_millimetre_longer_fails_and_names_tip_joint(planar_golden, tmp_path, capsys):
    longer = _copy(tmp_path, "planar_l2.urdf", '<origin xyz="0.3 0 0"', '<origin xyz="0.301 0 0"')
    code, doc, _ = _regress_json(capsys, planar_golden, longer)
    assert code == 1 and not doc["passed"]
    moved = [c for c in doc["model_changes"]["joint_changes"] if c["field"] == "origin_xyz"]
    assert [c["joint"] for c in moved] == ["tip_joint"]
    assert moved[0]["delta"] == pytest.approx(1e-3, abs=1e-12)
    checks = _checks(doc)
    # The tip moves radially along link 2: |Δp| = Δl2 = 1 mm at every q (closed form).
    q = np.load(planar_golden)["q"]
    expected = np.linalg.norm(_tip(q, L2 + 1e-3) - _tip(q), axis=1).max()
    assert checks[("position", "tip")]["max_abs_error"] == pytest.approx(expected, abs=1e-12)
    assert expected == pytest.approx(1e-3, abs=1e-12)
    assert not checks[("position", "tip")]["passed"] and not checks[("jacobian", "tip")]["passed"]
    # Unchanged by the tip's place: gravity (massless tip link) and the screw Jacobian (v at the base origin).
    assert checks[("gravity", None)]["passed"] and checks[("jacobian_screw", "tip")]["passed"]
    code, text, _ = run_cli(capsys, "regress", planar_golden, longer)
    assert code == 1 and "tip_joint" in text and "origin moved (by 0.001 m)" in text


def test_tol_overrides_a_quantity(planar_golden, tmp_path, capsys):
    longer = _copy(tmp_path, "planar_l2.urdf", '<origin xyz="0.3 0 0"', '<origin xyz="0.301 0 0"')
    _, doc, _ = _regress_json(capsys, planar_golden, longer, "--tol", "position=2e-3")
    check = _checks(doc)[("position", "tip")]
    assert check["tolerance"] == 2e-3 and check["passed"]
    assert _checks(doc)[("pose", "tip")]["tolerance"] == 1e-9


def test_junit_has_one_case_per_quantity_and_frame(planar_golden, tmp_path, capsys):
    longer = _copy(tmp_path, "planar_l2.urdf", '<origin xyz="0.3 0 0"', '<origin xyz="0.301 0 0"')
    report = tmp_path / "out" / "regress.xml"
    code, doc, _ = _regress_json(capsys, planar_golden, longer, "--junit", report)
    assert code == 1
    cases = {c.get("name"): c for c in ET.parse(report).getroot().iter("testcase")}
    expected = {f"{c['quantity']} @ {c['frame'] or 'joints'}" for c in doc["checks"]} | {"model structure"}
    assert set(cases) == expected
    failed = {name for name, c in cases.items() if c.find("failure") is not None}
    assert failed == {f"{c['quantity']} @ {c['frame'] or 'joints'}" for c in doc["checks"] if not c["passed"]}
    assert "position @ tip" in failed and "gravity @ joints" not in failed
    suite = ET.parse(report).getroot().find("testsuite")
    assert int(suite.get("tests")) == len(cases) and int(suite.get("failures")) == len(failed)


def test_a_renamed_joint_is_reported_as_renamed(planar_golden, tmp_path, capsys):
    text = PLANAR.read_text().replace('name="joint2"', 'name="elbow"')
    renamed = tmp_path / "renamed.urdf"
    renamed.write_text(text)
    code, doc, _ = _regress_json(capsys, planar_golden, renamed)
    changes = doc["model_changes"]
    assert changes["joints_renamed"] == [{"from": "joint2", "to": "elbow"}]
    assert not changes["joints_added"] and not changes["joints_removed"]
    assert code == 1 and all(c["passed"] for c in doc["checks"])  # same numbers, but a changed model


def test_an_added_joint_is_reported_as_added(planar_golden, tmp_path, capsys):
    extra = (
        '<link name="tool"/><joint name="tool_joint" type="fixed"><parent link="tip"/><child link="tool"/>'
    )
    extra += '<origin xyz="0.05 0 0"/></joint></robot>'
    added = _copy(tmp_path, "added.urdf", "</robot>", extra)
    code, doc, _ = _regress_json(capsys, planar_golden, added)
    assert code == 1 and doc["model_changes"]["joints_added"] == ["tool_joint"]
    assert "tool" in doc["model_changes"]["frames_added"]


def test_a_golden_of_another_model_is_a_change_report(planar_golden, capsys):
    code, out, err = run_cli(capsys, "regress", planar_golden, "ur5")
    assert code == 1 and not err.strip()
    assert "joint removed: joint1" in out and "joint added: shoulder_pan_joint" in out
    assert "numbers not compared" in out


def test_bad_inputs_get_one_line(planar_golden, tmp_path, capsys):
    data = planar_golden.read_bytes()
    truncated = tmp_path / "half.npz"
    truncated.write_bytes(data[: len(data) // 2])
    for argv in (
        ("regress", truncated),
        ("regress", PLANAR),  # not a snapshot
        ("regress", tmp_path / "missing.npz"),
        ("regress", planar_golden, "--tol", "jacobain=1e-6"),
        ("snapshot", "planar-2r", "--out", tmp_path / "x.npz", "--frame", "no_such_frame"),
    ):
        code, out, err = run_cli(capsys, *argv)
        assert code == 1 and not out, argv
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    _, _, err = run_cli(capsys, "regress", planar_golden, "--tol", "jacobain=1e-6")
    assert "jacobian, jacobian_local" in err and "gravity" in err
    _, _, err = run_cli(
        capsys, "snapshot", "planar-2r", "--out", tmp_path / "x.npz", "--frame", "no_such_frame"
    )
    assert "no_such_frame" in err and "tip" in err


def test_a_frame_the_model_lacks_is_noted_and_fails(tmp_path, capsys):
    golden = tmp_path / "two.npz"
    code, _, _ = run_cli(
        capsys, "snapshot", "planar-2r", "--out", golden, "--samples", "4", "--frame", "link2"
    )
    assert code == 0
    text = PLANAR.read_text().replace('"link2"', '"forearm"')
    other = tmp_path / "renamed_link.urdf"
    other.write_text(text)
    code, doc, _ = _regress_json(capsys, golden, other)
    assert code == 1 and any("no frame 'link2'" in n for n in doc["notes"])


def test_ur5_default_golden_is_under_1_mb_and_passes(tmp_path, capsys):
    golden = tmp_path / "ur5.npz"
    code, out, _ = run_cli(capsys, "snapshot", "ur5", "--out", golden, "--json")
    doc = json.loads(out)
    assert code == 0 and doc["configurations"]["seeded"] == 256 and doc["configurations"]["corner"] == 64
    assert golden.stat().st_size < 1_000_000 and doc["bytes"] == golden.stat().st_size
    code, doc, _ = _regress_json(capsys, golden)
    assert code == 0 and doc["passed"]
    # The recorded poses are Pinocchio's through a KinematicState, configuration by configuration.
    robot = jacserve.load("ur5")
    with np.load(golden) as z:
        for q, T in zip(z["q"][::40], z["f0.pose"][::40]):
            pose = robot.pose(q, "tool0")
            np.testing.assert_allclose(T[:3, 3], pose.p, rtol=0, atol=1e-12)
            np.testing.assert_allclose(T[:3, :3], pose.R, rtol=0, atol=1e-12)


def test_check_writes_junit_one_case_per_quantity(tmp_path, capsys):
    report = tmp_path / "check.xml"
    code, out, _ = run_cli(capsys, "check", "planar-2r", "--samples", "3", "--junit", report, "--json")
    names = [q["name"] for q in json.loads(out)["quantities"]]
    cases = list(ET.parse(report).getroot().iter("testcase"))
    assert code == 0 and [c.get("name") for c in cases] == names
    assert all(c.get("classname") == "jacserve.check.planar-2r" and c.find("failure") is None for c in cases)
