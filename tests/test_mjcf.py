"""MJCF models (issue 26 item 3): read as MuJoCo compiles them, checked against MuJoCo itself.

The reference is MuJoCo (the ``mujoco`` package, a test dependency): after ``mj_kinematics`` and
``mj_comPos``, ``mj_jacBody`` and ``mj_jacSite`` give ``jacp``/``jacr`` in world axes at the body's
or site's origin — jacserve's conventional form ``[v; ω]`` expressed in {0} — and ``xpos``/``xmat``
the poses. Columns are matched by joint name (MuJoCo's dof order may differ from jacserve's joint
order), and q is MuJoCo's qpos of each joint. Gravity torques are MuJoCo's ``qfrc_bias`` at rest.

The fixtures (tests/fixtures/mjcf) each hold a feature that changes kinematics: a rotated and
offset jointless top body (which Pinocchio 4.1's own MJCF reader misplaces), degree and radian
angles, an extrinsic Euler sequence, default classes, a ``<frame>``, two joints in one body, joint
anchors, ``ref``, a slide joint, sites placed by every orientation form, and includes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import jacserve
from jacserve.core.errors import MJCFError, UnsupportedModelError
from jacserve.model.mjcf import canonicalize_mjcf, is_mjcf

from helpers import mujoco_compare, run_cli, words

FIXTURES = Path(__file__).parent / "fixtures" / "mjcf"
#: the last three are written as real models are (MuJoCo Menagerie style; see each file's comment)
ARMS = (
    "rotated_top.xml",
    "features.xml",
    "included.xml",
    "panda_like.xml",
    "ur_like.xml",
    "scara_classes.xml",
)


def _mujoco():
    return pytest.importorskip("mujoco", reason="the MuJoCo cross-check needs the mujoco package")


@pytest.mark.parametrize("fixture", ARMS)
def test_jacobians_and_poses_of_every_body_and_site_equal_mujocos(fixture):
    _mujoco()
    assert mujoco_compare(FIXTURES / fixture) < 1e-9


@pytest.mark.parametrize("fixture", ARMS)
def test_gravity_torques_equal_mujocos_bias_at_rest(fixture):
    mujoco = _mujoco()
    path = FIXTURES / fixture
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    robot = jacserve.load(path)
    d.qpos[:] = m.qpos0 + np.linspace(0.2, -0.3, m.nq)
    mujoco.mj_forward(m, d)  # qvel = 0: qfrc_bias is the gravity term
    q = d.qpos[[int(m.joint(n).qposadr[0]) for n in robot.joint_names]]
    # MuJoCo's <option gravity> is not read (a note says so): pass it, as a user is told to
    tau = robot.statics(q, [0.0] * 6, gravity=True, gravity_vector=m.opt.gravity.copy()).gravity_tau
    expected = d.qfrc_bias[[int(m.joint(n).dofadr[0]) for n in robot.joint_names]]
    assert np.max(np.abs(np.asarray(tau) - expected)) < 1e-9, (tau, expected)


def test_pinocchios_own_mjcf_reader_misplaces_the_rotated_offset_top_body():
    """Why jacserve compiles MJCF itself: Pinocchio 4.1's reader puts the jointless top body at the origin."""
    pin = pytest.importorskip("pinocchio")
    mujoco = _mujoco()
    path = FIXTURES / "rotated_top.xml"
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    mount = m.body("mount").id
    robot = jacserve.load(path)
    assert np.allclose(robot.pose([0.0, 0.0], "mount").p, d.xpos[mount], atol=1e-12)
    model = pin.buildModelFromMJCF(str(path))
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    placed = data.oMf[model.getFrameId("mount")].translation
    if np.allclose(placed, d.xpos[mount], atol=1e-9):
        pytest.skip(f"this Pinocchio ({pin.__version__}) places the top body right")
    assert np.linalg.norm(placed - d.xpos[mount]) > 0.1


