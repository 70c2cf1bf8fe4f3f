"""Issue 15, part B: the "wrong or broken" list and the CLI's rough edges, one test (or more) each.

Every number checked comes from an independent source: closed forms of the planar 2R arm
(l1 = 0.5 m, l2 = 0.3 m: ``det J = l1 l2 sin θ2``), the UR5's known singularities (wrist:
sin q5 = 0, elbow: sin q3 = 0, shoulder: the wrist point on the cylinder of radius d4 about
joint 1), the URDF's structure (which joints lie on a chain), or a Jacobian computed apart.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from jacserve import FrameError, InputError
from jacserve.cli import main
from jacserve.core.parsing import parse_vector
from jacserve.present import text as render

from helpers import assert_close, words
from helpers import run_cli as run

MODELS = Path(__file__).resolve().parents[1] / "models"
L1, L2 = 0.5, 0.3


def run_json(capsys, *argv):
    code, out, err = run(capsys, *argv, "--json")
    assert code == 0, err
    return json.loads(out)


def planar_jacobian(t1, t2):
    """The seed arm's rows vx, vy in closed form."""
    s1, c1, s12, c12 = np.sin(t1), np.cos(t1), np.sin(t1 + t2), np.cos(t1 + t2)
    return np.array([[-L1 * s1 - L2 * s12, -L2 * s12], [L1 * c1 + L2 * c12, L2 * c12]])


# ------------------------------------------------------------------ wrong or broken
@pytest.mark.parametrize(
    "model,q",
    [
        ("planar-2r", (0.3, 0.0)),  # det J = l1 l2 sin θ2 = 0 for every θ1
        ("ur5", (0.1, -1.0, 1.2, -0.3, 0.0, 0.2)),  # wrist: q5 = 0
    ],
)
def test_at_a_singular_q_the_nearest_singular_configuration_is_q_itself(capsys, model, q):
    data = run_json(capsys, "analyze", model, "--q", ",".join(map(str, q)))
    assert data["singularity"]["singular"] is True
    nearest = data["nearest_singular"]
    assert [n["distance"] for n in nearest] == [0.0] * len(q)
    assert_close([n["at"] for n in nearest], q, 0.0)


def test_away_from_a_singularity_the_nearest_one_is_still_found_along_the_joint(robot):
    from jacserve.analysis.scan import nearest_along_joints

    r = robot("planar-2r")
    joint2 = nearest_along_joints(r, np.array([0.3, 0.9]), "tip", "vx,vy")[1]
    assert abs(joint2.at) < 1e-9 and joint2.distance == pytest.approx(-0.9, abs=1e-9)  # θ2 = 0


