"""Model diffs: joint by joint (structure_diff) and over a sampled workspace (workspace_diff, jacserve diff).

The expected numbers are the planar 2R arm's closed forms: with l2 changed by Δ the tip moves by
|Δ| along link 2 and the linear Jacobian changes by Δ·[[-s12, -s12], [c12, c12]].
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import jacserve
from jacserve.verify import modeldiff

from helpers import run_cli

PLANAR = (Path(__file__).resolve().parents[1] / "models" / "planar_2r.urdf").read_text()


def _model(text: str, name: str = "planar_2r"):
    return jacserve.load_urdf(text, name=name)


def test_an_origin_moved_by_one_millimetre():
    a = _model(PLANAR)
    b = _model(PLANAR.replace('<origin xyz="0.3 0 0"', '<origin xyz="0.301 0 0"'))
    changes = modeldiff.structure_diff(a, b)
    assert not changes.identical and not changes.structural
    (change,) = changes.joint_changes
    assert (change.joint, change.field, change.unit) == ("tip_joint", "origin_xyz", "m")
    assert change.delta == pytest.approx(0.301 - 0.3, abs=1e-15)


def test_an_axis_turned_and_a_limit_changed():
    theta = 0.1
    axis = f"0 {np.sin(theta):.17g} {np.cos(theta):.17g}"
    text = PLANAR.replace(
        '<axis xyz="0 0 1"/>\n    <limit lower="-3.14159265358979" upper="3.14159265358979" effort="30"',
        f'<axis xyz="{axis}"/>\n    <limit lower="-3.14159265358979" upper="3.14159265358979" effort="25"',
    )
    changes = modeldiff.structure_diff(_model(PLANAR), _model(text))
    by_field = {c.field: c for c in changes.joint_changes}
    assert by_field["axis"].joint == "joint2" and by_field["axis"].delta == pytest.approx(theta, abs=1e-12)
    assert by_field["effort"].delta == pytest.approx(-5.0)


def test_renamed_added_and_removed_joints():
    renamed = modeldiff.structure_diff(
        _model(PLANAR), _model(PLANAR.replace('name="joint2"', 'name="elbow"'))
    )
    assert renamed.joints_renamed == ({"from": "joint2", "to": "elbow"},) and renamed.structural
    assert not renamed.joints_added and not renamed.frames_added
    # A renamed joint whose origin also changed is no longer the same joint: removed and added.
    moved = PLANAR.replace('name="joint2"', 'name="elbow"').replace('xyz="0.5 0 0"', 'xyz="0.6 0 0"')
    changes = modeldiff.structure_diff(_model(PLANAR), _model(moved))
    assert changes.joints_removed == ("joint2",) and changes.joints_added == ("elbow",)


def test_workspace_diff_matches_the_closed_form():
    delta = 1e-3
    a = _model(PLANAR)
    b = _model(PLANAR.replace('<origin xyz="0.3 0 0"', f'<origin xyz="{0.3 + delta!r} 0 0"'))
    w = modeldiff.workspace_diff(a, b, samples=64, seed=1)
    (f,) = w.frames
    assert w.compared and f.frame == "tip" and f.cause == "tip_joint"
    assert f.max_position_error == pytest.approx(delta, abs=1e-12)
    assert f.max_rotation_error == 0.0
    Q = np.asarray([f.jacobian_q])
    s12, c12 = np.sin(Q.sum(1)), np.cos(Q.sum(1))
    expected = delta * max(abs(s12[0]), abs(c12[0]))  # the largest entry of ΔJ_v at that q
    assert f.max_jacobian_error == pytest.approx(expected, abs=1e-12)
    assert np.all(f.column_errors <= delta + 1e-12)


def test_workspace_diff_refuses_different_joint_lists():
    w = modeldiff.workspace_diff(jacserve.load("planar-2r"), jacserve.load("planar-3r"))
    assert not w.compared and "joint" in w.note


def test_diff_cli(tmp_path, capsys):
    longer = tmp_path / "longer.urdf"
    longer.write_text(PLANAR.replace('<origin xyz="0.3 0 0"', '<origin xyz="0.301 0 0"'))
    code, out, _ = run_cli(capsys, "diff", "planar-2r", longer, "--samples", "16", "--json")
    doc = json.loads(out)
    assert code == 1 and not doc["identical"]
    assert doc["changes"]["joint_changes"][0]["joint"] == "tip_joint"
    assert doc["workspace"]["frames"][0]["max_position_error"] == pytest.approx(1e-3, abs=1e-12)
    code, out, _ = run_cli(capsys, "diff", "planar-2r", "planar-2r", "--samples", "4")
    assert code == 0 and "identical" in out
    code, _, err = run_cli(capsys, "diff", "planar-2r", longer, "--frame", "nope")
    assert code == 1 and len(err.strip().splitlines()) == 1 and "nope" in err
