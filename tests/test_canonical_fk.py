"""The canonical URDF has the kinematics of the ORIGINAL file, through Pinocchio on both sides.

The cross-check compares two readers of the canonical text, so a canonicalisation bug (a wrong
locked origin, a dropped link, a mis-normalised axis, a mimic lost) is invisible to it. Here
Pinocchio reads the user's original file directly (``mimic=True``, so mimic joints follow their
primary), and every link frame's pose must equal the one from ``jacserve.load(name).urdf.xml``
on seeded random configurations, mapped joint by joint by NAME; locked joints (registry
``lock=``) are set in the original to their locked value.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import jacserve
from jacserve.model.registry import BUNDLED, EXAMPLE_ROBOT_DATA, bundled_dir, example_robot_data_dir

from helpers import assert_close

ENTRIES = (*BUNDLED, *EXAMPLE_ROBOT_DATA)
N_CONFIGURATIONS = 20
TOL = 1e-12


def _original_path(entry):
    if entry.source == "bundled":
        return bundled_dir() / entry.path
    erd = example_robot_data_dir()
    if erd is None:
        pytest.skip("example-robot-data is not installed")
    return erd / entry.path


def _joints_by_name(model: pin.Model) -> dict[str, pin.JointModel]:
    """The joints that own configuration entries (mimic joints have none), by name."""
    return {model.names[i]: model.joints[i] for i in range(1, model.njoints) if model.joints[i].nq > 0}


def _set(q: np.ndarray, joint: pin.JointModel, value: float) -> None:
    """Write one joint's value [rad or m] into Pinocchio's q: continuous joints are (cos, sin)."""
    if joint.nq == 2:
        q[joint.idx_q : joint.idx_q + 2] = np.cos(value), np.sin(value)
    else:
        assert joint.nq == 1, joint.shortname()
        q[joint.idx_q] = value


def _bodies(model: pin.Model) -> dict[str, int]:
    return {f.name: fid for fid, f in enumerate(model.frames) if f.type == pin.FrameType.BODY}


@pytest.mark.parametrize("entry", ENTRIES, ids=[e.name for e in ENTRIES])
def test_canonical_urdf_has_the_forward_kinematics_of_the_original_file(entry):
    path = _original_path(entry)
    assert path.is_file(), f"{entry.name}: original URDF {path} is missing"
    robot = jacserve.load(entry.name)
    mimic = any(j.mimic is not None for j in robot.urdf.joints)
    try:
        original = pin.buildModelFromUrdf(str(path), mimic=True)
    except Exception as exc:  # a file Pinocchio cannot read cannot be compared: say so
        raise AssertionError(f"{entry.name}: Pinocchio cannot build {path} directly: {exc}") from None
    canonical = pin.buildModelFromXML(robot.urdf.xml, mimic=mimic)

    locked = dict(entry.lock)
    orig_joints, canon_joints = _joints_by_name(original), _joints_by_name(canonical)
    assert set(canon_joints) == set(robot.joint_names)
    # Every configured joint of the original is either a joint of the canonical model or locked.
    assert set(orig_joints) == set(canon_joints) | set(locked), (entry.name, sorted(orig_joints))
    assert not set(canon_joints) & set(locked)

    bodies_o, bodies_c = _bodies(original), _bodies(canonical)
    assert set(bodies_c) == set(bodies_o), entry.name  # canonicalisation keeps every link
    assert bodies_c

    rng = np.random.default_rng([20260101, ENTRIES.index(entry)])
    d_o, d_c = original.createData(), canonical.createData()
    for _ in range(N_CONFIGURATIONS):
        q_o, q_c = pin.neutral(original), pin.neutral(canonical)
        for name, joint in canon_joints.items():
            lo = max(canonical.lowerPositionLimit[joint.idx_q], -np.pi) if joint.nq == 1 else -np.pi
            hi = min(canonical.upperPositionLimit[joint.idx_q], np.pi) if joint.nq == 1 else np.pi
            value = rng.uniform(lo, hi) if lo < hi else rng.uniform(-np.pi, np.pi)
            _set(q_c, joint, value)
            _set(q_o, orig_joints[name], value)
        for name, value in locked.items():
            _set(q_o, orig_joints[name], value)
        pin.framesForwardKinematics(original, d_o, q_o)
        pin.framesForwardKinematics(canonical, d_c, q_c)
        for link, fid in bodies_c.items():
            ref, got = d_o.oMf[bodies_o[link]], d_c.oMf[fid]
            assert_close(got.rotation, ref.rotation, TOL, f"{entry.name} {link} R")
            assert_close(got.translation, ref.translation, TOL, f"{entry.name} {link} p")
