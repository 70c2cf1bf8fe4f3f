"""The second-order routes (jacobian-dot, acceleration, inverse-acceleration; jacobian with a point or the
analytical form) through the real app: the answers are the CLI's JSON, batches equal single requests, errors
are 4xx."""

from __future__ import annotations

import json

import numpy as np
import pytest

import jacserve
from jacserve.cli import main
from test_service_support import PLANAR_2R, UR5_Q, assert_error, client

from helpers import assert_close

QD = [0.2, 0.1, -0.3, 0.4, 0.0, 0.1]


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    with client(tmp_path_factory.mktemp("second"), workers=1, max_batch=8) as c:
        yield c


@pytest.fixture(scope="module")
def base(api):
    r = api.post("/v1/models", json={"name": "ur5"})
    assert r.status_code in (200, 201), r.text
    return f"/v1/models/{r.json()['id']}"


def cli_json(capsys, *argv):
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def csv(values):
    return ",".join(repr(float(v)) for v in values)


def test_answers_are_the_cli_json(api, base, capsys):
    q, qd = csv(UR5_Q), csv(QD)
    pairs = [
        (
            "jacobian-dot",
            {"q": UR5_Q, "qdot": QD, "form": "body", "point": [0, 0, 0.1]},
            ["jacobian-dot", "ur5", "--q", q, "--qdot", qd, "--form", "body", "--point", "0,0,0.1"],
        ),
        (
            "jacobian-dot",
            {"q": UR5_Q, "qdot": QD, "form": "analytical", "orientation": "exponential"},
            [
                "jacobian-dot",
                "ur5",
                "--q",
                q,
                "--qdot",
                qd,
                "--form",
                "analytical",
                "--orientation",
                "exponential",
            ],
        ),
        (
            "acceleration",
            {"q": UR5_Q, "qdot": QD, "qddot": [1, 0, 0, 0, 0, 0], "expressed_in": "tool0"},
            [
                "acceleration",
                "ur5",
                "--q",
                q,
                "--qdot",
                qd,
                "--qddot",
                "1,0,0,0,0,0",
                "--expressed-in",
                "tool0",
            ],
        ),
        (
            "inverse-acceleration",
            {"q": UR5_Q, "qdot": QD, "acceleration": [0.1, 0, 0], "rows": "ax,ay,az"},
            [
                "inverse-acceleration",
                "ur5",
                "--q",
                q,
                "--qdot",
                qd,
                "--acceleration",
                "0.1,0,0",
                "--rows",
                "ax,ay,az",
            ],
        ),
        (
            "inverse-acceleration",
            {"q": UR5_Q, "qdot": QD, "acceleration": [0.1, 0, 0], "rows": "ax,ay,az", "point": [0, 0, 0.1]},
            [
                "inverse-acceleration",
                "ur5",
                "--q",
                q,
                "--qdot",
                qd,
                "--acceleration",
                "0.1,0,0",
                "--rows",
                "ax,ay,az",
                "--point",
                "0,0,0.1",
            ],
        ),
        (
            "jacobian",
            {"q": UR5_Q, "form": "analytical", "orientation": "quaternion"},
            ["jacobian", "ur5", "--q", q, "--form", "analytical", "--orientation", "quaternion"],
        ),
        (
            "jacobian",
            {"q": UR5_Q, "frame": "wrist_2_link", "point": [0.1, 0, 0], "expressed_in": "tool0"},
            [
                "jacobian",
                "ur5",
                "--q",
                q,
                "--frame",
                "wrist_2_link",
                "--point",
                "0.1,0,0",
                "--expressed-in",
                "tool0",
            ],
        ),
    ]
    for route, body, argv in pairs:
        answer = api.post(f"{base}/{route}", json=body)
        assert answer.status_code == 200, answer.text
        assert answer.json() == cli_json(capsys, *argv), route


def test_batches_equal_single_requests(api, base):
    Q = [UR5_Q, [0.0, -1.2, 0.5, 0.1, 0.2, 0.3]]
    batch = api.post(f"{base}/acceleration", json={"q": Q, "qdot": [QD, QD[::-1]], "qddot": [0] * 6}).json()
    for k, item in enumerate(batch["results"]):
        single = api.post(
            f"{base}/acceleration", json={"q": Q[k], "qdot": [QD, QD[::-1]][k], "qddot": [0] * 6}
        )
        assert item == single.json()
    dots = api.post(f"{base}/jacobian-dot", json={"q": Q, "qdot": QD}).json()["results"]
    robot = jacserve.load("ur5")
    for k, item in enumerate(dots):
        assert_close(item["matrix"], robot.jacobian_dot(Q[k], QD).matrix, 1e-15, "batch item")


def test_errors_are_4xx_and_name_the_problem(api, base):
    singular = api.post(
        "/v1/models", json={"urdf": PLANAR_2R.replace('xyz="0 0 1"', 'xyz="0 1 0"', 1)}
    )  # joint1 about y: R = Ry(θ1) Rz(θ2)
    assert singular.status_code in (200, 201), singular.text
    pitch = f"/v1/models/{singular.json()['id']}/jacobian"
    error = assert_error(
        api.post(pitch, json={"q": [np.pi / 2, 0.0], "form": "analytical", "orientation": "rpy"}),
        422,
        "singular",
    )
    assert "quaternion" in error["message"] and error.get("field") == "orientation"
    assert_error(api.post(f"{base}/acceleration", json={"q": UR5_Q, "qdot": QD, "qddot": [1, 2]}), 422)
    assert_error(api.post(f"{base}/jacobian-dot", json={"q": UR5_Q, "qdot": QD, "from": "body"}), 422)
    assert_error(api.post(f"{base}/jacobian", json={"q": UR5_Q, "point": [0, 1]}), 422)
    error = assert_error(
        api.post(f"{base}/inverse-acceleration", json={"q": UR5_Q, "qdot": QD, "acceleration": [1, 2]}), 422
    )
    assert "6 finite values" in error["message"]
    assert api.get("/health").json()["workers"]["alive"] >= 1  # the worker survived every one of them
