"""Singularity location names the textbook singularity, from the arm's geometry.

Each singular configuration is built by a closed form from the joint axes (the elbow stretched,
two wrist axes collinear or parallel, the wrist centre on the joint-1 axis or the UR shoulder
cylinder); the rank drop is then checked with an SVD of the Jacobian, independently of the
analysis, and the analysis must name the case.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import jacserve

KR6 = Path(__file__).parent / "fixtures" / "kr6_like.urdf"
A3, D4 = 0.035, 0.42  # the KR6-like fixture's elbow offset and forearm length [m]
GENERIC = np.array([0.3, 0.5, 0.8, 0.2, 0.7, -0.4])


@pytest.fixture(scope="module")
def kr6():
    return jacserve.load(str(KR6))


def line(r, q, k):
    """Direction and a point of joint ``k``'s axis at ``q``, in {0}."""
    j = {s.name: s for s in r.joints}[r.joint_names[k]]
    T = r.state(np.asarray(q, dtype=float)).pose(j.child)
    return T.R @ np.asarray(j.axis, dtype=float), T.p


def nearest(r, q, i, k):
    """The point of axis ``i`` nearest axis ``k`` (closed form for two skew lines)."""
    (zi, oi), (zk, ok) = line(r, q, i), line(r, q, k)
    d, c = ok - oi, zi @ zk
    return oi + zi * (d @ zi - c * (d @ zk)) / (1 - c * c)


def turned(q, k, delta):
    q = np.array(q, dtype=float)
    q[k] = np.arctan2(np.sin(q[k] + delta), np.cos(q[k] + delta))
    return q


def stretched(r, q, elbow, shoulder_point, wrist_point):
    """``q`` with joint ``elbow`` turned so that the shoulder and wrist points lie on opposite
    sides of its axis in one plane with it: the arm stretched out (the distance between them at
    its maximum over that joint)."""
    z, o = line(r, q, elbow)
    a, b = shoulder_point - o, wrist_point - o
    a, b = a - (a @ z) * z, b - (b @ z) * z  # components normal to the elbow axis
    return turned(q, elbow, np.arctan2(np.cross(b, -a) @ z, b @ -a))


def on_shoulder_plane(r, q, wrist_centre_link):
    """``q`` with joint 2 turned so that the wrist centre lies on the plane through the joint-1
    axis parallel to the joint-2 axis (the joint-1 axis itself when the arm plane holds it):
    ``c + A cos d + B sin d = 0`` for the turn ``d`` about the joint-2 axis."""
    z1, o1 = line(r, q, 0)
    z2, o2 = line(r, q, 1)
    n = np.cross(z1, z2)
    v = r.state(np.asarray(q, dtype=float)).pose(wrist_centre_link).p - o2
    c, A, B = n @ (o2 - o1), n @ v, n @ np.cross(z2, v)
    return turned(q, 1, np.arctan2(B, A) + np.arccos(-c / np.hypot(A, B)))


def assert_rank_drop(r, q):
    """The Jacobian at ``q`` loses rank: its smallest singular value is round-off (SVD)."""
    s = np.linalg.svd(r.jacobian(q).matrix, compute_uv=False)
    assert s[-1] < 1e-10 * s[0], s


def located(r, q):
    result = r.singularity(q)
    assert result.singular
    return result.location


# ------------------------------------------------------------------ the KR6-like arm
def test_kr6_like_elbow_is_at_the_offset_angle_not_at_zero(kr6):
    # Closed form: the arm is stretched at q3 = -atan2(a3, d4), not at the nominal q3 = 0.
    q = GENERIC.copy()
    q[2] = -np.arctan2(A3, D4)
    assert_rank_drop(kr6, q)
    # The same configuration found from the axes alone (shoulder point on joint 2, wrist centre).
    geometric = stretched(kr6, GENERIC, 2, nearest(kr6, GENERIC, 1, 0), nearest(kr6, GENERIC, 3, 4))
    assert geometric[2] == pytest.approx(q[2], abs=1e-12)
    assert located(kr6, q) == "elbow"
    zero = GENERIC.copy()
    zero[2] = 0.0
    assert not kr6.singularity(zero).singular


