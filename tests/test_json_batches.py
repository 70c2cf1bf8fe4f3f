"""JSON batches: the orjson answers and the batched Jacobian documents are the documents of before.

The reference for every answer is computed here, independently of the service's encoder: the
library's per-configuration results (``commands.X(robot, q, ...).to_dict()``, one call per
configuration) encoded by the standard library as the service did (``json.dumps(jsonable(...),
allow_nan=False)``) and decoded again. Every float is compared to the bit (``float.hex`` and the
sign of zero): orjson and the standard library both write shortest round-trip reprs. The one
exception is the batched Jacobian documents' ``matrix``: computed by the compiled batched kernel,
it is compared at the service's tolerance (1e-12, scaled) with the per-configuration result's
(Pinocchio's ``computeFrameJacobian``, one call per configuration); their warnings stay exact.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math

import numpy as np
import pytest

import jacserve
from jacserve.core.results import jsonable
from jacserve.service import schemas
from jacserve.service.jsonout import ArrayDocument, decode, encode
from jacserve.usecases import commands
from jacserve.usecases.jacobian_batch import jacobian_documents
from test_jacobian_dot import MIMIC
from test_service_support import client


def stdlib_document(body):
    """The service's encoding before orjson, decoded: ``json.loads(json.dumps(jsonable(body)))``."""
    return json.loads(json.dumps(jsonable(body), allow_nan=False, separators=(",", ":")))


#: The service's tolerance on a Jacobian against Pinocchio's per-configuration computeFrameJacobian
#: (issue 25: "equal Pinocchio to 1e-12, scaled"), scaled by max(1, the largest entry's magnitude).
MATRIX_RTOL = 1e-12


def assert_matrix_close(got, want, where):
    """A ``matrix`` of JSON numbers (null for non-finite) within :data:`MATRIX_RTOL`, scaled, of ``want``."""
    g = np.array(got, dtype=float)  # None -> nan
    w = np.array(want, dtype=float)
    assert g.shape == w.shape, (where, g.shape, w.shape)
    assert (np.isnan(g) == np.isnan(w)).all(), (where, got, want)
    finite = ~np.isnan(w)
    scale = max(1.0, float(np.abs(w[finite]).max(initial=0.0)))
    assert np.abs(g[finite] - w[finite]).max(initial=0.0) <= MATRIX_RTOL * scale, (where, got, want)


def assert_same(got, want, where="body", matrix_tol=False):
    """Equal documents: the same types, keys in the same order, every float to the bit.

    ``matrix_tol``: a ``matrix`` key's value within :data:`MATRIX_RTOL` (scaled) instead: the batched
    Jacobian documents compute their matrices with the compiled batched kernel, whose last bits may
    differ from the single call's (~1e-16); every other field (``q``, labels, warnings) to the bit.
    """
    assert type(got) is type(want), (where, got, want)
    if isinstance(want, dict):
        assert list(got) == list(want), (where, list(got), list(want))
        for key in want:
            if matrix_tol and key == "matrix":
                assert_matrix_close(got[key], want[key], f"{where}.{key}")
            else:
                assert_same(got[key], want[key], f"{where}.{key}", matrix_tol)
    elif isinstance(want, list):
        assert len(got) == len(want), (where, len(got), len(want))
        for i, (g, w) in enumerate(zip(got, want)):
            assert_same(g, w, f"{where}[{i}]", matrix_tol)
    elif isinstance(want, float):
        assert got.hex() == want.hex() and math.copysign(1, got) == math.copysign(1, want), (where, got, want)
    else:
        assert got == want, (where, got, want)


def ur5_batch(rng, N=40):
    """Random configurations, one outside the limits, the zero configuration (singular), near ones."""
    Q = rng.uniform(-np.pi, np.pi, (N, 6))
    Q[1] = 0.0  # shoulder and wrist singular: rank 5
    Q[2] = [0.1, -1.0, 1e-7, -0.3, 0.8, 0.2]  # elbow stretched: near the boundary
    Q[3] = [0.1, -1.0, 1.2, -0.3, 1e-4, 0.2]  # wrist near-singular
    Q[4, 0] = 7.0  # outside [-2π, 2π]
    return Q


# --------------------------------------------------------------------------------------------------
# The encoder
# --------------------------------------------------------------------------------------------------


class _Colour(enum.Enum):
    RED = "red"


