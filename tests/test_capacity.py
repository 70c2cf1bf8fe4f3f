"""Force capacity from the effort limits: the 2R arm by hand, linear programs solved here (SciPy),
the polytope's vertices and the ellipsoid inside it, models without effort limits, CLI and service."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
from scipy.optimize import linprog

import jacserve
from jacserve.cli import main
from jacserve.core.errors import UnsupportedModelError
from test_service_support import assert_error, client

from helpers import assert_close

MODELS = ("planar-2r", "planar-3r", "cylindrical-rpp", "spherical-wrist-6r", "ur5", "panda")


def _effort(r):
    return np.array([r.urdf.joint(name).effort for name in r.joint_names], dtype=float)


def _Jv(r, q, frame=None):
    """The linear rows of the conventional Jacobian, from the native implementation (not Pinocchio)."""
    return r.native.jacobian(np.asarray(q, float), frame or r.default_frame, "conventional")[:3]


def _lp_max_force(A, tau_max, d):
    """max s subject to -tau_max <= s A d <= tau_max, s >= 0."""
    a = (A @ d).reshape(-1, 1)
    res = linprog([-1.0], A_ub=np.vstack((a, -a)), b_ub=np.r_[tau_max, tau_max], bounds=[(0, None)])
    assert res.status == 0, res.message
    return res.x[0]


def _lp_support(A, tau_max, c):
    """max cᵀ f subject to |A f| <= tau_max."""
    res = linprog(-c, A_ub=np.vstack((A, -A)), b_ub=np.r_[tau_max, tau_max], bounds=[(None, None)] * c.size)
    assert res.status == 0, res.message
    return -res.fun


def test_planar_2r_by_hand():
    """At θ = (0, π/2): J_v = [[-l2, -l2], [l1, 0]] (l1 = 0.5, l2 = 0.3), τ_max = (50, 30) N·m.

    τ1 = -0.3 fx + 0.5 fy, τ2 = -0.3 fx. Along x: τ = s (-0.3, -0.3): s = min(50, 30)/0.3 = 100 N by
    joint2. Along y: τ = s (0.5, 0): s = 50/0.5 = 100 N by joint1. Vertices: |fx| <= 100 and
    |-0.3 fx + 0.5 fy| <= 50: (±100, …) with fy = (±50 + 0.3 fx)/0.5. Weakest: joint1's row
    (-0.3, 0.5), 50/|(-0.3, 0.5)| = 85.749 N along (-0.3, 0.5)/0.583.
    """
    r = jacserve.load("planar-2r")
    q = [0.0, np.pi / 2]
    x = r.force_capacity(q, direction=[1, 0, 0])
    assert x.max_force == pytest.approx(100.0, rel=1e-12) and x.limiting_joint == "joint2"
    assert_close(x.tau_at_max, [-30.0, -30.0], 1e-12)
    y = r.force_capacity(q, direction=[0, 2, 0])  # not unit: normalised
    assert y.max_force == pytest.approx(100.0, rel=1e-12) and y.limiting_joint == "joint1"
    assert_close(y.direction, [0, 1, 0], 1e-15)
    weakest = r.force_capacity(q)
    assert weakest.along == "weakest" and weakest.limiting_joint == "joint1"
    assert weakest.max_force == pytest.approx(50 / np.hypot(0.3, 0.5), rel=1e-12)
    assert_close(weakest.direction, np.array([-0.3, 0.5, 0]) / np.hypot(0.3, 0.5), 1e-12)
    assert weakest.force_labels == ("fx", "fy")
    expected = {(100.0, 160.0), (100.0, -40.0), (-100.0, 40.0), (-100.0, -160.0)}
    got = {tuple(np.round(v, 9)) for v in weakest.polytope_vertices}
    assert got == expected
    angles = np.unwrap(np.arctan2(weakest.polytope_vertices[:, 1], weakest.polytope_vertices[:, 0]))
    assert np.all(np.diff(angles) > 0)  # counter-clockwise


@pytest.mark.parametrize("name", MODELS)
def test_max_force_along_a_direction_is_the_lp_optimum(robot, rng, name):
    r = robot(name)
    for _ in range(5):
        q = r.random_configurations(1, rng)[0]
        d = rng.normal(size=3)
        res = r.force_capacity(q, direction=d)
        A = _Jv(r, q).T
        s = _lp_max_force(A, _effort(r), d / np.linalg.norm(d))
        assert res.max_force == pytest.approx(s, rel=1e-7)
        # The limiting joint is at its limit; no joint is past its own.
        tau = res.tau_at_max
        i = r.joint_names.index(res.limiting_joint)
        assert abs(tau[i]) == pytest.approx(_effort(r)[i], rel=1e-9)
        assert np.all(np.abs(tau) <= _effort(r) * (1 + 1e-9))


@pytest.mark.parametrize("name", MODELS)
def test_polytope_vertices_give_the_lp_support(robot, rng, name):
    r = robot(name)
    q = r.random_configurations(1, rng)[0]
    res = r.force_capacity(q)
    idx = {"fx": 0, "fy": 1, "fz": 2}
    A = _Jv(r, q)[[idx[label] for label in res.force_labels]].T
    V = res.polytope_vertices
    assert V is not None and V.shape[1] == len(res.force_labels)
    assert np.all(np.abs(V @ A.T) <= _effort(r) * (1 + 1e-9))  # every vertex is feasible
    for _ in range(10):
        c = rng.normal(size=len(res.force_labels))
        assert float(np.max(V @ c)) == pytest.approx(_lp_support(A, _effort(r), c), rel=1e-7)
    # The weakest direction's force is the largest ball about the origin inside the polytope.
    res_lp = linprog(
        [0.0] * len(res.force_labels) + [-1.0],
        A_ub=np.vstack(
            [np.r_[s * row, np.linalg.norm(row)] for row in A for s in (1, -1) if np.linalg.norm(row) > 0]
        ),
        b_ub=[t for row, t in zip(A, _effort(r)) for _ in (1, -1) if np.linalg.norm(row) > 0],
        bounds=[(0, 0)] * len(res.force_labels) + [(0, None)],
    )
    assert res.max_force == pytest.approx(-res_lp.fun, rel=1e-7)


@pytest.mark.parametrize("name", ("planar-2r", "ur5", "panda"))
def test_ellipsoid_is_inside_the_polytope(robot, rng, name):
    r = robot(name)
    q = r.random_configurations(1, rng)[0]
    res = r.force_capacity(q)
    idx = {"fx": 0, "fy": 1, "fz": 2}
    A = _Jv(r, q)[[idx[label] for label in res.force_labels]].T
    e = res.ellipsoid
    assert e.rows == res.force_labels
    for _ in range(20):  # points on the ellipsoid's surface: |W⁻¹ J_vᵀ f| = 1, so each |τ_i| <= τ_max_i
        u = rng.normal(size=len(e.lengths))
        u /= np.linalg.norm(u)
        f = e.axes.T @ (e.lengths * u)
        tau = A @ f
        assert np.linalg.norm(tau / _effort(r)) == pytest.approx(1.0, rel=1e-9)
        assert np.all(np.abs(tau) <= _effort(r) * (1 + 1e-9))


def test_singular_configuration_unbounded_polytope():
    """Stretched out along x (θ2 = 0, θ1 = 0): a force along x needs no torque at all."""
    r = jacserve.load("planar-2r")
    res = r.force_capacity([0.0, 0.0], direction=[1, 0, 0])
    assert res.max_force == float("inf") and res.limiting_joint is None
    assert res.polytope_vertices is None and any("unbounded" in n for n in res.notes)
    data = res.to_dict()
    assert data["max_force"] is None and data["polytope_vertices"] is None


_NO_EFFORT = (
    "<robot name='weak'><link name='a'/><link name='b'/><link name='c'/>"
    "<joint name='j1' type='revolute'><parent link='a'/><child link='b'/><axis xyz='0 0 1'/>"
    "<limit lower='-1' upper='1' effort='0' velocity='1'/></joint>"
    "<joint name='j2' type='continuous'><parent link='b'/><child link='c'/><axis xyz='0 0 1'/>"
    "<origin xyz='0.5 0 0'/></joint></robot>"
)


def test_model_without_effort_limits_names_the_joints(tmp_path, capsys):
    r = jacserve.load_urdf(_NO_EFFORT)
    with pytest.raises(UnsupportedModelError, match=r"j1, j2 have no positive <limit effort>"):
        r.force_capacity([0.1, 0.2])
    path = tmp_path / "weak.urdf"
    path.write_text(_NO_EFFORT)
    assert main(["statics", str(path), "--q", "0.1,0.2", "--capacity"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "j1, j2" in err and "effort" in err


def test_cli_capacity_json_and_rules(capsys):
    argv = ["statics", "planar-2r", "--q", "0,pi/2", "--capacity"]
    assert main([*argv, "--direction", "1,0,0", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("max_force", "limiting_joint", "direction", "polytope_vertices", "ellipsoid", "warnings"):
        assert key in data
    assert data["max_force"] == pytest.approx(100.0) and data["limiting_joint"] == "joint2"
    assert main([*argv, "--wrench", "1,0,0,0,0,0"]) == 1
    assert "--wrench" in capsys.readouterr().err
    assert (
        main(["statics", "planar-2r", "--q", "0,1", "--wrench", "1,0,0,0,0,0", "--direction", "1,0,0"]) == 1
    )
    assert "--direction" in capsys.readouterr().err
    assert main([*argv, "--direction", "0,0,0"]) == 1
    assert "--direction" in capsys.readouterr().err
    panda = ["statics", "panda", "--q", "0.3,-0.3,0.5,-2.2,0.4,2,0.8", "--capacity", "--direction", "0,0,-1"]
    assert main([*panda, "--crosscheck", "--json"]) == 0
    check = json.loads(capsys.readouterr().out)["crosscheck"]
    assert check["passed"] and check["compared"] == "Pinocchio vs native"


def test_service_capacity(tmp_path):
    with client(tmp_path, workers=1) as api:
        model = api.post("/v1/models", json={"name": "planar-2r"}).json()
        url = f"/v1/models/{model['id']}/statics"
        r = api.post(url, json={"q": [0.0, np.pi / 2], "capacity": True, "direction": [0, 1, 0]})
        assert r.status_code == 200, r.text
        body = r.json()
        assert body["max_force"] == pytest.approx(100.0) and body["limiting_joint"] == "joint1"
        assert body["warnings"] == []
        both = api.post(url, json={"q": [0.0, 1.0], "capacity": True, "wrench": [1, 0, 0, 0, 0, 0]})
        assert_error(both, 422)
        batch = api.post(url, json={"q": [[0.0, 1.0], [0.3, 1.2]], "capacity": True})
        assert batch.status_code == 200 and len(batch.json()["results"]) == 2


def test_report_draws_the_polygon_of_the_planar_arm(robot):
    from jacserve.present import capacity_plot
    from jacserve.present import report as html_report
    from jacserve.usecases.analyze import analyze

    r = robot("planar-2r")
    q = np.array([0.0, np.pi / 2])
    _, data = html_report.build(r, analyze(r, q), steps=21)
    polygon, ellipse = data["capacity"]["outlines"]["xy"]
    # The hand-computed vertices of test_planar_2r_by_hand, counter-clockwise from the drawn hull.
    assert {tuple(np.round(v, 9)) for v in polygon} == {
        (100.0, 160.0),
        (100.0, -40.0),
        (-100.0, 40.0),
        (-100.0, -160.0),
    }
    assert all(_cross_ok(polygon))
    # The drawn ellipse lies inside the polygon: each joint torque within its limit.
    A = _Jv(r, q)[:2].T
    assert np.all(np.abs(ellipse @ A.T) <= _effort(r) * (1 + 1e-9))
    assert (
        capacity_plot.report_figure(jacserve.load_urdf(_NO_EFFORT), np.array([0.1, 0.2]), "c", None) is None
    )


def _cross_ok(P):
    """Each consecutive turn of a counter-clockwise convex polygon is to the left."""
    for k in range(len(P)):
        o, a, b = P[k], P[(k + 1) % len(P)], P[(k + 2) % len(P)]
        yield (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]) > 0


def test_check_covers_the_capacity_and_says_when_it_cannot(monkeypatch):
    from jacserve.verify.crosscheck import check

    report = check(jacserve.load("planar-3r"), samples=3)
    names = {q.name for q in report.quantities}
    assert {"capacity_lp", "manipulability_gradient"} <= names and report.passed and report.warnings == []
    weak = check(jacserve.load_urdf(_NO_EFFORT), samples=2)
    assert "capacity_lp" not in {q.name for q in weak.quantities}
    assert any("no effort limits" in w for w in weak.warnings)
    # The linear programs are solved through their duals (verify/polytope_lp.py), not by SciPy: a
    # check without SciPy still compares the capacity (on main it skipped it, with a warning).
    monkeypatch.setitem(sys.modules, "scipy.optimize", None)  # as if SciPy were not installed
    without = check(jacserve.load("planar-3r"), samples=2)
    assert "capacity_lp" in {q.name for q in without.quantities}
    assert without.passed and without.warnings == []
