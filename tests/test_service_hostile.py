"""Hostile uploads: each is a 4xx JSON error, the server keeps answering, no worker crashes, no file is read.

"No file outside the upload is opened" is checked in both processes that could: the worker that
parses (its audit hook reports every open, listdir, exec or socket call made while a task runs,
in ``GET /health``; the ``/v1/debug/open`` hook is the positive control that the report works),
and the server process (an audit hook in this test process, where the TestClient app runs,
records opens of the files the payloads point at).
"""

from __future__ import annotations

import sys

import pytest

from test_service_support import PLANAR_2R, assert_error, chain_urdf, client

_LINK = '<link name="{}"/>'


def _joint(name, parent, child, jtype="revolute", extra='<axis xyz="0 0 1"/>'):
    return (
        f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="0 0 0.1"/>{extra}</joint>'
    )


def _robot(*parts: str, head: str = "") -> str:
    return head + '<robot name="hostile">' + "".join(parts) + "</robot>"


_LAUGHS = (
    '<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY lol "lol">'
    + "".join(
        f'<!ENTITY lol{i} "{("&lol" + str(i - 1) + ";") * 10 if i > 1 else "&lol;" * 10}">'
        for i in range(1, 10)
    )
    + ']><robot name="&lol9;"><link name="a"/></robot>'
)
_TWO_LINKS = _LINK.format("a") + _LINK.format("b")

#: name -> (URDF text, expected status, expected error code, words the message must contain)
HOSTILE = {
    "billion laughs": (_LAUGHS, 422, "invalid_urdf", "DOCTYPE"),
    "external entity": (
        '<!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]><robot name="&x;"><link name="a"/></robot>',
        422,
        "invalid_urdf",
        "DOCTYPE",
    ),
    "external DTD over the network": (
        '<!DOCTYPE robot SYSTEM "http://127.0.0.1:9/evil.dtd"><robot name="r"><link name="a"/></robot>',
        422,
        "invalid_urdf",
        "DOCTYPE",
    ),
    "parameter entity": (
        '<!DOCTYPE r [<!ENTITY % p SYSTEM "file:///etc/shadow"> %p;]><robot name="r"/>',
        422,
        "invalid_urdf",
        "",
    ),
    "NaN origin": (
        _robot(_TWO_LINKS, _joint("j", "a", "b").replace('xyz="0 0 0.1"', 'xyz="nan 0 0"')),
        422,
        "invalid_urdf",
        "finite",
    ),
    "infinite limit": (
        _robot(
            _TWO_LINKS, _joint("j", "a", "b", extra='<axis xyz="0 0 1"/><limit lower="-1e999" upper="1"/>')
        ),
        422,
        "invalid_urdf",
        "finite",
    ),
    "loop": (
        _robot(_TWO_LINKS, _joint("j1", "a", "b"), _joint("j2", "b", "a")),
        422,
        "invalid_urdf",
        "",
    ),
    "two parents": (
        _robot(_TWO_LINKS, _LINK.format("c"), _joint("j1", "a", "c"), _joint("j2", "b", "c")),
        422,
        "invalid_urdf",
        "two parent",
    ),
    "duplicate link": (_robot(_LINK.format("a"), _LINK.format("a")), 422, "invalid_urdf", "twice"),
    "duplicate joint": (
        _robot(_TWO_LINKS, _LINK.format("c"), _joint("j", "a", "b"), _joint("j", "b", "c")),
        422,
        "invalid_urdf",
        "twice",
    ),
    "unknown joint type": (
        _robot(_TWO_LINKS, _joint("j", "a", "b", jtype="screw")),
        422,
        "invalid_urdf",
        "unknown type",
    ),
    "floating joint": (
        _robot(_TWO_LINKS, _joint("j", "a", "b", jtype="floating")),
        422,
        "unsupported_model",
        "floating",
    ),
    "planar joint": (
        _robot(_TWO_LINKS, _joint("j", "a", "b", jtype="planar")),
        422,
        "unsupported_model",
        "planar",
    ),
    "zero axis": (
        _robot(_TWO_LINKS, _joint("j", "a", "b", extra='<axis xyz="0 0 0"/>')),
        422,
        "invalid_urdf",
        "axis",
    ),
    "missing child link": (
        _robot(_LINK.format("a"), _joint("j", "a", "ghost")),
        422,
        "invalid_urdf",
        "ghost",
    ),
    "no moving joint": (
        _robot(_TWO_LINKS, _joint("j", "a", "b", jtype="fixed")),
        422,
        "unsupported_model",
        "moving",
    ),
    "not a robot": ("<html><body>hi</body></html>", 422, "invalid_urdf", "<robot>"),
    "malformed XML": ("<robot name='r'><link name='a'></robot>", 422, "invalid_urdf", "malformed"),
    "control characters": ("<robot name='r'>\x00\x01</robot>", 422, "invalid_urdf", ""),
    "xacro": (
        '<robot xmlns:xacro="http://www.ros.org/wiki/xacro" name="r"><xacro:include filename="/etc/passwd"/>'
        '<link name="a"/></robot>',
        422,
        "invalid_urdf",
        "xacro",
    ),
    "4000-link chain (link cap)": (chain_urdf(4000), 422, "invalid_urdf", "1000 links"),
    "400-deep chain (depth cap)": (chain_urdf(400), 422, "invalid_urdf", "deeper than 300"),
    "wide tree (link cap)": (
        _robot(
            _LINK.format("root"),
            *(_LINK.format(f"x{i}") + _joint(f"j{i}", "root", f"x{i}") for i in range(1500)),
        ),
        422,
        "invalid_urdf",
        "1000",
    ),
    "too many joint variables": (chain_urdf(150), 422, "unsupported_model", "at most 100"),
    "over the URDF size cap": (
        _robot(_TWO_LINKS, "<!-- " + "x" * 1_100_000 + " -->"),
        422,
        "invalid_urdf",
        "byte limit",
    ),
    "deeply nested elements": (
        _robot(_TWO_LINKS, _joint("j", "a", "b"), "<x>" * 100_000 + "</x>" * 100_000),
        201,
        None,
        "",
    ),
}