@dataclasses.dataclass(frozen=True)
class _WithToDict:
    x: float

    def to_dict(self):
        return {"x": self.x, "twice": 2 * self.x}


@pytest.mark.parametrize(
    "body",
    [
        {"a": [1.0, float("nan"), float("inf"), -float("inf"), -0.0, 5e-324, 1.7976931348623157e308]},
        {"m": np.array([[1.0, np.nan], [np.inf, -0.0]]), "s": np.float64(np.nan), "i": np.int64(3)},
        {"f32": np.array([0.1, 1 / 3], dtype=np.float32), "b": np.bool_(True), "t": (1, 2.5)},
        {"strided": np.arange(12.0).reshape(3, 4)[:, ::2], "e": _Colour.RED, "d": _WithToDict(0.1)},
        {"σ": "µ—ü", "nested": [{"x": [[0.1, 0.2]]}], "none": None, "big": 2**62},
        [0.1, [0.2, [0.30000000000000004]]],
    ],
)
def test_encode_writes_the_standard_librarys_document(body):
    assert_same(json.loads(encode(body)), stdlib_document(body))


@pytest.mark.parametrize(
    "body",
    [{1: "int key", "b": 2}, {"big": 2**70}, {"lone": "\ud800"}, {"deep": [[[[[[[[[[0.5]]]]]]]]]]}],
)
def test_what_orjson_refuses_is_encoded_by_the_standard_library(body):
    assert_same(json.loads(encode(body)), stdlib_document(body))


def test_an_array_document_writes_float64_arrays_directly_non_finite_as_null():
    J = np.array([[[1.0, np.nan], [np.inf, -np.inf]], [[0.1, -0.0], [1e-300, 2.0 / 3.0]]])
    body = ArrayDocument(results=[{"matrix": J[k], "q": J[k, 0]} for k in range(2)])
    got = json.loads(encode(body))
    assert_same(got, stdlib_document(dict(body)))
    assert got["results"][0]["matrix"] == [[1.0, None], [None, None]]


def _loop():
    loop: list = []
    loop.append(loop)
    return {"loop": loop}


@pytest.mark.parametrize("body", [_loop(), {"x": object()}])
def test_errors_stay_the_standard_librarys(body):
    with pytest.raises(Exception) as before:
        stdlib_document(body)
    with pytest.raises(Exception) as now:
        encode(body)
    assert type(now.value) is type(before.value), (now.value, before.value)


# --------------------------------------------------------------------------------------------------
# The batched Jacobian documents
# --------------------------------------------------------------------------------------------------


def _per_configuration(robot, Q, **kw):
    return [commands.jacobian(robot, q, **kw).to_dict() for q in Q]


@pytest.mark.parametrize(
    ("name", "kw"),
    [
        ("ur5", {}),
        ("ur5", {"rows": "vx,vy,vz", "expressed_in": "tool0"}),
        ("ur5", {"frame": "wrist_2_link", "rows": "vx,vy,wz"}),
        ("panda", {}),
        ("cylindrical-rpp", {}),
        ("mimic", {"rows": "vx,vz,wy"}),
    ],
)
def test_batched_documents_equal_the_per_configuration_results(robot, rng, name, kw):
    model = jacserve.load_urdf(MIMIC, name="mimic") if name == "mimic" else robot(name)
    if name == "ur5":
        Q = ur5_batch(rng)
    else:
        lo, hi = model.limits()
        Q = rng.uniform(np.maximum(lo, -3.0), np.minimum(hi, 3.0), (30, model.n))
        Q[1] = 0.0
        Q[2] = np.minimum(hi, 3.0) + 0.5  # outside the limits
    documents = jacobian_documents(model, Q.tolist(), **kw)
    assert documents is not None
    want = _per_configuration(model, Q.tolist(), **kw)
    assert_same(stdlib_document(documents), stdlib_document(want), matrix_tol=True)
    got = json.loads(encode(ArrayDocument(results=documents)))
    assert_same(got, stdlib_document({"results": want}), matrix_tol=True)
    if name == "ur5" and not kw:
        warned = [d["warnings"] for d in want]
        assert any(w and w[0].startswith("at a singularity") for w in warned), warned
        assert any(any(line.startswith("q outside") for line in w) for w in warned), warned


