"""The bench's peers: the adapters' conversions (no peer needed), the harness around them, the peers.

The peers (pytorch_kinematics, roboticstoolbox, MuJoCo) are optional and never installed in CI:
everything here but the last test runs without them, on pure helpers and on fake peers that the
harness cannot tell from real ones. The last test checks each peer against Pinocchio where it is
installed, and where it is not, that the bench says so (skipped, with how to install it) instead
of passing silently.
"""

from __future__ import annotations

import importlib.util

import numpy as np
import pinocchio as pin
import pytest
from defusedxml.ElementTree import fromstring

import jacserve
from jacserve.core.errors import InputError, UnsupportedModelError
from jacserve.verify import bench, peers

# A 3R arm whose links carry the geometry a real URDF has (meshes on paths that do not exist here),
# a fixed tool link, and an existing <mujoco> block that must be replaced.
GEOMETRY = """<robot name="geo">
  <mujoco><compiler meshdir="/nowhere"/></mujoco>
  <link name="base"><visual><geometry><mesh filename="package://geo/base.stl"/></geometry></visual></link>
  <link name="l1"><collision><geometry><mesh filename="package://geo/l1.stl"/></geometry></collision>
    <visual><geometry><box size="0.1 0.1 0.1"/></geometry></visual></link>
  <link name="l2"/><link name="l3"/><link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.3" rpy="0.1 0.2 0.3"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.1 0 0.2" rpy="0 1.2 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j3" type="prismatic"><parent link="l2"/><child link="l3"/>
    <origin xyz="0 0.2 0" rpy="0.4 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.5" effort="1" velocity="1"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="l3"/><child link="tool"/>
    <origin xyz="0.05 0.02 0.1" rpy="0 0 0.7"/></joint>
</robot>"""

MIMIC = """<robot name="mimic">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/>
    <mimic joint="j1" multiplier="0.5" offset="0.1"/></joint>
  <joint name="tip_joint" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="0.2 0 0"/></joint>
</robot>"""


def pinocchio_jacobians(r, Q, frame):
    """Pinocchio's computeFrameJacobian, LOCAL_WORLD_ALIGNED: [v; w] of the frame's origin in {0}."""
    model, data, fid = r.model, r.model.createData(), r.frame_id(frame)
    return np.stack(
        [
            pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED).reshape(6, -1)
            for q in r.to_pinocchio(Q)
        ]
    )


# ---------------------------------------------------------------------------------- pure helpers
def test_mujoco_urdf_drops_geometry_keeps_fixed_links_and_the_kinematics(rng):
    original = jacserve.load_urdf(GEOMETRY, name="geo")
    text = peers.mujoco_urdf(GEOMETRY)
    root = fromstring(text)
    assert not [el for el in root.iter() if el.tag in ("visual", "collision")]
    (block,) = root.findall("mujoco")
    (compiler,) = block.findall("compiler")
    assert compiler.get("fusestatic") == "false"  # the fixed tool link stays a body of its own
    assert float(compiler.get("boundmass")) > 0 and float(compiler.get("boundinertia")) > 0
    assert compiler.get("meshdir") is None  # the old block is gone, not merged
    # The kinematics pass through unchanged: Pinocchio reads the same Jacobians from both texts.
    processed = jacserve.load_urdf(text, name="geo")
    Q = original.random_configurations(5, rng)
    for frame in ("tool", "l2"):
        J0, J1 = pinocchio_jacobians(original, Q, frame), pinocchio_jacobians(processed, Q, frame)
        assert np.array_equal(J0, J1), frame


def test_mujoco_urdf_refuses_what_is_not_a_urdf():
    with pytest.raises(InputError, match="expected <robot>"):
        peers.mujoco_urdf("<sdf/>")


def test_column_index_maps_the_peers_columns_to_the_models_by_joint_name():
    index = peers.column_index(["b", "a"], ["a", "b", "c"])
    assert index.tolist() == [1, 0, -1]  # c: a joint the peer's chain does not have
    J_peer = np.arange(2 * 6 * 2, dtype=float).reshape(2, 6, 2)
    J = peers.gather_columns(J_peer, index)
    assert J.shape == (2, 6, 3)
    assert np.array_equal(J[..., 0], J_peer[..., 1]) and np.array_equal(J[..., 1], J_peer[..., 0])
    assert not J[..., 2].any()
    with pytest.raises(InputError, match="joints the model lacks: x"):
        peers.column_index(["a", "x"], ["a", "b"])


def test_a_mimic_chain_is_unsupported_for_every_peer_before_any_peer_is_imported():
    r = jacserve.load_urdf(MIMIC, name="mimic")
    reason = peers.unsupported(r, "tip")
    assert reason is not None and "j2" in reason
    for name in peers.PEERS:
        with pytest.raises(UnsupportedModelError, match="mimic"):
            peers.build(name, r, "tip", np.zeros((3, r.n)))
    assert peers.unsupported(jacserve.load_urdf(GEOMETRY), "tool") is None


def test_an_unknown_peer_is_an_input_error(robot):
    with pytest.raises(InputError, match="unknown peer 'kdl'"):
        peers.build("kdl", robot("ur5"), "tool0", np.zeros((1, 6)))


