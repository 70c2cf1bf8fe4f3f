"""The JSON batch fast path answers what FastAPI's own validation answers, errors included.

References: every request is answered twice by the same app, once with the fast path
(:mod:`jacserve.service.routers.fastbatch`) and once with it switched off (FastAPI's parse and
pydantic's validation of the whole body, as before); the two answers must be the same bytes. The
JSON guard's walk is compared with the walk it replaced (written out here), message for message;
the singular-value screen with LAPACK's singular values.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from jacserve.analysis.batch_warnings import clearly_regular
from jacserve.service import jsonguard
from jacserve.service.analyses import _attach_q
from jacserve.service.routers import fastbatch
from test_json_batches import assert_matrix_close
from test_service_support import UR5_Q, client


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    with client(tmp_path_factory.mktemp("fast-path"), max_batch=50) as c:
        r = c.post("/v1/models", json={"name": "ur5"})
        assert r.status_code in (200, 201), r.text
        yield c, r.json()["id"]


def _bodies(rng):
    Q = rng.uniform(-3, 3, (12, 6))
    Q[1] = 0.0  # singular
    Q[2, 0] = 7.0  # outside the limits
    q = Q.tolist()
    ints = [[0, 1, -1, 2, 0, 1], [1, 0, 0, 0, 0, 0]]
    return {
        "plain": {"q": q},
        "ints": {"q": ints},  # JSON integers: the floats they are
        "negative zero and tiny": {"q": [[-0.0, 5e-324, 1e-300, 0.1, 0.2, 0.3]] * 3},
        "options": {"q": q, "rows": "vx,vy,wz", "expressed_in": "tool0", "frame": "wrist_3_link"},
        "rows as a list": {"q": q, "rows": ["vx", "wz"]},
        "screw": {"q": q, "form": "screw"},  # the batch path declines: one configuration at a time
        "crosscheck false": {"q": q[:3], "crosscheck": False},
        "point": {"q": q[:3], "point": [0.0, 0.1, 0.0]},
        "one row": {"q": q[:1]},
        "cap": {"q": (Q[:1].repeat(51, axis=0)).tolist()},  # over max_batch
        "a bool": {"q": [[0.1, True, 0.1, 0.1, 0.1, 0.1]]},
        "a string": {"q": [[0.1, "0.2", 0.1, 0.1, 0.1, 0.1]]},
        "a null": {"q": [[0.1, None, 0.1, 0.1, 0.1, 0.1]]},
        "ragged": {"q": [[0.1] * 6, [0.2] * 5]},
        "short rows": {"q": [[0.1] * 5, [0.2] * 5]},
        "an empty row": {"q": [[], []]},
        "over the bound": {"q": [[0.1, 2e6, 0.1, 0.1, 0.1, 0.1]]},
        "at the bound": {"q": [[1e6, -1e6, 0.1, 0.1, 0.1, 0.1]]},
        "a huge integer": {"q": [[10**30, 0, 0, 0, 0, 0]]},
        "unknown field": {"q": q, "expresed_in": "tool0"},
        "bad form": {"q": q, "form": "sideways"},
        "bad frame": {"q": q, "frame": "no_such_frame"},
        "nested deeper": {"q": [[[0.1] * 6]]},
        "mixed batch": {"q": [[0.1] * 6, 0.5]},
    }


def _literal(text: str) -> bytes:
    return text.encode()


RAW = {
    "NaN literal": _literal('{"q": [[NaN, 0.1, 0.1, 0.1, 0.1, 0.1]]}'),
    "Infinity literal": _literal('{"q": [[0.1, 0.1, 0.1, 0.1, 0.1, -Infinity]]}'),
    "duplicate key": _literal(
        '{"q": [[0.1, 0.1, 0.1, 0.1, 0.1, 0.1]], "q": [[0.2, 0.2, 0.2, 0.2, 0.2, 0.2]]}'
    ),
}


def _both(c, path, content, monkeypatch, taken):
    """The fast path's answer and the answer without it (status, content type, bytes)."""
    original = fastbatch._run

    def spy(*args):
        try:
            answer = original(*args)
        except Exception:  # an error answer of the fast path itself (the batch cap)
            taken.append(True)
            raise
        taken.append(answer is not None)
        return answer

    monkeypatch.setattr(fastbatch, "_run", spy)
    fast = c.post(path, content=content, headers={"content-type": "application/json"})
    monkeypatch.setattr(fastbatch, "_run", lambda *args: None)
    slow = c.post(path, content=content, headers={"content-type": "application/json"})
    monkeypatch.setattr(fastbatch, "_run", original)
    return fast, slow


