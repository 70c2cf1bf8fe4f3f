"""``jacserve check`` on mobile manipulators of the shape of rtb-data's frankie (issue 23).

Two fixtures under tests/fixtures/: ``mobile_gripper.urdf`` (a turning base on a legal 5 km rail
under a small arm with a mimic two-finger gripper and an effort-less camera mast) and
``placeholder_base.urdf`` (the same with frankie's ±999999 "no limit" placeholders on the base's
revolute and prismatic joints). Every number checked comes from an independent source: linear
programs solved here on the native Jacobian, the numerical policy's sampling ranges, or the
cross-check's own comparisons against finite differences and Pinocchio's other algorithms.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

import jacserve
from jacserve.analysis.capacity import polytope_vertices
from jacserve.core import numerics
from jacserve.core.results import Quantity
from jacserve.verify import crosscheck

from helpers import run_cli

FIXTURES = Path(__file__).parent / "fixtures"
MOBILE = FIXTURES / "mobile_gripper.urdf"
PLACEHOLDER = FIXTURES / "placeholder_base.urdf"
FD_QUANTITIES = ("jacobian_fd", "jacobian_dot_fd", "manipulability_gradient", "capacity_lp")


def _lp_support(A, tau_max, c):
    """max cᵀ f subject to |A f| <= tau_max, on the raw rows (no normalisation)."""
    res = linprog(-c, A_ub=np.vstack((A, -A)), b_ub=np.r_[tau_max, tau_max], bounds=[(None, None)] * c.size)
    assert res.status == 0, res.message
    return -res.fun


def test_placeholder_limits_of_a_mobile_base_are_unlimited_and_sampled_by_the_policy(capsys):
    r = jacserve.load(str(PLACEHOLDER))
    for name in ("base_yaw", "base_drive"):  # a revolute and a prismatic joint, both at ±999999
        joint = r.joints[r.joint_names.index(name)]
        assert joint.lower is None and joint.upper is None
        assert any(
            n.startswith(f"joint {name!r}: limits [-999999, 999999] are placeholders") for n in r.urdf.notes
        )
    L = r.characteristic_length(None)
    assert L < 10.0  # the ±999999 stroke is not a travel of the arm
    lo, hi = r.sampling_range()
    yaw, drive = r.joint_names.index("base_yaw"), r.joint_names.index("base_drive")
    assert (lo[yaw], hi[yaw]) == (-numerics.UNLIMITED_ANGLE, numerics.UNLIMITED_ANGLE)
    assert (lo[drive], hi[drive]) == (-L, L)
    Q = r.random_configurations(500, np.random.default_rng(0))
    assert np.all(np.abs(Q[:, yaw]) <= np.pi) and np.all(np.abs(Q[:, drive]) <= L)
    code, out, _ = run_cli(capsys, "info", str(PLACEHOLDER))
    assert code == 0
    rows = {line.split()[0]: line for line in out.splitlines() if line.startswith("base_")}
    assert "unlimited" in rows["base_yaw"] and "unlimited" in rows["base_drive"]
    assert "note: joint 'base_drive': limits [-999999, 999999] are placeholders" in out


@pytest.mark.parametrize("path", [PLACEHOLDER, MOBILE], ids=["placeholder", "rail"])
def test_check_passes_on_a_mobile_gripper_and_compares_the_capacity_where_it_exists(path):
    report = crosscheck.check(jacserve.load(str(path)), samples=6)
    failed = [q.name for q in report.quantities if not q.passed]
    assert report.passed, failed
    assert set(report.frames) == {"left_finger", "right_finger", "camera_link"}
    names = {q.name for q in report.quantities}
    assert "capacity_lp" in names  # compared on the fingers, though the camera mast has no effort limit
    assert report.warnings == ["capacity_lp not checked at camera_link: no effort limits on the chain"]


def test_check_cli_passes_on_the_placeholder_base(capsys):
    code, out, err = run_cli(capsys, "check", str(PLACEHOLDER), "--samples", "3")
    assert code == 0 and "internal error" not in err
    assert out.rstrip().endswith("passed")


@pytest.mark.parametrize(
    "path,drive",
    [(MOBILE, 4000.0), (MOBILE, -4900.0), (PLACEHOLDER, 999_999.0), (PLACEHOLDER, -6e5)],
    ids=["rail-4000", "rail-4900", "unlimited-999999", "unlimited-6e5"],
)
def test_the_polytope_of_a_base_far_from_its_axis_is_the_lp_polytope(path, drive):
    """Driven far along the rail (legal q: within ±5 km, or anywhere on the unlimited drive) the base
    yaw's row of J_vᵀ is 1e4 to 1e7 times the wrist's: every vertex is feasible and the vertices'
    support along any direction is the linear program's optimum (frankie's 'zero-size array')."""
    r = jacserve.load(str(path))
    rng = np.random.default_rng(3)
    for q in r.random_configurations(4, rng):
        q[r.joint_names.index("base_drive")] = drive
        res = r.force_capacity(q, frame="left_finger")
        held = np.isfinite(res.effort_limits)
        A = r.native.jacobian(q, "left_finger", "conventional")[:3, held].T
        tau = res.effort_limits[held]
        norms = np.linalg.norm(A, axis=1)
        assert norms.max() / norms.min() > 1e4  # the structure the old enumeration lost vertices on
        V = res.polytope_vertices
        assert V is not None and len(V) >= 8
        assert np.all(np.abs(V @ A.T) <= tau + 1e-9 * np.abs(V).max() * norms)  # feasible
        for _ in range(5):
            c = rng.normal(size=3)
            assert float(np.max(V @ c)) == pytest.approx(_lp_support(A, tau, c), rel=1e-7)


def test_polytope_vertices_of_rows_of_very_different_scale():
    """A cube |f_k| <= 1 N written with rows scaled by 1e6, 1 and 1e-3 (limits scaled alike)."""
    scales = np.array([1e6, 1.0, 1e-3])
    V = polytope_vertices(np.diag(scales), scales * 1.0)
    assert V is not None and len(V) == 8
    assert {tuple(np.round(v, 9)) for v in V} == {
        (x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)
    }


def _with_large_q(r, joint: str, value: float):
    """``r`` whose sampled configurations put ``joint`` (unlimited) at about ±``value`` (legal)."""
    sample = r.random_configurations

    def large(count, rng):
        Q = sample(count, rng)
        Q[:, r.joint_names.index(joint)] += value * np.where(np.arange(count) % 2, 1.0, -1.0)
        return Q

    r.random_configurations = large
    return r


@pytest.mark.parametrize(
    "path,joint,value",
    [
        (MOBILE, "base_yaw", 1e4),  # a continuous joint at 1e4 rad
        (MOBILE, "base_yaw", 1e6),
        (PLACEHOLDER, "base_yaw", 999_999.0),  # frankie's q, on joints now read as unlimited
        (PLACEHOLDER, "base_drive", 999_999.0),
    ],
    ids=["continuous-1e4", "continuous-1e6", "yaw-999999", "drive-999999"],
)
def test_a_large_legal_q_passes_the_finite_difference_and_lp_comparisons(path, joint, value):
    r = _with_large_q(jacserve.load(str(path)), joint, value)
    report = crosscheck.check(r, samples=4)
    by_name = {q.name: q for q in report.quantities}
    assert all(by_name[name].passed for name in FD_QUANTITIES), {
        n: by_name[n].max_scaled_error for n in FD_QUANTITIES
    }
    assert report.passed


def test_the_scale_of_a_finite_difference_is_max_1_reference_at_an_ordinary_q(robot, rng):
    """Round-off only widens a comparison where it matters: at |q| <= pi on UR5 and Panda the
    finite-difference scale is max(1, |J|), as before."""
    for name in ("ur5", "panda"):
        r = robot(name)
        for q in r.random_configurations(5, rng):
            st = r.state(q)
            J = r.jacobian(q).matrix
            assert crosscheck._jacobian_fd_scale(r, st, r.default_frame, J) == max(1.0, np.abs(J).max())


def test_the_finite_difference_jacobian_divides_by_the_step_taken():
    """A continuous joint at 1e6 rad: q ± 1e-6 are not 2e-6 apart in floating point; the
    difference still gives the unit column of a planar joint's angular row."""
    r = jacserve.load(str(MOBILE))
    q = r.neutral()
    q[r.joint_names.index("base_yaw")] = 1e6 + 0.3
    J = crosscheck.finite_difference_jacobian(r, q, "left_finger")
    assert J[5, r.joint_names.index("base_yaw")] == pytest.approx(1.0, abs=1e-9)  # wz of a z axis


def test_a_nan_comparison_is_kept_and_fails():
    quantity = Quantity("x", "test", 1e-9)
    quantity.add([0.0], [0.0])
    quantity.add([float("nan")], [0.0])
    quantity.add([1e-12], [0.0])
    assert np.isnan(quantity.max_scaled_error) and not quantity.passed