def test_frames_are_bodies_sites_and_joints_and_a_wrong_one_lists_them(capsys):
    robot = jacserve.load(FIXTURES / "features.xml")
    assert {"base", "upper", "fore", "wrist", "tip", "side", "up", "flange", "world_marker"} <= set(
        robot.frames
    )
    assert {"shoulder", "elbow_a", "elbow_b", "slide", "roll"} <= set(robot.frames)
    assert robot.default_frame == "flange"  # the tool-like site below the last joint
    assert robot.joint_names == ("shoulder", "elbow_a", "elbow_b", "slide", "roll")  # MuJoCo's qpos order
    code, out, err = run_cli(
        capsys, "jacobian", FIXTURES / "features.xml", "--q", "0,0,0,0,0", "--frame", "nope"
    )
    assert code != 0 and out == "" and len(err.strip().splitlines()) == 1, err
    assert "unknown frame 'nope'" in err and "flange" in err and "Traceback" not in err


def test_cli_reads_an_mjcf_model_with_includes(capsys):
    code, out, err = run_cli(capsys, "info", FIXTURES / "included.xml", "--json")
    assert code == 0, err
    import json

    info = json.loads(out)
    assert info["n"] == 3 and info["default_frame"] == "tool" and info["base_frame"] == "world"
    assert [j["name"] for j in info["joints"]] == ["j1", "j2", "j3"]
    assert info["joints"][1]["limits"] == pytest.approx([-150 * np.pi / 180, 150 * np.pi / 180])


def test_hinge_ref_makes_q_mujocos_qpos():
    """A hinge with ref: at q = ref the arm is as written (the placement MuJoCo compiles at qpos0)."""
    text = """<mujoco><compiler angle="radian"/><worldbody>
      <body name="a"><joint name="j" axis="0 0 1" ref="0.5"/>
        <site name="s" pos="1 0 0"/></body></worldbody></mujoco>"""
    robot = jacserve.load_urdf(text)
    assert np.allclose(robot.pose([0.5], "s").p, [1.0, 0.0, 0.0], atol=1e-15)
    assert np.allclose(robot.pose([0.0], "s").p, [np.cos(0.5), -np.sin(0.5), 0.0], atol=1e-15)
    assert any("ref 0.5" in note for note in robot.info()["notes"])


def test_limited_false_ignores_the_range_and_an_unlimited_hinge_is_continuous():
    text = """<mujoco><worldbody><body name="a"><joint name="j" range="-10 10" limited="false"/>
      <body name="b"><joint name="k" range="-10 10"/><site name="s" pos="1 0 0"/></body></body>
      </worldbody></mujoco>"""
    robot = jacserve.load_urdf(text)
    j, k = robot.joints
    assert (j.type, j.lower, j.upper) == ("continuous", None, None)
    assert (k.type, k.lower, k.upper) == ("revolute", pytest.approx(-np.pi / 18), pytest.approx(np.pi / 18))


def test_a_lock_holds_an_mjcf_joint_at_its_qpos():
    robot = jacserve.load(FIXTURES / "included.xml", lock={"j3": 0.2})
    full = jacserve.load(FIXTURES / "included.xml")
    assert robot.joint_names == ("j1", "j2")
    assert np.allclose(robot.pose([0.1, 0.3], "tool").p, full.pose([0.1, 0.3, 0.2], "tool").p, atol=1e-12)


def test_snapshot_native_and_pinocchio_agree_on_an_mjcf_model():
    """The canonical URDF feeds the native reimplementation too: both paths give MuJoCo's Jacobian."""
    robot = jacserve.load(FIXTURES / "features.xml")
    q = np.array([0.3, -0.2, 0.5, 0.1, 0.7])
    native = robot.native.jacobian(q, "flange")
    assert np.max(np.abs(np.asarray(native) - robot.jacobian(q, frame="flange").matrix)) < 1e-12


def _write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


