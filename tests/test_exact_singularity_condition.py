"""The condition number of an exact singularity: ``inf`` in Python and in every text output, ``null``
in every JSON (singularity, inverse velocity and acceleration, analyze and its report, sweep).

The singular configurations are closed forms: the 2R arm at θ2 = 0 (det J = l1 l2 sin θ2) and
UR5's wrist at q5 = 0 (joints 4 and 6 collinear); a regular configuration checks the finite
value against σ_max/σ_min of numpy's SVD of the Jacobian.
"""

from __future__ import annotations

import json
import math
import sys

import numpy as np
import pytest

import jacserve

from helpers import run_cli, words

SINGULAR = {"planar-2r": "0.3,0", "ur5": "0.1,-1.0,1.2,-0.3,0,0.2"}


run = run_cli


@pytest.mark.parametrize("model", SINGULAR)
def test_python_results_hold_inf(model):
    r = jacserve.load(model)
    q = [float(x) for x in SINGULAR[model].split(",")]
    assert r.singularity(q).condition_number == math.inf
    twist = np.full(2 if model == "planar-2r" else 6, 0.1)
    assert r.inverse_velocity(q, twist).condition_number == math.inf
    assert r.inverse_acceleration(q, np.zeros(r.n), twist).condition_number == math.inf
    from jacserve.usecases.analyze import analyze

    assert analyze(r, q).singularity.condition_number == math.inf


@pytest.mark.parametrize("model", SINGULAR)
def test_text_says_inf_and_json_says_null(capsys, model):
    q = SINGULAR[model]
    m = 2 if model == "planar-2r" else 6
    twist = ",".join(["0.1"] * m)
    commands = [
        ["singularity", model, "--q", q],
        ["inverse-velocity", model, "--q", q, "--twist", twist],
        ["inverse-velocity", model, "--q", q, "--twist", twist, "--method", "pinv"],
        ["inverse-acceleration", model, "--q", q, "--qdot", ",".join(["0"] * 6)[: 2 * m - 1]]
        + ["--acceleration", twist],
        ["analyze", model, "--q", q],
    ]
    for argv in commands:
        code, out, err = run(capsys, *argv)
        assert code == 0, err
        line = next(x for x in words(out).split(" · ") if "condition" in x) if "·" in out else out
        assert "condition" in words(out) and "inf (singular)" in words(out), (argv, line)
        assert "e+1" not in out  # no 1.5e+18 from a round-off σ_min
        code, out, _ = run(capsys, *argv, "--json")
        data = json.loads(out)
        block = data["singularity"] if argv[0] == "analyze" else data
        assert block["condition_number"] is None, argv


def test_a_regular_condition_number_is_sigma_max_over_sigma_min(capsys):
    r = jacserve.load("planar-2r")
    q = np.array([0.3, 0.9])
    s = np.linalg.svd(r.jacobian_matrix(q, rows="vx,vy"), compute_uv=False)
    _, out, _ = run(capsys, "singularity", "planar-2r", "--q", "0.3,0.9", "--json")
    assert json.loads(out)["condition_number"] == pytest.approx(s[0] / s[1], rel=1e-12)


def test_sweep_through_a_singularity_reports_an_infinite_max(tmp_path, capsys):
    # θ2 over 0..π in 5 points: two exact singularities (0, π) and three regular points.
    out = tmp_path / "s.npz"
    argv = ["sweep", "planar-2r", "--grid", "joint2=0:pi:5", "--measure", "condition", "--out", out]
    code, text, err = run(capsys, *argv, "--json")
    assert code == 0, err
    cond = json.loads(text)["measures"]["condition"]
    t2 = np.linspace(0, np.pi, 5)[1:4]
    regular = []
    for t in t2:
        s = np.linalg.svd(
            jacserve.load("planar-2r").jacobian_matrix([0.0, t], rows="vx,vy"), compute_uv=False
        )
        regular.append(s[0] / s[1])
    assert cond["min"] == pytest.approx(min(regular), rel=1e-12)
    assert cond["max"] is None  # inf: two of five are singular
    # numpy's linear quantiles of [3 regular values, inf, inf]: the median is the largest regular one.
    assert cond["quantiles"]["0.5"] == pytest.approx(max(regular), rel=1e-12)
    assert cond["quantiles"]["0.95"] is None
    assert np.isinf(np.load(out)["condition"]).sum() == 2
    code, text, _ = run(capsys, *argv)
    row = next(line for line in text.splitlines() if line.startswith("condition "))
    assert row.split()[-1] == "inf"


def test_report_shows_infinity_at_a_singularity(tmp_path, capsys):
    page = tmp_path / "r.html"
    code, _, err = run(capsys, "analyze", "planar-2r", "--q", "0.3,0", "--report", page)
    assert code == 0, err
    html = page.read_text(encoding="utf-8")
    assert "∞" in html and "e+1" not in html.split("<script")[0]


def test_analyze_progress_is_rich_on_a_terminal_and_silent_otherwise(capsys, monkeypatch):
    code, _, err = run(capsys, "analyze", "planar-2r", "--q", "0.3,0.9")
    assert code == 0 and err == ""  # off a terminal: nothing on stderr
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    code, _, err = run(capsys, "analyze", "planar-2r", "--q", "0.3,0.9")
    assert code == 0 and "analyze" in err and "\r\033[K" not in err  # rich's bar, not the old line
    code, out, err = run(capsys, "analyze", "planar-2r", "--q", "0.3,0.9", "--json")
    assert code == 0 and err == "" and json.loads(out)["q"] == [0.3, 0.9]
