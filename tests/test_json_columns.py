"""The JSON batch answer built by column in the worker is the answer built document by document.

References, each independent of the code under test:

* the bytes: :func:`jacserve.service.jsonout.encode` of the documents as dicts (orjson writing each
  document, the service's encoding before the columns), byte for byte;
* the documents: the single-configuration path, ``commands.jacobian(robot, q).to_dict()`` per
  configuration, decoded by the standard library: labels, ``q`` and warnings to the bit; the
  matrices of the configurations whose singular values the warnings needed to the bit (the single
  call's own matrices), the others at 1e-15, scaled (the batched kernel's rounding);
* the matrices again: Pinocchio's ``computeFrameJacobian`` per configuration, at 1e-12 scaled;
* the warnings' singular values: LAPACK's (``np.linalg.svd``), against the compiled Jacobi
  kernel's, and Python's own ``format`` for the digits a line prints.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pinocchio as pin
import pytest

from jacserve.analysis import batch_warnings
from jacserve.kinematics import svd
from jacserve.service import analyses
from jacserve.service.jsonout import ArrayDocument, encode, encode_columns
from jacserve.usecases import commands
from jacserve.usecases.jacobian_batch import jacobian_columns
from test_json_batches import stdlib_document, ur5_batch
from test_service_support import client

_PARAMS = {"frame": None, "form": None, "expressed_in": None, "rows": None, "crosscheck": False}


def _hard_batch(rng, N=600):
    """Random UR5 configurations with many near singularities (wrist, elbow, both) and some outside."""
    Q = rng.uniform(-np.pi, np.pi, (N, 6))
    k = N // 6
    Q[:k, 4] = np.geomspace(1e-10, 0.5, k) * rng.choice([-1.0, 1.0], k)  # wrist: σ_min across the threshold
    Q[k : 2 * k, 2] = rng.normal(0.0, 1e-3, k)  # elbow stretched
    Q[2 * k : 2 * k + 10] = 0.0  # rank 5
    Q[2 * k + 10 : 2 * k + 30, 0] = rng.choice([-7.0, 7.0], 20)  # outside [-2π, 2π]
    Q[2 * k + 30 : 2 * k + 40, 4] = 0.0  # wrist exactly singular and outside
    Q[2 * k + 30 : 2 * k + 40, 1] = 6.5
    return Q


def _answer(robot, Q, **kw) -> bytes:
    """The worker's answer to a JSON batch whose q came raw (the server's fast path)."""
    return encode(analyses.ANALYSES["jacobian"](robot, {**_PARAMS, **kw, "q": np.array(Q)}))


def _pinocchio(robot, Q, frame):
    model, data = robot.model, robot.model.createData()
    fid = robot.frame_id(frame)
    return np.array(
        [
            pin.computeFrameJacobian(model, data, robot.to_pinocchio(q), fid, pin.LOCAL_WORLD_ALIGNED)
            for q in Q
        ]
    )


@pytest.mark.parametrize("kw", [{}, {"rows": "vx,vy,wz", "expressed_in": "tool0"}, {"rows": "vx,vz,wy"}])
def test_the_column_answer_is_the_documents_answer_byte_for_byte(robot, rng, kw):
    model = robot("ur5")
    Q = _hard_batch(rng, 300)
    columns = jacobian_columns(model, Q, **kw)
    assert columns is not None
    want = encode(ArrayDocument(results=columns.documents()))  # document by document, as before
    assert encode_columns("results", columns.template, columns.columns) == want
    assert _answer(model, Q, **kw) == want


def test_the_answer_is_the_single_paths_and_pinocchios(robot, rng):
    model = robot("ur5")
    Q = _hard_batch(rng)
    got = json.loads(_answer(model, Q))["results"]
    single = [commands.jacobian(model, q).to_dict() for q in Q]
    want = stdlib_document(single)
    assert len(got) == len(want)
    warned = exact = 0
    reference = _pinocchio(model, Q, "tool0")
    for k, (g, w) in enumerate(zip(got, want)):
        assert list(g) == list(w), k
        for key in w:
            if key != "matrix":
                assert g[key] == w[key], (k, key, g[key], w[key])
        assert [x.hex() for x in g["q"]] == [x.hex() for x in w["q"]], k
        G, W = np.array(g["matrix"]), np.array(w["matrix"])
        scale = max(1.0, float(np.abs(W).max()))
        assert np.abs(G - W).max() <= 1e-15 * scale * 10, k  # the batched kernel's rounding at most
        assert np.abs(G - reference[k]).max() <= 1e-12 * scale, k  # Pinocchio's own Jacobian
        exact += bool((G == W).all())
        warned += bool(w["warnings"])
    assert warned > len(Q) // 5 and any(w["warnings"] and w["warnings"][0].startswith("at a") for w in want)
    assert any(any(line.startswith("q outside") for line in w["warnings"]) for w in want)
    # Where a warning was decided from singular values, the matrix is the single call's, to the bit.
    for k, w in enumerate(want):
        if any("singularity" in line for line in w["warnings"]):
            assert got[k]["matrix"] == w["matrix"], k
    assert exact >= warned // 2


def test_doubtful_values_are_left_to_lapack_with_the_same_warnings(robot, rng, monkeypatch):
    """With the agreement bound widened, most values are in doubt: LAPACK decides them, same lines."""
    model = robot("ur5")
    Q = _hard_batch(rng, 240)
    calls = []
    lapack = np.linalg.svd
    monkeypatch.setattr(batch_warnings, "AGREEMENT", 0.05)
    monkeypatch.setattr(batch_warnings.np.linalg, "svd", lambda *a, **k: calls.append(1) or lapack(*a, **k))
    got = [d["warnings"] for d in json.loads(_answer(model, Q))["results"]]
    monkeypatch.undo()
    assert calls  # the doubtful rows went to LAPACK
    assert got == [commands.jacobian(model, q).to_dict()["warnings"] for q in Q]


def test_jacobi_and_lapack_values_agree_far_within_the_bound(robot, rng):
    """The bound the warnings rely on, AGREEMENT · max(1, σ_max), holds with a margin of 100."""
    if svd.backend() != "numba":
        pytest.skip("no compiled kernel: LAPACK's values are used throughout")
    model = robot("ur5")
    Q = _hard_batch(rng, 900)
    J = model.jacobians(Q)
    labels = ("vx", "vy", "vz", "wx", "wy", "wz")
    Js = model.scaling(labels, model.default_frame).matrix(J)
    A = np.concatenate([Js, rng.normal(size=(200, 6, 6)) * np.geomspace(1e-12, 1e3, 200)[:, None, None]])
    A[-20:, :, 5] = A[-20:, :, 4]  # rank deficient
    jacobi, exact = svd.singular_values(A), np.linalg.svd(A, compute_uv=False)
    bound = batch_warnings.AGREEMENT * np.maximum(1.0, exact[:, :1])
    assert (np.abs(jacobi - exact) <= bound / 100).all()


def test_the_compiled_screen_gives_the_numpy_screens_verdicts(robot, rng):
    """The Cholesky screen's kernel against its NumPy loop, at thresholds that cut through the batch."""
    if svd.backend() != "numba":
        pytest.skip("no compiled kernel: the NumPy loop runs")
    model = robot("ur5")
    J = model.jacobians(_hard_batch(rng, 900))
    Js = model.scaling(("vx", "vy", "vz", "wx", "wy", "wz"), "tool0").matrix(J)
    wide = rng.normal(size=(300, 3, 5)) * np.geomspace(1e-9, 10, 300)[:, None, None]
    cut = 0
    for A in (Js, Js[:, :3], wide, np.swapaxes(wide, 1, 2)):
        G = A @ np.swapaxes(A, 1, 2) if A.shape[1] <= A.shape[2] else np.swapaxes(A, 1, 2) @ A
        for rtol in (1e-2, 3e-2, 0.1, 0.3, 1.0):
            c2 = (1.05 * rtol) ** 2 * np.maximum(1.0, np.trace(G, axis1=1, axis2=2))
            want = batch_warnings._shifted_cholesky(G, c2)
            cut += 0 < want.sum() < len(G)  # a threshold inside the batch
            assert (svd.shifted_cholesky(G, c2) == want).all(), (A.shape, rtol)
    assert cut >= 10
    G = Js @ np.swapaxes(Js, 1, 2)  # the screen as the warnings call it: the kernel's verdicts
    c2 = (1.05 * 1e-2) ** 2 * np.maximum(1.0, np.trace(G, axis1=1, axis2=2))
    assert (batch_warnings.clearly_regular(Js, 1e-2) == batch_warnings._shifted_cholesky(G, c2)).all()