def test_warnings_at_and_around_the_damping_threshold_are_the_single_calls(robot, rng):
    """Wrist angles from 1e-4 to 0.3 rad: σ_min crosses DAMPING_RTOL · max(1, σ_max) among them."""
    model = robot("ur5")
    Q = np.tile([0.1, -1.0, 1.2, -0.3, 0.8, 0.2], (400, 1))
    Q[:, 4] = np.geomspace(1e-4, 0.3, 400) * rng.choice([-1.0, 1.0], 400)
    want = _per_configuration(model, Q)
    lines = [w[0].split(":")[0] for w in (d["warnings"] for d in want) if w]
    assert "near a singularity" in lines and len(lines) < len(Q), lines  # both sides of the threshold
    assert_same(stdlib_document(jacobian_documents(model, Q)), stdlib_document(want), matrix_tol=True)


@pytest.mark.parametrize(
    ("Q", "kw"),
    [
        ([[0.1] * 6, [0.2] * 5], {}),  # ragged: the single path words the error
        ([[0.1] * 5, [0.2] * 5], {}),  # wrong length
        ([[0.1] * 6], {"form": "screw"}),  # another form
        ([[0.1] * 6], {"frame": "no_such_frame"}),
    ],
)
def test_what_the_batch_does_not_cover_is_left_to_the_single_path(robot, Q, kw):
    assert jacobian_documents(robot("ur5"), Q, **kw) is None


# --------------------------------------------------------------------------------------------------
# Every JSON batch endpoint, end to end through the service
# --------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    with client(tmp_path_factory.mktemp("json-batches"), max_batch=64) as c:
        yield c


@pytest.fixture(scope="module")
def ur5_id(api):
    r = api.post("/v1/models", json={"name": "ur5"})
    assert r.status_code in (200, 201), r.text
    return r.json()["id"]


def _cases(Q, rng):
    qs = Q.tolist()
    rates = rng.uniform(-1, 1, Q.shape).tolist()
    twist = [0.1, -0.05, 0.02, 0.0, 0.1, -0.2]
    wrench = [1.0, 2.0, 3.0, 0.1, 0.0, 0.5]
    return [
        ("jacobian", {"q": qs}, lambda r, k: commands.jacobian(r, qs[k])),
        (
            "jacobian",
            {"q": qs, "rows": "vx,vy,wz", "expressed_in": "tool0"},
            lambda r, k: commands.jacobian(r, qs[k], rows="vx,vy,wz", expressed_in="tool0"),
        ),
        ("jacobian", {"q": qs, "form": "body"}, lambda r, k: commands.jacobian(r, qs[k], form="body")),
        (
            "jacobian",
            {"q": qs, "point": [0.0, 0.1, 0.0]},
            lambda r, k: commands.jacobian(r, qs[k], point=[0.0, 0.1, 0.0]),
        ),
        ("velocity", {"q": qs, "qdot": rates}, lambda r, k: commands.velocity(r, qs[k], rates[k])),
        (
            "inverse-velocity",
            {"q": qs, "twist": twist},
            lambda r, k: commands.inverse_velocity(r, qs[k], twist),
        ),
        ("statics", {"q": qs, "wrench": wrench}, lambda r, k: commands.statics(r, qs[k], wrench=wrench)),
        ("statics", {"q": qs, "tau": rates}, lambda r, k: commands.inverse_statics(r, qs[k], tau=rates[k])),
        ("singularity", {"q": qs}, lambda r, k: commands.singularity(r, qs[k])),
        (
            "jacobian-dot",
            {"q": qs, "qdot": rates},
            lambda r, k: commands.jacobian_dot(r, qs[k], rates[k]),
        ),
        (
            "acceleration",
            {"q": qs, "qdot": rates, "qddot": rates},
            lambda r, k: commands.acceleration(r, qs[k], rates[k], rates[k]),
        ),
        (
            "inverse-acceleration",
            {"q": qs, "qdot": rates, "acceleration": twist},
            lambda r, k: commands.inverse_acceleration(r, qs[k], rates[k], twist),
        ),
    ]


