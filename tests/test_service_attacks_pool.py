"""Attacks on the worker pool and the API edge: exhaustion, starvation, bombs, oversized answers.

Real server processes and real sockets where the attack is about the process (file descriptors,
the fairness between clients, the log); the app in-process where a fault has to be injected (a
worker that cannot be started). Every loop is bounded; nothing is timed.
"""

from __future__ import annotations

import os
import queue
import resource
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from jacserve.service import fairness
from jacserve.service import pool as pool_module
from jacserve.service.fairness import (
    SHORT_S,
    ClientShares,
    Cost,
    CostBook,
    FairQueue,
    TooManyTasksError,
    client_group,
    is_heavy,
)
from test_service_support import PLANAR_2R, REPO, ServerProcess, assert_error, chain_urdf, client, free_port


# ------------------------------------------------------------------ the API edge
@pytest.fixture(scope="module")
def api(tmp_path_factory):
    with client(tmp_path_factory.mktemp("edge"), workers=1, max_reply_bytes=300_000, debug_hooks=True) as c:
        yield c


def test_a_validation_bomb_is_refused_before_validation(api):
    planar = api.post("/v1/models", json={"urdf": PLANAR_2R, "frame": "link2"}).json()["id"]
    bomb = {"q": [[""] * 600] * 1000}  # 1.8 MB: 600,000 strings where numbers belong
    err = assert_error(api.post(f"/v1/models/{planar}/jacobian", json=bomb), 422, "invalid_request")
    assert "hold" in err["message"] and len(err["message"]) < 300  # one line, from the shape guard
    nested = {"q": [[[[[[[[[[0.1]]]]]]]]]]}
    assert_error(api.post(f"/v1/models/{planar}/jacobian", json=nested), 422, "invalid_request")
    many = {f"k{i}": 1 for i in range(1000)}
    assert "keys" in assert_error(api.post("/v1/transforms", json=many), 422, "invalid_request")["message"]
    assert (
        api.post(f"/v1/models/{planar}/jacobian", json={"q": [0.1, 0.2], "rows": ["vx", "vy"]}).status_code
        == 200
    )


def test_names_over_the_cap_are_refused(api):
    long_name = PLANAR_2R.replace('<robot name="planar_2r"', '<robot name="' + "n" * 900_000 + '"', 1)
    # The URDF's own check refuses it (a name over the cap is an invalid URDF), before the API edge's.
    err = assert_error(api.post("/v1/models", json={"urdf": long_name}), 422, "invalid_urdf")
    assert "900000 characters" in err["message"] and "256" in err["message"]
    long_joint = chain_urdf(2).replace('name="j1"', 'name="' + "j" * 300 + '"').replace('"j1"', '"x"')
    r = api.post("/v1/models", json={"urdf": long_joint})
    assert assert_error(r, 422)["code"] in {"invalid_urdf", "invalid_input"}, r.text


def test_an_answer_over_the_reply_cap_is_a_422_not_a_huge_body(api):
    chain = api.post("/v1/models", json={"urdf": chain_urdf(40)}).json()["id"]
    r = api.post(f"/v1/models/{chain}/jacobian", json={"q": [[0.1] * 40] * 200})
    err = assert_error(r, 422, "reply_too_large")
    assert "300000-byte" in err["message"] and len(r.content) < 1000
    assert api.post(f"/v1/models/{chain}/jacobian", json={"q": [0.1] * 40}).status_code == 200


# ------------------------------------------------------------------ the pool refills itself
def test_a_pool_that_cannot_start_workers_says_degraded_and_refills(tmp_path, monkeypatch):
    with client(tmp_path, workers=1, debug_hooks=True) as c:
        planar = c.post("/v1/models", json={"name": "planar-2r"}).json()["id"]
        real = pool_module._Worker.__init__
        failures = {"left": 3}

        def emfile(self, *args, **kwargs):  # the first starts fail as under ulimit -n
            if failures["left"] > 0:
                failures["left"] -= 1
                raise OSError(24, "Too many open files")
            real(self, *args, **kwargs)

        monkeypatch.setattr(pool_module._Worker, "__init__", emfile)
        assert_error(c.post("/v1/debug/crash", json={}), 503, "worker_crashed")
        seen = c.get("/health")
        assert seen.json()["status"] == "degraded"
        assert seen.status_code in (200, 503)  # 503 while no worker is alive at all
        for _ in range(200):  # back-off 0.1, 0.2, 0.4 s, then a worker starts: bounded wait
            h = c.get("/health")
            if h.status_code == 200 and h.json()["status"] == "ok":
                break
            time.sleep(0.05)
        assert h.json()["status"] == "ok" and h.json()["workers"]["vacant"] == 0, h.json()
        assert failures["left"] == 0
        assert c.post(f"/v1/models/{planar}/jacobian", json={"q": [0.1, 0.2]}).status_code == 200