_ARM = '<body name="b"><joint name="j"/><site name="s" pos="1 0 0"/></body>'


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            '<mujoco><worldbody><include file="../outside.xml"/></worldbody></mujoco>',
            "outside the model's folder",
        ),
        ('<mujoco><worldbody><include file="/etc/passwd"/></worldbody></mujoco>', "absolute path"),
        (
            '<mujoco><worldbody><include file="missing.xml"/></worldbody></mujoco>',
            "cannot read included file",
        ),
        (
            f'<mujoco><asset><mesh name="m" file="../../m.stl"/></asset><worldbody>{_ARM}</worldbody>'
            "</mujoco>",
            "outside the model's folder",
        ),
        (
            '<mujoco><compiler meshdir="/tmp"/><asset><mesh name="m" file="m.stl"/></asset>'
            f"<worldbody>{_ARM}</worldbody></mujoco>",
            "absolute path",
        ),
        ('<mujoco><worldbody><body name="b"><joint type="ball"/></body></worldbody></mujoco>', "ball joint"),
        ('<mujoco><worldbody><body name="b"><freejoint/></body></worldbody></mujoco>', "free joint"),
        (
            '<mujoco><worldbody><body name="b"><joint name="j"/><site fromto="0 0 0 1 0 0"/></body>'
            "</worldbody></mujoco>",
            "fromto",
        ),
        (f'<mujoco><compiler coordinate="global"/><worldbody>{_ARM}</worldbody></mujoco>', "global"),
        (
            '<mujoco><worldbody><body name="b"><joint name="b2"/><site name="b"/></body></worldbody>'
            "</mujoco>",
            "unique",
        ),
        (
            '<mujoco><worldbody><body name="b" quat="1 0 0 0" euler="0 0 1"><joint/></body></worldbody>'
            "</mujoco>",
            "2 orientations",
        ),
        (
            '<mujoco><worldbody><body name="b" childclass="x"><joint/></body></worldbody></mujoco>',
            "childclass 'x'",
        ),
        ('<mujoco><worldbody><body name="b"><joint range="1 0"/></body></worldbody></mujoco>', "lower bound"),
        (
            '<mujoco><worldbody><body name="b"><joint axis="0 0 0"/></body></worldbody></mujoco>',
            "zero vector",
        ),
        ('<mujoco><worldbody><body name="b" pos="0 nan 0"><joint/></body></worldbody></mujoco>', "finite"),
        ('<mujoco><worldbody><joint name="j"/></worldbody></mujoco>', "outside a body"),
        (
            '<mujoco><compiler autolimits="false"/><worldbody><body name="b"><joint range="0 1"/></body>'
            "</worldbody></mujoco>",
            "no limited attribute",
        ),
        ('<mujoco><worldbody><composite type="grid"/></worldbody></mujoco>', "<composite>"),
        ('<!DOCTYPE x [<!ENTITY a "b">]><mujoco/>', "DOCTYPE"),
        ("<mujoco><worldbody><body>", "malformed XML"),
    ],
)
def test_bad_mjcf_is_one_line_naming_the_problem(tmp_path, capsys, text, message):
    folder = tmp_path / "model"
    path = _write(folder, "arm.xml", text)
    _write(tmp_path, "outside.xml", f"<mujoco>{_ARM}</mujoco>")
    with pytest.raises((MJCFError, UnsupportedModelError), match=None) as info:
        jacserve.load(path)
    assert message in str(info.value) and "\n" not in str(info.value), str(info.value)
    code, out, err = run_cli(capsys, "info", path)
    assert code != 0 and out == "" and len(err.strip().splitlines()) == 1 and message in words(err), err


def test_an_include_through_a_symbolic_link_out_of_the_folder_is_refused(tmp_path):
    outside = _write(tmp_path, "secret/part.xml", f"<mujoco>{_ARM}</mujoco>")
    folder = tmp_path / "model"
    folder.mkdir()
    (folder / "link.xml").symlink_to(outside)
    path = _write(folder, "arm.xml", '<mujoco><worldbody><include file="link.xml"/></worldbody></mujoco>')
    with pytest.raises(MJCFError, match="outside the model's folder"):
        jacserve.load(path)


def test_includes_and_files_are_refused_without_a_folder():
    with pytest.raises(MJCFError, match="not allowed in an uploaded MJCF"):
        canonicalize_mjcf('<mujoco><include file="a.xml"/></mujoco>')
    with pytest.raises(MJCFError, match="may reference no file"):
        canonicalize_mjcf(
            f'<mujoco><asset><mesh name="m" file="m.stl"/></asset><worldbody>{_ARM}</worldbody></mujoco>'
        )


