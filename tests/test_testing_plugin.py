"""The pytest plugin ``jacserve.testing``: assert_jacobian_close and the jacserve_snapshot fixture.

``assert_jacobian_close`` is called directly (its messages are strings to read) and once inside a
pytester run; the fixture only inside pytester runs, in-process with ``-p jacserve.testing`` (the
plugin is then loaded whether or not the installed jacserve's entry point is current), each run in
its own folder with a copy of models/planar_2r.urdf. Every number checked is one the test put there:
the perturbation it added to a Jacobian, the 1 mm it added to the arm's l2.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import tomllib

from jacserve.core.errors import InputError
from jacserve.testing import assert_jacobian_close
from jacserve.verify import snapshot as snapshots

pytest_plugins = ["pytester"]

REPO = Path(__file__).resolve().parents[1]
PLANAR = REPO / "models" / "planar_2r.urdf"
Q = np.array([[0.3, 0.9], [-1.2, 0.4], [2.0, -2.5], [0.7, 1.1], [-0.2, -0.6]])  # [rad]


def _vector(q) -> str:
    return "[" + ", ".join(f"{float(v):.6g}" for v in q) + "]"


@pytest.fixture
def planar(robot):
    return robot("planar-2r")


@pytest.fixture
def batch(planar):
    """The planar arm's Jacobians at Q: a list of results and the (N, 6, 2) matrices."""
    results = [planar.jacobian(q) for q in Q]
    return results, np.stack([r.matrix for r in results])


# --------------------------------------------------------------------------------------------------
# assert_jacobian_close: what passes
# --------------------------------------------------------------------------------------------------


def test_equal_jacobians_pass_as_results_arrays_and_batches(planar, batch):
    results, stacked = batch
    J = planar.jacobian(Q[0])
    assert_jacobian_close(J, J)
    assert_jacobian_close(J.matrix, J)
    assert_jacobian_close(results, stacked)
    assert_jacobian_close(stacked + 5e-10, results)  # inside 1e-9 · max(1, |J|)


def test_the_tolerance_is_scaled_by_the_largest_entry_of_each_configuration():
    """The default bound is 1e-9 · max(1, |J_k|): 3e-9 where |J| = 3, 1e-9 where |J| <= 1."""
    small = np.full((1, 6, 2), 0.5)
    large = np.full((1, 6, 2), 0.5)
    large[0, 0, 0] = 3.0
    both = np.concatenate([small, large])
    moved = both.copy()
    moved[1, 2, 1] += 2e-9  # within 3e-9 on the large configuration
    assert_jacobian_close(moved, both)
    moved[0, 2, 1] += 2e-9  # beyond 1e-9 on the small one
    with pytest.raises(
        AssertionError, match=r"configuration 0.*\|Δ\| = 2e-09 > 1e-09 · max\(1, \|J\|\) = 1e-09"
    ):
        assert_jacobian_close(moved, both)
    moved[0, 2, 1] -= 2e-9
    moved[1, 2, 1] += 2e-9  # 4e-9 in all: beyond 3e-9
    with pytest.raises(AssertionError, match=r"configuration 1.*= 3e-09 \(\|J\| = 3\)"):
        assert_jacobian_close(moved, both)


def test_rtol_and_atol_widen_the_bound(planar):
    J = planar.jacobian(Q[1])
    moved = J.matrix.copy()
    moved[0, 1] += 2e-6
    assert_jacobian_close(moved, J, rtol=1e-5)
    assert_jacobian_close(moved, J, atol=3e-6)
    with pytest.raises(AssertionError, match=r"> 1e-06 \+ 1e-09 · max\(1, \|J\|\)"):
        assert_jacobian_close(moved, J, atol=1e-6)


def test_nan_never_passes(planar):
    J = planar.jacobian(Q[0])
    moved = J.matrix.copy()
    moved[5, 0] = np.nan
    with pytest.raises(AssertionError, match=r"row wz, joint joint1, .*\|Δ\| = nan"):
        assert_jacobian_close(moved, J)


