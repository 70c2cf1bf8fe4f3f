"""URDF validation and canonicalisation: malformed, unsafe and odd input, each refused or reconciled."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import jacserve
import jacserve.model.urdf as urdf_module
from jacserve import UnsupportedModelError, URDFError
from jacserve.urdf import ParseLimits, canonicalize

from helpers import assert_close


def chain(joints: str, links=("a", "b", "c")) -> str:
    return "<robot name='t'>" + "".join(f"<link name='{n}'/>" for n in links) + joints + "</robot>"


REV = (
    "<joint name='{name}' type='revolute'><parent link='{p}'/><child link='{c}'/>"
    "<origin xyz='{xyz}'/><axis xyz='{axis}'/>"
    "<limit lower='-2' upper='2' effort='1' velocity='1'/>{extra}</joint>"
)


def rev(name, p, c, xyz="0 0 0", axis="0 0 1", extra=""):
    return REV.format(name=name, p=p, c=c, xyz=xyz, axis=axis, extra=extra)


GOOD = chain(rev("j1", "a", "b") + rev("j2", "b", "c", xyz="1 0 0"))


def test_good_chain_canonicalises():
    c = canonicalize(GOOD)
    assert [j.name for j in c.joints] == ["j1", "j2"] and c.root == "a"
    assert canonicalize(c.xml).xml == c.xml  # canonical text is a fixed point
    assert len(c.sha256) == 64


@pytest.mark.parametrize(
    "text,match",
    [
        ("<robot name='t'><link name='a'>", "malformed XML"),
        ("not xml at all", "malformed XML"),
        ("<?xml version='1.0' encoding='ebcdic-xyz'?><robot name='t'/>", "unknown encoding"),
        ("<model/>", "root element is <model>"),
        ("<robot name='t'/>", "no <link>"),
        (
            "<?xml version='1.0'?><!DOCTYPE r [<!ENTITY a 'x'>]><robot name='t'><link name='&a;'/></robot>",
            "DOCTYPE",
        ),
        ("<!DOCTYPE r SYSTEM 'file:///etc/passwd'><robot name='t'/>", "DOCTYPE"),
        (chain(rev("j1", "a", "b") + rev("j1", "b", "c")), "used twice"),
        ("<robot name='t'><link name='a'/><link name='a'/></robot>", "used twice"),
        (chain(rev("j1", "a", "b") + rev("j2", "c", "b")), "two parent joints"),
        (chain(rev("j1", "a", "x")), "not defined"),
        (chain(rev("j1", "a", "b") + rev("j2", "b", "c") + rev("j3", "c", "a")), "loop"),
        (chain(rev("j1", "a", "b", xyz="nan 0 0") + rev("j2", "b", "c")), "finite"),
        (chain(rev("j1", "a", "b", axis="0 0 inf") + rev("j2", "b", "c")), "finite"),
        (chain(rev("j1", "a", "b", axis="0 0 0") + rev("j2", "b", "c")), "zero <axis>"),
        (chain(rev("j1", "a", "b", xyz="1 2") + rev("j2", "b", "c")), "3 finite numbers"),
        (chain(rev("j1", "a", "b") + rev("j2", "b", "c").replace("revolute", "ball")), "unknown type"),
        (chain(rev("j1", "a", "b") + rev("j2", "b", "c", extra="<mimic joint='zz'/>")), "mimics 'zz'"),
        (
            "<robot name='t' xmlns:xacro='http://www.ros.org/wiki/xacro'><xacro:macro name='m'/></robot>",
            "xacro",
        ),
        (chain(rev("j1", "a", "b").replace("lower='-2'", "lower='3'") + rev("j2", "b", "c")), "above upper"),
    ],
)
def test_bad_urdf_is_refused_with_a_message_naming_it(text, match):
    with pytest.raises(URDFError, match=match) as exc:
        jacserve.load_urdf(text)
    assert "\n" not in str(exc.value)


def test_floating_and_planar_roots_are_refused():
    for jtype in ("floating", "planar"):
        text = chain(rev("j1", "a", "b").replace("revolute", jtype) + rev("j2", "b", "c"))
        with pytest.raises(UnsupportedModelError, match=jtype):
            jacserve.load_urdf(text)


def test_caps_bound_size_links_and_depth():
    with pytest.raises(URDFError, match="byte limit"):
        canonicalize(GOOD, limits=ParseLimits(max_bytes=100))
    with pytest.raises(URDFError, match="more than 2 links"):
        canonicalize(GOOD, limits=ParseLimits(max_links=2))
    with pytest.raises(URDFError, match="deeper than 1"):
        canonicalize(GOOD, limits=ParseLimits(max_depth=1))


def test_deep_chain_within_cap_loads():
    n = 300
    links = [f"l{i}" for i in range(n + 1)]
    joints = "".join(rev(f"j{i}", f"l{i}", f"l{i + 1}", xyz="0 0 0.01") for i in range(n))
    r = jacserve.load_urdf(chain(joints, links))
    assert r.n == n and r.default_frame == f"l{n}"


def test_non_unit_prismatic_axis_is_normalised():
    text = chain(
        "<joint name='j1' type='prismatic'><parent link='a'/><child link='b'/><axis xyz='0 0 5'/>"
        "<limit lower='0' upper='1' effort='1' velocity='1'/></joint>" + rev("j2", "b", "c", xyz="1 0 0")
    )
    r = jacserve.load_urdf(text)
    assert any("normalised" in n for n in r.urdf.notes)
    assert_close(r.pose([0.4, 0.0], "b").p, [0, 0, 0.4], 1e-15)  # moves 0.4 m, not 2 m
    assert_close(r.jacobian([0.4, 0.0], frame="b").matrix[:, 0], [0, 0, 1, 0, 0, 0], 1e-15)


def test_geometry_is_dropped_so_no_mesh_is_ever_opened(tmp_path):
    text = GOOD.replace(
        "<link name='b'/>",
        "<link name='b'><visual><geometry><mesh filename='package://nowhere/x.stl'/></geometry></visual>"
        "<collision><geometry><mesh filename='file:///etc/shadow'/></geometry></collision></link>",
    )
    c = canonicalize(text)
    assert "mesh" not in c.xml and "visual" not in c.xml and "/etc/shadow" not in c.xml


def test_mimic_joint_column_is_primary_plus_multiplier_times_follower():
    mult, off = -1.5, 0.25
    mimic = chain(
        rev("j1", "a", "b")
        + rev(
            "j2",
            "b",
            "c",
            xyz="1 0 0",
            axis="0 1 0",
            extra=f"<mimic joint='j1' multiplier='{mult}' offset='{off}'/>",
        )
        + "<link name='d'/><joint name='f' type='fixed'><parent link='c'/><child link='d'/>"
        "<origin xyz='0.5 0 0.2'/></joint>",
        links=("a", "b", "c"),
    )
    free = mimic.replace(f"<mimic joint='j1' multiplier='{mult}' offset='{off}'/>", "")
    rm, rf = jacserve.load_urdf(mimic), jacserve.load_urdf(free)
    assert rm.n == 1 and rm.joints[0].mimics == ("j2",) and rf.n == 2
    for q1 in (0.3, -0.8):
        q_free = [q1, mult * q1 + off]
        assert_close(rm.pose([q1], "d").matrix(), rf.pose(q_free, "d").matrix(), 1e-12, "FK")
        Jf = rf.jacobian(q_free, frame="d").matrix
        assert_close(rm.jacobian([q1], frame="d").matrix[:, 0], Jf[:, 0] + mult * Jf[:, 1], 1e-12, "J")


def test_joint_order_is_pinocchios_depth_first_by_name():
    # Siblings are written out of alphabetical order on purpose.
    text = (
        "<robot name='t'><link name='r'/><link name='x'/><link name='y'/><link name='z'/>"
        + rev("zeta", "r", "z")
        + rev("alpha", "r", "x")
        + rev("mid", "x", "y")
        + "</robot>"
    )
    r = jacserve.load_urdf(text, frame="y")
    assert r.joint_names == ("alpha", "mid", "zeta")
    assert [r.model.names[i] for i in range(1, r.model.njoints)] == list(r.joint_names)


def test_mimic_of_a_joint_pinocchio_reaches_later_is_refused_clearly():
    # "a_mimic" sorts before "b_primary" among the root's children, so Pinocchio meets it first.
    text = (
        "<robot name='t'><link name='r'/><link name='x'/><link name='y'/><link name='z'/>"
        + rev("b_primary", "r", "y")
        + rev("a_mimic", "r", "x", extra="<mimic joint='b_primary'/>")
        + rev("c_free", "x", "z")
        + "</robot>"
    )
    with pytest.raises(UnsupportedModelError, match="comes later"):
        jacserve.load_urdf(text, frame="z")
    r = jacserve.load_urdf(text, frame="z", lock={"b_primary": 0.3})  # locking it is the way out
    assert r.joint_names == ("c_free",)
    assert_close(
        r.pose([0.0], "x").R,
        jacserve.load_urdf(text.replace("<mimic joint='b_primary'/>", ""), frame="z")
        .pose([0.3, 0.3, 0.0], "x")
        .R,
        1e-12,
    )


def _limited(lower, upper, jtype="revolute") -> str:
    j1 = rev("j1", "a", "b").replace("lower='-2' upper='2'", f"lower='{lower}' upper='{upper}'")
    return chain(j1.replace("revolute", jtype) + rev("j2", "b", "c", xyz="1 0 0"))


@pytest.mark.parametrize(
    "lower,upper,jtype",
    [
        ("-1e16", "1e16", "revolute"),  # iris's rotors
        ("-1e6", "1e6", "revolute"),
        ("-999999", "999999", "revolute"),  # rtb-data frankie's mobile base
        ("-999999", "999999", "prismatic"),
        ("-9999", "9999", "revolute"),  # the threshold itself (core.numerics.PLACEHOLDER_LIMIT)
        ("-1e16", "0", "revolute"),  # one placeholder bound makes the joint unlimited
        ("-1e7", "1e7", "prismatic"),
    ],
)
def test_placeholder_limits_are_read_as_unlimited(lower, upper, jtype):
    r = jacserve.load_urdf(_limited(lower, upper, jtype))
    assert r.joints[0].lower is None and r.joints[0].upper is None
    expected = f"joint 'j1': limits [{float(lower):g}, {float(upper):g}] are placeholders for no limit"
    assert any(n.startswith(expected) and n.endswith("read as unlimited") for n in r.urdf.notes), r.urdf.notes
    Q = r.random_configurations(50, np.random.default_rng(0))
    span = 1.0 if jtype == "prismatic" else np.pi
    assert np.all(np.abs(Q[:, 0]) <= span)  # sampled over one turn (1 m), not over ±1e16


@pytest.mark.parametrize("bound", [200.0, 12.57, 9000.0])  # below the placeholder threshold (9999)
def test_multi_turn_revolute_limits_are_kept_and_noted(bound):
    r = jacserve.load_urdf(_limited(-bound, bound))
    assert (r.joints[0].lower, r.joints[0].upper) == (-bound, bound)
    m = pin.buildModelFromXML(r.urdf.xml)  # what Pinocchio reads from the canonical text
    jid = m.getJointId("j1")
    iq = m.joints[jid].idx_q
    assert (m.lowerPositionLimit[iq], m.upperPositionLimit[iq]) == (-bound, bound)
    note = f"joint 'j1': multi-turn limits [{-bound:g}, {bound:g}] rad ({bound / (2 * np.pi):.1f} turns) kept"
    assert note in r.urdf.notes, r.urdf.notes
    Q = r.random_configurations(2000, np.random.default_rng(0))
    assert np.max(np.abs(Q[:, 0])) > 0.9 * bound  # the whole multi-turn range is sampled


def test_one_turn_and_prismatic_limits_are_kept_without_a_multi_turn_note():
    for lower, upper, jtype in (
        ("-6.28318530718", "6.28318530718", "revolute"),
        ("-5000", "5000", "prismatic"),
    ):
        r = jacserve.load_urdf(_limited(lower, upper, jtype))
        assert (r.joints[0].lower, r.joints[0].upper) == (float(lower), float(upper))
        assert not any("j1" in n for n in r.urdf.notes), r.urdf.notes


def test_locked_origin_next_to_gimbal_lock_keeps_the_original_kinematics():
    # The locked origin R_o @ Rot(axis, value) lands 1e-9 rad from pitch = π/2, with rounding in
    # every entry (the origin's rpy is chosen so): the old rpy extraction lost ~5e-8 there and the
    # old guard (numpy's rtol = 1e-5) let that through.
    axis, value = np.array([0.6, 0.0, 0.8]), 0.7
    target = pin.rpy.rpyToMatrix(0.3, np.pi / 2 - 1e-9, -0.2)
    rpy = pin.rpy.matrixToRpy(target @ pin.exp3(value * axis).T)
    j1 = (
        "<joint name='j1' type='revolute'><parent link='a'/><child link='b'/>"
        f"<origin xyz='0.1 -0.2 0.3' rpy='{' '.join(repr(float(x)) for x in rpy)}'/>"
        "<axis xyz='0.6 0 0.8'/><limit lower='-2' upper='2' effort='1' velocity='1'/></joint>"
    )
    text = chain(j1 + rev("j2", "b", "c", xyz="1 0 0"))
    locked = canonicalize(text, lock={"j1": value})
    assert [j.name for j in locked.joints if j.moving] == ["j2"]
    original = pin.buildModelFromXML(text)  # Pinocchio on the user's text, joint j1 at the value
    canonical = pin.buildModelFromXML(locked.xml)
    for q2 in (0.0, 1.3):
        d_o, d_c = original.createData(), canonical.createData()
        pin.framesForwardKinematics(original, d_o, np.array([value, q2]))
        pin.framesForwardKinematics(canonical, d_c, np.array([q2]))
        for link in ("b", "c"):
            ref, got = d_o.oMf[original.getFrameId(link)], d_c.oMf[canonical.getFrameId(link)]
            assert_close(got.rotation, ref.rotation, 1e-12, f"R {link}")
            assert_close(got.translation, ref.translation, 1e-12, f"p {link}")


def test_the_locked_origin_guard_has_no_relative_tolerance(monkeypatch):
    # An rpy 1e-9 rad off the locked rotation must be refused. The origin is generic (no zero
    # entry in its rotation), so numpy's default rtol (1e-5 of each entry) used to accept it.
    text = chain(
        rev("j1", "a", "b", axis="1 2 3").replace("<origin xyz='0 0 0'/>", "<origin rpy='0.3 -0.7 1.1'/>")
        + rev("j2", "b", "c", xyz="1 0 0")
    )
    exact = urdf_module.matrix_to_rpy
    monkeypatch.setattr(urdf_module, "matrix_to_rpy", lambda R: exact(R) + 1e-9)
    with pytest.raises(URDFError, match="could not represent the locked origin"):
        canonicalize(text, lock={"j1": 0.4})
    monkeypatch.setattr(urdf_module, "matrix_to_rpy", exact)
    assert canonicalize(text, lock={"j1": 0.4}).joint("j1").type == "fixed"


def test_default_tip_follows_a_chain_that_ends_in_a_mimic_joint():
    text = chain(
        rev("j1", "a", "b") + rev("j2", "b", "c", xyz="1 0 0", extra="<mimic joint='j1' multiplier='2'/>")
    )
    r = jacserve.load_urdf(text)
    assert r.default_frame == "c" and r.n == 1
    assert_close(r.jacobian([0.0]).matrix[:, 0], [0, 1, 0, 0, 0, 3], 1e-15)  # both joints turn: 1 + 2


# ---------------------------------------------------------------------- magnitudes, names (issue 13, item 10)
def test_an_axis_of_huge_entries_is_the_unit_axis_it_means_not_an_overflow_to_zero(tmp_path):
    huge = canonicalize(chain(rev("j1", "a", "b", axis="1e308 1e308 0") + rev("j2", "b", "c", xyz="1 0 0")))
    axis = huge.joint("j1").axis
    assert_close(axis, [np.sqrt(0.5), np.sqrt(0.5), 0.0], 1e-15)  # closed form
    plain = canonicalize(chain(rev("j1", "a", "b", axis="1 1 0") + rev("j2", "b", "c", xyz="1 0 0")))
    assert plain.joint("j1").axis == axis
    path = tmp_path / "huge_axis.urdf"
    path.write_text(huge.xml)
    J = jacserve.load(str(path), frame="c").jacobian([0.3, -0.2]).matrix
    assert np.all(np.isfinite(J)) and np.linalg.norm(J[:, 0]) > 0.5  # the joint moves the tip


@pytest.mark.parametrize(
    "joints,match",
    [
        (rev("j1", "a", "b", xyz="1e300 0 0") + rev("j2", "b", "c"), r"origin xyz> must be within ±1e\+06"),
        (
            rev("j1", "a", "b")
            + rev("j2", "b", "c", xyz="1 0 0", extra="<mimic joint='j1' multiplier='1e308'/>"),
            r"mimic multiplier> must be within ±1e\+06",
        ),
        (
            rev("j1", "a", "b")
            + rev("j2", "b", "c", xyz="1 0 0", extra="<mimic joint='j1' offset='-1e20'/>"),
            r"mimic offset> must be within ±1e\+06",
        ),
        (
            rev("j1", "a", "b").replace("effort='1'", "effort='1e300'") + rev("j2", "b", "c"),
            r"effort> must be within ±1e\+15",
        ),
        (
            "<joint name='j1' type='revolute'><parent link='a'/><child link='b'/><origin rpy='1e200 0 0'/>"
            "<axis xyz='0 0 1'/></joint>" + rev("j2", "b", "c"),
            r"origin rpy> must be within ±1e\+06",
        ),
    ],
)
def test_absurd_magnitudes_are_refused_with_the_valid_range(joints, match):
    with pytest.raises(URDFError, match=match) as info:
        canonicalize(chain(joints))
    assert "\n" not in str(info.value)


def test_placeholder_limits_of_1e16_are_still_read_as_no_limit():
    joints = rev("j1", "a", "b").replace("lower='-2' upper='2'", "lower='-1e16' upper='1e16'")
    c = canonicalize(chain(joints + rev("j2", "b", "c")))
    assert c.joint("j1").lower is None and c.joint("j1").upper is None


def test_a_huge_lock_value_is_refused():
    with pytest.raises(URDFError, match=r"lock value must be within ±1e\+06"):
        canonicalize(GOOD.replace("lower='-2' upper='2' ", ""), lock={"j1": 1e300})


def test_a_robot_without_a_name_is_refused_as_urdfdom_does():
    nameless = GOOD.replace("<robot name='t'>", "<robot>")
    with pytest.raises(URDFError, match="no name"):
        canonicalize(nameless)
    with pytest.raises(ValueError):  # urdfdom, through Pinocchio, refuses the same text
        pin.buildModelFromXML(nameless)


@pytest.mark.parametrize("where", ["robot", "link", "joint"])
def test_names_over_256_characters_are_refused(where):
    long = "n" * 257
    text = {
        "robot": GOOD.replace("name='t'", f"name='{long}'"),
        "link": GOOD.replace("'c'", f"'{long}'"),
        "joint": GOOD.replace("'j2'", f"'{long}'"),
    }[where]
    with pytest.raises(URDFError, match="is 257 characters; at most 256"):
        canonicalize(text)
    canonicalize(text.replace(long, "n" * 256))  # 256 is fine


def test_a_link_and_a_joint_of_one_name_list_the_link_and_lose_no_frame(tmp_path):
    # joint "b" (child link "c") shares its name with link "b": urdfdom accepts it (separate maps)
    text = chain(rev("j1", "a", "b") + rev("b", "b", "c", xyz="1 0 0"))
    c = canonicalize(text)
    assert any("joint 'b' has the name of a link" in n and "child link 'c'" in n for n in c.notes)
    model = pin.buildModelFromXML(c.xml)
    data = model.createData()
    q = np.array([0.4, -0.7])
    pin.framesForwardKinematics(model, data, q)
    by_type = {(f.name, f.type): k for k, f in enumerate(model.frames)}
    joint_frame = by_type[("b", pin.FrameType.JOINT)]
    child_link = by_type[("c", pin.FrameType.BODY)]
    # Pinocchio's own joint frame of "b" is the frame of its child link "c": nothing is lost
    assert_close(data.oMf[joint_frame].homogeneous, data.oMf[child_link].homogeneous, 1e-15)
    path = tmp_path / "clash.urdf"
    path.write_text(text)
    frames = jacserve.load(str(path), frame="c").info()["frames"]
    assert [f["kind"] for f in frames if f["name"] == "b"] == ["link"]  # one frame "b": the link


@pytest.mark.parametrize(
    "text",
    [
        "plain",
        "",
        'say "hi"',
        "it's",
        """both ' and " """,
        "a<b>&c",
        "&amp; already",
        "tab\there",
        "x\ny\rz",
        "ü ∂",
    ],
)
def test_attribute_quoting_is_the_standard_library_s(text):
    from xml.sax.saxutils import quoteattr  # the reference the canonical writer used to import

    assert urdf_module.quoteattr(text) == quoteattr(text)


def test_names_with_quotes_and_markup_survive_the_canonical_text():
    names = ("j'1", 'j"2')
    links = ("base & co", "<b>", "c'\"")
    text = (
        "<robot name='r&amp;d &quot;arm&quot;'>"
        + "".join(
            f"<link name='{n.replace('&', '&amp;').replace('<', '&lt;').replace(chr(39), '&apos;')}'/>"
            for n in links
        )
        + rev("j&apos;1", "base &amp; co", "&lt;b>")
        + rev('j"2', "&lt;b>", "c&apos;&quot;", xyz="1 0 0")
        + "</robot>"
    )
    c = canonicalize(text)
    assert c.name == 'r&d "arm"' and [j.name for j in c.joints] == list(names)
    assert [link.name for link in c.links] == list(links)
    again = canonicalize(c.xml)
    assert again.xml == c.xml and [j.name for j in again.joints] == list(names)