@pytest.mark.parametrize(
    "x", [0.00524999999, 0.005245, 0.00525, 0.0193, 0.019999999999, 9.995e-3, 1e-3, 0.1235]
)
def test_same_digits_never_says_yes_where_format_differs(x):
    for d in (0.0, 1e-15, 1e-13, 1e-12, 1e-10, 1e-8):
        a, b = np.array([x - d * x]), np.array([x + d * x])
        if batch_warnings._same_digits(a, b)[0]:
            for y in np.linspace(a[0], b[0], 7):
                assert f"{y:.3g}" == f"{x:.3g}", (x, d, y)


def test_same_digits_on_random_intervals(rng):
    x = 10.0 ** rng.uniform(-9, 2, 20000)
    d = x * 10.0 ** rng.uniform(-16, -5, x.size)
    ok = batch_warnings._same_digits(x - d, x + d)
    assert ok.mean() > 0.5  # it settles most
    for i in np.flatnonzero(ok)[:3000]:
        lo, hi = float(x[i] - d[i]), float(x[i] + d[i])
        assert f"{lo:.3g}" == f"{hi:.3g}", (lo, hi)


def test_columns_encode_any_shapes_nulls_and_text():
    J = np.arange(24.0).reshape(2, 3, 4) / 7
    J[0, 1, 2], J[1, 0, 0], J[1, 2, 3] = np.nan, np.inf, -0.0
    q = np.array([[5e-324, -1.5], [1e300, np.nan]])
    s = np.array([0.1, -np.inf])
    template = {
        "a": None,
        "matrix": J[0],
        "label": 'σ_min ],[ "x"',
        "q": q[0],
        "s": 0.0,
        "w": [],
        "z": [1, 2],
    }
    columns = {"matrix": J, "q": q, "s": s, "w": [[], ["],[", "µ"]]}
    documents = [{**template, **{k: v[i] for k, v in columns.items()}} for i in range(2)]
    assert encode_columns("results", template, columns) == encode(ArrayDocument(results=documents))
    one = {k: v[:1] for k, v in columns.items()}
    assert encode_columns("r", template, one) == encode(ArrayDocument(r=documents[:1]))
    empty = {k: v[:0] for k, v in columns.items()}
    assert encode_columns("r", template, empty) == encode(ArrayDocument(r=[]))
    with np.errstate(over="ignore"), pytest.raises((TypeError, ValueError)):  # 1e300 is inf in float32
        encode_columns("r", template, {**columns, "q": q.astype(np.float32)})