# --------------------------------------------------------------------------------------------------
# assert_jacobian_close: the labelled message
# --------------------------------------------------------------------------------------------------


def test_the_message_names_the_row_the_joint_and_the_configuration(batch):
    results, stacked = batch
    moved = stacked.copy()
    vy, joint2 = results[0].rows.index("vy"), results[0].joints.index("joint2")
    moved[3, vy, joint2] += 2.1e-6
    with pytest.raises(AssertionError) as caught:
        assert_jacobian_close(moved, results)
    first, count = str(caught.value).splitlines()
    assert first.startswith(
        f"row vy, joint joint2, configuration 3 (q = {_vector(Q[3])}): "
        "|Δ| = 2.1e-06 > 1e-09 · max(1, |J|) = 1e-09 (actual "
    ), first
    assert count == f"(1 of {stacked.size} entries beyond the tolerance)"


def test_the_worst_entries_come_first(batch):
    results, stacked = batch
    moved = stacked.copy()
    moved[0, 0, 0] += 1e-7
    moved[4, 1, 1] += 3e-6
    moved[2, 5, 0] -= 4e-8
    with pytest.raises(AssertionError) as caught:
        assert_jacobian_close(moved, results)
    lines = str(caught.value).splitlines()
    assert lines[0].startswith("row vy, joint joint2, configuration 4 ")
    assert lines[1] == f"(3 of {stacked.size} entries beyond the tolerance; the 2 next worst:)"
    assert lines[2].startswith("  row vx, joint joint1, configuration 0 ")
    assert lines[3].startswith("  row wz, joint joint1, configuration 2 ")


def test_arrays_take_their_labels_from_the_keywords_or_else_their_indices():
    J = np.arange(12.0).reshape(2, 6) / 10
    moved = J.copy()
    moved[1, 4] += 1e-6
    with pytest.raises(AssertionError, match=r"^row 1, column 4: \|Δ\| = 1e-06"):
        assert_jacobian_close(moved, J)
    joints = [f"j{i}" for i in range(6)]
    with pytest.raises(AssertionError, match=r"^row vy, joint j4, at q = \[0, 0.5, 1, 1.5, 2, 2.5\]: "):
        assert_jacobian_close(moved, J, rows="vx,vy", joints=joints, q=np.arange(6) / 2)


def test_a_single_jacobian_names_its_q(planar):
    J = planar.jacobian(Q[2])
    moved = J.matrix.copy()
    moved[1, 0] -= 1e-6
    with pytest.raises(AssertionError, match=r"^row vy, joint joint1, at q = \[2, -2.5\]: \|Δ\| = 1e-06"):
        assert_jacobian_close(moved, J)


def test_a_failure_inside_a_pytest_run_shows_the_labelled_line(pytester):
    pytester.makepyfile(
        """
        import numpy as np
        from jacserve.testing import assert_jacobian_close

        def test_close():
            J = np.zeros((2, 2))
            assert_jacobian_close(J + [[0, 0], [0, 3e-6]], J, rows="vx,vy", joints=["shoulder", "elbow"])
        """
    )
    result = _run(pytester)
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*row vy, joint elbow: |Δ| = 3e-06 > 1e-09 · max(1, |J|) = 1e-09*"])


# --------------------------------------------------------------------------------------------------
# assert_jacobian_close: what it refuses to compare
# --------------------------------------------------------------------------------------------------


