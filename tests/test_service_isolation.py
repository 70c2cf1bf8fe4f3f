"""Worker isolation: a crash, a stall or a memory grab takes only its own request; the server goes on.

The ``debug_hooks`` setting mounts test-only endpoints that make the worker handling them call
``os.abort()``, read address 0 (SIGSEGV, what a native parser bug does), sleep past the time limit
or allocate past the memory cap.
"""

from __future__ import annotations

import threading
import time

import pytest

from test_service_support import UR5_Q, assert_error, client, process_gone


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    with client(
        tmp_path_factory.mktemp("iso"),
        workers=2,
        debug_hooks=True,
        request_timeout_s=2.0,
        worker_memory_mb=1024,
    ) as c:
        yield c


@pytest.fixture(scope="module")
def ur5(api):
    return api.post("/v1/models", json={"name": "ur5"}).json()["id"]


def _workers(api) -> dict:
    return api.get("/health").json()["workers"]


@pytest.mark.parametrize("kind,signal", [("abort", "SIGABRT"), ("segfault", "SIGSEGV")])
def test_a_crashing_worker_is_replaced_and_the_next_request_succeeds(api, ur5, kind, signal):
    before = _workers(api)
    err = assert_error(api.post("/v1/debug/crash", json={"kind": kind}), 503, "worker_crashed")
    assert signal in err["message"]
    after = _workers(api)
    assert after["restarts"] == before["restarts"] + 1 and after["crashes"] == before["crashes"] + 1
    assert signal in after["last_failure"]
    dead = set(before["pids"]) - set(after["pids"])
    assert len(dead) == 1 and all(process_gone(p) for p in dead)
    for _ in range(4):  # every worker answers: the replacement included
        r = api.post(f"/v1/models/{ur5}/jacobian", json={"q": UR5_Q})
        assert r.status_code == 200, r.text
    assert _workers(api)["alive"] == 2


def test_a_request_past_the_time_limit_is_stopped(api, ur5):
    before = _workers(api)
    err = assert_error(api.post("/v1/debug/sleep", json={"seconds": 30}), 422, "time_limit_exceeded")
    assert "2 s" in err["message"]
    after = _workers(api)
    assert after["timeouts"] == before["timeouts"] + 1 and after["restarts"] == before["restarts"] + 1
    assert api.post(f"/v1/models/{ur5}/jacobian", json={"q": UR5_Q}).status_code == 200


def test_memory_past_the_cap_is_a_422_not_a_dead_server(api, ur5):
    err = assert_error(api.post("/v1/debug/allocate", json={"megabytes": 4096}), 422, "memory_limit_exceeded")
    assert "1024 MiB" in err["message"]
    assert api.post("/v1/debug/allocate", json={"megabytes": 8}).status_code == 200
    assert api.post(f"/v1/models/{ur5}/jacobian", json={"q": UR5_Q}).status_code == 200


def test_a_crash_does_not_disturb_requests_on_other_workers(api, ur5):
    results: list[int] = []

    def steady():
        for _ in range(15):
            results.append(api.post(f"/v1/models/{ur5}/jacobian", json={"q": UR5_Q}).status_code)

    thread = threading.Thread(target=steady)
    thread.start()
    crashes = [api.post("/v1/debug/crash", json={}).status_code for _ in range(3)]
    thread.join(60)
    assert crashes == [503, 503, 503]
    assert results == [200] * 15  # a request never lands on the dying worker
    assert _workers(api)["alive"] == 2


def test_a_worker_killed_while_idle_is_replaced_without_failing_a_request(api, ur5):
    import os
    import signal

    before = _workers(api)
    for pid in before["pids"]:
        os.kill(pid, signal.SIGKILL)
    for _ in range(100):  # until both are dead: "while idle", not mid-task (that would be a crash)
        if all(process_gone(p) for p in before["pids"]):
            break
        time.sleep(0.05)
    for _ in range(3):
        assert api.post(f"/v1/models/{ur5}/jacobian", json={"q": UR5_Q}).status_code == 200
    after = _workers(api)
    assert after["restarts"] >= before["restarts"] + 2 and after["crashes"] == before["crashes"]
    assert not set(after["pids"]) & set(before["pids"])


def test_busy_pool_and_full_store_answer_in_the_error_shape(tmp_path):
    with client(tmp_path, workers=1, debug_hooks=True, queue_timeout_s=0.3, max_models=1) as c:
        first = c.post("/v1/models", json={"name": "planar-2r"})
        assert first.status_code == 201
        assert_error(c.post("/v1/models", json={"name": "planar-3r"}), 409, "store_full")
        assert c.post("/v1/models", json={"name": "planar-2r"}).status_code == 200  # stored already: fine
        sleeper = threading.Thread(target=lambda: c.post("/v1/debug/sleep", json={"seconds": 1.5}))
        sleeper.start()
        time.sleep(0.3)
        busy = c.post(f"/v1/models/{first.json()['id']}/jacobian", json={"q": [0.1, 0.2]})
        sleeper.join(30)
        assert_error(busy, 503, "busy")
        assert busy.headers["retry-after"] == "1"
        assert c.post(f"/v1/models/{first.json()['id']}/jacobian", json={"q": [0.1, 0.2]}).status_code == 200
