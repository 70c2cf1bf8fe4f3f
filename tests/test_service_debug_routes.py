"""``/v1/debug``: mounted only with the ``debug_hooks`` setting on; without it the routes do not exist.

Without the hooks every method and every body answers the plain 404 of an unknown path (not a 405
for the wrong method nor a 422 for a bad body, which would say the route is there), and the
OpenAPI schema never lists them. With the hooks on they answer, and are still left out of it.
"""

from __future__ import annotations

from test_service_support import assert_error, client

PROBES = (
    ("get", "/v1/debug/crash", None),  # wrong method: a 405 if the route existed
    ("post", "/v1/debug/crash", {"kind": "no-such-kind"}),  # bad body: a 422 if it existed
    ("post", "/v1/debug/sleep", {"seconds": -1}),
    ("post", "/v1/debug/allocate", {"megabytes": 0}),
    ("post", "/v1/debug/open", None),
    ("post", "/v1/debug/crash", {}),
    ("put", "/v1/debug/anything", None),
)


def _mounts(app) -> int:
    """How many times the debug router is mounted on ``app`` (its routes copied, or included whole)."""
    from jacserve.service.routers import debug

    copied = sum(getattr(route, "path", "") == "/v1/debug/sleep" for route in app.routes)
    return copied + sum(getattr(route, "original_router", None) is debug.router for route in app.routes)


def test_without_the_hooks_debug_routes_do_not_exist(tmp_path):
    with client(tmp_path) as c:
        for method, path, body in PROBES:
            assert_error(c.request(method.upper(), path, json=body), 404, "not_found")
        assert not any(p.startswith("/v1/debug") for p in c.get("/openapi.json").json()["paths"])
        assert _mounts(c.app) == 0
        assert c.post("/v1/models", json={"name": "planar-2r"}).status_code in (200, 201)  # the rest works


def test_with_the_hooks_debug_routes_answer_and_stay_out_of_the_schema(tmp_path):
    with client(tmp_path, debug_hooks=True) as c:
        assert c.post("/v1/debug/sleep", json={"seconds": 0}).status_code == 200
        assert_error(c.post("/v1/debug/sleep", json={"seconds": -1}), 422)  # validated: the route is there
        assert c.get("/v1/debug/crash").status_code == 405
        assert not any(p.startswith("/v1/debug") for p in c.get("/openapi.json").json()["paths"])
        assert _mounts(c.app) == 1
    with c:  # the lifespan again, on the same app: mounted once
        assert _mounts(c.app) == 1