def _limit_fds(n: int):
    def preexec():
        resource.setrlimit(resource.RLIMIT_NOFILE, (n, n))

    return preexec


def test_many_connections_under_a_low_fd_limit_neither_exhaust_nor_flood(tmp_path):
    # Under ulimit -n 1024 about 1300 idle connections used to exhaust the descriptors: the
    # replacement worker could not be started and the log got a traceback per accept() attempt.
    port = free_port()
    log = tmp_path / "server.log"
    cmd = [
        sys.executable,
        "-m",
        "jacserve.service",
        "--port",
        str(port),
        "--store",
        str(tmp_path / "m.sqlite"),
    ]
    cmd += ["--workers", "1", "--request-timeout", "1"]
    env = {**os.environ, "JACSERVE_DEBUG_HOOKS": "1"}
    with open(log, "wb") as err:
        proc = subprocess.Popen(
            cmd, stderr=err, stdout=subprocess.DEVNULL, env=env, cwd=REPO, preexec_fn=_limit_fds(400)
        )
    import httpx

    url = f"http://127.0.0.1:{port}"
    try:
        for _ in range(600):
            try:
                if httpx.get(url + "/health", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.1)
        held = []
        for _ in range(600):  # more than the 400 descriptors the server has
            try:
                held.append(
                    socket.create_connection(("127.0.0.1", port), timeout=2, source_address=("127.0.0.2", 0))
                )
            except OSError:
                pass
        # A time limit replaces the worker while the connections are open.
        r = httpx.post(url + "/v1/debug/sleep", json={"seconds": 5}, timeout=30)
        assert r.status_code == 422 and r.json()["error"]["code"] == "time_limit_exceeded"
        for _ in range(100):
            h = httpx.get(url + "/health", timeout=5)
            if h.json()["status"] == "ok":
                break
            time.sleep(0.1)
        assert h.status_code == 200 and h.json()["status"] == "ok", h.json()
        planar = httpx.post(url + "/v1/models", json={"name": "planar-2r"}, timeout=30).json()["id"]
        ok = httpx.post(f"{url}/v1/models/{planar}/jacobian", json={"q": [0.1, 0.2]}, timeout=30)
        assert ok.status_code == 200
        for s in held:
            s.close()
    finally:
        proc.terminate()
        proc.wait(30)
    text = log.read_text()
    assert "Too many open files" not in text and "Traceback" not in text
    assert len(text.splitlines()) < 200


def test_worker_replacements_leave_no_semaphore_behind(tmp_path):
    def semaphores():
        return {p.name for p in Path("/dev/shm").glob("sem.mp-*")} if Path("/dev/shm").is_dir() else set()

    with client(tmp_path, workers=1, debug_hooks=True) as c:
        before = semaphores()
        for _ in range(6):
            assert_error(c.post("/v1/debug/crash", json={}), 503, "worker_crashed")
        for _ in range(100):
            if c.get("/health").json()["status"] == "ok":
                break
            time.sleep(0.05)
        leaked = semaphores() - before
    assert len(leaked) < 3, leaked  # one per replacement before the fix (6); others' are rare


# ------------------------------------------------------------------ fairness between clients
def test_fair_queue_keeps_the_last_worker_from_heavy_tasks():
    q = FairQueue(reserve=True)
    q.put("w1")
    q.put("w2")
    assert q.get("a", 1, heavy=True) == "w1"
    with pytest.raises(queue.Empty):  # the last idle worker is kept for light tasks
        q.get("b", 0.05, heavy=True)
    assert q.get("c", 1) == "w2"
    assert is_heavy(256, 100) and not is_heavy(256, 6) and is_heavy(50, 100, check=True)