def test_fast_answers_and_errors_are_fastapis(api, rng, monkeypatch):
    c, ur5 = api
    path = f"/v1/models/{ur5}/jacobian"
    cases = {name: json.dumps(body).encode() for name, body in _bodies(rng).items()} | RAW
    fast_taken = {}
    for name, content in cases.items():
        taken: list[bool] = []
        fast, slow = _both(c, path, content, monkeypatch, taken)
        assert (fast.status_code, fast.headers["content-type"]) == (
            slow.status_code,
            slow.headers["content-type"],
        )
        assert fast.content == slow.content, (name, fast.text[:300], slow.text[:300])
        fast_taken[name] = any(taken)
    for name in ("plain", "ints", "negative zero and tiny", "options", "rows as a list", "screw", "one row"):
        assert fast_taken[name], name  # these went the fast way, and answered as the slow way
    assert fast_taken["cap"]  # checked by the same cap, with the same words
    for name in (
        "a bool",
        "a string",
        "a null",
        "ragged",
        "over the bound",
        "a huge integer",
        "unknown field",
    ):
        assert not fast_taken[name], name  # left to FastAPI's validation


def test_fast_batch_equals_the_single_requests(api, rng):
    c, ur5 = api
    Q = rng.uniform(-3, 3, (8, 6)).tolist()
    batch = c.post(f"/v1/models/{ur5}/jacobian", json={"q": Q, "rows": "vx,vy,vz"})
    assert batch.status_code == 200, batch.text
    results = batch.json()["results"]
    for q, got in zip(Q, results):
        one = c.post(f"/v1/models/{ur5}/jacobian", json={"q": q, "rows": "vx,vy,vz"}).json()
        # The batch's matrices come from the compiled batched kernel: equal to the single request's
        # (Pinocchio's computeFrameJacobian) at the service's tolerance, 1e-12 scaled; the rest exactly.
        assert_matrix_close(got.pop("matrix"), one.pop("matrix"), "matrix")
        assert got == one


def test_other_content_types_and_bad_ids_are_left_to_fastapi(api):
    c, ur5 = api
    body = json.dumps({"q": [UR5_Q, UR5_Q]})
    r = c.post(f"/v1/models/{ur5}/jacobian", content=body, headers={"content-type": "text/plain"})
    assert r.status_code == 422, r.text
    r = c.post(
        f"/v1/models/{ur5.upper()}/jacobian", content=body, headers={"content-type": "application/json"}
    )
    assert r.status_code == 422 and r.json()["error"]["code"] == "invalid_request", r.text


def test_batch_array_takes_only_what_the_schema_takes():
    assert fastbatch.batch_array([[1, 2.5]]).tolist() == [[1.0, 2.5]]
    for q in (
        [],
        [[]],
        [[0.1], [0.1, 0.2]],
        [[True]],
        [[0.1, "1"]],
        [[math.nan]],
        [[1e6 + 1]],
        [(0.1,)],
        [0.1],
    ):
        assert fastbatch.batch_array(q) is None, q
    assert fastbatch.batch_array([[0.0]] * 1001) is None  # over HARD_MAX_BATCH


def test_a_raw_q_needs_its_shape():
    payload = memoryview(np.arange(12.0).tobytes())
    task = {"params": {"q_shape": [2, 6]}}
    _attach_q(task, payload)
    assert task["params"]["q"].tolist() == np.arange(12.0).reshape(2, 6).tolist()
    for shape in (None, [3, 6], [12], [2, -6], ["2", 6]):
        with pytest.raises(Exception, match="raw q"):
            _attach_q({"params": {"q_shape": shape}}, payload)


