"""``POST /v1/models/{id}/jacobians``: ``.npy`` configurations in, ``.npy`` Jacobians out.

Values are checked against Pinocchio single calls (``Robot.jacobian_matrix``, one
``computeFrameJacobian`` per configuration), a different path from the batched kernel the endpoint
runs; the labels in the response headers against the labelled single-call result. Bad arrays get
the JSON error shape before any work is queued.
"""

from __future__ import annotations

import io

import numpy as np
import pytest

import jacserve
from test_service_support import assert_error, client

from helpers import assert_close

NPY = {"content-type": "application/x-npy"}


def _npy(array: np.ndarray, **kw) -> bytes:
    buf = io.BytesIO()
    np.save(buf, array, **kw)
    return buf.getvalue()


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    with client(tmp_path_factory.mktemp("npy"), workers=1, max_npy_rows=5000) as c:
        c.ur5 = c.post("/v1/models", json={"name": "ur5"}).json()["id"]
        yield c


@pytest.mark.parametrize(
    "params",
    [
        {},
        {"form": "screw"},
        {"form": "body", "rows": "wx,wy,wz"},
        {"expressed_in": "tool0", "frame": "tool0"},
    ],
    ids=["conventional", "screw", "body-angular", "expressed-in"],
)
def test_batched_jacobians_match_pinocchio_single_calls(api, params):
    Q = np.random.default_rng(1).uniform(-3, 3, (2000, 6))
    r = api.post(f"/v1/models/{api.ur5}/jacobians", content=_npy(Q), headers=NPY, params=params)
    assert r.status_code == 200, r.text[:300]
    assert r.headers["content-type"] == "application/x-npy"
    J = np.load(io.BytesIO(r.content))
    robot = jacserve.load("ur5")
    kw = {k: v for k, v in params.items()}
    m = 3 if "rows" in params else 6
    assert J.shape == (2000, m, 6) and J.dtype == np.float64
    for k in (0, 1, 999, 1999):
        assert_close(J[k], robot.jacobian_matrix(Q[k], **kw), 1e-12)
    labelled = robot.jacobian(Q[0], **kw)
    assert r.headers["x-jacserve-rows"] == ",".join(labelled.rows)
    assert r.headers["x-jacserve-form"] == labelled.form and r.headers["x-jacserve-frame"] == labelled.frame
    assert r.headers["x-jacserve-expressed-in"] == labelled.expressed_in
    assert r.headers["x-jacserve-shape"] == f"2000,{m},6"


def _bad(api, body: bytes, status: int = 422, headers=NPY, code: str = "invalid_input") -> str:
    r = api.post(f"/v1/models/{api.ur5}/jacobians", content=body, headers=headers)
    code = {415: "unsupported_media_type"}.get(status, code)
    return assert_error(r, status, code)["message"]


def test_bad_arrays_get_a_json_error(api):
    Q = np.zeros((10, 6))
    assert "float64" in _bad(api, _npy(Q.astype(np.float32)))
    assert "float64" in _bad(api, _npy(Q.astype(">f8")))
    assert "2-D" in _bad(api, _npy(np.zeros(6)))
    assert "6 joint variables" in _bad(api, _npy(np.zeros((10, 5))))
    assert "truncated" in _bad(api, _npy(Q)[:-8])
    assert "truncated" in _bad(api, _npy(Q) + b"\0" * 8)
    assert "Fortran" in _bad(api, _npy(np.asfortranarray(np.zeros((10, 6)))))
    assert "not a .npy" in _bad(api, b"[[0, 0, 0, 0, 0, 0]]")
    assert "1 to 5000" in _bad(api, _npy(np.zeros((5001, 6))))
    assert "1 to 5000" in _bad(api, _npy(np.zeros((0, 6))))
    bad = Q.copy()
    bad[7, 2] = np.nan
    assert "configuration 7" in _bad(api, _npy(bad), code="invalid_configuration")
    bad[7, 2] = np.inf
    assert "configuration 7" in _bad(api, _npy(bad), code="invalid_configuration")
    assert "application/x-npy" in _bad(api, _npy(Q), 415, headers={"content-type": "application/json"})
    r = api.post(f"/v1/models/{api.ur5}/jacobians", content=_npy(Q), headers=NPY, params={"form": "scre"})
    assert_error(r, 422, "invalid_request")
    r = api.post(f"/v1/models/{api.ur5}/jacobians", content=_npy(Q), headers=NPY, params={"frame": "nope"})
    assert_error(r, 422, "unknown_frame")
    # the server goes on
    ok = api.post(f"/v1/models/{api.ur5}/jacobians", content=_npy(Q), headers=NPY)
    assert ok.status_code == 200 and np.load(io.BytesIO(ok.content)).shape == (10, 6, 6)


def test_binary_tasks_open_no_file_in_the_worker(api):
    r = api.post(f"/v1/models/{api.ur5}/jacobians", content=_npy(np.zeros((3000, 6))), headers=NPY)
    assert r.status_code == 200
    assert api.get("/health").json()["workers"]["sandbox_events"] == []


def test_an_unknown_model_is_404(api):
    r = api.post(f"/v1/models/{'0' * 64}/jacobians", content=_npy(np.zeros((1, 6))), headers=NPY)
    assert_error(r, 404, "model_not_found")


def test_the_endpoint_is_in_the_openapi_schema(api):
    op = api.get("/openapi.json").json()["paths"]["/v1/models/{model_id}/jacobians"]["post"]
    assert "application/x-npy" in op["requestBody"]["content"]
    assert {p["name"] for p in op["parameters"]} >= {
        "form",
        "frame",
        "rows",
        "expressed_in",
        "quantity",
        "point",
    }


