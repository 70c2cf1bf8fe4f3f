"""Access control on a real server (``python -m jacserve.service --api-keys FILE``, loopback sockets).

401 without a key or with a wrong one, in the JSON error shape; a model uploaded under one key is
404 for another (get, URDF, analyses, listing); the same URDF under two keys is new to each;
per-key quotas answer 429 with ``Retry-After``. Numbers are checked against the library itself
(``jacserve.load``), a path that shares no code with the service's store or HTTP layers.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import pytest

import jacserve
from jacserve.service.auth import ApiKeys, AuthConfigError, load_api_keys, owner_of_key
from test_service_support import PLANAR_2R, REPO, ServerProcess, assert_error

from helpers import assert_close

KEY_A = "a" * 20 + "-alice-key"
KEY_B = "b" * 20 + "-bob-key"


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("auth")
    keys = root / "keys.txt"
    keys.write_text(f"# the operator's keys\n\n{KEY_A}\n   {KEY_B}  \n# {'c' * 30}\n")
    env = {"JACSERVE_KEY_MAX_MODELS": "2", "JACSERVE_KEY_MAX_CONCURRENT": "1", "JACSERVE_DEBUG_HOOKS": "1"}
    with ServerProcess(
        root / "m.sqlite", root / "log", "--workers", "2", "--api-keys", str(keys), env=env
    ) as s:
        yield s


def _as(key: str) -> dict:
    return {"Authorization": f"Bearer {key}"}


def test_requests_without_a_valid_key_are_401_json(server):
    with server.client() as c:
        for headers in ({}, _as("z" * 30), {"Authorization": f"Basic {KEY_A}"}, {"Authorization": "Bearer"}):
            r = c.get("/v1/models", headers=headers)
            err = assert_error(r, 401, "unauthorized")
            assert r.headers["www-authenticate"] == "Bearer"
            assert "API key" in err["message"]
        assert_error(c.post("/v1/models", json={"name": "ur5"}), 401, "unauthorized")
        assert_error(c.get("/openapi.json"), 401, "unauthorized")
        assert c.get("/openapi.json", headers=_as(KEY_A)).status_code == 200
        assert c.get("/health").status_code == 200  # probes need no key (and see no internals)


def test_a_model_of_one_key_is_404_to_another_and_the_same_urdf_is_new_to_each(server):
    with server.client() as c:
        a = c.post("/v1/models", json={"urdf": PLANAR_2R, "frame": "link2"}, headers=_as(KEY_A))
        assert a.status_code == 201, a.text
        mid = a.json()["id"]
        q = {"q": [0.3, -0.4]}
        for path in (f"/v1/models/{mid}", f"/v1/models/{mid}/urdf"):
            assert_error(c.get(path, headers=_as(KEY_B)), 404, "model_not_found")
            assert c.get(path, headers=_as(KEY_A)).status_code == 200
        assert_error(c.post(f"/v1/models/{mid}/jacobian", json=q, headers=_as(KEY_B)), 404, "model_not_found")
        assert c.get("/v1/models", headers=_as(KEY_B)).json()["total"] == 0
        assert [m["id"] for m in c.get("/v1/models", headers=_as(KEY_A)).json()["models"]] == [mid]

        b = c.post("/v1/models", json={"urdf": PLANAR_2R, "frame": "link2"}, headers=_as(KEY_B))
        assert b.status_code == 201 and b.json()["id"] == mid  # new to B: no sign that A has it
        again = c.post("/v1/models", json={"urdf": PLANAR_2R, "frame": "link2"}, headers=_as(KEY_B))
        assert again.status_code == 200
        J = c.post(f"/v1/models/{mid}/jacobian", json=q, headers=_as(KEY_B)).json()
        path = REPO / "models" / "planar_2r.urdf"
        assert_close(J["matrix"], jacserve.load(str(path), frame="link2").jacobian(q["q"]).matrix, 1e-12)


def test_the_model_quota_of_a_key_is_429_with_retry_after(server):
    with server.client() as c:
        c.post("/v1/models", json={"name": "planar-2r"}, headers=_as(KEY_A))  # A: its first or second
        c.post("/v1/models", json={"urdf": PLANAR_2R, "frame": "link2"}, headers=_as(KEY_A))
        assert c.get("/v1/models", headers=_as(KEY_A)).json()["total"] == 2
        r = c.post("/v1/models", json={"name": "planar-3r"}, headers=_as(KEY_A))
        err = assert_error(r, 429, "quota_exceeded")
        assert "quota is 2" in err["message"] and int(r.headers["retry-after"]) > 0
        assert c.post("/v1/models", json={"name": "planar-3r"}, headers=_as(KEY_B)).status_code == 201


def test_requests_in_flight_per_key_are_limited_and_other_keys_are_not(server):
    with server.client() as c:
        mid = c.post("/v1/models", json={"urdf": PLANAR_2R, "frame": "link2"}, headers=_as(KEY_B)).json()[
            "id"
        ]
        slow = threading.Thread(
            target=lambda: c.post("/v1/debug/sleep", json={"seconds": 3}, headers=_as(KEY_A)), daemon=True
        )
        slow.start()
        time.sleep(0.8)
        r = c.get("/v1/models", headers=_as(KEY_A))
        err = assert_error(r, 429, "too_many_requests")
        assert r.headers["retry-after"] == "1" and "1 requests in flight" in err["message"]
        other = c.post(f"/v1/models/{mid}/jacobian", json={"q": [0.1, 0.2]}, headers=_as(KEY_B))
        assert other.status_code == 200, other.text
        slow.join(30)
        assert c.get("/v1/models", headers=_as(KEY_A)).status_code == 200  # answered: the slot is free


def test_keys_file_rules(tmp_path):
    path = tmp_path / "keys"
    path.write_text(f"# comment\n\n{KEY_A}\n{KEY_A}\n")
    keys = load_api_keys(path)
    assert len(keys) == 1 and keys.owner(KEY_A.encode()) == owner_of_key(KEY_A)
    assert keys.owner(KEY_A[:-1].encode()) is None and keys.owner(b"") is None
    assert KEY_A not in owner_of_key(KEY_A)  # the stored owner is not the key
    for text, match in [("# only comments\n", "holds no key"), ("short\n", "line 1 has 5 characters")]:
        path.write_text(text)
        with pytest.raises(AuthConfigError, match=match):
            load_api_keys(path)
    path.write_text(f"{KEY_A}\nhas a space in it 1234567\n")
    with pytest.raises(AuthConfigError, match="line 2 is not a key") as info:
        load_api_keys(path)
    assert "space in it" not in str(info.value)  # never echo a (possibly secret) line
    with pytest.raises(AuthConfigError, match="cannot read"):
        load_api_keys(tmp_path / "missing")
    assert isinstance(ApiKeys([KEY_A, KEY_B]).owner(KEY_B.encode()), str)


def test_a_bad_keys_file_stops_the_server_with_one_line(tmp_path):
    cmd = [sys.executable, "-m", "jacserve.service", "--port", "1", "--store", str(tmp_path / "m.sqlite")]
    run = subprocess.run(
        [*cmd, "--api-keys", str(tmp_path / "nope")], capture_output=True, text=True, timeout=60
    )
    assert run.returncode == 2
    assert run.stderr.count("\n") == 1 and "--api-keys" in run.stderr and "Traceback" not in run.stderr