def test_fair_queue_serves_the_client_served_longest_ago_first():
    q = FairQueue(reserve=False)
    q.put("w")
    for name in ("a", "b"):  # a was served, then b
        q.put(q.get(name, 1), name, held=True)
    assert q.get("x", 1) == "w"  # x holds the only worker
    order: list[str] = []

    def wait(name):
        worker = q.get(name, 10)
        order.append(name)
        q.put(worker, name, held=True)

    waiters = [threading.Thread(target=wait, args=(name,)) for name in ("b", "a")]
    for t in waiters:  # b queues first, then a
        t.start()
        for _ in range(200):  # until it waits (bounded)
            if len(q._waiting) == waiters.index(t) + 1:
                break
            time.sleep(0.01)
    q.put("w", "x", held=True)  # both hold nothing; a was served longest ago: a goes first
    for t in waiters:
        t.join(10)
    assert q.qsize() == 1
    assert order == ["a", "b"]


def test_a_client_past_the_time_limit_may_not_take_the_last_worker():
    shares = ClientShares(workers=2, time_limit_s=10.0)
    with shares.hold("a", idle=2):
        pass
    shares.penalise("a")
    with pytest.raises(TooManyTasksError) as exc:
        with shares.hold("a", idle=1):
            pass
    assert exc.value.status == 429 and int(exc.value.headers["Retry-After"]) > 0
    with shares.hold("a", idle=2), shares.hold("b", idle=1):  # a still has its share; b is not penalised
        with pytest.raises(TooManyTasksError):
            with shares.hold("a", idle=2):  # a penalised client holds at most workers - 1
                pass


def test_heavy_requests_of_two_clients_leave_a_worker_for_a_third(tmp_path):
    # Two clients looping slow checks used to hold both workers; every other request waited.
    with ServerProcess(
        tmp_path / "m.sqlite", tmp_path / "log", "--workers", "2", "--request-timeout", "20"
    ) as s:
        with s.client(timeout=60) as c:
            chain = c.post("/v1/models", json={"urdf": chain_urdf(100)}).json()["id"]
            planar = c.post("/v1/models", json={"name": "planar-2r"}).json()["id"]
        done: list[str] = []

        def heavy(ip):
            transport = __import__("httpx").HTTPTransport(local_address=ip)
            with __import__("httpx").Client(base_url=s.url, transport=transport, timeout=60) as c:
                c.post(f"/v1/models/{chain}/check", json={"samples": 50})
            done.append(ip)

        threads = [threading.Thread(target=heavy, args=(ip,)) for ip in ("127.0.0.2", "127.0.0.3")]
        for t in threads:
            t.start()
        time.sleep(0.5)
        with s.client(timeout=60) as c:
            answers = [
                c.post(f"/v1/models/{planar}/jacobian", json={"q": [0.1, 0.2]}).status_code for _ in range(3)
            ]
        light_done_with = len(done)
        for t in threads:
            t.join(60)
    assert answers == [200, 200, 200]
    assert light_done_with < 2  # the light requests did not wait for both heavy ones


# ------------------------------------------------------------------ changing address (issue 24, item 3)
def test_ipv6_clients_count_by_their_64_and_ipv4_by_the_address():
    same = {
        client_group(a) for a in ("2001:db8:1:2::1", "2001:db8:1:2:ffff:ffff:ffff:fffe", "2001:db8:1:2::9")
    }
    assert same == {"2001:db8:1:2::/64"}
    assert client_group("2001:db8:1:3::1") == "2001:db8:1:3::/64"
    assert client_group("::1") == "::/64"
    assert client_group("::ffff:192.0.2.7") == "192.0.2.7"  # IPv4-mapped: the IPv4 address
    assert client_group("127.0.0.2") == "127.0.0.2" and client_group("127.0.0.3") == "127.0.0.3"
    assert client_group("testclient") == "testclient" and client_group(None) is None


def test_the_fair_queue_keeps_serving_past_ten_thousand_addresses():
    # One request from each of 10 002 addresses (an IPv6 /48 holds 65 536 /64s): the queue forgets
    # the clients neither waiting nor holding, and goes on handing out its workers.
    q = FairQueue(reserve=False)
    q.put("w")
    for k in range(10_002):
        client = f"2001:db8:0:{k:x}::/64"
        assert q.get(client, 1) == "w"
        q.put("w", client, held=True)
    assert q.get("valid", 1) == "w"
    assert len(q._served) <= 10_001


