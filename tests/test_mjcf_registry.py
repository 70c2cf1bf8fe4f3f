"""Real MJCF models from the package registry (issue 26 item 3), checked against MuJoCo itself.

The models are the files that ``gymnasium`` (its MuJoCo environments: the 2-joint Reacher and the
7-joint Pusher arm, and the jointed chains beside them) and ``gymnasium-robotics`` (the Franka Panda
of its Kitchen environment) install: both are in the ``test`` extra, so a missing one fails here
rather than skipping. They are found through each package's folder (``importlib.util.find_spec``,
which does not import the package). The reference is MuJoCo (``mj_jacBody``, ``mj_jacSite``,
``xpos``/``xmat``) through ``helpers.mujoco_compare``, as tests/test_mjcf.py does on
the fixtures; the models jacserve refuses are refused in one line naming the reason.
"""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path

import mujoco
import pytest

import jacserve
from jacserve.core.errors import MJCFError, UnsupportedModelError

from helpers import mujoco_compare, run_cli


def _package_folder(name: str) -> Path:
    spec = importlib.util.find_spec(name)
    assert spec is not None and spec.submodule_search_locations, (
        f"the test extra's {name} is not installed: pip install -e '.[test]'"
    )
    return Path(list(spec.submodule_search_locations)[0])


GYM = _package_folder("gymnasium") / "envs" / "mujoco" / "assets"
ROBOTICS = _package_folder("gymnasium_robotics") / "envs" / "assets"
#: gymnasium's arms (reacher: 2 hinges and a 2-slide target; pusher: a 7-joint PR2-like arm, slides
#: for the object and goal) and its other fixed-base chains of hinges and slides
GYM_MODELS = (
    "reacher.xml",
    "pusher.xml",
    "pusher_v5.xml",
    "inverted_pendulum.xml",
    "inverted_double_pendulum.xml",
    "swimmer.xml",
    "hopper.xml",
    "walker2d.xml",
    "walker2d_v5.xml",
    "point.xml",
)
#: the Kitchen's Franka alone: its chain and assets (with meshdir="franka_assets/meshes") are
#: fragments (<mujocoinclude>) meant to be included from the folder above franka_assets
FRANKA = """<mujoco model="kitchen franka">
  <include file="franka_assets/assets.xml"/>
  <worldbody>
    <include file="franka_assets/chain.xml"/>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def franka(tmp_path_factory) -> Path:
    """The Franka in a main file beside a copy of franka_assets (the package's folder may be read-only)."""
    folder = tmp_path_factory.mktemp("kitchen_franka")
    shutil.copytree(ROBOTICS / "kitchen_franka" / "franka_assets", folder / "franka_assets")
    (folder / "franka.xml").write_text(FRANKA)
    return folder / "franka.xml"


@pytest.mark.parametrize("within_limits", [True, False], ids=["within-limits", "qpos0-pm-1"])
@pytest.mark.parametrize("name", GYM_MODELS)
def test_gymnasium_models_jacobians_and_poses_equal_mujocos(name, within_limits):
    assert mujoco_compare(GYM / name, samples=6, within_limits=within_limits) < 1e-9


def test_the_arms_have_the_joints_mujoco_gives_them():
    assert len(jacserve.load(GYM / "reacher.xml").joint_names) == 4  # 2 arm hinges, 2 target slides
    pusher = jacserve.load(GYM / "pusher.xml").joint_names
    assert sum(n.startswith("r_") for n in pusher) == 7 and len(pusher) == 11


@pytest.mark.parametrize("within_limits", [True, False], ids=["within-limits", "qpos0-pm-1"])
def test_kitchen_franka_jacobians_and_poses_equal_mujocos(franka, within_limits):
    robot = jacserve.load(franka)
    assert len(robot.joint_names) == 9  # 7 arm joints, 2 finger slides
    assert {"end_effector", "panda0_link7"} <= set(robot.frames)
    assert mujoco_compare(franka, samples=6, within_limits=within_limits) < 1e-9


def test_masses_mujoco_infers_from_geoms_are_named_in_a_note(franka):
    """These models give their bodies geoms and no <inertial>: MuJoCo infers masses (its qfrc_bias
    differs from jacserve's gravity torques) and jacserve says it does not, naming the bodies."""
    for path, body in ((GYM / "hopper.xml", "thigh"), (franka, "panda0_link1")):
        notes = jacserve.load(path).info()["notes"]
        assert mujoco.MjModel.from_xml_path(str(path)).body(body).mass[0] > 0
        assert any("the inertia MuJoCo infers from geoms is not read" in n and body in n for n in notes)


REFUSED = [
    (GYM / "ant.xml", UnsupportedModelError, "joint 'root' is a free joint"),
    (GYM / "humanoid.xml", UnsupportedModelError, "joint 'root' is a free joint"),
    (GYM / "half_cheetah.xml", MJCFError, "is given to a body and a joint"),
    (
        ROBOTICS / "kitchen_franka" / "kitchen_assets" / "kitchen_env_model.xml",
        MJCFError,
        "<include> file '../franka_assets/assets.xml' lies outside the model's folder",
    ),
    (ROBOTICS / "fetch" / "reach.xml", MJCFError, "<compiler texturedir> '../textures' lies outside"),
    (ROBOTICS / "hand" / "reach.xml", MJCFError, "<compiler meshdir> '../stls/hand' lies outside"),
]


@pytest.mark.parametrize(("path", "error", "message"), REFUSED, ids=[p.name for p, *_ in REFUSED])
def test_models_jacserve_does_not_take_are_refused_in_one_line(
    capsys, tmp_path, monkeypatch, path, error, message
):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes warnings (half_cheetah's settotalmass) to ./MUJOCO_LOG.TXT
    mujoco.MjModel.from_xml_path(str(path))  # MuJoCo itself compiles each one
    with pytest.raises(error) as caught:
        jacserve.load(path)
    assert message in str(caught.value)
    code, out, err = run_cli(capsys, "info", path)
    assert code != 0 and out == "" and len(err.strip().splitlines()) == 1, err
    assert message in err and "Traceback" not in err
