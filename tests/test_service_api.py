"""The HTTP API through the real app (TestClient, overridden settings, tmp store): shapes and numbers."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import jacserve
from jacserve.service import Settings, get_settings
from jacserve.service.store import model_id
from jacserve.spatial import twist_transform, wrench_transform
from test_service_support import PLANAR_2R, UR5_Q, assert_error, client

from helpers import assert_close


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    with client(tmp_path_factory.mktemp("api"), workers=2, max_batch=8, max_check_samples=5) as c:
        yield c


@pytest.fixture(scope="module")
def ur5(api):
    r = api.post("/v1/models", json={"name": "ur5"})
    assert r.status_code in (200, 201), r.text
    return r.json()


def test_named_model_is_described_like_the_cli_info(api, ur5):
    robot = jacserve.load("ur5")
    info = robot.info()
    assert ur5["name"] == ur5["model"] == "ur5"
    assert ur5["n"] == 6 and ur5["default_frame"] == "tool0" and ur5["base_frame"] == robot.base_frame
    assert ur5["joints"] == info["joints"] and ur5["frames"] == info["frames"]
    assert ur5["source"] == "registry"
    assert ur5["urdf_sha256"] == robot.urdf.sha256
    assert ur5["id"] == model_id(robot.urdf.xml, "ur5", "tool0", getattr(robot, "default_rows", None))
    assert api.get(f"/v1/models/{ur5['id']}").json() == ur5
    urdf = api.get(f"/v1/models/{ur5['id']}/urdf")
    assert urdf.status_code == 200 and urdf.headers["content-type"].startswith("application/xml")
    assert urdf.text == robot.urdf.xml


def test_same_upload_twice_is_one_model_and_defaults_change_the_id(api):
    first = api.post("/v1/models", json={"urdf": PLANAR_2R})
    again = api.post("/v1/models", json={"urdf": PLANAR_2R})
    assert first.status_code in (200, 201) and again.status_code == 200
    assert first.json()["id"] == again.json()["id"]
    assert again.headers["location"] == f"/v1/models/{first.json()['id']}"
    other = api.post("/v1/models", json={"urdf": PLANAR_2R, "frame": "link2"})
    assert other.status_code in (200, 201), other.text
    assert other.json()["default_frame"] == "link2" and other.json()["id"] != first.json()["id"]
    assert other.json()["urdf_sha256"] == first.json()["urdf_sha256"]  # same canonical URDF
    locked = api.post("/v1/models", json={"urdf": PLANAR_2R, "lock": {"joint2": 0.5}})
    assert locked.status_code in (200, 201) and locked.json()["n"] == 1
    assert locked.json()["urdf_sha256"] != first.json()["urdf_sha256"]  # a lock changes the canonical text
    listing = api.get("/v1/models", params={"limit": 1000}).json()
    ids = [m["id"] for m in listing["models"]]
    assert {first.json()["id"], other.json()["id"], locked.json()["id"]} <= set(ids)
    assert listing["total"] == len(ids) and len(set(ids)) == len(ids)
    assert len(api.get("/v1/models", params={"limit": 1}).json()["models"]) == 1


def test_jacobian_equals_the_library_in_every_form(api, ur5):
    robot = jacserve.load("ur5")
    for form in ("conventional", "screw", "body"):
        r = api.post(f"/v1/models/{ur5['id']}/jacobian", json={"q": UR5_Q, "form": form})
        assert r.status_code == 200, r.text
        expected = robot.jacobian(UR5_Q, form=form)
        assert r.json() == json.loads(json.dumps(expected.to_dict()))  # exactly the CLI's JSON
        assert_close(np.array(r.json()["matrix"]), expected.matrix, 1e-12, form)
        assert r.json()["rows"] == list(expected.rows) and r.json()["reference_point"]
    r = api.post(
        f"/v1/models/{ur5['id']}/jacobian",
        json={"q": UR5_Q, "rows": "vx,vy,wz", "expressed_in": "tool0", "crosscheck": True},
    )
    body = r.json()
    assert body["rows"] == ["vx", "vy", "wz"] and body["expressed_in"] == "tool0"
    assert body["crosscheck"]["passed"] is True
    assert_close(body["matrix"], robot.jacobian(UR5_Q, expressed_in="tool0", rows="vx,vy,wz").matrix, 1e-12)


def test_batches_equal_single_requests(api, ur5):
    rng = np.random.default_rng(7)
    Q = rng.uniform(-np.pi, np.pi, (4, 6)).tolist()
    base = f"/v1/models/{ur5['id']}"
    batch = api.post(base + "/jacobian", json={"q": Q, "form": "screw"}).json()["results"]
    singles = [api.post(base + "/jacobian", json={"q": q, "form": "screw"}).json() for q in Q]
    assert batch == singles
    qdots = rng.normal(size=(4, 6)).tolist()
    batch = api.post(base + "/velocity", json={"q": Q, "qdot": qdots}).json()["results"]
    assert batch == [
        api.post(base + "/velocity", json={"q": q, "qdot": qd}).json() for q, qd in zip(Q, qdots)
    ]
    wrench = [1.0, -2.0, 3.0, 0.1, 0.2, -0.3]  # one vector, broadcast over the batch
    batch = api.post(base + "/statics", json={"q": Q, "wrench": wrench}).json()["results"]
    assert batch == [api.post(base + "/statics", json={"q": q, "wrench": wrench}).json() for q in Q]
    assert len(api.post(base + "/singularity", json={"q": Q[:2]}).json()["results"]) == 2
    assert_error(api.post(base + "/velocity", json={"q": Q, "qdot": qdots[:2]}), 422, "invalid_input")
    assert_error(api.post(base + "/jacobian", json={"q": [UR5_Q] * 9}), 422, "invalid_input")  # max_batch 8
    bad = api.post(base + "/jacobian", json={"q": [UR5_Q, UR5_Q[:3]]})
    assert "batch item 1" in assert_error(bad, 422, "invalid_configuration")["message"]


def test_velocity_and_inverse_velocity_numbers(api, ur5):
    J = jacserve.load("ur5").jacobian(UR5_Q).matrix
    qdot = [0.3, -0.2, 0.5, 0.1, -0.4, 0.25]
    base = f"/v1/models/{ur5['id']}"
    v = api.post(base + "/velocity", json={"q": UR5_Q, "qdot": qdot}).json()
    assert_close(v["twist"], J @ np.array(qdot), 1e-12, "twist = J qdot")
    assert v["rows"] == ["vx", "vy", "vz", "wx", "wy", "wz"] and v["links"]
    twist = [0.05, -0.02, 0.1, 0.0, 0.2, -0.1]
    inv = api.post(base + "/inverse-velocity", json={"q": UR5_Q, "twist": twist, "method": "exact"}).json()
    assert inv["case"] == "iso-constrained"
    assert_close(J @ np.array(inv["qdot"]), twist, 1e-9, "J qdot = twist")
    rows = api.post(
        base + "/inverse-velocity", json={"q": UR5_Q, "twist": [0.1, 0.0, 0.0], "rows": "vx,vy,vz"}
    )
    assert rows.json()["case"] == "redundant" and len(rows.json()["null_space"]) == 3


def test_statics_tau_is_J_transpose_F(api, ur5):
    robot = jacserve.load("ur5")
    F = np.array([5.0, -3.0, 10.0, 0.4, -0.2, 0.1])
    base = f"/v1/models/{ur5['id']}"
    st = api.post(base + "/statics", json={"q": UR5_Q, "wrench": F.tolist(), "gravity": True}).json()
    J = robot.jacobian(UR5_Q).matrix
    assert_close(st["tau"], J.T @ F, 1e-9, "tau = J^T F")
    assert st["wrench_labels"] == ["fx", "fy", "fz", "nx", "ny", "nz"] and st["gravity_tau"] is not None
    J_screw = robot.jacobian(UR5_Q, form="screw").matrix
    W = np.array([0.3, 0.1, -0.2, 4.0, 1.0, -2.0])
    sc = api.post(base + "/statics", json={"q": UR5_Q, "wrench": W.tolist(), "pairing": "screw"}).json()
    assert_close(sc["tau"], J_screw.T @ W, 1e-9, "tau = J_screw^T [m_o; f]")
    inv = api.post(base + "/statics", json={"q": UR5_Q, "tau": st["tau"]}).json()
    assert_close(inv["wrench"], F, 1e-8, "inverse statics recovers F")
    assert_error(api.post(base + "/statics", json={"q": UR5_Q}), 422, "invalid_request")
    assert_error(
        api.post(base + "/statics", json={"q": UR5_Q, "tau": [1] * 6, "gravity": True}), 422, "invalid_input"
    )


def test_singularity_and_check(api):
    planar = api.post("/v1/models", json={"name": "planar-2r"}).json()
    base = f"/v1/models/{planar['id']}"
    s = api.post(base + "/singularity", json={"q": [0.4, 0.0], "rows": "vx,vy"}).json()
    assert s["singular"] is True and s["kind"] == "boundary" and s["rank"] == 1
    assert s["condition_number"] is None or s["condition_number"] > 1e12
    ok = api.post(base + "/check", json={"samples": 3, "seed": 1}).json()
    assert ok["passed"] is True and ok["samples"] == 3 and ok["seed"] == 1
    assert_error(api.post(base + "/check", json={"samples": 6}), 422, "invalid_input")  # max_check_samples 5


def test_transforms_match_jacserve_spatial(api):
    pose = [0.3, -0.1, 0.5, 0.2, -0.4, 1.1]
    twist = [1.0, 2.0, 3.0, -0.5, 0.25, 0.75]
    r = api.post("/v1/transforms", json={"pose": pose, "twist": twist, "order": "angular-first"}).json()
    X = twist_transform(pose, "angular-first")
    assert_close(r["matrix"], X, 1e-14) and assert_close(r["result"], X @ twist, 1e-14)
    assert r["rows"] == ["wx", "wy", "wz", "vx", "vy", "vz"] and r["kind"] == "twist"
    w = api.post("/v1/transforms", json={"matrix": r["pose"]["matrix"], "wrench": twist}).json()
    assert_close(w["matrix"], wrench_transform(pose), 1e-12)
    assert w["rows"] == ["fx", "fy", "fz", "nx", "ny", "nz"]
    assert_error(api.post("/v1/transforms", json={"pose": pose, "matrix": r["pose"]["matrix"]}), 422)
    bad = [[1, 0, 0, 0], [0, 2, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    assert (
        "rotation"
        in assert_error(api.post("/v1/transforms", json={"matrix": bad}), 422, "invalid_input")["message"]
    )


def test_errors_share_one_shape(api, ur5):
    base = f"/v1/models/{ur5['id']}"
    msg = assert_error(api.post(base + "/jacobian", json={"q": [0.1]}), 422, "invalid_configuration")[
        "message"
    ]
    assert "needs 6" in msg and "shoulder_pan_joint" in msg
    msg = assert_error(api.post(base + "/jacobian", json={"q": UR5_Q, "frame": "nope"}), 422, "unknown_frame")
    assert "tool0" in msg["message"]
    err = assert_error(
        api.post(base + "/jacobian", json={"q": "x", "expresed_in": "tool0"}), 422, "invalid_request"
    )
    assert "expresed_in" in err["message"] and err["details"]
    nan = b'{"q": [NaN, 0, 0, 0, 0, Infinity]}'  # Python's json reads these; the schema refuses them
    assert_error(api.post(base + "/jacobian", content=nan, headers={"content-type": "application/json"}), 422)
    assert_error(api.post(base + "/jacobian", json={"q": UR5_Q, "form": "twisted"}), 422, "invalid_request")
    assert_error(api.post(base + "/jacobian", json={"q": UR5_Q, "rows": "vq"}), 422, "invalid_input")
    broken = api.post(base + "/jacobian", content=b"{not json", headers={"content-type": "application/json"})
    assert_error(broken, 422, "invalid_request")
    assert_error(api.post(f"/v1/models/{'0' * 64}/jacobian", json={"q": UR5_Q}), 404, "model_not_found")
    assert_error(api.get(f"/v1/models/{'a' * 64}"), 404, "model_not_found")
    assert_error(api.get("/v1/models/not-an-id"), 422, "invalid_request")
    assert_error(api.get("/v2/anything"), 404, "not_found")
    assert_error(api.delete("/v1/models"), 405, "method_not_allowed")
    assert_error(api.post("/v1/models", json={"name": "ur5", "urdf": PLANAR_2R}), 422, "invalid_request")
    assert_error(api.post("/v1/models", json={"name": "no_such_arm"}), 404, "model_not_found")
    assert_error(api.post("/v1/models", json={"name": "/etc/passwd"}), 422, "invalid_request")
    assert "fixed-base" in assert_error(api.post("/v1/models", json={"name": "anymal"}), 422)["message"]
    assert_error(api.post("/v1/debug/crash", json={}), 404, "not_found")  # test hooks off by default


def test_openapi_is_published_with_bounds_and_error_shapes(api):
    spec = api.get("/openapi.json").json()
    paths = spec["paths"]
    for path in (
        "/health",
        "/v1/models",
        "/v1/models/{model_id}",
        "/v1/models/{model_id}/jacobian",
        "/v1/models/{model_id}/velocity",
        "/v1/models/{model_id}/inverse-velocity",
        "/v1/models/{model_id}/statics",
        "/v1/models/{model_id}/singularity",
        "/v1/models/{model_id}/check",
        "/v1/transforms",
    ):
        assert path in paths, path
    assert not any(p.startswith("/v1/debug") for p in paths)
    jac = paths["/v1/models/{model_id}/jacobian"]["post"]
    assert set(jac["responses"]) >= {"200", "404", "413", "422", "503"}
    err = jac["responses"]["422"]["content"]["application/json"]["schema"]["$ref"]
    assert err.endswith("/ErrorOut")
    schemas = spec["components"]["schemas"]
    check = schemas["CheckRequest"]["properties"]["samples"]
    assert check["minimum"] == 1 and check["maximum"] == 200
    assert "HTTPValidationError" not in schemas  # every 422 is documented in the service's own shape


def test_health_reports_the_pool(api):
    h = api.get("/health").json()
    assert h["status"] == "ok" and h["workers"]["size"] == 2 and h["workers"]["alive"] == 2
    assert h["workers"]["sandbox_events"] == [] and h["models"] >= 1


def test_settings_from_environment_and_validation(tmp_path):
    s = Settings.from_env(
        {"JACSERVE_WORKERS": "3", "JACSERVE_DEBUG_HOOKS": "1", "JACSERVE_STORE_PATH": str(tmp_path)}
    )
    assert s.workers == 3 and s.debug_hooks is True and s.store_path == tmp_path
    with pytest.raises(ValueError, match="JACSERVE_WORKERS"):
        Settings.from_env({"JACSERVE_WORKERS": "many"})
    with pytest.raises(ValueError, match="positive"):
        Settings(workers=0)
    assert "jacserve" in str(Settings.from_env({}).store_path) and get_settings() is get_settings()


def test_server_process_never_imports_pinocchio():
    code = (
        "import sys; from jacserve.service.server import add_arguments; "
        "assert 'fastapi' not in sys.modules, 'fastapi for --help'; "
        "from jacserve.service import create_app; app = create_app(); app.openapi(); "
        "assert 'pinocchio' not in sys.modules, 'pinocchio'; "
        "assert 'jacserve.urdf' not in sys.modules, 'urdf'; print('ok')"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == "ok", out.stderr[-2000:]


def test_batched_paths_open_no_file_inside_a_task(tmp_path):
    # A check of 20 configurations runs the compiled batched kernel; the worker loaded it at start,
    # so the audit hook records no file access during the task.
    with client(tmp_path, workers=1, max_check_samples=20) as c:
        planar = c.post("/v1/models", json={"name": "planar-2r"}).json()
        ok = c.post(f"/v1/models/{planar['id']}/check", json={"samples": 20}).json()
        assert ok["passed"] is True and ok["samples"] == 20
        assert c.get("/health").json()["workers"]["sandbox_events"] == []
