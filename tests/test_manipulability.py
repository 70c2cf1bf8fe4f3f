"""The manipulability gradient ∂w/∂q: the kinematic Hessian and the gradient vs finite differences,
the 2R arm's closed form, singular configurations, and the null-space climb on Panda."""

from __future__ import annotations

import json

import numpy as np
import pytest

import jacserve
from jacserve.analysis.manipulability import kinematic_hessian
from jacserve.cli import main
from jacserve.core.errors import InputError

from helpers import assert_close

MODELS = ("planar-2r", "planar-3r", "cylindrical-rpp", "spherical-wrist-6r", "ur5", "panda")
H = 1e-6  # central-difference step [rad or m]


def _mimic_arm():
    """A 3-joint chain whose j2 mimics j1 (multiplier -0.7, offset 0.2): two joint variables."""
    return jacserve.load_urdf(
        "<robot name='m'><link name='a'/><link name='b'/><link name='c'/><link name='d'/>"
        "<joint name='j1' type='revolute'><parent link='a'/><child link='b'/><axis xyz='0 0 1'/>"
        "<origin xyz='0.1 0 0.2' rpy='0.3 0 0'/><limit lower='-2' upper='2' effort='5' velocity='1'/></joint>"
        "<joint name='j2' type='revolute'><parent link='b'/><child link='c'/><axis xyz='0 1 0'/>"
        "<origin xyz='0.4 0 0'/><limit lower='-2' upper='2' effort='5' velocity='1'/>"
        "<mimic joint='j1' multiplier='-0.7' offset='0.2'/></joint>"
        "<joint name='j3' type='prismatic'><parent link='c'/><child link='d'/><axis xyz='1 0 0'/>"
        "<origin xyz='0 0.3 0' rpy='0 0.2 0.1'/><limit lower='-1' upper='1' effort='5' velocity='1'/></joint>"
        "</robot>",
        name="mimic",
    )


def _fd_jacobian_derivative(r, q, frame, expressed_in, b):
    e = np.zeros(r.n)
    e[b] = H
    Jp = r.jacobian_matrix(q + e, frame, "conventional", expressed_in)
    Jm = r.jacobian_matrix(q - e, frame, "conventional", expressed_in)
    return (Jp - Jm) / (2 * H)


def _w_by_det(r, q, frame, rows, expressed_in=None):
    """w = sqrt(det(J Jᵀ)) (or sqrt(det(Jᵀ J)) when m > n) by a determinant, not by the SVD."""
    J = r.jacobian(q, frame, "conventional", expressed_in, rows).matrix
    G = J @ J.T if J.shape[0] <= J.shape[1] else J.T @ J
    return float(np.sqrt(max(0.0, np.linalg.det(G))))


@pytest.mark.parametrize("name", MODELS)
def test_kinematic_hessian_is_the_derivative_of_pinocchios_jacobian(robot, rng, name):
    r = robot(name)
    for _ in range(3):
        q = r.random_configurations(1, rng)[0]
        Hk = kinematic_hessian(r.state(q), r.default_frame)
        for b in range(r.n):
            fd = _fd_jacobian_derivative(r, q, r.default_frame, None, b)
            assert_close(Hk[b], fd, 1e-7, f"{name} ∂J/∂q_{b}")


def test_kinematic_hessian_in_a_moving_frame(robot, rng):
    r = robot("panda")
    q = r.random_configurations(1, rng)[0]
    Hk = kinematic_hessian(r.state(q), r.default_frame, "panda_link4")
    for b in range(r.n):
        fd = _fd_jacobian_derivative(r, q, r.default_frame, "panda_link4", b)
        assert_close(Hk[b], fd, 1e-7, f"∂(ᵏJ)/∂q_{b}")


def test_mimic_joints_hessian_and_gradient(rng):
    r = _mimic_arm()
    assert r.n == 2
    for _ in range(3):
        q = r.random_configurations(1, rng)[0]
        Hk = kinematic_hessian(r.state(q), "d")
        for b in range(r.n):
            assert_close(Hk[b], _fd_jacobian_derivative(r, q, "d", None, b), 1e-7, f"mimic ∂J/∂q_{b}")
        grad = r.manipulability_gradient(q, "d", rows="vx,vy")
        fd = [
            (_w_by_det(r, q + e, "d", "vx,vy") - _w_by_det(r, q - e, "d", "vx,vy")) / (2 * H)
            for e in np.eye(2) * H
        ]
        assert_close(grad, fd, 1e-6, "mimic ∂w/∂q")


@pytest.mark.parametrize(
    ("name", "rows", "expressed_in"),
    [
        ("panda", None, None),  # redundant: 6 rows, 7 joints
        ("panda", "vx,vy,vz", "panda_link3"),  # translation only, in a moving frame
        ("ur5", None, None),  # square
        ("ur5", "linear", None),
        ("cylindrical-rpp", None, None),  # prismatic columns; m = 6 > n = 3: sqrt(det(Jᵀ J))
        ("planar-3r", "vx,vy", None),
        ("spherical-wrist-6r", "wx,wy,wz", None),
    ],
)
def test_gradient_is_the_derivative_of_w(robot, rng, name, rows, expressed_in):
    r = robot(name)
    for _ in range(3):
        q = r.random_configurations(1, rng)[0]
        res = r.singularity(q, rows=rows, expressed_in=expressed_in, gradient=True)
        fd = [
            (
                _w_by_det(r, q + e, None, res.rows, expressed_in)
                - _w_by_det(r, q - e, None, res.rows, expressed_in)
            )
            / (2 * H)
            for e in np.eye(r.n) * H
        ]
        assert res.manipulability == pytest.approx(_w_by_det(r, q, None, res.rows, expressed_in), rel=1e-9)
        assert_close(res.manipulability_gradient, fd, 1e-6, f"{name} rows {rows} ∂w/∂q")