def test_a_never_seen_client_waits_behind_one_served_before():
    q = FairQueue(reserve=False)
    q.put("w")
    q.put(q.get("valid", 1), "valid", held=True)  # the valid client was served once
    assert q.get("x", 1) == "w"  # x holds the only worker
    order: list[str] = []

    def wait(name):
        worker = q.get(name, 10)
        order.append(name)
        q.put(worker, name, held=True)

    waiters = [threading.Thread(target=wait, args=(name,)) for name in ("new-address", "valid")]
    for t in waiters:  # the new address queues first, then the valid client
        t.start()
        for _ in range(200):  # until it waits (bounded)
            if len(q._waiting) == waiters.index(t) + 1:
                break
            time.sleep(0.01)
    q.put("w", "x", held=True)
    for t in waiters:
        t.join(10)
    assert order == ["valid", "new-address"]  # a new address counts as served just now


def test_new_kinds_push_out_the_least_recently_seen_and_a_kind_is_a_fixed_size_key():
    book = CostBook()
    valid = Cost.of("jacobian", "planar", {}, 1, 2)
    book.observe(valid, 0.001)  # measured short: light
    for k in range(fairness._KINDS_KEPT + 10):  # a client inventing kinds
        book.observe(Cost.of("jacobian", "m", {"frame": f"f{k}" + "x" * 1000}, 1, 2), 0.001)
        if k % 1000 == 0:
            book.observe(valid, 0.001)  # the valid client's kind, in use all along
    assert book.expected_s(valid) is not None  # remembered: the oldest-inserted is not what goes
    assert book.expected_s(Cost.of("jacobian", "m", {"frame": "f0" + "x" * 1000}, 1, 2)) is None
    assert len(Cost.of("jacobian", "m", {"frame": "x" * 100_000}, 1, 2).kind) == 32


def test_a_task_still_running_only_raises_what_its_kind_is_expected_to_cost():
    book = CostBook()
    # A singularity batch of 19 on a 100-joint chain (declared work 19 x 100^3), found long at
    # SHORT_S while it runs: one configuration of it (10^6) is still heavy by its declared work.
    big = Cost.of("singularity", "chain100", {}, 19, 19 * 100**3)
    book.observe(big, SHORT_S * 1.01, running=True)
    one = Cost.of("singularity", "chain100", {}, 1, 100**3)
    assert book.admit(one)
    # A kind measured at 0.02 s per configuration (a 19-batch took 0.38 s): a task of it still
    # running at 0.25 s (0.013 s per configuration so far) does not make a 19-batch look lighter.
    kind = Cost.of("velocity", "chain100", {}, 19, 1900)
    book.observe(kind, 0.38)
    book.observe(kind, 0.25, running=True)
    assert book.expected_s(kind) == pytest.approx(0.38)
    assert book.admit(kind)


def test_single_configurations_measured_slow_per_configuration_leave_a_batch_light():
    # One planar-2r Jacobian takes 5 ms, nearly all of it the task's overhead: a batch of 100 of
    # them is not 100 x 5 ms. It is judged in its own size class (unmeasured, declared work 200).
    book = CostBook()
    for _ in range(3):
        book.observe(Cost.of("jacobian", "planar", {}, 1, 2), 0.005)
    assert book.expected_s(Cost.of("jacobian", "planar", {}, 100, 200)) is None
    assert not book.admit(Cost.of("jacobian", "planar", {}, 100, 200))
    assert Cost.of("jacobian", "planar", {}, 5, 10).kind == Cost.of("jacobian", "planar", {}, 16, 32).kind
    assert Cost.of("jacobian", "planar", {}, 4, 8).kind != Cost.of("jacobian", "planar", {}, 5, 10).kind


def test_the_cost_book_keeps_measured_and_unknown_slow_work_off_the_last_worker():
    book = CostBook()
    tiny = Cost.of("velocity", "m", {}, 1, 100)
    assert not book.admit(tiny)  # unmeasured, small declared work: the one probe
    other = Cost.of("velocity", "m2", {}, 1, 100)
    assert book.admit(other)  # a second task of unknown cost while the probe runs: heavy
    book.release(tiny)
    assert not book.admit(other)
    book.observe(other, 3 * SHORT_S)  # it ran long: its kind is slow now, for any batch size
    book.release(other)
    assert book.admit(Cost.of("velocity", "m2", {}, 1, 100))
    assert book.admit(Cost.of("velocity", "m3", {}, 1, 100))  # a new model: the analysis ran slow
    assert book.admit(Cost.of("jacobian", "m", {}, 19, 1900))  # unmeasured, large declared work
    measured = Cost.of("jacobian", "m", {}, 256, 25_600)
    book.observe(measured, SHORT_S / 10)  # measured short: light whatever its declared work
    assert not book.admit(measured)
    assert not book.admit(Cost.of("jacobian", "m", {"frame": "other"}, 1, 100))  # another kind: the probe
    assert book.admit(Cost.of("statics", "m", {}, 1, 100))  # unknown too, while the probe runs: heavy


