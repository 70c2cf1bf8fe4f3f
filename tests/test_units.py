"""Answers that must not depend on where the base is mounted nor on the unit of length.

Every rank, singularity, damping and least-squares decision is taken on the dimensionless
``J_s = S_r J S_c`` (jacserve.core.numerics). The references here are the same arm described
differently: moved 100 km away, or written in millimetres — the physics is the same, so the
answers must be (up to the change of unit).
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import jacserve
from jacserve.model.registry import bundled_dir, example_robot_data_dir

from helpers import assert_close


def _text(relative: str, bundled: bool = True) -> str:
    base = bundled_dir() if bundled else example_robot_data_dir()
    return (base / relative).read_text()


def _scaled(text: str, factor: float) -> str:
    """The same URDF with every length (origin xyz, prismatic limits aside) times ``factor``."""

    def scale(match: re.Match) -> str:
        values = " ".join(repr(float(v) * factor) for v in match.group(1).split())
        return f'xyz="{values}"'

    def prismatic(match: re.Match) -> str:  # a prismatic joint's limits are lengths too
        return re.sub(
            r'(lower|upper)="([^"]*)"',
            lambda m: f'{m.group(1)}="{float(m.group(2)) * factor!r}"',
            match.group(0),
        )

    text = re.sub(r"<inertial>.*?</inertial>", "", text, flags=re.S)
    text = re.sub(r'<joint[^>]*type="prismatic".*?</joint>', prismatic, text, flags=re.S)
    return re.sub(r'(?<!axis )xyz="([^"]*)"', scale, text)


def _mounted(text: str, offset) -> str:
    """The same URDF with its root link fixed at ``offset`` [m] from a new base link ``mount``."""
    root = re.search(r'<joint[^>]*>\s*<parent link="([^"]+)"', text).group(1)
    joint = (
        f'<link name="mount"/><joint name="mount_joint" type="fixed"><parent link="mount"/>'
        f'<child link="{root}"/><origin xyz="{offset[0]} {offset[1]} {offset[2]}"/></joint>'
    )
    return text.replace("</robot>", joint + "</robot>")


def test_boundary_kind_does_not_depend_on_where_the_base_is():
    near = jacserve.load_urdf(_text("planar_2r.urdf"), frame="tip", rows="vx,vy")
    far = jacserve.load_urdf(_mounted(_text("planar_2r.urdf"), (1e5, 0.0, 0.0)), frame="tip", rows="vx,vy")
    for q in ((0.3, 0.0), (1.1, np.pi)):  # stretched out and folded back: boundary (seed 001)
        a, b = near.singularity(q), far.singularity(q)
        assert a.singular and b.singular and a.kind == b.kind == "boundary", (a.kind, b.kind)
        assert_close(b.lost_directions[0].vector, a.lost_directions[0].vector, 1e-6)


def test_interior_kind_does_not_depend_on_where_the_base_is():
    q = (0.3, 0.5, 0.8, 0.2, 0.0, -0.4)  # wrist: joints 4 and 6 collinear
    near = jacserve.load_urdf(_text("spherical_wrist_6r.urdf"), frame="tool0")
    far = jacserve.load_urdf(_mounted(_text("spherical_wrist_6r.urdf"), (0.0, -1e5, 3e4)), frame="tool0")
    a, b = near.singularity(q), far.singularity(q)
    assert a.kind == b.kind == "interior" and a.rank == b.rank == 5


@pytest.mark.parametrize("factor", [1e-3, 1e3])
def test_singularity_decisions_do_not_depend_on_the_unit_of_length(factor):
    m = jacserve.load_urdf(_text("spherical_wrist_6r.urdf"), frame="tool0")
    mm = jacserve.load_urdf(_scaled(_text("spherical_wrist_6r.urdf"), factor), frame="tool0")
    assert mm.characteristic_length("tool0") == pytest.approx(factor * m.characteristic_length("tool0"))
    rng = np.random.default_rng(7)
    for q in [*rng.uniform(-2, 2, (5, 6)), (0.3, 0.5, 0.8, 0.2, 0.0, -0.4)]:
        a, b = m.singularity(q), mm.singularity(q)
        assert (a.rank, a.singular, a.kind) == (b.rank, b.singular, b.kind)
        assert_close(b.scaled_singular_values, a.scaled_singular_values, 1e-9)


@pytest.mark.parametrize("factor", [1e-3, 1e3])
def test_inverse_velocity_does_not_depend_on_the_unit_of_length(factor):
    m = jacserve.load_urdf(_text("planar_2r.urdf"), frame="tip")
    mm = jacserve.load_urdf(_scaled(_text("planar_2r.urdf"), factor), frame="tip")
    xd = np.array([0.1, -0.2, 0.3])  # vx, vy [m/s], wz [rad/s]: three rows, two joints (least squares)
    unit = np.array([factor, factor, 1.0])  # the same twist in the other unit of length
    for q in ((0.4, 1.1), (0.3, 0.02), (0.3, 0.0)):  # regular, near singular (damped), singular
        a = m.inverse_velocity(q, xd, rows="vx,vy,wz")
        b = mm.inverse_velocity(q, unit * xd, rows="vx,vy,wz")
        assert a.method == b.method and a.rank == b.rank
        assert_close(b.qdot, a.qdot, 1e-9)
    sq = m.inverse_velocity((0.3, 0.02), xd[:2], rows="vx,vy")
    sq_mm = mm.inverse_velocity((0.3, 0.02), factor * xd[:2], rows="vx,vy")
    assert "damped" in sq.method and sq.method == sq_mm.method and sq.damping == pytest.approx(sq_mm.damping)
    assert_close(sq_mm.qdot, sq.qdot, 1e-9)


def test_inverse_statics_does_not_depend_on_the_unit_of_length():
    m = jacserve.load_urdf(_text("cylindrical_rpp.urdf"), frame="tip")
    mm = jacserve.load_urdf(_scaled(_text("cylindrical_rpp.urdf"), 1e3), frame="tip")
    tau = np.array([2.0, 5.0, 1.0])  # N·m for the revolute base, N for the prismatic joints
    unit = np.array([1e3, 1.0, 1.0])  # in mm: the same torque is 1000 N·mm; forces stay in N
    q_m = np.array([0.3, 0.2, 0.1])
    q_mm = q_m * np.array([1.0, 1e3, 1e3])
    a, b = m.inverse_statics(q_m, tau), mm.inverse_statics(q_mm, unit * tau)
    assert a.rank == b.rank
    assert_close(b.wrench, a.wrench * np.array([1, 1, 1, 1e3, 1e3, 1e3]), 1e-9)
