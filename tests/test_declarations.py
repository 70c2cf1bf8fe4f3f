"""One declaration per analysis: a toy analysis declared outside jacserve appears in every front end.

The toy (``toy-reach``: the distance of the frame origin from the base origin, times a factor) is
written to a temporary folder as a module and an installed distribution's entry point in the
``jacserve.analyses`` group, as a package adding an analysis would ship it. The test then finds it
in the CLI (its subcommand, flags, help with defaults, text and JSON, warnings), in ``print``, over
HTTP on a real server (its route, its request schema in the OpenAPI, its answer and warnings), and
checks its number against the closed form of the planar 2R arm: ``|p| = sqrt(l1² + l2² + 2 l1 l2 cos θ2)``.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from jacserve.core.errors import InputError
from jacserve.usecases import catalog, declarations

from helpers import run_cli

# The bundled planar 2R arm: link lengths from its URDF (joint2's origin, the tip's origin).
L1, L2 = 0.5, 0.3

TOY = '''
"""A toy analysis declared outside jacserve: the reach of a frame."""
from dataclasses import dataclass

import numpy as np

from jacserve.core.display import Table
from jacserve.core.results import Result, Vector
from jacserve.usecases.declarations import FRAME, Q, Analysis, Kind, Param, register


@dataclass(frozen=True)
class ReachResult(Result):
    """The distance of a frame's origin from the base origin.

    Attributes:
        distance: |p_0_n| times scale [m].
        frame: the frame {n}.
        q: the configuration [rad or m].
        scale: the factor.
    """

    distance: float
    frame: str
    q: Vector
    scale: float


def reach(robot, q, frame=None, scale=1.0):
    frame = robot.resolve_frame(frame)
    q = robot.configuration(q)
    return ReachResult(
        distance=scale * float(np.linalg.norm(robot.pose(q, frame).p)), frame=frame, q=q, scale=scale
    )


def table(r):
    return Table(f"reach of {r.frame} [m]", ("distance",), ("value",), [[r.distance]], index_name="measure")


TOY = register(
    Analysis(
        "toy-reach",
        "the distance of the frame origin from the base origin",
        reach,
        (Q, FRAME, Param("scale", Kind.NUMBER, "a factor", default=1.0, low=0.0, low_open=True, high=10.0)),
        (ReachResult,),
        table=table,
        warm_up=({},),
    )
)
'''


@pytest.fixture(scope="module")
def plugin(tmp_path_factory) -> Path:
    """A folder holding the toy module and a distribution whose entry point names it."""
    root = tmp_path_factory.mktemp("plugin")
    (root / "jacserve_toy.py").write_text(textwrap.dedent(TOY))
    info = root / "jacserve_toy-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: jacserve-toy\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[jacserve.analyses]\ntoy = jacserve_toy:TOY\n")
    return root


@pytest.fixture(scope="module")
def toy(plugin):
    """The toy imported in this process (registered), removed from the registry afterwards."""
    sys.path.insert(0, str(plugin))
    try:
        import jacserve_toy

        yield jacserve_toy
    finally:
        sys.path.remove(str(plugin))
        declarations.unregister("toy-reach")
        sys.modules.pop("jacserve_toy", None)


def _reach(q) -> float:
    return math.sqrt(L1**2 + L2**2 + 2 * L1 * L2 * math.cos(q[1]))


def test_the_toy_is_a_cli_command_with_the_shared_flags(toy, capsys):
    with pytest.raises(SystemExit) as exited:
        run_cli(capsys, "toy-reach", "--help")
    out = capsys.readouterr().out
    assert exited.value.code == 0
    for flag in ("--q", "--deg", "--frame", "--xacro-arg", "--package-path", "--json", "--scale"):
        assert flag in out, flag
    assert "(default: 1.0)" in out  # the help states the declared default


def test_the_toy_answers_in_text_and_json(toy, capsys):
    code, out, err = run_cli(capsys, "toy-reach", "planar-2r", "--q", "0.3,0.9", "--json", "--scale", "2")
    assert code == 0, err
    doc = json.loads(out)
    assert abs(doc["distance"] - 2 * _reach((0.3, 0.9))) < 1e-12
    assert doc["frame"] == "tip" and doc["scale"] == 2 and doc["warnings"] == []
    code, out, err = run_cli(capsys, "toy-reach", "planar-2r", "--q", "0.3,40", "--deg")
    assert code == 0 and out.startswith("reach of tip [m]"), out
    assert f"{_reach((0.3, math.radians(40))):.6g}" in out


def test_the_toy_gets_the_warnings_every_result_carries(toy, capsys):
    # q outside the limits (joint1 at 4.5 rad > pi), and a stretched arm: singular in rows vx, vy.
    code, _, err = run_cli(capsys, "toy-reach", "planar-2r", "--q", "4.5,0")
    assert code == 0
    assert "warning: q outside the joint limits: joint1 = 4.5" in err
    assert "warning: at a singularity: rank 1 < 2 (rows vx,vy of tip)" in err


def test_the_toy_flags_are_checked_in_one_line(toy, capsys):
    code, out, err = run_cli(capsys, "toy-reach", "planar-2r", "--scale", "0")
    assert code == 1 and out == ""
    assert err == "jacserve toy-reach: error: --scale: 0 is out of range; it must be > 0 and <= 10\n"


def test_the_toy_prints_as_its_declared_table(toy):
    import jacserve

    result = declarations.call(catalog.get("toy-reach"), jacserve.load("planar-2r"), [0.3, 0.9], {})
    assert str(result).splitlines()[0] == "reach of tip [m]"
    assert "<table" in result._repr_html_()


def test_an_unknown_analysis_lists_the_declared_ones():
    with pytest.raises(InputError, match=r"unknown analysis 'reach'; analyses: .*jacobian, velocity"):
        catalog.get("reach")


def test_the_toy_is_an_http_route_in_the_openapi_with_warnings(plugin, tmp_path):
    from test_service_support import ServerProcess

    env = {"PYTHONPATH": os.pathsep.join([str(plugin), os.environ.get("PYTHONPATH", "")])}
    server = ServerProcess(tmp_path / "models.sqlite", tmp_path / "log.jsonl", "--workers", "1", env=env)
    try:
        with server.client() as api:
            spec = api.get("/openapi.json").json()
            assert "/v1/models/{model_id}/toy-reach" in spec["paths"]
            schema = spec["components"]["schemas"]["ToyReachRequest"]
            assert set(schema["properties"]) == {"q", "frame", "scale"}
            assert "ReachOut" in spec["components"]["schemas"]
            model = api.post("/v1/models", json={"name": "planar-2r"}).json()["id"]
            one = api.post(f"/v1/models/{model}/toy-reach", json={"q": [0.3, 0.9], "scale": 3.0})
            assert one.status_code == 200, one.text
            assert abs(one.json()["distance"] - 3 * _reach((0.3, 0.9))) < 1e-12
            batch = api.post(f"/v1/models/{model}/toy-reach", json={"q": [[0.3, 0.9], [4.5, 0.0]]}).json()
            pairs = zip(batch["results"], ([0.3, 0.9], [4.5, 0.0]))
            assert all(abs(r["distance"] - _reach(q)) < 1e-12 for r, q in pairs)
            assert batch["results"][0]["warnings"] == []
            assert any(w.startswith("q outside the joint limits") for w in batch["results"][1]["warnings"])
            bad = api.post(f"/v1/models/{model}/toy-reach", json={"q": [0.3, 0.9], "scale": 11})
            assert bad.status_code == 422 and bad.json()["error"]["code"] == "invalid_request"
    finally:
        server.stop()


def test_the_toy_is_found_by_a_fresh_cli_process(plugin):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(plugin), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run(
        [sys.executable, "-m", "jacserve", "toy-reach", "planar-2r", "--q", "0.3,0.9", "--json"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert abs(json.loads(out.stdout)["distance"] - _reach((0.3, 0.9))) < 1e-12


def test_the_plugin_scan_sees_the_toy_where_importlib_metadata_does(plugin, tmp_path):
    from importlib.metadata import distributions, entry_points

    from jacserve.usecases.plugin_scan import may_declare

    group = declarations.ENTRY_POINT_GROUP
    assert may_declare(group, [str(plugin)])
    assert [p.name for d in distributions(path=[str(plugin)]) for p in d.entry_points if p.group == group]
    assert not may_declare("jacserve.no-such-group", [str(plugin)])
    # A distribution without entry points, one naming another group, a missing folder: nothing.
    bare = tmp_path / "bare"
    (bare / "other-1.0.dist-info").mkdir(parents=True)
    (bare / "third-1.0.dist-info").mkdir()
    (bare / "third-1.0.dist-info" / "entry_points.txt").write_text("[console_scripts]\nthird = third:main\n")
    (bare / "old.egg-info").write_text("Metadata-Version: 1.0\n")  # an egg-info that is a file
    assert not may_declare(group, [str(bare), str(tmp_path / "missing")])
    assert not list(distributions(path=[str(bare)]))[0].entry_points.select(group=group)
    # An .egg folder's EGG-INFO (as importlib.metadata reads it), a zip on the path: looked for.
    egg = tmp_path / "toy-0.1.egg" / "EGG-INFO"
    egg.mkdir(parents=True)
    (egg / "entry_points.txt").write_text(f"[{group}]\ntoy = jacserve_toy:TOY\n")
    assert may_declare(group, [str(egg.parent)])
    (tmp_path / "plugins.zip").write_bytes(b"PK\x05\x06" + bytes(18))  # an empty zip archive
    assert may_declare(group, [str(tmp_path / "plugins.zip")])
    # On this interpreter's path: wherever importlib.metadata finds entry points, the scan does too.
    for name in (group, "console_scripts", "pytest11", "jacserve.no-such-group"):
        if entry_points(group=name):
            assert may_declare(name), name
    assert not entry_points(group="jacserve.no-such-group") and not may_declare("jacserve.no-such-group")


def test_the_plugin_scan_reads_the_path_when_the_metadata_backport_is_loaded(plugin, monkeypatch):
    """Dask imports the importlib_metadata backport, whose path finder reads the same folders."""

    from jacserve.usecases.plugin_scan import may_declare

    importlib_metadata = pytest.importorskip("importlib_metadata")  # installed with the test extra (Dask)
    backport = importlib_metadata.MetadataPathFinder()
    monkeypatch.setattr(sys, "meta_path", [*sys.meta_path, backport])
    assert not may_declare("jacserve.no-such-group", [str(plugin)])
    assert may_declare(declarations.ENTRY_POINT_GROUP, [str(plugin)])

    class Elsewhere:  # a finder of distributions that are not on the path: only importlib.metadata knows
        def find_distributions(self, context=None):
            return iter(())

    monkeypatch.setattr(sys, "meta_path", [*sys.meta_path, Elsewhere()])
    assert may_declare("jacserve.no-such-group", [str(plugin)])