def test_caps_apply_to_mjcf_as_to_urdf():
    from jacserve.model.urdf import ParseLimits

    deep = "".join(f'<body name="b{k}"><joint name="j{k}"/>' for k in range(30)) + "</body>" * 30
    with pytest.raises(MJCFError, match="nested deeper than 20"):
        canonicalize_mjcf(f"<mujoco><worldbody>{deep}</worldbody></mujoco>", limits=ParseLimits(max_depth=20))
    with pytest.raises(MJCFError, match="more than 10 bodies"):
        canonicalize_mjcf(f"<mujoco><worldbody>{deep}</worldbody></mujoco>", limits=ParseLimits(max_links=10))
    with pytest.raises(MJCFError, match="over the 100-byte limit"):
        canonicalize_mjcf(
            f"<mujoco><worldbody>{deep}</worldbody></mujoco>", limits=ParseLimits(max_bytes=100)
        )


def test_detection_is_by_the_root_element():
    assert is_mjcf(b'<?xml version="1.0"?>\n<!-- an arm -->\n<mujoco model="x">')
    assert is_mjcf("<mujoco/>") and not is_mjcf('<robot name="r"/>') and not is_mjcf("<?xml?><robot/>")
    assert is_mjcf(b'\xef\xbb\xbf<!DOCTYPE m [<!ENTITY a "b">]>\n<mujoco>') and not is_mjcf("<mujocox/>")
    # a URDF full of comments is scanned once (a regular expression of lazy groups backtracked for minutes)
    assert not is_mjcf("<?xml version='1.0'?>\n" + "<!-- a -- comment -->\n" * 2000 + '<robot name="r"/>')
    assert not is_mjcf("<!-- never closed " + "-" * 70000)


# ---------------------------------------------------------------------------------------- the service
@pytest.fixture(scope="module")
def api(tmp_path_factory):
    from test_service_support import client

    with client(tmp_path_factory.mktemp("mjcf_api"), workers=1) as c:
        yield c


def test_service_takes_a_self_contained_mjcf_upload(api):
    text = (FIXTURES / "features.xml").read_text()
    r = api.post("/v1/models", json={"urdf": text})
    assert r.status_code in (200, 201), r.text
    body = r.json()
    assert body["n"] == 5 and body["default_frame"] == "flange" and body["model"] == "features"
    q = [0.3, -0.2, 0.5, 0.1, 0.7]
    answer = api.post(f"/v1/models/{body['id']}/jacobian", json={"q": q, "frame": "tip"})
    assert answer.status_code == 200, answer.text
    expected = jacserve.load(FIXTURES / "features.xml").jacobian(q, frame="tip").matrix
    assert np.max(np.abs(np.array(answer.json()["matrix"]) - expected)) < 1e-12
    canonical = api.get(f"/v1/models/{body['id']}/urdf")
    assert canonical.status_code == 200 and canonical.text.startswith("<robot")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ((FIXTURES / "included.xml").read_text(), "not allowed in an uploaded MJCF"),
        (
            f'<mujoco><asset><mesh name="m" file="arm.stl"/></asset><worldbody>{_ARM}</worldbody></mujoco>',
            "may reference no file",
        ),
        ('<mujoco><worldbody><body name="b"><joint type="ball"/></body></worldbody></mujoco>', "ball joint"),
    ],
)
def test_service_refuses_mjcf_with_includes_or_files_in_one_line(api, text, message):
    from test_service_support import assert_error

    error = assert_error(api.post("/v1/models", json={"urdf": text}), 422)
    assert message in error["message"] and "\n" not in error["message"], error


@pytest.mark.parametrize("command", ["jacobian", "analyze", "sweep", "view", "snapshot", "diff"])
def test_help_says_model_may_be_mjcf(capsys, command):
    from jacserve.cli import main

    with pytest.raises(SystemExit) as exit_:
        main([command, "--help"])
    assert exit_.value.code == 0
    assert "MJCF .xml" in words(capsys.readouterr().out)