def _mismatches(planar):
    q = Q[0]
    J = planar.jacobian(q)
    return {
        "form": (
            planar.jacobian(q, form="screw"),
            J,
            "form differs: actual 'screw', expected 'conventional'",
        ),
        "frame": (planar.jacobian(q, frame="link2"), J, "frame differs: actual 'link2', expected 'tip'"),
        "expressed_in": (planar.jacobian(q, expressed_in="tip"), J, "expressed_in differs: actual 'tip'"),
        "rows": (
            planar.jacobian(q, rows="vx,vy"),
            planar.jacobian(q, rows="vx,wz"),
            "rows differ: actual vx, vy; expected vx, wz",
        ),
        "configuration": (planar.jacobian(Q[1]), J, f"configurations differ: actual q = {_vector(Q[1])}"),
        "kind": (planar.jacobian_dot(q, [0.1, 0.2]), J, "kind differs: actual 'JacobianDotResult'"),
        "shape": (J.matrix[:3], J, "shapes differ: actual is 3×2, expected 6×2"),
        "joints": (np.zeros((6, 2)), np.zeros((6, 2)), None),
    }


@pytest.mark.parametrize("label", ["form", "frame", "expressed_in", "rows", "configuration", "kind", "shape"])
def test_jacobians_with_different_labels_are_not_compared(planar, label):
    actual, expected, message = _mismatches(planar)[label]
    with pytest.raises(AssertionError) as caught:
        assert_jacobian_close(actual, expected)
    assert str(caught.value).startswith(f"Jacobians not compared: {message}"), str(caught.value)


def test_keywords_that_contradict_a_result_are_refused(planar, batch):
    results, _ = batch
    J = results[0]
    with pytest.raises(AssertionError, match=r"^actual's rows are vx, vy, vz, wx, wy, wz, not vx, vy"):
        assert_jacobian_close(J, J.matrix, rows="vx,vy,vz,wx,wz,wy")
    with pytest.raises(
        AssertionError, match=r"^actual's joints are joint1, joint2, not a, b as joints= says"
    ):
        assert_jacobian_close(J, J.matrix, joints=["a", "b"])
    with pytest.raises(
        AssertionError, match=r"^actual was computed at q = \[0.3, 0.9\], not at q = \[0, 0\]"
    ):
        assert_jacobian_close(J, J.matrix, q=[0.0, 0.0])


def test_batches_of_different_sizes_or_a_single_against_a_batch_are_refused(batch):
    results, stacked = batch
    with pytest.raises(
        AssertionError, match=r"^Jacobians not compared: batch sizes differ: actual has 4, expected 5"
    ):
        assert_jacobian_close(stacked[:4], results)
    with pytest.raises(
        AssertionError, match=r"^Jacobians not compared: actual is one Jacobian, the other a batch"
    ):
        assert_jacobian_close(stacked[0], stacked[:1])


def test_a_list_of_results_must_share_its_labels(planar):
    mixed = [planar.jacobian(Q[0]), planar.jacobian(Q[1], form="body")]
    with pytest.raises(
        AssertionError, match=r"^actual is not one batch: form differs: actual\[0\] 'conventional'"
    ):
        assert_jacobian_close(mixed, np.zeros((2, 6, 2)))


@pytest.mark.parametrize(
    ("kwargs", "field", "text"),
    [
        ({"actual": np.zeros(3)}, "actual", "actual has shape (3,); a Jacobian is (m, n)"),
        ({"actual": [[1, 2], [3]]}, "actual", "actual is not a Jacobian"),
        ({"rows": "vx"}, "rows", "rows= names 1 labels but actual has 6 rows"),
        ({"joints": ["a", "b", "c"]}, "joints", "joints= names 3 labels but actual has 2 columns"),
        ({"q": [1.0, 2.0, 3.0]}, "q", "q has shape (3,); actual needs (2,) or (1, 2)"),
        ({"rtol": -1e-9}, "rtol", "rtol must be finite and not negative"),
        ({"atol": "x"}, "atol", "atol must be a number"),
    ],
)
def test_bad_arguments_get_one_line_errors(kwargs, field, text):
    args = {"actual": np.zeros((6, 2)), "expected": np.zeros((6, 2)), **kwargs}
    with pytest.raises(InputError) as caught:
        assert_jacobian_close(args.pop("actual"), args.pop("expected"), **args)
    assert caught.value.field == field
    assert str(caught.value).startswith(text) and "\n" not in str(caught.value), str(caught.value)