def test_planar_2r_closed_form():
    """w = |det J| = l1 l2 |sin θ2|: ∂w/∂θ1 = 0 and ∂w/∂θ2 = l1 l2 cos θ2 sign(sin θ2)."""
    r = jacserve.load("planar-2r")
    l1, l2 = 0.5, 0.3
    for q in ([0.3, 0.9], [-1.2, 2.5], [2.0, -0.4]):
        grad = r.manipulability_gradient(q)
        expected = [0.0, l1 * l2 * np.cos(q[1]) * np.sign(np.sin(q[1]))]
        assert_close(grad, expected, 1e-12, f"2R ∂w/∂q at {q}")


def test_at_a_singularity_the_gradient_is_undefined(capsys):
    r = jacserve.load("planar-2r")
    res = r.singularity([0.4, 0.0], gradient=True)
    assert res.singular and res.manipulability == pytest.approx(0.0, abs=1e-15)
    assert np.isnan(res.manipulability_gradient).all()
    assert any("not differentiable" in n for n in res.notes)
    assert main(["singularity", "planar-2r", "--q", "0.4,0", "--gradient", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["manipulability_gradient"] == [None, None]


def test_gradient_is_omitted_unless_asked(capsys):
    assert main(["singularity", "ur5", "--q", "0.1,-1,1.2,-0.3,0.8,0.2", "--json"]) == 0
    assert "manipulability_gradient" not in json.loads(capsys.readouterr().out)
    assert main(["singularity", "ur5", "--q", "0.1,-1,1.2,-0.3,0.8,0.2", "--gradient", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    r = jacserve.load("ur5")
    assert len(data["manipulability_gradient"]) == len(data["joints"]) == r.n
    assert_close(
        data["manipulability_gradient"], r.manipulability_gradient([0.1, -1, 1.2, -0.3, 0.8, 0.2]), 1e-12
    )


def _integrate(r, q, twist, steps, dt, **kw):
    """Euler steps of the inverse-velocity solution; the task error J q̇ - twist and w at each step."""
    errors, ws = [], [r.singularity(q).manipulability]
    for _ in range(steps):
        res = r.inverse_velocity(q, twist, method="pinv", **kw)
        J = r.jacobian_matrix(q)
        errors.append(float(np.max(np.abs(J @ res.qdot - twist))))
        q = q + dt * res.qdot
        ws.append(r.singularity(q).manipulability)
    return np.array(errors), np.array(ws), res


def test_null_space_climb_on_panda_raises_w_and_keeps_the_task():
    r = jacserve.load("panda")
    q0 = np.array([0.3, -0.3, 0.5, -2.2, 0.4, 2.0, 0.8])  # off the symmetric pose, where ∂w/∂q ⟂ N
    # No task motion: the joints move in the null space only, up the gradient of w.
    errors, ws, res = _integrate(r, q0, np.zeros(6), 8, 0.05, secondary="manipulability", gain=2.0)
    assert res.secondary_objective == "manipulability"
    assert np.all(errors <= 1e-10), errors
    assert np.all(np.diff(ws) > 0), ws
    # A task motion: J q̇ is still the commanded twist, and w ends higher than without the climb.
    twist = np.array([0.05, -0.02, 0.03, 0.0, 0.1, 0.0])
    errors, climbed, _ = _integrate(r, q0, twist, 8, 0.05, secondary="manipulability", gain=2.0)
    assert np.all(errors <= 1e-10), errors
    _, plain, _ = _integrate(r, q0, twist, 8, 0.05)
    assert climbed[-1] > plain[-1]


def test_secondary_manipulability_is_the_projected_gradient(robot, rng):
    r = robot("panda")
    q = r.random_configurations(1, rng)[0]
    res = r.inverse_velocity(q, np.zeros(6), secondary="manipulability", gain=0.5)
    N = res.null_space  # orthonormal rows spanning the null space
    assert_close(res.secondary, N.T @ (N @ (0.5 * r.manipulability_gradient(q))), 1e-12)


def test_secondary_errors():
    r = jacserve.load("panda")
    q = np.zeros(7)
    with pytest.raises(InputError, match="manipulability"):
        r.inverse_velocity(q, np.zeros(6), secondary="manip")
    with pytest.raises(InputError, match="gain"):
        r.inverse_velocity(q, np.zeros(6), gain=2.0)
    with pytest.raises(InputError, match="gain"):
        r.inverse_velocity(q, np.zeros(6), secondary="manipulability", gain=-1.0)


def test_cli_secondary_manipulability(capsys):
    q = "0,-0.3,0,-2.2,0,2,0.8"
    argv = ["inverse-velocity", "panda", "--q", q, "--twist", "0,0,0,0,0,0", "--secondary", "manipulability"]
    assert main([*argv, "--gain", "0.5", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["secondary_objective"] == "manipulability" and len(data["secondary"]) == 7
    assert main([*argv[:-1], "sideways"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--secondary" in err