def test_every_json_batch_answers_the_document_of_the_per_configuration_results(api, ur5_id, robot, rng):
    Q = ur5_batch(rng, 24)
    model = robot("ur5")
    nulls = 0
    for analysis, body, one in _cases(Q, rng):
        r = api.post(f"/v1/models/{ur5_id}/{analysis}", json=body)
        assert r.status_code == 200, (analysis, r.text[:300])
        assert r.headers["content-type"] == "application/json", r.headers
        want = stdlib_document({"results": [one(model, k).to_dict() for k in range(len(Q))]})
        got = json.loads(r.content)
        assert_same(got, want, analysis, matrix_tol=analysis == "jacobian")  # the batch path's kernel
        nulls += json.dumps(want).count("null")
        # The answer is what the published schema (OpenAPI) says it is.
        getattr(schemas, f"{''.join(w.title() for w in analysis.split('-'))}BatchOut").model_validate(got)
    assert nulls > 0  # a non-finite number (e.g. a condition number at a singularity) answered as null


def test_batch_errors_are_worded_as_before(api, ur5_id):
    r = api.post(f"/v1/models/{ur5_id}/jacobian", json={"q": [[0.1] * 6, [0.2] * 5]})
    assert r.status_code == 422, r.text
    assert "batch item 1" in r.json()["error"]["message"], r.text
    body = b'{"q": [[0.1, 0.1, 0.1, 0.1, 0.1, 0.1], [NaN, 0.1, 0.1, 0.1, 0.1, Infinity]]}'
    r = api.post(f"/v1/models/{ur5_id}/jacobian", content=body, headers={"content-type": "application/json"})
    assert r.status_code == 422, r.text
    assert r.json()["error"]["code"] == "invalid_request", r.text


@pytest.mark.parametrize(
    "text",
    [
        b'{"q": [[0.1, -0.0, 1e-320, 1.7976931348623157e308], [1, 2]], "rows": "vx,vy"}',
        b'{"q": [NaN, Infinity, -Infinity]}',  # json.loads takes these literals; orjson does not
        b'{"big": 123456789012345678901234567890, "dup": 1, "dup": 2}',
        b'{"lone": "\\ud800", "pair": "\\ud83d\\ude00", "s": "\\u03c3"}',
        '{"text": "σ"}'.encode(),
        '{"big": -1234567890123456789012}',  # text, not bytes
        b'\xef\xbb\xbf{"bom": 1}',
        '{"utf16": [1.5]}'.encode("utf-16"),
        b'{"i64": [9223372036854775807, -9223372036854775808, 18446744073709551615]}',
        b"[1234567890123456789012, -98765432109876543210, 0.0012345678901234567, 1.5e-12]",
        b"[0.00000000000000000000000001234567890123456789012, 1e+0000000000000000000000012, 7]",
        b'{"k": 12345678901234567890123}',
    ],
)
def test_decode_gives_json_loads_values(text):
    got, want = decode(text), json.loads(text)
    assert repr(got) == repr(want)  # nan included (nan != nan)
    assert_same(json.loads(json.dumps(got)), json.loads(json.dumps(want)))


@pytest.mark.parametrize("text", [b"", b"{", b'{"a": 1,}', b"[" * 100_000 + b"]" * 100_000, b"\xff"])
def test_decode_refuses_what_json_loads_refuses(text):
    with pytest.raises(Exception) as before:
        json.loads(text)
    with pytest.raises(Exception) as now:
        decode(text)
    assert type(now.value) is type(before.value), (now.value, before.value)


def test_batched_singularity_lines_are_the_single_functions_lines():
    """Rank-deficient, near the threshold on both sides, far above it, σ_max below 1, and NaN rows."""
    from jacserve.analysis.batch_warnings import singularity_lines
    from jacserve.analysis.result_warnings import singularity_line

    S = np.array(
        [
            [2.0, 1.0, 1e-12],  # rank 2
            [2.0, 1.0, 0.0199999],  # just below 1e-2 * 2
            [2.0, 1.0, 0.02],  # at the threshold: no line
            [2.0, 1.0, 0.5],  # far above
            [0.5, 0.1, 0.00999],  # σ_max < 1: the threshold is 1e-2
            [0.5, 0.1, 9.99e-9],  # just below the rank tolerance (1e-8): rank 2
            [0.5, 0.1, 1.01e-8],  # just above it: rank 3, near
            [np.nan, 0.1, 0.01],
            [3.0, np.inf, 1e-3],
        ]
    )
    labels = ("vx", "vy", "wz")
    want = [singularity_line(s, labels, "tool0") for s in S]
    assert singularity_lines(S, labels, "tool0") == want
    assert any(w.startswith("at a singularity") for w in want) and any(w.startswith("near") for w in want)
    assert "" in want