# --------------------------------------------------------------------------------------------------
# The guard's walk
# --------------------------------------------------------------------------------------------------


def _walk_before(data, max_elements):
    """The walk of jsonguard.inspect_json before the fast counts (one step per value)."""
    where = jsonguard._where
    count = 0
    stack = [(data, (), 1)]
    while stack:
        value, path, depth = stack.pop()
        count += 1
        if count > max_elements:
            return f"the body holds more than {max_elements} values; send smaller batches"
        if depth > jsonguard.MAX_DEPTH:
            return f"{where(path)}: nested deeper than {jsonguard.MAX_DEPTH} levels"
        if isinstance(value, dict):
            if len(value) > jsonguard.MAX_KEYS:
                return f"{where(path)}: an object with {len(value)} keys (at most {jsonguard.MAX_KEYS})"
            stack.extend((v, (*path, k), depth + 1) for k, v in value.items())
        elif isinstance(value, list):
            if len(value) > jsonguard.MAX_LABELS:
                for i, item in enumerate(value):
                    if isinstance(item, bool) or not isinstance(item, (int, float, list)):
                        return (
                            f"{where((*path, i))}: a list of {len(value)} items holds a "
                            f"{type(item).__name__}; lists in this API hold numbers (or lists of numbers)"
                        )
            stack.extend((v, (*path, i), depth + 1) for i, v in enumerate(value))
    return None


def _deep(levels, leaf):
    for _ in range(levels):
        leaf = [leaf]
    return leaf


@pytest.mark.parametrize("limit", [5, 40, 61, 62, 63, 1000])
def test_the_guards_walk_says_what_it_said(limit):
    rows = [[0.1] * 6 for _ in range(8)]
    bodies = [
        {"q": rows},
        {"q": rows + [[0.1, True]]},
        {"q": [[0.1] * 9 + ["x"]]},
        {"q": [[True] * 9]},
        {"q": rows, "rows": ["vx"] * 9},
        {"q": _deep(7, [0.1, 0.2])},
        {"q": _deep(6, [0.1, 0.2])},
        {"q": _deep(5, [[0.1], [0.2]])},
        {"q": _deep(6, [[0.1], [0.2]])},
        {"q": [_deep(7, 0.1)] + rows},
        {"q": rows + [_deep(7, 0.1)]},
        {"a": {str(i): i for i in range(200)}, "q": rows},
        [[1, 2], [3, [4, [5]]], []],
        [[0.5] * 20] * 3,
        {"q": [[]] * 10},
    ]
    for body in bodies:
        assert jsonguard._walk(body, limit) == _walk_before(body, limit), body
        assert jsonguard.inspect_json(json.dumps(body).encode(), limit) == _walk_before(body, limit)


