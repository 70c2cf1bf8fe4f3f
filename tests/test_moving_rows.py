"""Which Jacobian rows an arm moves (planarity) comes from its joint axes, once per model.

The structural verdict (:meth:`KinematicModel.moving_rows`) is compared with the sampled one it
replaces (the rows any of 16 seeded random Jacobians moves), on every bundled model and several
example-robot-data arms, and the ``singularity`` use case is shown to compute no batched Jacobian
for it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import jacserve
from jacserve.core.conventions import LINEAR_FIRST
from jacserve.kinematics import jacobian as jacobian_module
from jacserve.model.registry import BUNDLED
from jacserve.usecases import commands

MODELS = Path(__file__).resolve().parents[1] / "models"
EXAMPLE_ARMS = ("ur5", "panda", "kinova", "double_pendulum", "asr_twodof", "baxter")


def sampled_rows(robot, frame):
    """The rows some joint moves on 16 seeded random configurations (the former, sampled test)."""
    J = robot.jacobians(robot.random_configurations(16, np.random.default_rng(0)), frame)
    return tuple(r for r, k in zip(LINEAR_FIRST, np.max(np.abs(J), axis=(0, 2)) > 1e-12) if k)


def frames_of(robot):
    return sorted({robot.default_frame, *robot.leaf_frames()} - {None})


@pytest.mark.parametrize("name", [e.name for e in BUNDLED] + list(EXAMPLE_ARMS))
def test_structural_rows_equal_the_sampled_rows(robot, name):
    r = robot(name)
    for frame in frames_of(r):
        assert r.moving_rows(frame) == sampled_rows(r, frame), frame


def test_the_planar_arms_are_planar_and_the_others_are_not(robot):
    planar = {e.name for e in BUNDLED} - {"cylindrical-rpp", "spherical-wrist-6r"}
    for name in [e.name for e in BUNDLED] + ["ur5", "panda"]:
        r = robot(name)
        assert (r.moving_rows(r.default_frame) == ("vx", "vy", "wz")) == (name in planar), name


def test_singularity_computes_no_batched_jacobian_for_the_rows_note(monkeypatch):
    r = jacserve.load(str(MODELS / "planar_2r.urdf"))  # from its path: no default rows

    def refuse(*args, **kwargs):
        raise AssertionError("a batched Jacobian was computed")

    monkeypatch.setattr(r, "jacobians", refuse)
    monkeypatch.setattr(jacobian_module, "batch_jacobians", refuse)
    result = commands.singularity(r, (0.3, 0.0))
    assert commands.default_rows_kind(r, None) == "planar"
    assert any("this arm is planar" in note for note in result.notes)
    assert commands.default_rows_kind(jacserve.load("planar-2r"), None) == "model"
    assert commands.default_rows_kind(r, "vx,vy") is None


def test_the_verdict_is_computed_once_per_frame(monkeypatch):
    r = jacserve.load(str(MODELS / "planar_3r.urdf"))
    first = r.moving_rows(r.default_frame)
    monkeypatch.setattr(r, "state", lambda q: pytest.fail("computed again"))
    assert r.moving_rows(r.default_frame) == first == ("vx", "vy", "wz")
