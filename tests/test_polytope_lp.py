"""The capacity check's linear programs, solved through their duals (verify/polytope_lp.py).

Every optimum is compared with SciPy's HiGHS (``scipy.optimize.linprog``, the test extra), an
independent solver, on random polytopes: rows of very different scale, zero rows, rank-deficient
rows with the direction inside or outside their span (bounded / unbounded), one to three force
components. The check itself must be able to fail: a polytope that lost its best vertex is caught.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import linprog

import jacserve
from jacserve.analysis import capacity
from jacserve.core.results import Quantity
from jacserve.verify import derived, polytope_lp


def _highs_support(A, tau_max, c) -> float:
    """``max cᵀ f`` subject to ``|A f| <= tau_max`` by HiGHS (unit rows: its tolerances are absolute)."""
    norms = np.linalg.norm(A, axis=1)
    keep = norms > 0
    A_hat, dist = A[keep] / norms[keep, None], tau_max[keep] / norms[keep]
    res = linprog(-c, A_ub=np.vstack((A_hat, -A_hat)), b_ub=np.r_[dist, dist], bounds=[(None, None)] * c.size)
    if res.status in (2, 3):  # f = 0 is feasible: "infeasible or unbounded" is unbounded
        return float("inf")
    assert res.status == 0, res.message
    return float(-res.fun)


def _random_polytope(rng, d: int, m: int):
    A = rng.normal(size=(m, d)) * 10.0 ** rng.uniform(-3, 3, size=(m, 1))  # rows 1e-3 to 1e3
    return A, rng.uniform(1.0, 100.0, size=m), rng.normal(size=d)


@pytest.mark.parametrize("d", [1, 2, 3])
def test_the_support_is_highs_optimum_on_random_polytopes(d):
    rng = np.random.default_rng(d)
    bounded = unbounded = 0
    for _ in range(150):
        A, tau, c = _random_polytope(rng, d, int(rng.integers(1, 9)))
        if rng.random() < 0.2:
            A[rng.integers(len(A))] = 0.0  # a joint that resists nothing here
        expected = _highs_support(A, tau, c)
        got = polytope_lp.support(A, tau, c)
        if np.isinf(expected):
            unbounded += 1
            assert got == np.inf
        else:
            bounded += 1
            assert got == pytest.approx(expected, rel=1e-8)
    assert bounded >= 50 and (d == 1 or unbounded >= 5)  # both cases met


def test_rank_deficient_rows_bound_only_the_directions_in_their_span():
    rng = np.random.default_rng(7)
    for _ in range(40):
        A, tau, _ = _random_polytope(rng, 3, 5)
        A[:, 2] = 0.7 * A[:, 0] - 1.3 * A[:, 1]  # rank 2: the polytope is a prism, unbounded along one line
        inside = A.T @ rng.normal(size=5)  # in the rows' span: a finite optimum
        assert polytope_lp.support(A, tau, inside) == pytest.approx(_highs_support(A, tau, inside), rel=1e-8)
        outside = np.cross(A[0], A[1])  # normal to the span: unbounded
        assert polytope_lp.support(A, tau, outside) == np.inf == _highs_support(A, tau, outside)
    assert polytope_lp.support(np.zeros((3, 2)), np.ones(3), np.array([1.0, 0.0])) == np.inf
    assert polytope_lp.support(np.zeros((3, 2)), np.ones(3), np.zeros(2)) == 0.0


def test_the_largest_force_along_a_direction_is_highs_optimum():
    rng = np.random.default_rng(11)
    for _ in range(100):
        A, tau, d = _random_polytope(rng, 3, int(rng.integers(1, 8)))
        d /= np.linalg.norm(d)
        a = (A @ d).reshape(-1, 1)
        res = linprog([-1.0], A_ub=np.vstack((a, -a)), b_ub=np.r_[tau, tau], bounds=[(0, None)])
        assert res.status == 0, res.message
        assert derived.lp_max_force(A, tau, d) == pytest.approx(res.x[0], rel=1e-8)
    assert derived.lp_max_force(np.zeros((2, 3)), np.ones(2), np.array([1.0, 0.0, 0.0])) == np.inf


def test_a_polytope_that_lost_its_best_vertex_fails_the_check(monkeypatch):
    r = jacserve.load("ur5")
    q = r.random_configurations(1, np.random.default_rng(0))[0]
    st = r.state(q)
    honest = Quantity("capacity_lp", "", 1e-7)
    assert derived.check_capacity(r, st, r.default_frame, np.random.default_rng(5), honest)
    assert honest.passed and honest.max_abs_error < 1e-9

    real = capacity.polytope_vertices

    def without_the_best(A, tau_max):  # the vertex the check's direction c peaks at, removed
        V = real(A, tau_max)
        c = np.random.default_rng(5).normal(size=(2, 3))[1]  # the check's draws: d, then c
        return np.delete(V, int(np.argmax(V @ c)), axis=0)

    monkeypatch.setattr(capacity, "polytope_vertices", without_the_best)
    broken = Quantity("capacity_lp", "", 1e-7)
    assert derived.check_capacity(r, st, r.default_frame, np.random.default_rng(5), broken)
    assert not broken.passed


def test_check_imports_no_scipy(tmp_path):
    """The capacity check needs no solver: ``jacserve check`` imports no SciPy (on main it imported
    scipy.optimize: 0.3-0.5 s of every check's and every ``analyze``'s start) and still compares
    the capacity (tests/test_cli_startup.py: nor does ``analyze --report``)."""
    probe = (
        "import json, sys\n"
        "from jacserve.verify.crosscheck import check\n"
        "import jacserve\n"
        "report = check(jacserve.load('ur5'), samples=2)\n"
        "json.dump({'names': [q.name for q in report.quantities], 'passed': report.passed,"
        " 'scipy': sorted(m for m in sys.modules if m.split('.')[0] == 'scipy')}, open(sys.argv[1], 'w'))\n"
    )
    out = tmp_path / "found.json"
    done = subprocess.run(
        [sys.executable, "-c", probe, str(out)], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    found = json.loads(out.read_text())
    assert found["scipy"] == [] and "capacity_lp" in found["names"] and found["passed"]