def test_the_pool_records_a_long_task_before_it_ends(tmp_path):
    with client(tmp_path, workers=2, debug_hooks=True) as c:
        pool = c.app.state.pool
        cost = Cost.of("debug-sleep", "m", {}, 1, 1)
        sleeper = threading.Thread(
            target=pool.run, args=({"op": "debug", "action": "sleep", "seconds": 3},), kwargs={"cost": cost}
        )
        sleeper.start()
        seen = None
        for _ in range(250):  # bounded: until the running task is known long
            seen = pool.costs.expected_s(cost)
            if seen is not None or not sleeper.is_alive():
                break
            time.sleep(0.01)
        still_running = sleeper.is_alive()
        sleeper.join(30)
    assert seen is not None and seen >= SHORT_S and still_running
    assert pool.costs.expected_s(cost) >= 3.0  # and its whole time once it ended


def test_a_new_address_per_request_leaves_the_valid_client_only_200s(tmp_path):
    # Four threads, each request from a new loopback address, asking for slow batches that counted
    # as light (configurations x joints under 2000): the valid client used to get 503s.
    import httpx

    env = {"JACSERVE_QUEUE_TIMEOUT_S": "4"}
    args = ("--workers", "2", "--request-timeout", "3")
    with ServerProcess(tmp_path / "m.sqlite", tmp_path / "log", *args, env=env) as s:
        with s.client(timeout=60) as c:
            chain = c.post("/v1/models", json={"urdf": chain_urdf(100)}).json()["id"]
            planar = c.post("/v1/models", json={"name": "planar-2r"}).json()["id"]
        q = [[0.1] * 100] * 19
        bodies = [("singularity", {"q": q}), ("velocity", {"q": q, "qdot": [0.1] * 100})]
        stop, lock, sent = threading.Event(), threading.Lock(), []

        def attacker(k):
            name, body = bodies[k % 2]
            for _ in range(12):  # bounded; each request from an address never used before
                if stop.is_set():
                    return
                with lock:
                    ip = f"127.0.0.{20 + len(sent)}"
                    sent.append(ip)
                transport = httpx.HTTPTransport(local_address=ip)
                with httpx.Client(base_url=s.url, transport=transport, timeout=30) as a:
                    try:
                        a.post(f"/v1/models/{chain}/{name}", json=body)
                    except httpx.HTTPError:
                        pass

        threads = [threading.Thread(target=attacker, args=(k,)) for k in range(4)]
        for t in threads:
            t.start()
        time.sleep(1.0)  # the attack holds the workers
        answers = []
        with s.client(timeout=30) as c:
            for _ in range(4):
                answers.append(c.post(f"/v1/models/{planar}/jacobian", json={"q": [0.1, 0.2]}).status_code)
        stop.set()
        for t in threads:
            t.join(60)
    assert answers == [200, 200, 200, 200], answers
    assert len(sent) >= 4


# ------------------------------------------------------------------ bad options
def test_bad_port_and_missing_store_folder_are_one_line_errors(tmp_path):
    missing = tmp_path / "nonexistent" / "dir" / "x.sqlite"
    for args, words in (
        (["--port", "99999"], "--port 99999"),
        (["--port", "1", "--store", str(missing)], "does not exist"),
    ):
        out = subprocess.run(
            [sys.executable, "-m", "jacserve.service", *args],
            capture_output=True,
            text=True,
            timeout=60,
            cwd=REPO,
        )
        assert out.returncode == 2, out.stderr
        lines = out.stderr.strip().splitlines()
        assert len(lines) == 1 and words in lines[0] and "Traceback" not in out.stderr, out.stderr
    assert not missing.parent.exists()  # no silent mkdir