# ------------------------------------------------------------------------- second order: [q | qdot]
@pytest.mark.parametrize(
    "params",
    [
        {},
        {"form": "screw"},
        {"form": "body", "rows": "wz,vx"},
        {"expressed_in": "wrist_1_link"},
        {"point": "0.05,-0.1,0.02", "frame": "wrist_3_link"},
    ],
    ids=["conventional", "screw", "body-rows", "expressed-in", "point"],
)
def test_jacobian_dot_takes_q_and_qdot_blocks(api, params):
    rng = np.random.default_rng(2)
    Q, Qd = rng.uniform(-3, 3, (1500, 6)), rng.normal(size=(1500, 6))
    body = _npy(np.hstack((Q, Qd)))
    r = api.post(
        f"/v1/models/{api.ur5}/jacobians",
        content=body,
        headers=NPY,
        params={**params, "quantity": "jacobian_dot"},
    )
    assert r.status_code == 200, r.text[:300]
    Jd = np.load(io.BytesIO(r.content))
    robot = jacserve.load("ur5")
    kw = {k: v for k, v in params.items() if k != "point"}
    if "point" in params:
        kw["point"] = [float(v) for v in params["point"].split(",")]
    m = 2 if "rows" in params else 6
    assert Jd.shape == (1500, m, 6)
    for k in (0, 1, 749, 1499):  # one Pinocchio time variation per configuration
        assert_close(Jd[k], robot.jacobian_dot(Q[k], Qd[k], **kw).matrix, 1e-12)
    labelled = robot.jacobian_dot(Q[0], Qd[0], **kw)
    assert r.headers["x-jacserve-quantity"] == "jacobian_dot"
    assert r.headers["x-jacserve-rows"] == ",".join(labelled.rows)
    assert r.headers["x-jacserve-form"] == labelled.form
    assert r.headers["x-jacserve-reference-point"].startswith(labelled.reference_point.split(" ")[0])
    assert r.headers["x-jacserve-shape"] == f"1500,{m},6"


@pytest.mark.parametrize(
    "params",
    [{}, {"expressed_in": "tool0", "rows": "alphaz,ax"}, {"point": "0,0,0.1"}],
    ids=["base", "expressed-in-rows", "point"],
)
def test_accelerations_take_q_qdot_and_qddot_blocks(api, params):
    rng = np.random.default_rng(3)
    Q, Qd, Qdd = rng.uniform(-3, 3, (800, 6)), rng.normal(size=(800, 6)), rng.normal(size=(800, 6))
    r = api.post(
        f"/v1/models/{api.ur5}/jacobians",
        content=_npy(np.hstack((Q, Qd, Qdd))),
        headers=NPY,
        params={**params, "quantity": "acceleration"},
    )
    assert r.status_code == 200, r.text[:300]
    A = np.load(io.BytesIO(r.content))
    robot = jacserve.load("ur5")
    kw = {k: v for k, v in params.items() if k != "point"}
    if "point" in params:
        kw["point"] = [float(v) for v in params["point"].split(",")]
    m = 2 if "rows" in params else 6
    assert A.shape == (800, m)
    for k in (0, 399, 799):
        assert_close(A[k], robot.acceleration(Q[k], Qd[k], Qdd[k], **kw).acceleration, 1e-12)
    assert r.headers["x-jacserve-quantity"] == "acceleration"
    assert r.headers["x-jacserve-rows"] == ",".join(robot.acceleration(Q[0], Qd[0], Qdd[0], **kw).rows)


def test_second_order_bad_requests_get_a_json_error(api):
    Q = np.zeros((10, 6))

    def bad(array, params, status=422, code="invalid_input"):
        r = api.post(f"/v1/models/{api.ur5}/jacobians", content=_npy(array), headers=NPY, params=params)
        return assert_error(r, status, code)["message"]

    dot = {"quantity": "jacobian_dot"}
    assert "[q | qdot]" in bad(Q, dot) and "send (N, 12)" in bad(Q, dot)
    assert "send (N, 18)" in bad(np.zeros((10, 12)), {"quantity": "acceleration"})
    assert "6 joint variables: send (N, 6)" in bad(np.zeros((10, 12)), {})  # a plain request as before
    rates = np.zeros((10, 12))
    rates[4, 9] = np.nan  # a joint rate
    assert "configuration 4" in bad(rates, dot, code="invalid_configuration")
    assert "form" in bad(np.zeros((10, 18)), {"quantity": "acceleration", "form": "screw"})
    assert "point applies to quantity=jacobian_dot" in bad(Q, {"point": "0,0,0"})
    assert "3 finite numbers" in bad(rates * 0, {**dot, "point": "0,nan,0"})
    assert "3 finite numbers" in bad(rates * 0, {**dot, "point": "1,2"})
    r = api.post(
        f"/v1/models/{api.ur5}/jacobians", content=_npy(Q), headers=NPY, params={"quantity": "hessian"}
    )
    assert_error(r, 422, "invalid_request")
    ok = api.post(f"/v1/models/{api.ur5}/jacobians", content=_npy(Q), headers=NPY)  # the server goes on
    assert ok.status_code == 200 and ok.headers["x-jacserve-quantity"] == "jacobian"


def test_second_order_tasks_open_no_file_in_the_worker(api):
    body = _npy(np.zeros((3000, 12)))
    r = api.post(
        f"/v1/models/{api.ur5}/jacobians", content=body, headers=NPY, params={"quantity": "jacobian_dot"}
    )
    assert r.status_code == 200
    r = api.post(
        f"/v1/models/{api.ur5}/jacobians",
        content=_npy(np.zeros((3000, 18))),
        headers=NPY,
        params={"quantity": "acceleration"},
    )
    assert r.status_code == 200
    assert api.get("/health").json()["workers"]["sandbox_events"] == []