# ------------------------------------------------------------------------- found in review (as a user)
def test_a_class_orientation_overrides_the_one_its_parent_class_gives():
    """MuJoCo takes the nearest orientation (a class's euler over its parent's quat); it was refused."""
    mujoco = _mujoco()
    text = """<mujoco><compiler angle="radian"/><default><site quat="0.7 0.1 0.2 0.3"/>
      <default class="c"><site euler="0.1 0.2 0.3"/></default></default><worldbody>
      <body name="b"><joint name="j"/><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
      <site name="s" class="c"/><site name="t"/></body></worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(text)
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    robot = jacserve.load_urdf(text)
    for name in ("s", "t"):
        assert np.max(np.abs(robot.pose([0.0], name).R - d.site_xmat[m.site(name).id].reshape(3, 3))) < 1e-12
    with pytest.raises(MJCFError, match="2 orientations"):  # two in one class: MuJoCo refuses it too
        canonicalize_mjcf(text.replace('<site euler="0.1 0.2 0.3"/>', '<site euler="0 0 1" quat="1 0 0 0"/>'))


def test_an_equality_joint_coupling_is_named_in_a_note_and_no_mimic_is_made():
    robot = jacserve.load(FIXTURES / "panda_like.xml")
    assert "finger_joint1" in robot.joint_names and "finger_joint2" in robot.joint_names  # both columns
    assert all(j.mimic is None for j in robot.urdf.joints)
    notes = [n for n in robot.info()["notes"] if "<equality><joint>" in n]
    assert (
        len(notes) == 1 and "'finger_joint1' to joint 'finger_joint2'" in notes[0] and "no mimic" in notes[0]
    )


def test_option_gravity_other_than_the_default_is_named_in_a_note():
    notes = jacserve.load(FIXTURES / "ur_like.xml").info()["notes"]
    assert any('<option gravity="0 0 -9.80665"> is not read' in n and "--gravity-vector" in n for n in notes)
    assert not any("<option gravity" in n for n in jacserve.load(FIXTURES / "panda_like.xml").info()["notes"])


@pytest.mark.parametrize(
    "args",
    [
        ("velocity", "--qdot", "1,0,0,0,0,0,0,0,0"),
        ("statics", "--wrench", "0,0,10,0,0,0", "--gravity"),
        ("singularity",),
        ("jacobian", "--frame", "attachment_site", "--json"),
    ],
)
def test_cli_commands_on_a_menagerie_style_model(capsys, args):
    q = "0.1,-0.2,0.3,-1.5,0.2,1.5,0.4,0.01,0.02"
    code, out, err = run_cli(capsys, args[0], FIXTURES / "panda_like.xml", "--q", q, *args[1:])
    assert code == 0 and out and "Traceback" not in err, err


# ----------------------------------------------------------------------- found in review (as an attacker)
def test_many_default_classes_under_wide_defaults_cost_no_copies():
    """Each class copied every attribute it inherits: classes × attributes (minutes, gigabytes at 1 MB)."""
    import tracemalloc

    attrs = " ".join(f'a{k}="1"' for k in range(2000))
    classes = "".join(f'<default class="c{k}"/>' for k in range(2000))
    text = (
        f'<mujoco><default><joint range="-1 1" {attrs}/>{classes}</default><worldbody>'
        '<body name="b"><joint name="j" class="c1999"/></body></worldbody></mujoco>'
    )
    tracemalloc.start()
    try:
        canonical = canonicalize_mjcf(text)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    joint = canonical.joints[-1]
    assert (joint.lower, joint.upper) == pytest.approx((-np.pi / 180, np.pi / 180))  # inherited, in degrees
    assert peak < 40e6, peak  # the copies took 105 MB here (4000 × 4000: 418 MB)


def test_joints_count_against_the_cap():
    """50 000 joints in one body passed the body cap and took 9 s to write an 11 MB URDF."""
    from jacserve.model.urdf import ParseLimits

    text = '<mujoco><worldbody><body name="b">' + "<joint/>" * 50 + "</body></worldbody></mujoco>"
    with pytest.raises(MJCFError, match="more than 10 bodies, frames, sites and joints"):
        canonicalize_mjcf(text, limits=ParseLimits(max_links=10))


def test_an_unknown_encoding_is_one_line_not_a_lookup_error():
    text = '<?xml version="1.0" encoding="ebcdic-xyz"?><mujoco><worldbody/></mujoco>'
    with pytest.raises(MJCFError, match=r"unknown encoding: ebcdic-xyz; write the model in UTF-8 \(or omit"):
        canonicalize_mjcf(text)


@pytest.mark.parametrize(
    "text",
    [
        '<mujoco><worldbody><body name="{big}" quat="0 0 0 0"><joint/></body></worldbody></mujoco>',
        '<mujoco><worldbody><body name="b" childclass="{big}"><joint/></body></worldbody></mujoco>',
        '<mujoco><worldbody><body name="b"><joint name="j" type="{big}"/></body></worldbody></mujoco>',
        '<mujoco><worldbody><body name="{big}"/><body name="{big}"/></worldbody></mujoco>',
        "<mujoco><worldbody><{big}/></worldbody></mujoco>",
        '<mujoco><include file="{big}"/></mujoco>',
    ],
)
def test_a_huge_name_is_cut_in_the_message(text):
    """A megabyte name came back whole in the one-line error (a megabyte 422)."""
    with pytest.raises(MJCFError) as info:
        canonicalize_mjcf(text.replace("{big}", "N" * 500_000))
    assert len(str(info.value)) < 400 and "\n" not in str(info.value), str(info.value)[:400]


def test_service_survives_the_attacks_and_answers_the_next_client(api):
    from test_service_support import assert_error

    attrs = " ".join(f'a{k}="1"' for k in range(20000))
    laughs = "".join(f'<default class="c{k}"/>' for k in range(30000))  # 20 000 × 30 000 copies on main
    attacks = [
        (f"<mujoco><default><joint {attrs}/>{laughs}</default><worldbody>"
         '<body name="b"><joint name="j" class="c1"/><site name="s"/></body></worldbody></mujoco>'),
        '<mujoco><worldbody><body name="b">' + "<joint/>" * 50000 + "</body></worldbody></mujoco>",
        '<?xml version="1.0" encoding="ebcdic-xyz"?><mujoco/>',
        '<?xml version="1.0" encoding="ebcdic-xyz"?><robot name="r"/>',  # the neighbour: a URDF (500 before)
        '<mujoco><worldbody><body name="' + "N" * 600_000 + '" quat="0 0 0 0"><joint/></body></worldbody>'
        "</mujoco>",
    ]  # fmt: skip
    for text in attacks:
        r = api.post("/v1/models", json={"urdf": text})
        if r.status_code != 201:  # the class chain is a valid model; the others are refused
            error = assert_error(r, 422)
            assert "\n" not in error["message"] and len(error["message"]) < 400, error
    text = (FIXTURES / "features.xml").read_text()
    assert api.post("/v1/models", json={"urdf": text}).status_code in (200, 201)


def test_an_include_is_read_no_further_than_the_byte_cap(tmp_path, monkeypatch):
    """A huge file under the folder was read whole before the cap was checked."""
    from jacserve.model.urdf import ParseLimits

    folder = tmp_path / "model"
    _write(folder, "big.xml", "<mujoco>" + " " * 5000 + "</mujoco>")
    text = '<mujoco><worldbody><include file="big.xml"/></worldbody></mujoco>'
    asked = []
    real_open = Path.open

    def watched(self, mode="r", *args, **kwargs):
        stream = real_open(self, mode, *args, **kwargs)
        if self.name == "big.xml":
            real_read = stream.read
            stream.read = lambda n=-1: asked.append(n) or real_read(n)
        return stream

    monkeypatch.setattr(Path, "open", watched)
    with pytest.raises(MJCFError, match="over the 1000-byte limit"):
        canonicalize_mjcf(text, folder=folder, limits=ParseLimits(max_bytes=1000))
    assert asked and all(0 <= n <= 1000 for n in asked), asked
