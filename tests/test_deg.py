"""``--deg`` on every command that has it: angles (and their rates) read in degrees and shown so,
the JSON in SI radians. Every number is checked against the seed 2R arm's closed forms with the
degrees converted by numpy, or against the same command given radians."""

from __future__ import annotations

import json

import numpy as np
import pytest

from jacserve.cli.main import get_argument_parser

from helpers import assert_close, run_cli

L1, L2 = 0.5, 0.3


def run(capsys, *argv):
    code, out, err = run_cli(capsys, *argv)
    assert code == 0, err
    return out


def run_json(capsys, *argv):
    return json.loads(run(capsys, *argv, "--json"))


def J2(t1, t2):
    """The 2R arm's rows vx, vy (closed form)."""
    s1, c1, s12, c12 = np.sin(t1), np.cos(t1), np.sin(t1 + t2), np.cos(t1 + t2)
    return np.array([[-L1 * s1 - L2 * s12, -L2 * s12], [L1 * c1 + L2 * c12, L2 * c12]])


def J2_dot(t1, t2, d1, d2):
    """d/dt of :func:`J2` along (θ̇1, θ̇2), by hand."""
    s1, c1, s12, c12 = np.sin(t1), np.cos(t1), np.sin(t1 + t2), np.cos(t1 + t2)
    d12 = d1 + d2
    return np.array(
        [
            [-L1 * c1 * d1 - L2 * c12 * d12, -L2 * c12 * d12],
            [-L1 * s1 * d1 - L2 * s12 * d12, -L2 * s12 * d12],
        ]
    )


Q_DEG, QD_DEG, QDD_DEG = (30.0, 60.0), (10.0, -20.0), (5.0, 15.0)
Q, QD, QDD = np.deg2rad(Q_DEG), np.deg2rad(QD_DEG), np.deg2rad(QDD_DEG)
ARGS = ("--q", "30,60", "--deg")


def test_every_command_with_a_q_has_deg():
    parser = get_argument_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices
    with_q = [name for name, p in sub.items() if any(a.dest == "q" for a in p._actions)]
    assert {"analyze", "sweep", "jacobian-dot", "acceleration", "inverse-acceleration"} <= set(with_q)
    lacking = [name for name in with_q if not any(a.dest == "deg" for a in sub[name]._actions)]
    assert lacking == []  # view too: its --q and sliders in degrees (tests/test_view.py)


def test_analyze_converts_q_and_qdot_and_shows_degrees(capsys):
    data = run_json(capsys, "analyze", "planar-2r", *ARGS, "--qdot", "10,-20")
    assert_close(data["q"], Q, 1e-15, "q in rad")
    assert_close(data["velocity"]["qdot"], QD, 1e-15, "qdot in rad/s")
    assert_close(data["velocity"]["twist"][:2], J2(*Q) @ QD, 1e-12, "twist = J q̇ (closed form)")
    assert "rad" in data["units"]
    text = " ".join(run(capsys, "analyze", "planar-2r", *ARGS, "--qdot", "10,-20").split())
    assert "analysis at q = (30, 60) [deg|m]" in text
    assert "qdot = (10, -20) [deg/s | m/s]" in text
    assert "[-180, 180]" in text  # the limits ±π, in degrees
    # The nearest singularity along joint2 alone is θ2 = 0 (det J = l1 l2 sin θ2), 60° away.
    lines = run(capsys, "analyze", "planar-2r", *ARGS).splitlines()
    row = next(line for line in lines if line.startswith("joint2 ") and "boundary" in line)
    assert row.split()[1:3] == ["0", "-60"]


def test_sweep_converts_grid_and_q(tmp_path, capsys):
    out = tmp_path / "s.npz"
    # joint1 held at 30° (--q), joint2 swept over 0..180° in 5 points.
    data = run_json(
        capsys, "sweep", "planar-2r", "--deg", "--q", "30,0", "--grid", "joint2=0:180:5", "--out", out
    )
    assert data["configurations"] == 5
    saved = np.load(out)
    assert_close(saved["q"][:, 0], np.full(5, np.pi / 6), 1e-15, "held joint in rad")
    assert_close(saved["q"][:, 1], np.linspace(0, np.pi, 5), 1e-15, "grid in rad")
    w = np.abs(L1 * L2 * np.sin(saved["q"][:, 1]))  # |det J| of the 2R arm
    assert_close(saved["manipulability"], w, 1e-12, "manipulability = |l1 l2 sin θ2|")
    # The same sweep given radians writes the same configurations.
    again = tmp_path / "r.npz"
    run(capsys, "sweep", "planar-2r", "--q", "pi/6,0", "--grid", "joint2=0:pi:5", "--out", again)
    assert_close(np.load(again)["q"], saved["q"], 1e-15, "deg vs rad")
    text = run(capsys, "sweep", "planar-2r", "--deg", "--grid", "joint1=0:90:3,joint2=0:180:5", "--out", out)
    assert "q [deg|m]" in text and "(0, 180)" in text


def test_second_order_commands_convert_rates_and_accelerations(capsys):
    dot = run_json(capsys, "jacobian-dot", "planar-2r", *ARGS, "--qdot", "10,-20")
    assert_close(dot["matrix"][:2], J2_dot(*Q, *QD), 1e-10, "J̇ (closed form)")
    acc = run_json(capsys, "acceleration", "planar-2r", *ARGS, "--qdot", "10,-20", "--qddot", "5,15")
    expected = J2(*Q) @ QDD + J2_dot(*Q, *QD) @ QD
    assert_close(acc["acceleration"][:2], expected, 1e-10, "a = J q̈ + J̇ q̇ (closed form)")
    a = np.array([0.1, -0.2])
    inv = run_json(
        capsys, "inverse-acceleration", "planar-2r", *ARGS, "--qdot", "10,-20", "--acceleration", "0.1,-0.2"
    )
    qdd = np.linalg.solve(J2(*Q), a - J2_dot(*Q, *QD) @ QD)
    assert_close(inv["qddot"], qdd, 1e-10, "q̈ = J⁻¹ (a - J̇ q̇), in rad/s²")
    text = run(
        capsys, "inverse-acceleration", "planar-2r", *ARGS, "--qdot", "10,-20", "--acceleration", "0.1,-0.2"
    )
    assert "q = (30, 60) [deg|m]" in text and "qddot [deg/s² | m/s²]" in text
    row = next(line for line in text.splitlines() if line.startswith("joint1 "))
    assert float(row.split()[1]) == pytest.approx(np.rad2deg(qdd[0]), rel=1e-5)
    text = run(capsys, "acceleration", "planar-2r", *ARGS, "--qdot", "10,-20", "--qddot", "5,15")
    assert "qdot = (10, -20) [deg/s | m/s]" in text and "qddot = (5, 15) [deg/s² | m/s²]" in text


def test_inverse_statics_header_shows_degrees(capsys):
    text = run(capsys, "statics", "planar-2r", *ARGS, "--tau", "1,0.5")
    assert "q = (30, 60) [deg|m]" in text


def test_the_report_provenance_repeats_deg(tmp_path, capsys):
    page = tmp_path / "r.html"
    run(capsys, "analyze", "planar-2r", *ARGS, "--report", page)
    html = page.read_text(encoding="utf-8")
    assert "--q 30,60" in html and "--deg" in html  # the command as given: its q is in degrees