# ---------------------------------------------------------------------------------- the harness
def test_the_harness_reports_each_peers_error_timing_and_failure(robot, monkeypatch):
    """Fake peers: one off by 1e-9, one failing while timed, one unsupported; at most 5 configurations."""
    r = robot("ur5")
    seen = {}

    def fake_build(name, rob, frame, Q):
        seen[name] = len(Q)
        if name == "mujoco":
            raise UnsupportedModelError("no such thing here")
        if name == "roboticstoolbox":

            def crash():
                raise RuntimeError("peer crashed")

            return crash
        return lambda: rob.jacobians(Q, frame, method="native") + 1e-9  # the NumPy reimplementation

    monkeypatch.setattr(bench.peers, "installed", lambda name: True)
    monkeypatch.setattr(bench.peers, "build", fake_build)
    monkeypatch.setattr(bench, "PEER_MAX_BATCH", 5)
    case = bench.Case(r, "tool0", np.random.default_rng(0), 8)
    out = bench._peers(case, (3, 8), repeats=3)
    # Built at N = 3, then at N = 8 timed at the cap; the two that failed are not tried again.
    assert seen == {"pytorch_kinematics": 5, "roboticstoolbox": 3, "mujoco": 3}
    assert out["mujoco"]["status"] == "unsupported" and "no such thing" in out["mujoco"]["note"]
    assert out["roboticstoolbox"]["status"] == "error" and "peer crashed" in out["roboticstoolbox"]["note"]
    rec = out["pytorch_kinematics"]
    assert rec["status"] == "ok" and set(rec["batches"]) == {"3", "8"}
    for N, r8 in rec["batches"].items():
        assert r8["n_timed"] == min(int(N), 5) and r8["repeats"] == 3
        assert abs(r8["max_abs_error"] - 1e-9) < 1e-12  # the offset, not hidden by the harness
        assert r8["best_jacobians_per_s"] >= r8["jacobians_per_s"] > 0 and r8["spread"] >= 0
        assert r8["best_ratio_to_pinocchio"] == pytest.approx(
            r8["best_jacobians_per_s"] / r8["pinocchio_best_jacobians_per_s"], rel=1e-12
        )
        assert r8["ratio_to_pinocchio"] == pytest.approx(
            r8["jacobians_per_s"] / r8["pinocchio_jacobians_per_s"], rel=1e-12
        )


def test_without_the_peers_the_bench_lists_them_as_skipped(robot, monkeypatch):
    """With every peer module hidden (find_spec answers None), nothing is imported and each is skipped."""
    real = importlib.util.find_spec
    hidden = set(peers.PEERS) | {"torch"}
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name in hidden else real(name, *a)
    )
    data = bench.measure_peers([("planar-2r", robot("planar-2r"))], (4,), repeats=1)
    entry = data["models"]["planar-2r"]["peers"]
    assert set(entry) == set(peers.PEERS)
    for name, rec in entry.items():
        assert rec == {"status": "skipped", "note": f"not installed ({peers.PEERS[name]})"}


# ---------------------------------------------------------------------------------- the peers
@pytest.mark.parametrize("peer", sorted(peers.PEERS))
def test_each_peer_agrees_with_pinocchio_or_the_bench_says_it_is_missing(robot, peer):
    """Installed: its Jacobians equal Pinocchio's [v; w] in {0} to 1e-12. Absent: listed as skipped."""
    cases = [
        (robot("ur5"), "tool0"),
        (robot("panda"), "panda_hand_tcp"),
        (jacserve.load_urdf(GEOMETRY), "tool"),
    ]
    if not peers.installed(peer):
        case = bench.Case(cases[0][0], cases[0][1], np.random.default_rng(0), 4)
        rec = bench._peers(case, (4,), repeats=1)[peer]
        assert rec["status"] == "skipped" and peers.PEERS[peer] in rec["note"]
        return
    for r, frame in cases:
        Q = r.random_configurations(16, np.random.default_rng(1))
        J = peers.build(peer, r, frame, Q)()
        assert J.shape == (16, 6, r.n) and J.dtype == np.float64
        err = float(np.max(np.abs(J - pinocchio_jacobians(r, Q, frame))))
        assert err < 1e-12, f"{peer} on {r.name}/{frame}: max abs error {err:.2e}"


# ---------------------------------------------------------------------------------- side effects
def test_xacro_models_still_load_after_a_library_replaced_xacros_find(monkeypatch):
    """roboticstoolbox imports xacrodoc, which replaces xacro's $(find) process-wide: jacserve's own
    package lookup must still resolve $(find PKG) (it did not, once a bench run had imported it)."""
    from pathlib import Path

    from xacro import substitution_args

    def foreign_find(pkg):  # what xacrodoc's lookup does for a package it was never told about
        raise LookupError(f"Package not found: {pkg}")

    monkeypatch.setattr(substitution_args, "_eval_find", foreign_find)
    two_link = Path(__file__).parent / "fixtures" / "xacro" / "two_link_description" / "urdf"
    r = jacserve.load(two_link / "two_link.urdf.xacro")
    assert r.n == 2 and r.default_frame == "tip"
    assert substitution_args._eval_find is foreign_find  # put back after the expansion