def test_subpackages_are_attributes_after_a_bare_import():
    code = (
        "import jacserve\n"
        "r = jacserve.load('planar-2r')\n"
        "assert jacserve.crosscheck.check(r, samples=2).passed\n"
        "spec = jacserve.sweep.SweepSpec\n"
        "assert callable(jacserve.sweep.run_sweep) and callable(jacserve.sweep.make_spec)\n"
        "assert callable(jacserve.native.jacobian)\n"
        "print('ok')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr


def test_a_huge_sweep_is_refused_off_a_terminal_with_its_size(capsys, tmp_path):
    out = tmp_path / "big.npz"
    code, stdout, err = run(
        capsys, "sweep", "planar-2r", "--grid", "joint1=-pi:pi:100000,joint2=-pi:pi:100000", "--out", out
    )
    assert code == 1 and stdout == "" and err.count("\n") == 1
    # 1e10 configurations × 8 bytes × (index + 2 joints + 4 default measures) = 560 GB.
    assert "10,000,000,000 configurations" in err and "560 GB" in err and "--yes" in err
    assert not out.exists() and not (tmp_path / "big.npz.parts").exists()


def test_the_sweep_estimate_is_the_file_size(robot, tmp_path):
    from jacserve.sweep import estimate, make_spec, parse_grid, run_sweep

    r = robot("planar-2r")
    spec = make_spec(r, rows="vx,vy", grid=parse_grid(r, "joint1=0:1:30,joint2=0:1:40"), measures=("rank",))
    size = estimate(spec)
    assert size["configurations"] == 1200 and size["seconds"] > 0
    run_sweep(spec, tmp_path / "s.npz", r)
    with np.load(tmp_path / "s.npz") as d:
        data_bytes = sum(d[k].nbytes for k in ("index", "q", "rank"))
    assert size["output_bytes"] == data_bytes == 1200 * 8 * (1 + 2 + 1)


def test_a_large_sweep_runs_with_yes_and_asks_on_a_terminal(capsys, tmp_path, monkeypatch):
    from jacserve.analysis import sweep

    monkeypatch.setitem(sweep.CONFIRM_ABOVE, "configurations", 10)  # make 36 configurations "large"
    argv = ["sweep", "planar-2r", "--grid", "joint1=0:1:6,joint2=0:1:6", "--measure", "rank"]
    code, _, err = run(capsys, *argv, "--out", tmp_path / "a.npz")
    assert code == 1 and "add --yes" in err
    code, _, err = run(capsys, *argv, "--out", tmp_path / "b.npz", "--yes")
    assert code == 0 and (tmp_path / "b.npz").exists()
    assert "starting a large sweep: 36 configurations" in err  # said once, even off a terminal
    # On a terminal the user is asked; "n" leaves nothing behind.
    monkeypatch.setattr(sys.stdin, "isatty", lambda: True, raising=False)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    monkeypatch.setattr("builtins.input", lambda: "n")
    code, _, err = run(capsys, *argv, "--out", tmp_path / "c.npz")
    assert code == 1 and "Run it? [y/N]" in err and not (tmp_path / "c.npz").exists()


def test_default_rows_by_name_and_by_path_are_visible_and_agree_with_rows_vx_vy(capsys):
    code, text, _ = run(capsys, "singularity", "planar-2r", "--q", "0.3,0")
    assert code == 0 and "rows vx,vy: the default of planar-2r" in words(text)
    path = MODELS / "planar_2r.urdf"
    code, text, _ = run(capsys, "singularity", path, "--q", "0.3,0")
    text = words(text)
    assert code == 0 and "this arm is planar" in text and "--rows vx,vy" in text and "--rows planar" in text
    by_name = run_json(capsys, "singularity", "planar-2r", "--q", "0.3,0")
    by_path = run_json(capsys, "singularity", path, "--q", "0.3,0", "--rows", "vx,vy")
    assert by_name["singular"] is by_path["singular"] is True  # det J = l1 l2 sin 0 = 0
    assert by_name["rows"] == by_path["rows"] == ["vx", "vy"]
    assert any("rows vx,vy" in n for n in by_name["notes"])  # the library's note, in the JSON too
    # A spatial arm by path gets no planar hint.
    code, text, _ = run(capsys, "singularity", MODELS / "spherical_wrist_6r.urdf")
    assert code == 0 and "planar" not in text


def test_help_states_the_real_default_rows(capsys):
    for command in ("singularity", "inverse-velocity", "analyze", "sweep"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        out = " ".join(capsys.readouterr().out.split())
        assert "vx,vy for the bundled planar arms" in out and "default all six" not in out


def test_on_a_tree_n_counts_the_joints_that_move_the_frame(capsys, robot):
    r = robot("baxter")
    # Independent: the joints on the URDF chain from the base to left_hand_link.
    chain = {j.name for j in r.chain_joints("left_hand_link")}
    expected = [j for j in r.joint_names if j in chain]
    assert len(expected) == 7 and r.n == 17
    data = run_json(capsys, "singularity", "baxter", "--frame", "left_hand_link")
    assert data["case"] == "redundant" and data["moving_joints"] == expected
    code, text, _ = run(capsys, "singularity", "baxter", "--frame", "left_hand_link")
    assert "n = 7 joints that move left_hand_link" in words(text)
    code, text, _ = run(
        capsys, "inverse-velocity", "baxter", "--frame", "left_hand_link", "--twist", "0.1,0,0,0,0,0"
    )
    assert code == 0 and "(m = 6, n = 7 joints that move left_hand_link)" in words(text)
    iv = run_json(
        capsys, "inverse-velocity", "baxter", "--frame", "left_hand_link", "--twist", "0.1,0,0,0,0,0"
    )
    off_chain = [k for k, j in enumerate(r.joint_names) if j not in chain]
    assert np.max(np.abs(np.asarray(iv["qdot"])[off_chain])) < 1e-12  # minimum norm: they stay still
    # The head has one joint: rank 1 of 6 rows is full for it (deficient), not a singularity.
    head = run_json(capsys, "singularity", "baxter", "--frame", "head")
    assert (head["case"], head["rank"], head["singular"]) == ("deficient", 1, False)


# ------------------------------------------------------------------ rough edges
def test_a_scan_labels_the_start_configuration_and_does_not_print_it_as_a_finding(capsys):
    code, text, err = run(capsys, "singularity", "ur5", "--scan", "400")
    # No progress bar off a terminal: stderr holds at most the result's one-line warnings.
    assert code == 0 and all(line.startswith("warning: ") for line in err.splitlines()), err
    before_scan = text.split("scan over")[0]
    assert "at the neutral q (no --q given), which the scan does not use" in words(before_scan)
    assert "lost task direction" not in before_scan and "singular values" not in before_scan
    assert "kind" in text and "location" in text and "dependent joints" in text


def test_scan_points_name_wrist_elbow_and_shoulder_as_the_geometry_says(robot):
    from jacserve.analysis.scan import scan

    r = robot("ur5")
    res = scan(r, r.neutral(), "tool0", samples=3000, seed=1, max_points=20)
    d4 = 0.13585 - 0.1197 + 0.093  # the UR5 URDF's lateral offsets: the shoulder cylinder's radius
    seen = set()
    for p in res.points:
        q = p.q
        if abs(np.sin(q[4])) < 1e-6:
            truth = "wrist"
        elif abs(np.sin(q[2])) < 1e-6:
            truth = "elbow"
        else:
            assert abs(np.hypot(*r.state(q).pose("wrist_3_link").p[:2]) - d4) < 1e-6
            truth = "shoulder"
        assert p.location == truth, (q, p.dependent_joints)
        seen.add(truth)
    assert seen == {"wrist", "elbow", "shoulder"}


@pytest.mark.parametrize(
    "model,q,where",
    [
        ("planar-2r", (0.3, 0.0), "elbow"),  # stretched out
        ("spherical-wrist-6r", (0.3, 0.5, 0.8, 0.2, 0.0, -0.4), "wrist"),  # joints 4 and 6 collinear
    ],
)
def test_location_of_known_singularities(robot, model, q, where):
    s = robot(model).singularity(q)
    assert s.singular and s.location == where


def test_always_parallel_axes_are_not_reported_as_the_cause(robot):
    r = robot("ur5")
    # Independent: UR5's shoulder-lift, elbow and wrist-1 axes are all along the same link axis
    # at every q (the URDF's fixed rotations), so they are parallel at any configuration at all.
    always = {("shoulder_lift_joint", "elbow_joint"), ("shoulder_lift_joint", "wrist_1_joint")}
    always |= {("elbow_joint", "wrist_1_joint")}
    for q in (r.neutral(), np.array([0.1, -1.0, 1.2, -0.3, 0.0, 0.2])):
        s = r.singularity(q)
        assert s.singular and not (set(s.parallel_axes) & always) and not (set(s.collinear_axes) & always)
    wrist = robot("spherical-wrist-6r").singularity((0.3, 0.5, 0.8, 0.2, 0.0, -0.4))
    assert ("joint4", "joint6") in wrist.collinear_axes  # a pair that lines up here only


def test_progress_shows_on_a_terminal_only_and_never_under_json(capsys, monkeypatch, tmp_path):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    code, _, err = run(capsys, "singularity", "planar-2r", "--scan", "300")
    assert code == 0 and "refining candidates" in err
    code, _, err = run(
        capsys, "sweep", "planar-2r", "--samples", "500", "--chunk", "100", "--out", tmp_path / "s.npz"
    )
    assert code == 0 and "sweep: chunks" in err
    code, out, err = run(capsys, "singularity", "planar-2r", "--scan", "300", "--json")
    assert code == 0 and err == "" and json.loads(out)["scan"]["points"]


def test_bench_and_check_all_show_progress_on_a_terminal(capsys, monkeypatch):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    code, _, err = run(capsys, "bench", "planar-2r", "--batch", "16", "--repeats", "1")
    assert code == 0 and "bench: models" in err
    code, _, err = run(capsys, "check", "--all", "--samples", "1")
    assert code == 0 and "check --all" in err
    monkeypatch.undo()
    code, _, err = run(capsys, "check", "--all", "--samples", "1")
    assert code == 0 and err == ""


def test_tables_fit_100_columns_unless_wide(capsys):
    for argv in (
        ["models"],
        ["jacobian", "panda"],
        ["velocity", "ur5", "--qdot", "0.1,0.1,0.1,0.1,0.1,0.1"],
        ["statics", "ur5", "--wrench", "0,0,-10,0,0,0", "--gravity"],
        ["singularity", "ur5", "--scan", "500"],
        ["singularity", "baxter", "--frame", "left_hand_link"],
        ["inverse-velocity", "panda", "--twist", "0.1,0,0,0,0,0.2"],
    ):
        code, out, _ = run(capsys, *argv)
        assert code == 0 and max(len(line) for line in out.splitlines()) <= 100, argv
    code, out, _ = run(capsys, "models", "--wide")
    assert code == 0 and max(len(line) for line in out.splitlines()) > 100


def test_a_wide_table_is_cut_into_blocks_led_by_the_label_column():
    headers = ["row", *(f"column_{k}" for k in range(12))]
    rows = [["vx", *(f"{k}.123456" for k in range(12))]]
    cut = render.table(headers, rows)
    assert max(map(len, cut.splitlines())) <= 100 and cut.count("vx") >= 2
    assert all(f"column_{k}" in cut for k in range(12))
    assert cut.count("vx") == 1 + cut.count("\n\n")  # one label per block
    assert render.table(headers, rows, wide=True).count("vx") == 1


def test_unknown_model_error_is_short_with_did_you_mean(capsys):
    code, _, err = run(capsys, "jacobian", "ur55")
    assert code == 1 and "did you mean 'ur5'" in err and len(err) < 200 and "/" not in err


def test_frames_match_case_insensitively_or_suggest(capsys, tmp_path):
    exact = run_json(capsys, "jacobian", "ur5", "--frame", "tool0")
    folded = run_json(capsys, "jacobian", "ur5", "--frame", "Tool0")
    assert folded["frame"] == "tool0" and folded["matrix"] == exact["matrix"]
    code, _, err = run(capsys, "jacobian", "ur5", "--frame", "tol0")
    assert code == 1 and "did you mean 'tool0'" in err and err.count("\n") == 1
    # Two frames that differ by case only: ambiguous, so both are suggested and neither taken.
    src = (MODELS / "planar_2r.urdf").read_text()
    twin = src.replace(
        "</robot>",
        '<link name="TIP"/><joint name="cap" type="fixed"><parent link="tip"/>'
        '<child link="TIP"/></joint></robot>',
    )
    path = tmp_path / "twin.urdf"
    path.write_text(twin)
    import jacserve

    r = jacserve.load(str(path))
    with pytest.raises(FrameError, match=r"did you mean 'tip' or 'TIP'|did you mean 'TIP' or 'tip'"):
        r.require_frame("Tip")
    assert r.require_frame("TIP") == "TIP" and r.require_frame("tip") == "tip"


@pytest.mark.parametrize("text", ["(0.3, 0.9)", "[0.3,0.9]", "0.3,0.9,", "0.3 0.9", " ( 0.3 , 0.9 , ) "])
def test_q_accepts_the_printed_and_python_forms(capsys, text):
    data = run_json(capsys, "jacobian", "planar-2r", "--q", text, "--rows", "vx,vy")
    assert_close(data["matrix"], planar_jacobian(0.3, 0.9), 1e-12)


@pytest.mark.parametrize(
    "text,needle", [("(0.3,0.9", "without closing"), ("0.3]", "without opening"), ("()", "no numbers")]
)
def test_malformed_brackets_are_one_line_errors(text, needle):
    with pytest.raises(InputError, match=needle):
        parse_vector(text, "--q")


def test_deg_reads_degrees_and_shows_them_while_json_stays_in_radians(capsys):
    data = run_json(capsys, "jacobian", "planar-2r", "--q", "30,45", "--deg", "--rows", "vx,vy")
    assert_close(data["q"], [np.pi / 6, np.pi / 4], 1e-15)
    assert_close(data["matrix"], planar_jacobian(np.pi / 6, np.pi / 4), 1e-12)
    assert "rad" in data["units"]
    code, text, _ = run(capsys, "jacobian", "planar-2r", "--q", "30,45", "--deg")
    assert code == 0
    assert "q = (30, 45) [deg|m]" in text
    # Rates in deg/s: the twist is J q̇ with q̇ in rad/s.
    v = run_json(capsys, "velocity", "planar-2r", "--q", "30,0", "--deg", "--qdot", "10,0")
    expected = planar_jacobian(np.pi / 6, 0) @ np.deg2rad([10, 0])
    assert_close(v["twist"][:2], expected, 1e-12)
    # A prismatic joint stays in metres under --deg.
    rpp = run_json(capsys, "jacobian", "cylindrical-rpp", "--q", "90,0.2,0.1", "--deg")
    assert_close(rpp["q"], [np.pi / 2, 0.2, 0.1], 1e-15)


def test_sweep_files_hold_q_per_joint_in_the_documented_grid_order(tmp_path, capsys):
    pytest.importorskip("pyarrow", reason="parquet output needs pyarrow (in the test extra)")
    import pyarrow.parquet as pq

    grid = "shoulder_lift_joint=-1:1:4,elbow_joint=0:2:3"
    for out in (tmp_path / "s.npz", tmp_path / "s.parquet"):
        assert run(capsys, "sweep", "ur5", "--grid", grid, "--measure", "rank", "--out", out)[0] == 0
    with np.load(tmp_path / "s.npz") as d:
        q, meta = d["q"], json.loads(str(d["spec"]))
    assert meta["grid_shape"] == [4, 3] and meta["joints"][1:3] == ["shoulder_lift_joint", "elbow_joint"]
    # Independent: the grid built with numpy in row-major order (the last grid joint fastest).
    A, B = np.meshgrid(np.linspace(-1, 1, 4), np.linspace(0, 2, 3), indexing="ij")
    assert_close(q[:, 1], A.ravel(), 1e-15) and assert_close(q[:, 2], B.ravel(), 1e-15)
    assert np.all(q[:, [0, 3, 4, 5]] == 0)  # held at the neutral q
    table = pq.read_table(tmp_path / "s.parquet")
    assert table.column_names == meta["columns"] == ["index", *meta["joints"], "rank"]
    assert_close(table["elbow_joint"].to_numpy(), B.ravel(), 1e-15)
    assert "row-major" in json.loads(table.schema.metadata[b"jacserve.sweep"])["order"]


def test_lost_direction_and_null_motion_are_labelled_vectors_in_json(capsys, robot):
    data = run_json(capsys, "singularity", "planar-2r", "--grid", "joint1,joint2", "--steps", "21")
    r = robot("planar-2r")
    for p in data["scan"]["points"]:
        assert isinstance(p["lost_direction"], str) and isinstance(p["null_motion"], str)  # kept
        u, v = p["lost_direction_vector"], p["null_motion_vector"]
        assert list(u) == ["vx", "vy"] and list(v) == ["joint1", "joint2"]
        assert np.linalg.norm(list(u.values())) == pytest.approx(1.0)
        J = planar_jacobian(*p["q"])  # closed form, not our Jacobian
        assert np.linalg.norm(J @ np.array(list(v.values()))) < 1e-8  # the motion moves nothing
        assert np.linalg.norm(np.array(list(u.values())) @ J) < 1e-8  # the direction cannot be moved
        assert r.singularity(p["q"]).singular


def test_the_condition_number_of_an_exact_singularity_is_inf_everywhere(capsys, tmp_path):
    data = run_json(capsys, "singularity", "planar-2r", "--q", "0.3,0")
    assert data["condition_number"] is None and data["inverse_condition"] == 0  # JSON: null = infinite
    code, text, _ = run(capsys, "singularity", "planar-2r", "--q", "0.3,0")
    assert code == 0 and "condition number : inf" in text and "e+1" not in text
    iv = run_json(capsys, "inverse-velocity", "planar-2r", "--q", "0.3,0", "--twist", "0,0.1")
    assert iv["condition_number"] is None
    out = tmp_path / "s.npz"
    assert run(capsys, "sweep", "planar-2r", "--grid", "joint1=0:1:2,joint2=-pi:pi:3", "--out", out)[0] == 0
    with np.load(out) as d:
        singular = np.abs(np.sin(d["q"][:, 1])) < 1e-12  # θ2 = -π, 0, π: all singular (det = l1 l2 sin θ2)
        assert np.all(np.isinf(d["condition"][singular])) and np.all(d["rank"][singular] == 1)


def test_round_off_and_negative_zero_are_not_shown(capsys):
    code, text, _ = run(capsys, "jacobian", "planar-2r", "--q", "1e-11,0")
    assert code == 0
    table = text.split("\n\n", 1)[1]
    assert "e-12" not in table and "e-11" not in table and "-0 " not in table and "-0\n" not in table
    data = run_json(capsys, "jacobian", "planar-2r", "--q", "1e-11,0")
    assert data["matrix"][0][0] == pytest.approx(-0.8 * np.sin(1e-11), rel=1e-9)  # JSON keeps it
    assert render.vector([0.3, 4.9e-12, -0.0]) == "(0.3, 0, 0)"
    assert render.vector([4.9e-12, 5e-13]) == "(4.9e-12, 0)"  # alone, a small value is not round-off


def test_analyze_reports_the_joints_that_move_the_frame_on_a_tree(capsys, robot):
    r = robot("baxter")
    chain = {j.name for j in r.chain_joints("left_hand_link")}
    data = run_json(capsys, "analyze", "baxter", "--frame", "left_hand_link")
    assert data["audit"]["n"] == 17  # the model's joints, as before
    assert data["audit"]["moving_joints"] == [j for j in r.joint_names if j in chain]
    assert data["singularity"]["case"] == "redundant" and len(data["singularity"]["moving_joints"]) == 7


# ------------------------------------------------------------------ issue 23, part B
@pytest.mark.parametrize("n", [0, -3, 1_000_001])
def test_a_bad_scan_size_names_the_scan_flag(capsys, n):
    code, _, err = run(capsys, "singularity", "planar-2r", f"--scan={n}")
    assert code == 1 and err.count("\n") == 1, err
    assert err.startswith("jacserve singularity: error: --scan: ") and "--samples" not in err, err
    assert "between 1 and 1000000" in err and f"got {n}" in err, err
    code, _, err = run(capsys, "check", "planar-2r", "--samples", "0")  # check's flag stays --samples
    assert code == 1 and "--samples" in err and "--scan" not in err, err


@pytest.mark.parametrize("spec", ["folder", "folder/", "./folder"])
def test_a_directory_as_model_says_it_is_one_and_what_model_may_be(capsys, tmp_path, monkeypatch, spec):
    folder = tmp_path / "folder"
    folder.mkdir()
    (folder / "arm.urdf").write_text((MODELS / "planar_2r.urdf").read_text())
    monkeypatch.chdir(tmp_path)
    for command in ("info", "jacobian"):
        code, _, err = run(capsys, command, spec)
        assert code == 1 and err.count("\n") == 1, err
        assert f"{spec} is a directory" in err and "no such URDF file" not in err, err
        assert "URDF or .xacro file" in err and "jacserve models" in err and "arm.urdf" in err, err


def test_a_directory_named_like_a_model_does_not_hide_the_model(capsys, tmp_path, monkeypatch):
    (tmp_path / "planar-2r").mkdir()
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "info", "planar-2r")
    assert code == 0 and "n = 2 joints" in out, err
