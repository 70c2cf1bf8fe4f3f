"""Every result carries ``warnings`` (q outside the limits, near a singularity, damping applied), in
JSON and on stderr in text mode; ``gravity_vector`` is reported and settable."""

from __future__ import annotations

import dataclasses
import inspect
import json

import numpy as np
import pinocchio as pin
import pytest

import jacserve
from jacserve.cli import main
from jacserve.core import results
from jacserve.usecases import commands
from test_service_support import assert_error, client

from helpers import assert_close

Q_UR5 = [0.1, -1.0, 1.2, -0.3, 0.8, 0.2]


def test_every_result_type_has_warnings():
    kinds = [
        cls
        for _, cls in inspect.getmembers(results, inspect.isclass)
        if dataclasses.is_dataclass(cls)
        and cls.__module__ in (results.__name__, "jacserve.core.report_results")  # every type of jacserve
        and cls is not results.Quantity  # one compared number inside a check, not a result
    ]
    assert len(kinds) > 20
    for cls in kinds:
        names = {f.name for f in dataclasses.fields(cls)}
        assert "warnings" in names, cls.__name__


def test_q_outside_the_limits(capsys):
    r = jacserve.load("planar-2r")
    res = commands.jacobian(r, [4.0, 0.5], rows="vx,vy")
    assert res.warnings == ("q outside the joint limits: joint1 = 4 not in [-3.14159, 3.14159] rad",)
    assert commands.jacobian(r, [3.0, 0.5], rows="vx,vy").warnings == ()
    assert main(["jacobian", "planar-2r", "--q", "4,0.5", "--json"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["warnings"] == list(res.warnings) and err == ""  # JSON: in the JSON only
    assert main(["jacobian", "planar-2r", "--q", "4,0.5"]) == 0
    out, err = capsys.readouterr()
    assert err == f"warning: {res.warnings[0]}\n" and "warning:" not in out  # text: on stderr


def test_near_a_singularity_agrees_with_the_scaled_sigma_min():
    """The warning appears exactly where σ_min(J / L) < 1e-2 max(1, σ_max), L = l1 + l2 = 0.8 m."""
    r = jacserve.load("planar-2r")
    for t2 in (0.0, 1e-4, 3e-3, 0.02, 0.05, 0.3, np.pi - 0.01, np.pi):
        q = [0.4, t2]
        s = np.linalg.svd(r.jacobian(q, rows="vx,vy").matrix / 0.8, compute_uv=False)
        near = s[-1] < 1e-2 * max(1.0, s[0])
        warned = [w for w in r.singularity(q).warnings if "singularity" in w]
        assert bool(warned) == bool(near), (t2, s, warned)
        if warned and s[-1] <= 1e-8 * max(1, s[0]):
            assert warned[0].startswith("at a singularity: rank 1 < 2")


def test_damping_applied():
    r = jacserve.load("planar-2r")
    damped = r.inverse_velocity([0.3, 0.9], [0.1, 0.0], damping=0.05)
    assert any(w.startswith("damping applied: damped least squares with λ = 0.05") for w in damped.warnings)
    plain = r.inverse_velocity([0.3, 0.9], [0.1, 0.0])
    assert plain.warnings == ()
    auto = r.inverse_velocity([0.3, 1e-3], [0.1, 0.0])  # near the singularity: auto damps
    assert auto.damping > 0 and any("damping applied" in w for w in auto.warnings)
    assert any("near a singularity" in w for w in auto.warnings)


def test_parts_of_a_result_show_warnings_only_when_they_have_some():
    r = jacserve.load("ur5")
    data = r.velocity(Q_UR5, np.ones(6)).to_dict()
    assert data["warnings"] == [] and all("warnings" not in link for link in data["links"])
    sing = r.singularity([0.0, -1.0, 0.0, -1.0, 0.0, 0.0]).to_dict()
    assert sing["lost_directions"] and all("warnings" not in d for d in sing["lost_directions"])
    assert any("singularity" in w for w in sing["warnings"])


def test_check_report_has_warnings(capsys):
    assert main(["check", "planar-2r", "--samples", "2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["warnings"] == []


def _com_gravity(r, q, g):
    """Gravity torques from the centre-of-mass Jacobian (not computeGeneralizedGravity): -m Jcomᵀ g."""
    model = r.model
    data = model.createData()
    Jcom = pin.jacobianCenterOfMass(model, data, r.to_pinocchio(np.asarray(q, float)))
    return -pin.computeTotalMass(model) * Jcom.T @ np.asarray(g, float)


def test_gravity_vector_default_and_set():
    r = jacserve.load("ur5")
    wrench = np.zeros(6)
    default = r.statics(Q_UR5, wrench, gravity=True)
    assert_close(default.gravity_vector, [0, 0, -9.81], 0)
    assert_close(default.gravity_tau, _com_gravity(r, Q_UR5, [0, 0, -9.81]), 1e-10)
    sideways = r.statics(Q_UR5, wrench, gravity_vector=[3.0, -1.0, -9.0])  # implies gravity
    assert_close(sideways.gravity_vector, [3.0, -1.0, -9.0], 0)
    assert_close(sideways.gravity_tau, _com_gravity(r, Q_UR5, [3.0, -1.0, -9.0]), 1e-10)
    assert "gravity_vector" not in r.statics(Q_UR5, wrench).to_dict()  # not asked: not reported


def test_gravity_vector_cli_and_rules(capsys):
    argv = ["statics", "ur5", "--q", ",".join(map(str, Q_UR5)), "--wrench", "0,0,0,0,0,0"]
    assert main([*argv, "--gravity-vector", "0,0,-1.62", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["gravity_vector"] == [0, 0, -1.62]
    assert_close(data["gravity_tau"], _com_gravity(jacserve.load("ur5"), Q_UR5, [0, 0, -1.62]), 1e-10)
    assert main([*argv, "--gravity-vector", "0,-9.81"]) == 1
    assert "--gravity-vector" in capsys.readouterr().err
    assert main(["statics", "ur5", "--tau", "1,0,0,0,0,0", "--gravity-vector", "0,0,-9.81"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--gravity-vector" in err


def test_service_warnings_and_gravity_vector(tmp_path):
    with client(tmp_path, workers=1) as api:
        model = api.post("/v1/models", json={"name": "ur5"}).json()
        base = f"/v1/models/{model['id']}"
        st = api.post(
            f"{base}/statics", json={"q": Q_UR5, "wrench": [0] * 6, "gravity_vector": [0, 0, -1.62]}
        )
        assert st.status_code == 200, st.text
        assert st.json()["gravity_vector"] == [0, 0, -1.62] and st.json()["warnings"] == []
        far = api.post(f"{base}/jacobian", json={"q": [7.0, -1.0, 1.2, -0.3, 0.8, 0.2]})
        assert far.status_code == 200 and far.json()["warnings"][0].startswith("q outside the joint limits")
        grad = api.post(f"{base}/singularity", json={"q": Q_UR5, "gradient": True})
        assert grad.status_code == 200
        assert_close(
            grad.json()["manipulability_gradient"], jacserve.load("ur5").manipulability_gradient(Q_UR5), 1e-12
        )
        iv = api.post(
            f"{base}/inverse-velocity", json={"q": Q_UR5, "twist": [0.1, 0, 0, 0, 0, 0], "damping": 0.1}
        )
        assert iv.status_code == 200 and any("damping applied" in w for w in iv.json()["warnings"])
        climb = {
            "q": Q_UR5,
            "twist": [0.1, 0, 0],
            "rows": "vx,vy,vz",
            "secondary": "manipulability",
            "gain": 0.5,
        }
        climbed = api.post(f"{base}/inverse-velocity", json=climb)
        assert climbed.status_code == 200, climbed.text
        expected = jacserve.load("ur5").inverse_velocity(
            Q_UR5, [0.1, 0, 0], rows="vx,vy,vz", secondary="manipulability", gain=0.5
        )
        assert climbed.json()["secondary_objective"] == "manipulability"
        assert_close(climbed.json()["qdot"], expected.qdot, 1e-12)
        assert_error(
            api.post(f"{base}/statics", json={"q": Q_UR5, "wrench": [0] * 6, "gravity_vector": [0, 0]}), 422
        )


@pytest.mark.parametrize("name", ("planar-2r", "ur5"))
def test_warnings_in_the_openapi_schema(tmp_path, name):
    with client(tmp_path, workers=1) as api:
        schema = api.get("/openapi.json").json()["components"]["schemas"]
        for out in ("JacobianOut", "StaticsOut", "CapacityOut", "SingularityOut", "InverseVelocityOut"):
            assert "warnings" in schema[out]["properties"], out
        assert "manipulability_gradient" in schema["SingularityOut"]["properties"]
        assert "gravity_vector" in schema["StaticsOut"]["properties"]
