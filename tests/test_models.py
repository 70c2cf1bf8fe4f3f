"""Every bundled model and every example-robot-data arm loads and yields a finite Jacobian."""

from __future__ import annotations

import numpy as np
import pytest

import jacserve
from jacserve import FrameError, ModelNotFoundError, UnsupportedModelError
from jacserve.registry import BUNDLED as BUNDLED_ENTRIES
from jacserve.registry import EXAMPLE_ROBOT_DATA, NOT_ARMS, example_robot_data_dir, resolve

from helpers import BUNDLED, ERD_ARMS


def test_registry_lists_what_the_tests_cover():
    assert {e.name for e in BUNDLED_ENTRIES} == set(BUNDLED)
    served = {e.name for e in EXAMPLE_ROBOT_DATA if e.default_frame is not None}
    assert served == set(ERD_ARMS)


@pytest.mark.parametrize("name", BUNDLED + ERD_ARMS)
def test_model_loads_with_a_finite_jacobian(robot, rng, name):
    r = robot(name)
    assert r.default_frame in r.frames
    assert r.n == len(r.joint_names) >= 1
    for q in [r.neutral(), *r.random_configurations(3, rng)]:
        J = r.jacobian(q)
        assert J.matrix.shape == (6, r.n) and np.all(np.isfinite(J.matrix))
        assert not r.outside_limits(q)
    assert np.any(np.abs(r.jacobian(r.random_configurations(1, rng)[0]).matrix) > 1e-6)


@pytest.mark.parametrize("name,frame", [("baxter", "left_hand_link"), ("allegro_right_hand", "link_3.0_tip")])
def test_tree_models_need_a_frame(robot, name, frame):
    r = robot(name)
    assert r.default_frame is None
    with pytest.raises(FrameError, match="choose an end-effector frame"):
        r.jacobian(r.neutral())
    J = r.jacobian(r.neutral(), frame=frame)
    # Only the joints on the chain to the frame move it.
    moving = {r.joint_names[i] for i in np.flatnonzero(np.abs(J.matrix).sum(axis=0) > 0)}
    chain = set(r.chain(frame))
    assert moving <= {j.name for j in r.joints if j.child in chain}


def test_example_robot_data_is_found_in_the_installed_package():
    robots = example_robot_data_dir()
    assert robots is not None and (robots / "ur_description").is_dir()
    assert resolve("UR5").path == robots / "ur_description/urdf/ur5_robot.urdf"


def test_model_spec_as_a_path(tmp_path):
    src = resolve("planar-2r").path
    dst = tmp_path / "my_arm.urdf"
    dst.write_bytes(src.read_bytes())
    r = jacserve.load(str(dst))
    assert r.name == "my_arm" and r.default_frame == "tip" and r.n == 2


def test_unknown_model_is_short_and_points_at_jacserve_models():
    with pytest.raises(ModelNotFoundError) as exc:
        jacserve.load("no_such_arm")
    msg = str(exc.value)
    # No directories (the ~900 characters of paths), no name list: one short line.
    assert "jacserve models" in msg and "/" not in msg and "\n" not in msg and len(msg) < 160


@pytest.mark.parametrize("typo,meant", [("ur55", "ur5"), ("pnada", "panda"), ("planar_2", "planar-2r")])
def test_unknown_model_suggests_the_closest_names(typo, meant):
    with pytest.raises(ModelNotFoundError, match=f"did you mean '{meant}'"):
        jacserve.load(typo)


@pytest.mark.parametrize("name", sorted(NOT_ARMS)[:6])
def test_floating_base_robots_are_refused_by_name(name):
    with pytest.raises(UnsupportedModelError, match="fixed-base arms"):
        jacserve.load(name)


def test_missing_file_path():
    with pytest.raises(ModelNotFoundError, match="no such URDF file"):
        jacserve.load("missing/arm.urdf")


def test_panda_fingers_are_locked_and_kinova_continuous_joints_take_one_angle(robot):
    panda = robot("panda")
    assert panda.n == 7 and "panda_finger_joint1" not in panda.joint_names
    kinova = robot("kinova")
    types = [j.type for j in kinova.joints]
    assert types.count("continuous") == 3 and kinova.model.nq == 9 and kinova.n == 6
    q = np.array([0.3, 2.0, 1.0, -0.5, 3.0, 0.7])
    qp = kinova.to_pinocchio(q)
    j = kinova.model.joints[1]  # first joint is continuous: (cos, sin)
    assert qp[j.idx_q] == pytest.approx(np.cos(0.3)) and qp[j.idx_q + 1] == pytest.approx(np.sin(0.3))


def test_lock_matches_the_unlocked_model_at_that_value(rng):
    full = jacserve.load("ur5")
    locked = jacserve.load("ur5", lock={"elbow_joint": 0.7})
    assert locked.n == 5
    for q in locked.random_configurations(3, rng):
        q_full = np.insert(q, 2, 0.7)
        np.testing.assert_allclose(locked.pose(q).matrix(), full.pose(q_full).matrix(), atol=1e-12)
        J_full = full.jacobian(q_full).matrix
        np.testing.assert_allclose(locked.jacobian(q).matrix, np.delete(J_full, 2, axis=1), atol=1e-12)