# --------------------------------------------------------------------------------------------------
# The plugin: registered, cheap to import
# --------------------------------------------------------------------------------------------------


def test_pyproject_registers_the_plugin_as_a_pytest_entry_point():
    project = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert project["entry-points"]["pytest11"] == {"jacserve.testing": "jacserve.testing"}
    testing = project["optional-dependencies"]["testing"]
    assert any(dep.startswith("pytest-regressions") for dep in testing)
    assert set(testing) - {"pytest>=7"} <= set(project["optional-dependencies"]["test"])


def test_importing_the_plugin_loads_nothing_but_itself():
    """pytest imports every registered plugin in every session: no Pinocchio, no computing layer."""
    probe = (
        "import sys, json, pytest, jacserve; before = set(sys.modules); import jacserve.testing; "
        "print(json.dumps(sorted(set(sys.modules) - before)))"
    )
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO / "src"), os.environ.get("PYTHONPATH")])),
    }
    done = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, env=env, timeout=120, check=False
    )
    assert done.returncode == 0, done.stderr
    loaded = json.loads(done.stdout.strip().splitlines()[-1])
    assert [m for m in loaded if not m.startswith("jacserve.testing")] == [], loaded


def test_the_plugin_adds_its_flag(pytester):
    result = _run(pytester, "--help")
    result.stdout.fnmatch_lines(["*--jacserve-update*"])


# --------------------------------------------------------------------------------------------------
# The jacserve_snapshot fixture, in pytester runs
# --------------------------------------------------------------------------------------------------

ARM_TEST = """
def test_arm(jacserve_snapshot):
    report = jacserve_snapshot.check("planar_2r.urdf", samples=4)
    assert report.passed
"""
GOLDEN = Path("test_arm") / "test_arm.npz"  # pytest-regressions' place: beside the module, by test name


@pytest.fixture
def arm(pytester):
    """A folder with the planar arm and a test of its golden."""
    (pytester.path / "planar_2r.urdf").write_text(PLANAR.read_text(encoding="utf-8"), encoding="utf-8")
    pytester.makepyfile(test_arm=ARM_TEST)
    return pytester


def _run(pytester, *args):
    # In-process: this module imported jacserve.testing already, too late for assertion rewriting.
    quiet = ("-W", "ignore::pytest.PytestAssertRewriteWarning")
    return pytester.runpytest("-p", "jacserve.testing", "-p", "no:cacheprovider", *quiet, *args)


def _lengthen_l2(pytester, by: float = 0.001) -> None:
    """l2 (joint 2 to the tip frame, 0.3 m) longer by ``by`` [m]: the tip_joint origin moves."""
    path = pytester.path / "planar_2r.urdf"
    text = path.read_text(encoding="utf-8")
    assert text.count('xyz="0.3 0 0"') == 1
    path.write_text(text.replace('xyz="0.3 0 0"', f'xyz="{0.3 + by:g} 0 0"'), encoding="utf-8")


def _record_golden(pytester, robot) -> Path:
    """The golden as jacserve.verify.snapshot writes it, placed where the fixture looks."""
    path = pytester.path / GOLDEN
    path.parent.mkdir(parents=True, exist_ok=True)
    snapshots.save(snapshots.record(robot, samples=4), path)
    return path


def test_a_first_run_without_a_golden_fails_with_one_line(arm):
    result = _run(arm)
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(
        [f"*no jacserve golden {GOLDEN.as_posix()}: run pytest --jacserve-update to record it"]
    )
    assert not (arm.path / GOLDEN).exists()


def test_a_golden_of_the_same_model_passes(arm, robot):
    import jacserve

    _record_golden(arm, jacserve.load(str(arm.path / "planar_2r.urdf")))
    _run(arm).assert_outcomes(passed=1)