# --------------------------------------------------------------------------------------------------
# The singular-value screen
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(6, 6), (3, 6), (6, 2), (1, 4)])
def test_the_screen_never_passes_a_matrix_near_the_threshold(rng, shape):
    m, n = shape
    k = min(m, n)
    N = 3000
    U = np.linalg.qr(rng.normal(size=(N, m, m)))[0]
    V = np.linalg.qr(rng.normal(size=(N, n, n)))[0]
    smax = rng.uniform(0.1, 20.0, N)
    ratio = np.concatenate([rng.uniform(0.9, 1.2, N // 2), 10 ** rng.uniform(-6, 0.5, N - N // 2)])
    s = np.tile(smax[:, None], (1, k))
    s[:, -1] = np.minimum(smax, ratio * 1e-2 * np.maximum(1.0, smax))  # σ_min around the threshold
    S = np.zeros((N, m, n))
    S[:, range(k), range(k)] = s
    Js = U @ S @ V
    lapack = np.linalg.svd(Js, compute_uv=False)
    regular = lapack[:, -1] >= 1e-2 * np.maximum(1.0, lapack[:, 0])
    screened = clearly_regular(Js, 1e-2)
    assert not (screened & ~regular).any()  # never a matrix LAPACK puts below the threshold
    Js[0, 0, 0] = np.nan
    assert not clearly_regular(Js, 1e-2)[0]  # NaN: not proved
    assert screened[regular].any()  # and it does spare SVDs


def _old_scan(body: bytes, max_elements: int) -> str | None:
    """The raw-bytes pre-check as it was written before (every pattern counted)."""
    if body.count(b",") >= max_elements:
        return f"the body holds more than {max_elements} values; send smaller batches"
    quotes = body.count(b'"') - body.count(b'\\"')
    tokens = quotes // 2 + body.count(b"null") + body.count(b"true") + body.count(b"false") + body.count(b"{")
    if tokens > jsonguard.MAX_TOKENS:
        most = jsonguard.MAX_TOKENS
        return (
            f"the body holds more than {most} strings, literals or objects; the lists of this API "
            + "hold numbers"
        )
    return None


@pytest.mark.parametrize(
    "body",
    [
        b'{"q": [[0.1, 0.2]]}',
        b'{"q": ' + b"[null]," * 3000 + b"}",
        b'{"q": ' + b"[true, false]," * 1100 + b"}",
        b'{"q": ' + b'"\\"",' * 2100 + b"}",
        b'{"q": ' + b'"a\\\\",' * 4100 + b"}",
        b"{" * 2049,
        b'{"q": [1e5, 2E-3, -0.0]' + b",1" * 50 + b"}",
        b"nul" * 3000 + b"l",
        b'"' * 4099,
    ],
)
def test_the_scan_refuses_what_it_refused(body):
    for limit in (10, 100, 200_000):
        assert jsonguard.scan_bytes(body, limit) == _old_scan(body, limit)


def test_the_walk_marks_only_batches_of_numbers():
    body = json.dumps(
        {"q": [[0.1, 2, -3]], "bools": [[True, 0.1]], "strings": [["a"]], "flat": [0.5]}
    ).encode()
    problem, data, numeric = jsonguard._inspect(body, 1000)
    assert problem is None
    assert numeric == {id(data["q"])}


@pytest.mark.parametrize(
    "q",
    [
        [[0, 1, -1, 2, 3, 4]],
        [[2**53 + 1, -(2**63), 10**18, 0.1, -0.0, 5e-324]],
        [[9007199254740993, 1e6, -1e6, 123456789012345678, 0, 0]] * 3,
    ],
)
def test_a_typed_batch_is_the_array_numpy_makes(q):
    want = np.array(q, dtype=np.float64)
    for typed in (False, True):
        got = fastbatch.batch_array(q, typed=typed)
        if (np.abs(want) > 1e6).any():
            assert got is None
        else:
            assert got.tobytes() == want.tobytes() and got.shape == want.shape


def test_a_typed_batch_past_float_range_is_left_to_fastapi():
    assert fastbatch.batch_array([[10**400, 0.0]], typed=True) is None


def _h11_answer(headers):
    import h11

    from jacserve.service.protocol import _CheckedConnection

    plain = h11.Connection(h11.SERVER)
    plain.receive_data(b"GET / HTTP/1.1\r\nHost: x\r\n\r\n")
    plain.next_event(), plain.next_event()
    checked = _CheckedConnection(plain, protocol=None)
    head = checked.send(h11.Response(status_code=200, headers=headers))
    return h11, checked, head


def test_a_body_h11_frames_as_it_is_goes_to_the_transport_uncopied():
    h11, checked, head = _h11_answer([("content-length", "5")])
    assert head.startswith(b"HTTP/1.1 200 ")
    body = memoryview(bytearray(b"hello"))
    out = checked.send(event=h11.Data(data=body))
    assert out is body  # not a joined copy
    assert checked.send(event=h11.EndOfMessage()) == b""
    with pytest.raises(h11.LocalProtocolError):  # h11 still counts the declared length
        _, again, _ = _h11_answer([("content-length", "2")])
        again.send(event=h11.Data(data=b"abc"))


def test_a_chunked_body_is_framed_by_h11_as_before():
    h11, checked, _ = _h11_answer([("transfer-encoding", "chunked")])
    assert checked.send(event=h11.Data(data=b"hello")) == b"5\r\nhello\r\n"
    assert checked.send(event=h11.EndOfMessage()) == b"0\r\n\r\n"