def test_ur5_batch_answers_too(robot, rng):
    model = robot("ur5")
    Q = ur5_batch(rng, 64)
    got = json.loads(_answer(model, Q))["results"]
    want = stdlib_document([commands.jacobian(model, q).to_dict() for q in Q])
    assert [g["warnings"] for g in got] == [w["warnings"] for w in want]
    assert all(math.isfinite(x) for g in got for row in g["matrix"] for x in row)


def test_a_batch_with_singular_configurations_opens_no_file_inside_its_task(tmp_path, rng):
    """The worker loads the Jacobi kernel at start (batch_warnings.warm_up): the audit records nothing."""
    with client(tmp_path, workers=1, max_batch=64) as c:
        ur5 = c.post("/v1/models", json={"name": "ur5"}).json()["id"]
        r = c.post(f"/v1/models/{ur5}/jacobian", json={"q": _hard_batch(rng, 60).tolist()})
        assert r.status_code == 200, r.text[:300]
        assert any(d["warnings"] for d in r.json()["results"])
        assert c.get("/health").json()["workers"]["sandbox_events"] == []


@pytest.mark.parametrize("size", [0, 1000, 256 * 1024 - 1, 256 * 1024, 3 * 1024 * 1024 + 7])
def test_a_raw_answer_reads_whole_into_a_buffer_the_routes_relay(size, rng):
    """Into a bytearray or, from 256 KiB on, a populated mapping: the same bytes, relayed and parsed."""
    import socket
    import threading

    from jacserve.service.pool import Reply
    from jacserve.service.routers.common import relay
    from jacserve.service.worker import read_raw, write_raw

    data = (
        b'"' + bytes(rng.integers(97, 123, max(0, size - 2), dtype=np.uint8)) + b'"'
        if size >= 2
        else b" " * size
    )
    a, b = socket.socketpair()
    with a, b:
        writer = threading.Thread(target=write_raw, args=(b.fileno(), data))
        writer.start()
        got = read_raw(a.fileno(), size)
        writer.join()
    assert bytes(got) == data and len(got) == size
    reply = Reply(200, None, (), got)
    if size > 10:
        assert reply.json() == json.loads(data)

    class _Request:
        class state:  # noqa: N801 - what relay writes an error code into
            pass

    assert bytes(relay(_Request(), reply).body) == data
