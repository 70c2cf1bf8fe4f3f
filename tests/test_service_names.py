"""Names and headers on a real server (h11 on loopback): refused at upload, and never a broken answer head.

Before the name check, a URDF whose tip link held CR/LF (as XML character references), a bidi
override or a zero-width space was stored, and the ``.npy`` endpoint's ``X-Jacserve-Frame``
header then failed inside h11: an empty reply (CR/LF) or a 500 (a character outside latin-1).
Now the upload is a one-line 422 naming the character, ``frame`` and ``lock`` are checked the
same way, a legal non-ASCII frame (``gelenk_ü``, ``関節``) comes back percent-encoded (decoded here
with the standard library), and a model a store of an older jacserve already holds with such
a name is answered with a JSON 422, not an empty reply.
"""

from __future__ import annotations

import io
import json
import time
from urllib.parse import unquote

import httpx
import numpy as np
import pytest

from jacserve.model.urdf import canonicalize
from jacserve.service.store import SQLiteStore, StoredModel, model_id
from test_service_support import ServerProcess, assert_error

NPY = {"content-type": "application/x-npy"}
BAD = {
    "crlf": ("tip&#13;&#10;X-Evil: 1", "U+000D"),
    "bidi": ("tip\u202egpj", "U+202E"),
    "zw": ("ti\u200bp", "U+200B"),
}


def _urdf(tip: str) -> str:
    return f"""<robot name="r"><link name="base"/><link name="{tip}"/>
<joint name="j" type="revolute"><parent link="base"/><child link="{tip}"/><origin xyz="0 0 0.5"/>
<axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint></robot>"""


def _npy(rows: int = 3) -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.linspace(-1, 1, rows).reshape(rows, 1))
    return buf.getvalue()


def _legacy(tip: str) -> StoredModel:
    """A model as an older jacserve stored it: canonical text and info with ``tip`` as the tip name."""
    canonical = canonicalize(_urdf("TIPNAME"))
    urdf = canonical.xml.replace("TIPNAME", tip.replace("\r", "&#13;").replace("\n", "&#10;"))
    info = {"n": 1, "joints": [], "frames": [{"name": tip, "kind": "link"}], "default_frame": tip}
    return StoredModel(model_id(urdf, "r", tip, None), "r", urdf, tip, None, info, "upload", time.time())


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("names")
    store = SQLiteStore(root / "m.sqlite", create_parent=False)
    legacy = {
        key: store.put(_legacy(name.replace("&#13;&#10;", "\r\n")))[0].id for key, (name, _) in BAD.items()
    }
    store.close()
    with ServerProcess(root / "m.sqlite", root / "log", "--workers", "1") as s:
        s.legacy = legacy
        yield s


@pytest.mark.parametrize("key", list(BAD))
def test_an_upload_with_an_invisible_character_in_a_name_is_a_one_line_422(server, key):
    name, code = BAD[key]
    with server.client() as c:
        before = c.get("/v1/models").json()["total"]
        error = assert_error(c.post("/v1/models", json={"urdf": _urdf(name)}), 422)
        assert code in error["message"] and "\n" not in error["message"], error
        assert c.get("/v1/models").json()["total"] == before  # nothing stored


@pytest.mark.parametrize(
    "body,field",
    [
        ({"name": "ur5", "frame": "tool0\u202e"}, "frame"),
        ({"name": "ur5", "frame": "tool0\r\nX-Evil: 1"}, "frame"),
        ({"name": "planar-2r", "lock": {"joint1\u200b": 0.0}}, "lock"),
        ({"urdf": _urdf("tip"), "frame": "tip\u2028"}, "frame"),
    ],
)
def test_frame_and_lock_names_are_checked_the_same_way(server, body, field):
    with server.client() as c:
        error = assert_error(c.post("/v1/models", json=body), 422, "invalid_input")
        assert error.get("field") == field and "U+" in error["message"], error


@pytest.mark.parametrize("tip", ["gelenk_ü", "関節"])
def test_a_legal_non_ascii_frame_comes_back_percent_encoded(server, tip):
    with server.client() as c:
        r = c.post("/v1/models", json={"urdf": _urdf(tip)})
        assert r.status_code in (200, 201), r.text
        assert r.json()["default_frame"] == tip
        a = c.post(f"/v1/models/{r.json()['id']}/jacobians", content=_npy(), headers=NPY)
        assert a.status_code == 200, a.text[:300]
        raw = dict(a.headers.raw)[b"x-jacserve-frame"]
        assert raw == b"".join(bytes([b]) if b < 0x80 else f"%{b:02X}".encode() for b in tip.encode())
        assert unquote(raw.decode("ascii"), errors="strict") == tip
        J = np.load(io.BytesIO(a.content))
        assert J.shape == (3, 6, 1) and a.headers["x-jacserve-shape"] == "3,6,1"


@pytest.mark.parametrize("key", list(BAD))
def test_a_model_an_older_store_holds_is_answered_in_json_not_an_empty_reply(server, key):
    id, code = server.legacy[key], BAD[key][1]
    with server.client() as c:
        assert c.get(f"/v1/models/{id}").status_code == 200
        try:
            a = c.post(f"/v1/models/{id}/jacobians", content=_npy(), headers=NPY)
        except httpx.RemoteProtocolError as exc:  # the empty reply of h11's failed header
            pytest.fail(f"no answer: {exc}")
        error = assert_error(a, 422)
        assert code in error["message"], error
        j = c.post(f"/v1/models/{id}/jacobian", json={"q": [0.1]})
        assert code in assert_error(j, 422)["message"]
    log = server.log.read_text(errors="replace")
    assert "Traceback" not in log, log[-2000:]
    assert all(json.loads(line) for line in log.splitlines() if line.startswith("{"))
