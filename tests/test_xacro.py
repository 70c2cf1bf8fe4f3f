"""xacro MODELs (CLI and Python, never HTTP): arguments, $(find PKG) and package:// by the three rules,
and one-line errors naming the file. The fixtures are small xacro files under tests/fixtures/xacro."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import jacserve
from jacserve.cli import main
from jacserve.core.errors import InputError, URDFError
from jacserve.model import xacro
from test_service_support import assert_error, client

from helpers import assert_close

FIXTURES = Path(__file__).parent / "fixtures" / "xacro"
TWO_LINK = FIXTURES / "two_link_description" / "urdf" / "two_link.urdf.xacro"
ONE_LINK = FIXTURES / "workspace" / "one_link.urdf.xacro"


def _planar_2r_jacobian(l1, l2, t1, t2):
    """docs/conventions.md, the worked check: J_0 of the 2-link arm, rows vx, vy."""
    s1, c1, s12, c12 = np.sin(t1), np.cos(t1), np.sin(t1 + t2), np.cos(t1 + t2)
    return np.array([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12]])


def test_xacro_arm_loads_as_its_expansion_with_arguments():
    default = jacserve.load(TWO_LINK)
    assert default.name == "two_link" and default.n == 2 and default.default_frame == "tip"
    assert_close(
        default.jacobian([0.3, 0.9], rows="vx,vy").matrix, _planar_2r_jacobian(0.5, 0.3, 0.3, 0.9), 1e-12
    )
    longer = jacserve.load(TWO_LINK, xacro_args=["l1:=0.7", "l2:=0.25"])
    assert_close(
        longer.jacobian([0.3, 0.9], rows="vx,vy").matrix, _planar_2r_jacobian(0.7, 0.25, 0.3, 0.9), 1e-12
    )
    mapping = jacserve.load(TWO_LINK, xacro_args={"l1": "0.7", "l2": "0.25"})
    assert mapping.urdf.xml == longer.urdf.xml
    # Effort limits come through the macro: the force capacity of the 2R arm at (0, π/2) by hand.
    cap = longer.force_capacity([0.0, np.pi / 2], direction=[1, 0, 0])
    assert cap.max_force == pytest.approx(30 / 0.25) and cap.limiting_joint == "link2_joint"


def test_find_by_package_xml_walking_up_from_the_file():
    # two_link.urdf.xacro's $(find two_link_description) is the folder above it holding package.xml.
    assert (
        xacro.find_package("two_link_description", [], TWO_LINK)
        == (FIXTURES / "two_link_description").resolve()
    )


def test_find_under_package_paths_by_package_xml_or_folder_name():
    roots = [FIXTURES / "pkgs", FIXTURES]
    assert (
        xacro.find_package("common_macros", roots, ONE_LINK)
        == (FIXTURES / "pkgs" / "common_macros").resolve()
    )
    assert (
        xacro.find_package("two_link_description", roots, ONE_LINK)
        == (FIXTURES / "two_link_description").resolve()
    )


def test_package_paths_and_ros_package_path(monkeypatch):
    with pytest.raises(URDFError, match=r"one_link\.urdf\.xacro: package 'common_macros' not found"):
        jacserve.load(ONE_LINK)
    r = jacserve.load(ONE_LINK, package_paths=[FIXTURES / "pkgs", FIXTURES])
    assert r.n == 1 and r.pose([0.0]).p == pytest.approx([0.4, 0, 0])
    monkeypatch.setenv("ROS_PACKAGE_PATH", f"{FIXTURES / 'pkgs'}:{FIXTURES}")
    assert jacserve.load(ONE_LINK).urdf.xml == r.urdf.xml


def test_package_uri_in_an_include_resolves():
    # one_link includes package://two_link_description/urdf/link.xacro for its z_link macro.
    r = jacserve.load(ONE_LINK, package_paths=[FIXTURES / "pkgs", FIXTURES])
    assert r.joint_names == ("link1_joint",) and r.urdf.joint("link1_joint").effort == 10


@pytest.mark.parametrize(
    ("name", "args", "message"),
    [
        (
            "broken.urdf.xacro",
            None,
            r"broken\.urdf\.xacro: xacro could not expand it: name 'undefined_length'",
        ),
        ("needs_arg.urdf.xacro", None, r"needs_arg\.urdf\.xacro: .*undefined argument 'length'.*--xacro-arg"),
        ("missing.urdf.xacro", None, r"no such URDF file"),
    ],
)
def test_bad_xacro_is_one_line_naming_the_file(name, args, message):
    with pytest.raises(jacserve.JacserveError, match=message) as info:
        jacserve.load(FIXTURES / "workspace" / name, xacro_args=args)
    assert "\n" not in str(info.value)


def test_malformed_xml_is_one_line(tmp_path):
    bad = tmp_path / "bad.urdf.xacro"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(URDFError, match=r"bad\.urdf\.xacro: xacro could not expand it") as info:
        jacserve.load(bad)
    assert "\n" not in str(info.value)


def test_argument_and_path_errors():
    with pytest.raises(InputError, match="NAME:=VALUE"):
        jacserve.load(TWO_LINK, xacro_args=["l1=0.7"])
    with pytest.raises(InputError, match="no such package path"):
        jacserve.load(TWO_LINK, package_paths=[FIXTURES / "nowhere"])
    with pytest.raises(InputError, match=r"apply to a \.xacro MODEL"):
        jacserve.load("planar-2r", xacro_args=["a:=1"])


def test_cli_xacro_flags(capsys):
    argv = ["jacobian", str(TWO_LINK), "--q", "0.3,0.9", "--rows", "vx,vy", "--xacro-arg", "l1:=0.7"]
    assert main([*argv, "--xacro-arg", "l2:=0.25", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert_close(data["matrix"], _planar_2r_jacobian(0.7, 0.25, 0.3, 0.9), 1e-12)
    paths = ["--package-path", str(FIXTURES / "pkgs"), "--package-path", str(FIXTURES)]
    assert main(["info", str(ONE_LINK), *paths, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n"] == 1
    assert main(["info", str(ONE_LINK)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "common_macros" in err and "--package-path" in err
    assert main(["info", str(TWO_LINK), "--xacro-arg", "l1"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("jacserve info: error: --xacro-arg:")


def test_xacro_never_over_http(tmp_path):
    """The service takes URDF text or a registry name only: a xacro path is no model name it knows."""
    with client(tmp_path, workers=1) as api:
        by_path = api.post("/v1/models", json={"name": "two_link.urdf.xacro"})
        assert by_path.status_code == 404, by_path.text
        text = TWO_LINK.read_text()  # uploaded as text, it is refused, not expanded: $(find …) never runs
        error = assert_error(api.post("/v1/models", json={"urdf": text}), 422, "invalid_urdf")
        assert "xacro" in error["message"]