def test_a_changed_model_fails_naming_the_joint_and_the_tip_error(arm):
    import jacserve

    _record_golden(arm, jacserve.load(str(arm.path / "planar_2r.urdf")))
    _lengthen_l2(arm)
    result = _run(arm)
    result.assert_outcomes(failed=1)
    out = result.stdout.str()
    assert f"regression of planar_2r against {GOLDEN.as_posix()} → FAILED" in out
    # The tip moves 1 mm along link 2 at every q: |Δp| = 1e-3 m, scaled by max(1, |p|) = 1.
    position = next(line for line in out.splitlines() if line.split()[:2] == ["position", "tip"])
    assert position.split()[2:5] == ["FAILED", "1.00e-03", "1.00e-03"], position
    assert "joint tip_joint: origin moved (by 0.001 m): (0.3, 0, 0) -> (0.301, 0, 0)" in out
    assert "pytest --jacserve-update rewrites the golden" in out


def test_update_records_a_missing_golden_and_the_next_run_passes(arm):
    result = _run(arm, "--jacserve-update")
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines([f"*--jacserve-update recorded the jacserve golden {GOLDEN.as_posix()}*"])
    golden = snapshots.load(arm.path / GOLDEN)
    assert golden.header["model"] == "planar_2r" and golden.header["samples"] == 4
    assert golden.header["command"] == "pytest test_arm.py::test_arm"
    _run(arm).assert_outcomes(passed=1)


def test_update_rewrites_a_failing_golden_and_the_next_run_passes(arm):
    import jacserve

    old = _record_golden(arm, jacserve.load(str(arm.path / "planar_2r.urdf"))).read_bytes()
    _lengthen_l2(arm)
    _run(arm).assert_outcomes(failed=1)
    assert (arm.path / GOLDEN).read_bytes() == old  # a plain run never writes

    result = _run(arm, "--jacserve-update")
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines([f"*--jacserve-update rewrote the jacserve golden {GOLDEN.as_posix()}*"])
    assert 'xyz="0.301 0.0 0.0"' in snapshots.load(arm.path / GOLDEN).header["canonical_urdf"]
    _run(arm).assert_outcomes(passed=1)
    _run(arm, "--jacserve-update").assert_outcomes(passed=1)  # a passing golden is left as it is


def test_an_unreadable_golden_fails_with_one_line_and_update_rewrites_it(arm):
    path = arm.path / GOLDEN
    path.parent.mkdir(parents=True)
    path.write_bytes(b"PK\x03\x04 truncated")
    result = _run(arm)
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(
        [f"*jacserve golden {GOLDEN.as_posix()} is not a readable jacserve snapshot (*)"]
    )
    _run(arm, "--jacserve-update").assert_outcomes(failed=1)
    _run(arm).assert_outcomes(passed=1)


def test_a_missing_frame_fails_with_one_line(arm):
    arm.makepyfile(
        test_frame="""
        def test_frame(jacserve_snapshot):
            jacserve_snapshot.check("planar_2r.urdf", frames=["nowhere"], samples=2)
        """
    )
    result = _run(arm, "test_frame.py", "--jacserve-update")
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*jacserve_snapshot: *nowhere*"])
    assert not (arm.path / "test_frame").exists()


def test_two_checks_in_one_test_have_their_own_goldens(arm):
    arm.makepyfile(
        test_two="""
        def test_both(jacserve_snapshot):
            jacserve_snapshot.check("planar_2r.urdf", samples=2, name="tip")
            jacserve_snapshot.check("planar_2r.urdf", frames=["link2"], samples=2, name="link 2")
        """
    )
    _run(arm, "test_two.py", "--jacserve-update").assert_outcomes(failed=1)  # stops at the first record
    _run(arm, "test_two.py", "--jacserve-update").assert_outcomes(failed=1)
    assert sorted(p.name for p in (arm.path / "test_two").iterdir()) == [
        "test_both__link_2.npz",
        "test_both__tip.npz",
    ]
    _run(arm, "test_two.py").assert_outcomes(passed=1)