#: Uploads whose dangerous parts are dropped: accepted, and nothing they point at is ever opened.
DEFUSED = {
    "mesh at a system file": '<visual><geometry><mesh filename="file:///etc/passwd"/></geometry></visual>',
    "package path escaping": '<collision><geometry><mesh filename="package://../../../etc/shadow"/></geometry></collision>',
    "XInclude": '<xi:include xmlns:xi="http://www.w3.org/2001/XInclude" href="/etc/passwd" parse="text"/>',
}

_WATCHED = ("/etc/passwd", "/etc/shadow", "evil.dtd")


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    with client(tmp_path_factory.mktemp("hostile"), workers=1, debug_hooks=True) as c:
        yield c


@pytest.fixture(scope="module")
def opened_here():
    """Opens of the watched files in this process (the server process of the TestClient app)."""
    seen: list[str] = []
    state = {"on": True}

    def hook(event, args):
        if state["on"] and event == "open" and args and any(w in str(args[0]) for w in _WATCHED):
            seen.append(str(args[0]))

    sys.addaudithook(hook)  # cannot be removed: switched off at teardown instead
    yield seen
    state["on"] = False


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_hostile_upload_is_a_4xx_json_error_and_the_server_survives(api, opened_here, case):
    text, status, code, words = HOSTILE[case]
    r = api.post("/v1/models", json={"urdf": text})
    if status == 201:
        assert r.status_code in (200, 201), r.text[:300]
    else:
        err = assert_error(r, status, code)
        assert words in err["message"], err
        assert len(err["message"]) < 1000 and "\n" not in err["message"]
    health = api.get("/health").json()
    assert health["status"] == "ok"
    assert health["workers"]["crashes"] == 0 and health["workers"]["restarts"] == 0, health
    assert opened_here == []


@pytest.mark.parametrize("case", sorted(DEFUSED))
def test_references_to_files_are_dropped_never_opened(api, opened_here, case):
    urdf = PLANAR_2R.replace('<link name="link1">', '<link name="link1">' + DEFUSED[case], 1)
    if case == "XInclude":
        urdf = PLANAR_2R.replace("</robot>", DEFUSED[case] + "</robot>")
    assert DEFUSED[case] in urdf
    r = api.post("/v1/models", json={"urdf": urdf})
    assert r.status_code in (200, 201), r.text
    canonical = api.get(f"/v1/models/{r.json()['id']}/urdf").text
    assert "mesh" not in canonical and "include" not in canonical and "etc" not in canonical
    assert opened_here == []


def test_bad_names_frames_and_locks(api):
    assert_error(
        api.post("/v1/models", json={"urdf": PLANAR_2R, "frame": "../../etc/passwd"}), 422, "unknown_frame"
    )
    assert_error(
        api.post("/v1/models", json={"urdf": PLANAR_2R, "lock": {"ghost": 0.1}}), 422, "invalid_urdf"
    )
    assert_error(api.post("/v1/models", json={"name": "../models/planar_2r.urdf"}), 422, "invalid_request")
    assert_error(api.post("/v1/models", json={"urdf": 42}), 422, "invalid_request")
    assert_error(
        api.post("/v1/models", content=b"[]" * 10, headers={"content-type": "application/json"}), 422
    )


def test_text_that_is_not_unicode(api):
    lone = b'{"urdf": "\\ud800<robot name=\\"r\\"><link name=\\"a\\"/></robot>"}'
    r = api.post("/v1/models", content=lone, headers={"content-type": "application/json"})
    assert_error(r, 422)
    r = api.post("/v1/models", content=b"\xff\xfe{}", headers={"content-type": "application/json"})
    assert_error(r, 422, "invalid_request")


def test_oversize_body_is_refused_before_it_is_read(api):
    big = b'{"urdf": "' + b"x" * 50_000_000 + b'"}'
    r = api.post("/v1/models", content=big, headers={"content-type": "application/json"})
    assert "byte limit" in assert_error(r, 413, "request_too_large")["message"]
    assert api.get("/health").json()["status"] == "ok"


def test_no_worker_touched_a_file_and_the_audit_does_report_one(api, opened_here):
    workers = api.get("/health").json()["workers"]
    assert workers["sandbox_events"] == [] and workers["crashes"] == 0, workers
    assert opened_here == []
    # positive control: a task that does open a file is reported
    assert api.post("/v1/debug/open", json={}).status_code == 200
    assert any(
        e.startswith("open: /dev/null") for e in api.get("/health").json()["workers"]["sandbox_events"]
    )
