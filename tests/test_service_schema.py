"""Property-based tests of the API against its own OpenAPI schema (schemathesis), on a real server.

Every operation in ``/openapi.json`` is called with generated requests (valid and invalid per the
schema) against ``python -m jacserve.service`` on loopback; every answer must be no 5xx, a
documented status code and content type, and a body that conforms to the documented response
schema; requests the schema forbids must be refused. Analyses are pointed at a real stored model,
a one-joint arm (so that the many generated one-number lists are valid configurations), and
generated frame names are mapped onto its frames, so that many requests reach the analyses rather
than stop at a 404 or an unknown frame.

Bounded: the coverage phase (boundary and type-violating values of every field) plus 8 random
examples per operation, about 1200 requests in ~15 s; a 10 s per-example deadline, and the
server's own time limit. The schema is taken from ``create_app().openapi()`` at collection (no
server, no workers) and checked to be the one the server publishes (schemathesis' lazy
``from_fixture`` loader does not run under pytest 9, hence this split).
"""

from __future__ import annotations

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis import GenerationMode
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    negative_data_rejection,
    response_schema_conformance,
    status_code_conformance,
)

from jacserve.service import create_app
from test_service_support import ServerProcess

CHECKS = [
    not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_schema_conformance,
    negative_data_rejection,
]
SPEC = create_app().openapi()
ONE_JOINT = """<robot name="one"><link name="base"/><link name="tip"/>
<joint name="j" type="revolute"><parent link="base"/><child link="tip"/><origin xyz="0 0 0.5"/>
<axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint></robot>"""
FRAMES = ("tip", "base", "j")
_ANALYSES = ("jacobian", "velocity", "statics", "singularity", "check", "jacobian-dot", "acceleration")
# (endswith: inverse-velocity, inverse-acceleration too)
schema = schemathesis.openapi.from_dict(SPEC)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("schema")
    with ServerProcess(tmp / "models.sqlite", tmp / "server.log", "--workers", "2") as s:
        with s.client() as c:
            assert c.get("/openapi.json").json() == SPEC
            r = c.post("/v1/models", json={"urdf": ONE_JOINT})
            assert r.status_code in (200, 201), r.text
            s.model_id = r.json()["id"]
        yield s


@schema.parametrize()
@settings(max_examples=8, deadline=10_000, suppress_health_check=list(HealthCheck), derandomize=True)
def test_api_conforms_to_its_schema(case, server):
    if "model_id" in (case.path_parameters or {}) and case.path.endswith(_ANALYSES):
        case.path_parameters["model_id"] = server.model_id
        positive = case.meta is None or case.meta.generation.mode is GenerationMode.POSITIVE
        if positive and isinstance(case.body, dict):  # a negative case keeps its invalid value
            for key in ("frame", "expressed_in", "wrench_frame"):
                if isinstance(case.body.get(key), str):
                    case.body[key] = FRAMES[len(case.body[key]) % len(FRAMES)]
    case.call_and_validate(base_url=server.url, checks=CHECKS, timeout=30)


def test_representative_answers_conform_to_the_schema(server):
    """Answers the generator rarely reaches (6-joint arm, batches, inverse problems), validated directly."""
    from test_service_support import UR5_Q

    with server.client() as c:
        ur5 = c.post("/v1/models", json={"name": "ur5"})
        base = f"/v1/models/{ur5.json()['id']}"
        calls = [
            ("POST", "/v1/models", ur5),
            ("GET", "/v1/models", c.get("/v1/models")),
            ("GET", "/v1/models/{model_id}", c.get(base)),
            ("GET", "/v1/registry", c.get("/v1/registry")),
            ("GET", "/health", c.get("/health")),
            (
                "POST",
                "/v1/transforms",
                c.post("/v1/transforms", json={"pose": [0, 0, 1, 0, 0, 1], "wrench": [1] * 6}),
            ),
        ]
        bodies = {
            "jacobian": [
                {"q": UR5_Q, "crosscheck": True},
                {"q": [UR5_Q, UR5_Q], "form": "body", "rows": "linear"},
            ],
            "velocity": [
                {"q": UR5_Q, "qdot": [1] * 6, "crosscheck": True},
                {"q": [UR5_Q] * 2, "qdot": [1] * 6},
            ],
            "inverse-velocity": [
                {"q": UR5_Q, "twist": [0.1] * 6},
                {"q": [UR5_Q] * 2, "twist": [0.1, 0.2], "rows": "vx,vy", "secondary": [1] * 6},
                {"q": [0.0, -1.0, 0.0, 0.0, 0.0, 0.0], "twist": [0.1] * 6, "method": "dls", "damping": 0.1},
            ],
            "statics": [
                {"q": UR5_Q, "wrench": [1] * 6, "gravity": True, "crosscheck": True},
                {"q": UR5_Q, "wrench": [1] * 6, "point": [0, 0, 0.1]},
                {"q": UR5_Q, "tau": [1] * 6, "rows": "vx,vy,vz"},
                {"q": [UR5_Q] * 2, "tau": [[1] * 6, [2] * 6]},
            ],
            "singularity": [
                {"q": UR5_Q},
                {"q": [0.0, -1.0, 0.0, 0.0, 0.0, 0.0]},
                {"q": [UR5_Q] * 2, "rows": "linear"},
            ],
            "check": [{"samples": 2}],
            "jacobian-dot": [
                {"q": UR5_Q, "qdot": [1] * 6, "form": "screw"},
                {"q": [UR5_Q] * 2, "qdot": [1] * 6, "point": [0, 0, 0.1], "rows": "linear"},
            ],
            "acceleration": [{"q": UR5_Q, "qdot": [1] * 6, "qddot": [0.5] * 6, "point": [0, 0, 0.1]}],
            "inverse-acceleration": [
                {"q": UR5_Q, "qdot": [1] * 6, "acceleration": [0.1] * 6},
                {"q": [UR5_Q] * 2, "qdot": [1] * 6, "acceleration": [0.1, 0.2], "rows": "ax,ay"},
            ],
        }
        for analysis, items in bodies.items():
            for body in items:
                calls.append(
                    ("POST", f"/v1/models/{{model_id}}/{analysis}", c.post(f"{base}/{analysis}", json=body))
                )
        calls.append(("POST", "/v1/models/{model_id}/jacobian", c.post(f"{base}/jacobian", json={"q": [1]})))
        for body in (
            {"q": UR5_Q, "form": "analytical", "orientation": "rpy"},
            {"q": UR5_Q, "point": [0, 0, 1]},
        ):
            calls.append(("POST", "/v1/models/{model_id}/jacobian", c.post(f"{base}/jacobian", json=body)))
        for method, path, response in calls:
            assert response.status_code < 500, (path, response.text[:300])
            assert str(response.status_code) in SPEC["paths"][path][method.lower()]["responses"], (
                path,
                response,
            )
            schema[path][method].validate_response(response)  # the body against the documented schema
    assert (
        any(r.status_code == 422 for _, _, r in calls) and sum(r.status_code == 200 for _, _, r in calls) > 15
    )