def test_kr6_like_wrist_and_shoulder(kr6):
    wrist = GENERIC.copy()
    wrist[4] = 0.0  # joints 4 and 6 collinear
    assert_rank_drop(kr6, wrist)
    assert located(kr6, wrist) == "wrist"
    shoulder = on_shoulder_plane(kr6, GENERIC, "link5")
    z1, o1 = line(kr6, shoulder, 0)
    centre = nearest(kr6, shoulder, 3, 4)
    assert np.linalg.norm(np.cross(centre - o1, z1)) < 1e-12  # the wrist centre on the joint-1 axis
    assert_rank_drop(kr6, shoulder)
    assert located(kr6, shoulder) == "shoulder"


# ------------------------------------------------------------------ the bundled spherical-wrist 6R
def test_spherical_wrist_6r_stretched_elbow_is_elbow(robot):
    r = robot("spherical-wrist-6r")
    q = np.array([0.3, 0.5, 0.0, 0.2, 0.7, -0.4])  # joint3 = 0: the arm stretched out
    assert_rank_drop(r, q)
    assert located(r, q) == "elbow"
    folded = stretched(r, GENERIC, 2, nearest(r, GENERIC, 1, 0), nearest(r, GENERIC, 3, 4))
    assert abs(np.sin(folded[2])) < 1e-12  # the closed form agrees: joint3 = 0
    folded[2] = np.pi  # folded back
    assert_rank_drop(r, folded)
    assert located(r, folded) == "elbow"


def test_spherical_wrist_6r_wrist_and_shoulder(robot):
    r = robot("spherical-wrist-6r")
    wrist = GENERIC.copy()
    wrist[4] = 0.0
    assert_rank_drop(r, wrist)
    assert located(r, wrist) == "wrist"
    shoulder = on_shoulder_plane(r, GENERIC, "link5")
    assert np.hypot(*r.state(shoulder).pose("link5").p[:2]) < 1e-12  # on the joint-1 (z) axis
    assert_rank_drop(r, shoulder)
    assert located(r, shoulder) == "shoulder"


# ------------------------------------------------------------------ UR5
UR5_Q = np.array([0.1, -1.0, 1.2, -0.3, 0.5, 0.2])


def test_ur5_wrist_elbow_and_shoulder(robot):
    r = robot("ur5")
    wrist = UR5_Q.copy()
    wrist[4] = 0.0  # wrist 1 and wrist 3 parallel (with the arm's parallel axes)
    elbow = UR5_Q.copy()
    elbow[2] = 0.0  # stretched out
    shoulder = on_shoulder_plane(r, UR5_Q, "wrist_3_link")
    d4 = 0.13585 - 0.1197 + 0.093  # the URDF's lateral offsets: the shoulder cylinder's radius
    assert np.hypot(*r.state(shoulder).pose("wrist_3_link").p[:2]) == pytest.approx(d4, abs=1e-12)
    for q, where in ((wrist, "wrist"), (elbow, "elbow"), (shoulder, "shoulder")):
        assert_rank_drop(r, q)
        assert located(r, q) == where


# ------------------------------------------------------------------ Panda (7R, redundant)
def test_panda_stretched_in_its_plane_is_elbow(robot):
    r = robot("panda")
    # Joints 1, 3 and 5 at zero keep the arm in one vertical plane; joint 4 then stretches it
    # (the shoulder point, where axes 1 and 2 meet, and the wrist point, where 5 and 6 meet, on
    # opposite sides of axis 4): joints 2, 4 and 6, normal to the plane, can no longer move the
    # hand along the arm, so the rank drops although the arm is redundant.
    q = np.array([0.0, 0.4, 0.0, -1.0, 0.0, 1.2, 0.3])
    q = stretched(r, q, 3, nearest(r, q, 1, 0), nearest(r, q, 4, 5))
    assert r.outside_limits(q) == ()
    assert_rank_drop(r, q)
    assert located(r, q) == "elbow"


def test_a_regular_configuration_has_no_location(robot):
    s = robot("spherical-wrist-6r").singularity(GENERIC)
    assert not s.singular and s.location is None and s.dependent_joints == ()
