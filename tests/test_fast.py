"""The batched fast path (jacserve.fast) against per-configuration Pinocchio, and the thin single calls.

Every expected value comes from Pinocchio called here, one configuration at a time (its block
swaps and rotations written out below from CONVENTIONS.md), or from the NumPy native path.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import warnings
import zlib

import numpy as np
import pinocchio as pin
import pytest

import jacserve
from jacserve import bench, fast
from jacserve.kinematics import single
from jacserve.robot import FAST_MIN_BATCH

from helpers import BUNDLED, ERD_ARMS, assert_close

TOL = 1e-12
TREES = {"baxter": ("left_gripper", "right_gripper"), "allegro_right_hand": ("link_3.0_tip", "link_15.0_tip")}
_ANGULAR_FIRST = [3, 4, 5, 0, 1, 2]  # our angular-first rows, as rows of Pinocchio's [v; w]


def pin_reference(r, Q, frame, form="conventional", expressed_in=None):
    """Per-configuration Pinocchio Jacobians (N, 6, n) in our forms (CONVENTIONS.md)."""
    model = r.model
    data = model.createData()
    out = []
    for q in np.atleast_2d(Q):
        q_pin = r.to_pinocchio(q)
        if form == "conventional":
            J = pin.computeFrameJacobian(model, data, q_pin, r.frame_id(frame), pin.LOCAL_WORLD_ALIGNED)
            J = J.reshape(6, -1)
            if expressed_in is not None:
                pin.framesForwardKinematics(model, data, q_pin)
                R_k_0 = data.oMf[r.frame_id(expressed_in)].rotation.T
                J = np.vstack((R_k_0 @ J[:3], R_k_0 @ J[3:]))  # both blocks in {k}'s axes
        else:
            ref = pin.WORLD if form == "screw" else pin.LOCAL
            J = pin.computeFrameJacobian(model, data, q_pin, r.frame_id(frame), ref).reshape(6, -1)
            J = J[_ANGULAR_FIRST]  # [v; w] -> [w; v]
        out.append(J)
    return np.array(out)


def _frames(r):
    """(frame, expressed_in frames) to test on a model: its tip, a middle link and the tip itself."""
    if r.name in TREES:
        leaves = TREES[r.name]
        return [(leaves[0], [leaves[1], leaves[0]]), (leaves[1], [leaves[0]])]
    middle = r.joints[len(r.joints) // 2].child
    return [(r.default_frame, [middle, r.default_frame])]


# ---------------------------------------------------------------------------------- independence
def test_import_jacserve_does_not_import_numba():
    code = (
        "import sys, jacserve, jacserve.robot, jacserve.forms, jacserve.bench\n"
        "r = jacserve.load('planar-2r'); r.jacobians(r.random_configurations(3, __import__('numpy')"
        ".random.default_rng(0)))\n"
        "print('numba' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
    out = subprocess.run(
        [sys.executable, "-c", "import jacserve, sys; print('numba' in sys.modules)"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.stdout.strip() == "False"


# ---------------------------------------------------------------------------------- every model
@pytest.mark.parametrize("name", BUNDLED + ERD_ARMS + tuple(TREES))
def test_fast_equals_per_configuration_pinocchio(robot, name):
    r = robot(name)
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    Q = r.random_configurations(67, rng)  # one whole chunk and a short one
    for frame, others in _frames(r):
        for form in ("conventional", "screw", "body"):
            got = r.jacobians(Q, frame, form=form, method="fast")
            assert got.shape == (67, 6, r.n)
            assert_close(got, pin_reference(r, Q, frame, form), TOL, f"{name} {frame} {form}")
        for k in others:
            got = r.jacobians(Q, frame, expressed_in=k, method="fast")
            assert_close(got, pin_reference(r, Q, frame, expressed_in=k), TOL, f"{name} {frame} in {k}")


@pytest.mark.parametrize("name", ["ur5", "panda", "cylindrical-rpp", "planar-2r"])
def test_rows_and_out_buffer(robot, rng, name):
    r = robot(name)
    Q = r.random_configurations(129, rng)
    cases = [("conventional", "vz,wx", [2, 3]), ("screw", "vz,wx", [5, 0]), ("body", "wz,vx,vy", [2, 3, 4])]
    for form, rows, idx in cases:
        out = np.full((129, len(idx), r.n), np.nan)
        got = r.jacobians(Q, form=form, rows=rows, out=out, method="fast")
        assert got is out
        assert_close(out, pin_reference(r, Q, r.default_frame, form)[:, idx], TOL, f"{form} {rows}")
    # The same buffer reused for another configuration set is fully overwritten.
    Q2 = r.random_configurations(129, rng)
    r.jacobians(Q2, form="body", rows="wz,vx,vy", out=out, method="fast")
    assert_close(out, pin_reference(r, Q2, r.default_frame, "body")[:, [2, 3, 4]], TOL)
    # A strided (non-contiguous) buffer is filled too.
    big = np.zeros((129, 6, 2 * r.n))
    view = big[:, :, ::2]
    assert r.jacobians(Q, out=view, method="fast") is view
    assert_close(view, pin_reference(r, Q, r.default_frame), TOL)


@pytest.mark.parametrize("N", [1, 2, 63, 64, 65, 127, 2049])
def test_batch_sizes(robot, N):
    r = robot("panda")
    Q = r.random_configurations(N, np.random.default_rng(N))
    assert_close(r.jacobians(Q, method="fast"), pin_reference(r, Q, r.default_frame), TOL, f"N={N}")
    one = r.jacobians(Q[0], method="fast")  # a single configuration is a batch of one
    assert one.shape == (1, 6, 7)
    assert_close(one[0], pin_reference(r, Q[0], r.default_frame)[0], TOL)


def test_empty_batch_and_bad_out(robot):
    r = robot("ur5")
    assert r.jacobians(np.zeros((0, 6)), method="fast").shape == (0, 6, 6)
    Q = np.zeros((3, 6))
    for bad in (np.zeros((3, 6, 5)), np.zeros((3, 6, 6), dtype=np.float32), [[0.0]]):
        with pytest.raises(jacserve.InputError, match="out must be"):
            r.jacobians(Q, out=bad, method="fast")
    with pytest.raises(jacserve.InputError, match="valid methods"):
        r.jacobians(Q, method="gpu")
    with pytest.raises(jacserve.InputError, match="expressed in"):
        r.jacobians(Q, form="screw", expressed_in="wrist_1_link", method="fast")
    with pytest.raises(jacserve.FrameError):
        r.jacobians(Q, frame="nowhere", method="fast")
    with pytest.raises(jacserve.ConfigurationError):
        r.jacobians(np.full((3, 6), np.nan), method="fast")


def test_large_angles_use_the_exact_sin_cos(robot, rng):
    r = robot("ur5")
    Q = r.random_configurations(70, rng)
    Q[:10] += 2.0e6  # beyond the polynomial's range: the chunk takes libm's sin/cos
    Q[10:20] *= 1.0e3
    Q[20:30] = np.pi / 2 * np.round(Q[20:30] / (np.pi / 2))  # quadrant boundaries
    ref = pin_reference(r, Q, "tool0")
    assert_close(r.jacobians(Q, method="fast"), ref, 1e-9, "large angles")  # Pinocchio's own range reduction
    assert_close(r.jacobians(Q[10:], method="fast"), ref[10:], TOL, "moderate angles")


# ---------------------------------------------------------------------------------- joint kinds
def _urdf(extra_joint: str = "", j2_type: str = "revolute", j2_axis: str = "0 1 0") -> str:
    """A 4-moving-joint chain with fixed joints between and after, an off-axis joint and a tool."""
    return (
        "<robot name='kinds'><link name='base'/><link name='a'/><link name='b'/><link name='c'/>"
        "<link name='d'/><link name='e'/><link name='tool'/><link name='side'/>"
        "<joint name='j1' type='revolute'><parent link='base'/><child link='a'/><axis xyz='0 0 1'/>"
        "<origin xyz='0.1 0 0.2' rpy='0.3 0 0'/><limit lower='-2' upper='2' effort='1' velocity='1'/></joint>"
        "<joint name='fixed_ab' type='fixed'><parent link='a'/><child link='b'/>"
        "<origin xyz='0 0.05 0.1' rpy='0 0.4 0'/></joint>"
        f"<joint name='j2' type='{j2_type}'><parent link='b'/><child link='c'/><axis xyz='{j2_axis}'/>"
        "<origin xyz='0.4 0 0'/><limit lower='-1' upper='1' effort='1' velocity='1'/></joint>"
        "<joint name='j3' type='continuous'><parent link='c'/><child link='d'/><axis xyz='1 2 3'/>"
        "<origin xyz='0 0.3 0' rpy='0 0.2 0.1'/></joint>"
        "<joint name='j4' type='prismatic'><parent link='d'/><child link='e'/><axis xyz='0 1 1'/>"
        "<origin xyz='0.1 0 0.1' rpy='0.5 -0.2 1.0'/>"
        f"<limit lower='-0.2' upper='0.3' effort='1' velocity='1'/>{extra_joint}</joint>"
        "<joint name='tool_joint' type='fixed'><parent link='e'/><child link='tool'/>"
        "<origin xyz='0 0 0.12' rpy='0.1 0.2 0.3'/></joint>"
        "<joint name='side_joint' type='fixed'><parent link='c'/><child link='side'/>"
        "<origin xyz='0.2 0.1 0' rpy='0 0 1.2'/></joint></robot>"
    )


@pytest.mark.parametrize(
    "urdf",
    [
        _urdf(),
        _urdf(j2_type="prismatic", j2_axis="0 0 2"),
        _urdf(extra_joint="<mimic joint='j2' multiplier='-0.7' offset='0.05'/>", j2_type="prismatic"),
    ],
    ids=["revolute-continuous-prismatic", "two-prismatic", "prismatic-mimic"],
)
@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_joint_kinds_fixed_joints_and_mid_chain_frames(urdf, rng, backend, monkeypatch):
    if backend == "numpy":  # the NumPy twin of the kernel (numba unavailable)
        monkeypatch.setitem(fast._state, "kernels", None)
        monkeypatch.setitem(fast._state, "reason", "numba is not available (test)")
    r = jacserve.load_urdf(urdf, frame="tool")
    Q = r.random_configurations(70, rng)
    for frame in ("tool", "tool_joint", "side", "c", "j2", "a", "base"):
        for form in ("conventional", "screw", "body"):
            got = r.jacobians(Q, frame, form=form, method="fast")
            assert_close(got, pin_reference(r, Q, frame, form), TOL, f"{frame} {form}")
        for k in ("side", "tool", "a"):
            got = r.jacobians(Q, frame, expressed_in=k, method="fast")
            assert_close(got, pin_reference(r, Q, frame, expressed_in=k), TOL, f"{frame} in {k}")
        R, p = r.poses(Q, frame, method="fast")
        for i in (0, 33, 69):
            oMf = _pin_pose(r, Q[i], frame)
            assert_close(R[i], oMf.rotation, TOL, f"R {frame}")
            assert_close(p[i], oMf.translation, TOL, f"p {frame}")
    if backend == "numba":
        _assert_streamed_equal(r, Q, monkeypatch, ("tool", "c", "a"), {"expressed_in": "side"})


def _assert_streamed_equal(r, Q, monkeypatch, frames, *extra):
    """Every form and a row subset, streamed (threshold 0: a fresh, line-aligned result, written a
    group of configurations at a time) and into an ``out=`` off a line, equal the cached stores' bit
    for bit."""
    cases = [{"form": "conventional"}, {"form": "screw"}, {"form": "body"}, {"rows": "wz,vx,vy"}, *extra]
    want = {(f, i): r.jacobians(Q, f, method="fast", **c) for f in frames for i, c in enumerate(cases)}
    with monkeypatch.context() as m:
        m.setattr(fast, "STREAM_MIN_BYTES", 0)
        for (f, i), expected in want.items():
            got = r.jacobians(Q, f, method="fast", **cases[i])
            assert fast.streams(got) and np.array_equal(got, expected), (f, cases[i])
            raw = np.empty(expected.size + 3)
            off = raw[3:].reshape(expected.shape)  # 24 bytes past the block's start: lead != 0
            assert np.array_equal(r.jacobians(Q, f, method="fast", out=off, **cases[i]), expected), (f, i)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_revolute_mimic_adds_its_column_to_the_primary(rng, backend, monkeypatch):
    if backend == "numpy":  # the NumPy twin of the kernel (numba unavailable)
        monkeypatch.setitem(fast._state, "kernels", None)
        monkeypatch.setitem(fast._state, "reason", "numba is not available (test)")
    # j2 revolute, mimicked by a revolute j5 further down the chain.
    urdf = (
        _urdf()
        .replace(
            "<joint name='tool_joint' type='fixed'><parent link='e'/>",
            "<joint name='j5' type='revolute'><parent link='e'/><child link='f'/><axis xyz='0 0 1'/>"
            "<origin xyz='0 0.1 0'/><limit lower='-3' upper='3' effort='1' velocity='1'/>"
            "<mimic joint='j2' multiplier='1.5' offset='-0.3'/></joint>"
            "<joint name='tool_joint' type='fixed'><parent link='f'/>",
        )
        .replace("<link name='tool'/>", "<link name='tool'/><link name='f'/>")
    )
    r = jacserve.load_urdf(urdf, frame="tool")
    assert r.n == 4 and r.joints[1].mimics == ("j5",)
    Q = r.random_configurations(70, rng)
    for form in ("conventional", "screw", "body"):
        assert_close(r.jacobians(Q, form=form, method="fast"), pin_reference(r, Q, "tool", form), TOL, form)
        assert_close(
            r.jacobians(Q, form=form, method="fast"), r.jacobians(Q, form=form, method="native"), 1e-12, form
        )
    if backend == "numba":
        _assert_streamed_equal(r, Q, monkeypatch, ("tool", "c"))


# ---------------------------------------------------------------------------------- poses
def _pin_pose(r, q, frame):
    data = r.model.createData()
    pin.framesForwardKinematics(r.model, data, r.to_pinocchio(q))
    return data.oMf[r.frame_id(frame)]


@pytest.mark.parametrize("name", ["ur5", "panda", "cylindrical-rpp", "kinova", "baxter"])
def test_poses_equal_pinocchio(robot, rng, name):
    r = robot(name)
    frame = "left_gripper" if name == "baxter" else r.default_frame
    Q = r.random_configurations(100, rng)
    for method in ("fast", "native", "pinocchio", "auto"):
        R, p = r.poses(Q, frame, method=method)
        assert R.shape == (100, 3, 3) and p.shape == (100, 3)
        for i in range(0, 100, 9):
            oMf = _pin_pose(r, Q[i], frame)
            assert_close(R[i], oMf.rotation, TOL, f"{method} R")
            assert_close(p[i], oMf.translation, TOL, f"{method} p")


def test_limited_threads_gives_the_same_numbers(robot, rng):
    r = robot("ur5")
    Q = r.random_configurations(5000, rng)  # above the size that uses every thread
    every = r.jacobians(Q, method="fast")
    with fast.limited_threads(1) as used:
        assert used == 1 and fast.threads() == 1
        one = r.jacobians(Q, method="fast")
    assert fast.threads() >= 1
    assert_close(one, every, 0.0, "bitwise the same on one thread")


def test_fast_poses_into_caller_buffers(robot, rng):
    r = robot("panda")
    Q = r.random_configurations(65, rng)
    R, p = np.empty((65, 3, 3)), np.empty((65, 3))
    got = fast.poses(r, Q, "panda_link8", out=(R, p))
    assert got[0] is R and got[1] is p
    assert_close(p[64], _pin_pose(r, Q[64], "panda_link8").translation, TOL)


# ---------------------------------------------------------------------------------- fallback
@pytest.fixture
def no_numba(monkeypatch):
    """The fast path with numba unavailable (as where it is not installed)."""
    monkeypatch.setitem(fast._state, "kernels", None)
    monkeypatch.setitem(fast._state, "reason", "numba is not available (test)")


@pytest.mark.parametrize("name", ["ur5", "panda", "planar-2r", "cylindrical-rpp", "baxter"])
def test_numpy_twin_equals_pinocchio_in_every_form_and_rows(robot, rng, no_numba, name):
    r = robot(name)
    Q = r.random_configurations(5000, rng)  # more than one block of the NumPy twin
    for frame, ks in _frames(r):
        for form in ("conventional", "screw", "body"):
            ref = pin_reference(r, Q[::97], frame, form)
            assert_close(r.jacobians(Q, frame, form=form, method="fast")[::97], ref, TOL, f"{frame} {form}")
            got = r.jacobians(Q[:50], frame, form=form, rows="wz,vx", method="fast")
            labels = (
                ("vx", "vy", "vz", "wx", "wy", "wz")
                if form == "conventional"
                else ("wx", "wy", "wz", "vx", "vy", "vz")
            )
            sel = [labels.index("wz"), labels.index("vx")]
            assert_close(got, pin_reference(r, Q[:50], frame, form)[:, sel], TOL, f"{frame} {form} rows")
        for k in ks:
            got = r.jacobians(Q[:50], frame, expressed_in=k, method="fast")
            assert_close(got, pin_reference(r, Q[:50], frame, expressed_in=k), TOL, f"{frame} in {k}")


def test_fallback_without_numba_is_the_native_path(robot, rng, no_numba):
    r = robot("panda")
    Q = r.random_configurations(40, rng)
    assert fast.backend() == "numpy" and fast.threads() == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the fallback is silent
        got = r.jacobians(Q, form="body", rows="wz,vx", method="fast")
        _, p = r.poses(Q, method="fast")
    assert_close(got, pin_reference(r, Q, r.default_frame, "body")[:, [2, 3]], TOL)
    assert_close(p[7], _pin_pose(r, Q[7], r.default_frame).translation, TOL)
    assert fast.status()["reason"] == "numba is not available (test)"


def test_a_failing_kernel_falls_back_once_and_says_why(robot, rng, monkeypatch):
    class Broken:
        @staticmethod
        def launch(kernel, args, N):
            raise RuntimeError("LLVM could not lower it")

        jacobian_kernel = pose_kernel = None

    monkeypatch.setitem(fast._state, "kernels", Broken)
    monkeypatch.setitem(fast._state, "reason", None)
    monkeypatch.setitem(fast._state, "first_call_s", {})
    r = robot("ur5")
    Q = r.random_configurations(20, rng)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = r.jacobians(Q, form="screw", method="fast")
    assert_close(got, pin_reference(r, Q, "tool0", "screw"), TOL)
    assert fast.backend() == "numpy" and "LLVM could not lower it" in fast.status()["reason"]


def test_disabled_by_environment_in_a_subprocess():
    code = (
        "import numpy as np, sys, jacserve\nfrom jacserve import fast\n"
        "r = jacserve.load('ur5'); Q = r.random_configurations(50, np.random.default_rng(1))\n"
        "J = r.jacobians(Q, method='fast'); K = r.jacobians(Q, method='pinocchio')\n"
        "print(fast.backend(), 'numba' in sys.modules, float(np.max(np.abs(J - K))))"
    )
    env = {**__import__("os").environ, "JACSERVE_DISABLE_NUMBA": "1"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    backend, imported, err = out.stdout.split()
    assert backend == "numpy" and imported == "False" and float(err) < 1e-12


# ---------------------------------------------------------------------------------- the dispatch
def test_every_method_agrees_and_auto_picks_by_size(robot, rng):
    r = robot("kinova")
    Q = r.random_configurations(FAST_MIN_BATCH + 3, rng)
    ref = pin_reference(r, Q, r.default_frame, "screw")
    for method in ("auto", "fast", "native", "pinocchio"):
        assert_close(r.jacobians(Q, form="screw", method=method), ref, TOL, method)
        assert_close(r.jacobians(Q[:3], form="screw", method=method), ref[:3], TOL, method)


def test_a_short_lived_process_keeps_small_batches_off_unloaded_kernels(monkeypatch):
    from jacserve.kinematics import jacobian as kin

    cold = kin.FAST_COLD_BATCH
    assert FAST_MIN_BATCH < cold
    for is_loaded in (False, True):
        monkeypatch.setattr(fast, "loaded", lambda is_loaded=is_loaded: is_loaded)
        # A library call (a long-running process): the kernel from FAST_MIN_BATCH on, loaded or not.
        assert [kin.batch_method("auto", n) for n in (FAST_MIN_BATCH - 1, FAST_MIN_BATCH, cold)] == [
            "pinocchio",
            "fast",
            "fast",
        ]
        with kin.short_lived():
            small = "fast" if is_loaded else "pinocchio"
            assert kin.batch_method("auto", FAST_MIN_BATCH - 1) == "pinocchio"
            assert kin.batch_method("auto", FAST_MIN_BATCH) == small
            assert kin.batch_method("auto", cold - 1) == small
            assert kin.batch_method("auto", cold) == "fast"
            for method in ("fast", "pinocchio", "native"):  # a named path is always that path
                assert kin.batch_method(method, 3) == method
        assert kin.batch_method("auto", FAST_MIN_BATCH) == "fast"  # the block's end restores the rule


def test_short_lived_batches_equal_the_kernel_s(robot, rng, monkeypatch):
    from jacserve.kinematics import jacobian as kin

    r = robot("ur5")
    Q = r.random_configurations(FAST_MIN_BATCH + 5, rng)
    monkeypatch.setattr(fast, "loaded", lambda: False)
    with kin.short_lived():
        small = r.jacobians(Q)
    assert_close(small, pin_reference(r, Q, r.default_frame), TOL)
    assert_close(small, r.jacobians(Q, method="fast"), TOL)


def test_pinocchio_loop_expresses_in_frames_off_the_chain(robot, rng):
    # computeFrameJacobian updates only the joints supporting {n}: {k} beyond {n} needs its own pass.
    r = robot("panda")
    Q = r.random_configurations(4, rng)
    got = r.jacobians(Q, "panda_link3", expressed_in="panda_link7", method="pinocchio")
    assert_close(got, pin_reference(r, Q, "panda_link3", expressed_in="panda_link7"), TOL)


# ---------------------------------------------------------------------------------- single calls
@pytest.mark.parametrize("name", ["ur5", "planar-2r", "cylindrical-rpp"])
def test_jacobian_matrix_is_the_labelled_matrix(robot, rng, name):
    r = robot(name)
    middle = r.joints[len(r.joints) // 2].child
    for q in r.random_configurations(3, rng):
        for kwargs in (
            {},
            {"form": "screw"},
            {"form": "body", "rows": "wz,vx"},
            {"expressed_in": middle},
            {"rows": ["vx", "vy"]},
            {"frame": middle, "form": "conventional"},
        ):
            labelled = r.jacobian(q, **kwargs)
            bare = r.jacobian_matrix(q, **kwargs)
            assert isinstance(bare, np.ndarray) and bare.shape == labelled.matrix.shape
            assert_close(bare, labelled.matrix, 0.0, str(kwargs))
            assert_close(bare, r.jacobian_matrix(list(q), **kwargs), 0.0)
        form_ref = pin_reference(r, q, r.default_frame, "screw")[0]
        assert_close(r.jacobian_matrix(q, form="screw"), form_ref, TOL)


def test_jacobian_matrix_checks_its_input(robot):
    r = robot("ur5")
    with pytest.raises(jacserve.ConfigurationError, match="not finite"):
        r.jacobian_matrix(np.array([0.0, np.nan, 0, 0, 0, 0]))
    with pytest.raises(jacserve.ConfigurationError, match="needs 6"):
        r.jacobian_matrix(np.zeros(5))
    with pytest.raises(jacserve.FrameError):
        r.jacobian_matrix(np.zeros(6), frame="nowhere")
    with pytest.raises(jacserve.InputError):
        r.jacobian_matrix(np.zeros(6), form="twisted")
    big = np.full(6, 1e200)  # finite, though its squares overflow (then checked in full): accepted
    with np.errstate(over="ignore"):
        assert np.all(np.isfinite(r.jacobian_matrix(big)))


def test_labelled_jacobian_keeps_its_own_q(robot):
    r = robot("ur5")
    q = np.full(6, 0.3)
    res = r.jacobian(q)
    q[:] = 0.0
    assert_close(res.q, np.full(6, 0.3), 0.0)


# ---------------------------------------------------------------------------------- the bench
def test_bench_smoke_tiny(tmp_path):
    parser = argparse.ArgumentParser()
    bench.add_arguments(parser)
    args = parser.parse_args(
        ["planar-2r", "--batch", "7", "70", "--repeats", "1", "--peers", "--plot", str(tmp_path / "t.png")]
    )
    data, text = bench.run(args)
    json.dumps(data)  # JSON-ready as it is
    assert {"versions", "machine", "threads", "fast_path", "models"} <= set(data)
    assert {"python", "numpy", "pinocchio", "numba"} <= set(data["versions"])
    assert data["versions"]["single_call"] == single.EXTENSION
    assert data["threads"]["cpu_count"] >= 1
    entry = data["models"]["planar-2r"]
    compiled = single.EXTENSION == "compiled"  # then the methods' Python path is timed beside them
    assert set(entry["single"]) == {
        "pinocchio",
        "pinocchio-joint-jacobians",
        "robot.jacobian",
        "robot.jacobian_matrix",
    } | ({"robot.jacobian (Python path)", "robot.jacobian_matrix (Python path)"} if compiled else set())
    for N in ("7", "70"):
        rec = entry["batched"][N]
        assert set(rec) == {
            "pinocchio",
            "pinocchio-lean",
            "pinocchio-joint-jacobians",
            "native",
            "fast",
            "fast-np-empty",
            "fast-fresh",
            "fast-1-thread",
        }
        for r in rec.values():
            assert r["jacobians_per_s"] > 0 and r["ratio_to_pinocchio"] > 0
            assert r["best_jacobians_per_s"] >= r["jacobians_per_s"] and r["spread"] >= 0
            assert r["repeats"] == 1  # the rounds asked for
            assert r["max_abs_error"] < 1e-12
    for peer, rec in entry["peers"].items():
        assert rec["status"] in ("ok", "skipped"), (peer, rec.get("note"))  # an installed peer must work
        if rec["status"] == "skipped":
            assert "not installed" in rec["note"]
        else:
            assert all(r["max_abs_error"] < 1e-12 for r in rec["batches"].values()), peer
    assert (tmp_path / "t.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "planar-2r" in text and "Jacobians/s" in text
    assert isinstance(data["warnings"], list)


def test_interleaved_rounds_alternate_the_paths_and_busy_spreads_are_flagged(monkeypatch):
    from jacserve.verify import bench as harness

    order = []
    times = harness.interleaved({"a": lambda: order.append("a"), "b": lambda: order.append("b")}, 4)
    assert order == ["a", "b"] + ["a", "b"] * 4  # one warm-up each, then A B A B ...
    assert [len(t) for t in times.values()] == [4, 4]
    order.clear()
    clock = [0.0]  # a fake clock that each call of a path advances by one unit

    def path(name):
        return lambda: (order.append(name), clock.__setitem__(0, clock[0] + 1.0))

    monkeypatch.setattr(harness.time, "perf_counter", lambda: clock[0])
    times = harness.interleaved({"a": path("a"), "b": path("b")}, 3, primed=True)
    monkeypatch.undo()
    assert order == ["a", "b"] + ["a", "a", "b", "b"] * 3  # each timed run right after its untimed twin
    assert times == {"a": [1.0] * 3, "b": [1.0] * 3}  # the twin is not in the timing
    st = harness.summary([2.0, 1.0, 4.0], count=10)
    assert st["best_per_s"] == 10.0 and st["median_per_s"] == 5.0 and st["spread"] == 1.0
    rec = {"pinocchio": {"spread": 0.5, "best_jacobians_per_s": 2.0, "jacobians_per_s": 1.0}}
    data = {"models": {"m": {"batched": {"10": rec}, "single": {"pinocchio": {"spread": 0.01}}}}}
    (line,) = harness.busy_warnings(data)
    assert "m N=10" in line and "busy" in line


def test_generated_chains_have_the_asked_joints():
    from jacserve.verify.bench import chain_urdf

    for n in (1, 6, 25):
        r = jacserve.load_urdf(chain_urdf(n))
        assert r.n == n
        Q = r.random_configurations(20, np.random.default_rng(n))
        assert_close(r.jacobians(Q, method="fast"), pin_reference(r, Q, r.default_frame), TOL)


def test_fresh_results_never_share_memory_with_a_live_one(robot, rng):
    r = robot("ur5")
    Q = r.random_configurations(30_000, rng)  # 8.6 MB results: from the pool of released ones
    J1 = r.jacobians(Q)
    J2 = r.jacobians(Q[::-1])
    assert not np.shares_memory(J1, J2)
    view = J2[5]
    del J2  # released, but a view of it lives on: it must not be handed out again
    J3 = r.jacobians(Q)
    assert not np.shares_memory(J3, view) and not np.shares_memory(J3, J1)
    assert np.array_equal(J3, J1) and np.array_equal(view, J1[-6])
    del view, J3  # now it may be reused: the numbers are still every configuration's own
    J4 = r.jacobians(Q[:, ::-1].copy() if r.n > 1 else Q)
    assert_close(J4[::500], pin_reference(r, Q[::500, ::-1], r.default_frame), TOL)


_STREAM_CASES = [
    {"form": "conventional"},
    {"form": "screw"},
    {"form": "body"},
    {"form": "conventional", "rows": "vz,wx"},
    {"form": "body", "rows": "wz,vx,vy"},
]


@pytest.mark.parametrize("name", ["ur5", "panda", "cylindrical-rpp", "planar-2r", "baxter"])
def test_streamed_stores_give_the_same_numbers(robot, rng, name, monkeypatch):
    """Every output written by non-temporal stores (threshold 0) equals the cached stores' bit for bit."""
    r = robot(name)
    Q = r.random_configurations(3 * 64 + 37, rng)  # a partial last chunk: lines split across configurations
    frame, others = _frames(r)[0]
    cases = _STREAM_CASES + [{"expressed_in": others[0]}]
    expected = [r.jacobians(Q, frame, method="fast", **case) for case in cases]  # small: not streamed
    assert not any(fast.streams(J) for J in expected)
    monkeypatch.setattr(fast, "STREAM_MIN_BYTES", 0)
    for case, want in zip(cases, expected):
        got = r.jacobians(Q, frame, method="fast", **case)
        assert fast.streams(got), case  # a fresh result starts a cache line: it was streamed
        assert np.array_equal(got, want), case
        raw = np.empty(got.size + 8)
        for shift in range(8):  # an out= starting anywhere in a line: partial lines stored as usual
            shifted = raw[shift : shift + got.size].reshape(got.shape)
            shifted[...] = np.nan
            assert fast.streams(shifted)
            assert np.array_equal(r.jacobians(Q, frame, method="fast", out=shifted, **case), want), case
        odd = np.empty(8 * got.size + 4, np.uint8)[4:].view(np.float64).reshape(got.shape)
        assert not fast.streams(odd)  # values not 8-byte aligned: cached stores
        assert np.array_equal(r.jacobians(Q, frame, method="fast", out=odd, **case), want), case
    # Independently of the cached path: Pinocchio, configuration by configuration.
    got = r.jacobians(Q, frame, method="fast")
    assert_close(got[::17], pin_reference(r, Q[::17], frame), TOL, name)


def test_streamed_lines_split_between_threads(robot, rng, monkeypatch):
    """On both threads, into an ``out=`` off a line: the lines split between two tasks come out right."""
    r = robot("panda")  # 42 values a configuration: chunk edges fall inside lines
    Q = r.random_configurations(3 * 2048 + 5, rng)  # above the kernels' PARALLEL_MIN
    want = r.jacobians(Q, method="fast")
    assert not fast.streams(want)
    monkeypatch.setattr(fast, "STREAM_MIN_BYTES", 0)
    raw = np.empty(want.size + 8)
    for shift in (1, 3, 7):
        out = raw[shift : shift + want.size].reshape(want.shape)
        out[...] = np.nan
        assert fast.streams(out)
        with fast.limited_threads(2):
            assert np.array_equal(r.jacobians(Q, method="fast", out=out), want), shift


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_an_output_buffer_starts_a_line_and_gets_the_fresh_results_numbers(robot, rng, name, monkeypatch):
    """``fast.output_buffer``: line-aligned, so a streamed ``out=`` takes the grouped path; same numbers."""
    r = robot(name)
    Q = r.random_configurations(4 * 64 + 9, rng)
    want = r.jacobians(Q, method="fast")  # small: cached stores
    monkeypatch.setattr(fast, "STREAM_MIN_BYTES", 0)
    for shape in ((len(Q), 6, r.n), [len(Q), 6, r.n]):
        buf = fast.output_buffer(shape)
        assert buf.shape == want.shape and buf.dtype == np.float64 and buf.ctypes.data % 64 == 0
        assert buf.flags.c_contiguous and buf.flags.writeable and fast.streams(buf)
        buf[...] = np.nan
        assert r.jacobians(Q, method="fast", out=buf) is buf
        assert np.array_equal(buf, want)
    assert_close(buf[::31], pin_reference(r, Q[::31], r.default_frame), TOL, name)


@pytest.mark.parametrize("shape", [(-1, 6, 6), (3.5, 6, 6), "abc", None, (2, "6")])
def test_an_output_buffer_of_a_bad_shape_is_one_line(shape):
    with pytest.raises(jacserve.InputError) as err:
        fast.output_buffer(shape)
    text = str(err.value)
    assert "non-negative integers" in text and "\n" not in text, text


def test_large_results_are_streamed_and_right(robot, rng):
    """At the real threshold (three times it, both threads), large fresh results are streamed."""
    r = robot("panda")
    N = 3 * fast.STREAM_MIN_BYTES // (8 * 6 * r.n) + 11  # 2 of the 6 rows are still as large
    Q = r.random_configurations(N, rng)
    J = r.jacobians(Q, method="fast")
    assert J.nbytes >= fast.STREAM_MIN_BYTES and fast.streams(J)
    assert_close(J[::997], pin_reference(r, Q[::997], r.default_frame), TOL)
    assert np.array_equal(J[-40:], r.jacobians(Q[-40:], method="fast"))  # small: cached stores
    sub = r.jacobians(Q, rows="wx,vy", method="fast")
    assert fast.streams(sub) and np.array_equal(sub[:, 0], J[:, 3]) and np.array_equal(sub[:, 1], J[:, 1])


def test_scaling_studies_run_small():
    from jacserve.verify.bench import chain_urdf, scaling_batch, scaling_joints

    chains = [(n, jacserve.load_urdf(chain_urdf(n))) for n in (2, 5)]
    joints = scaling_joints(chains, 300, 1)
    assert set(joints) == {"2", "5"}
    for rec in joints.values():
        assert set(rec) == {"pinocchio", "fast", "fast-fresh"}
        assert all(r["best_jacobians_per_s"] > 0 and r["ns_per_jacobian_per_joint"] > 0 for r in rec.values())
    batch = scaling_batch(jacserve.load("planar-2r"), (100, 250, 500), 1, chunk=200)
    assert set(batch["batches"]["100"]) == {"pinocchio", "fast-out", "fast-fresh"}
    assert set(batch["batches"]["250"]) == {"fast-out"}  # streamed: 200 + 50, through one buffer
    assert batch["batches"]["500"]["fast-out"]["jacobians_per_s"] > 0


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_the_kernel_finds_a_non_finite_value_anywhere(robot, rng, bad):
    """The kernel's own finiteness check: one bad value in any row, chunk, task or path raises."""
    r = robot("ur5")
    N = 3 * 2048 + 37  # both threads, several tasks, a partial last chunk
    Q = r.random_configurations(N, rng)
    cases = [{}, {"rows": "vz,wx"}, {"form": "body"}, {"expressed_in": "wrist_1_link"}]
    out = np.empty((N, 6, r.n))
    for row in (0, 63, 64, N // 2, N - 1):
        for col in (0, r.n - 1):
            Q_bad = Q.copy()
            Q_bad[row, col] = bad
            where = f"row {row}, joint {r.joint_names[col]}"
            for case in cases:
                with pytest.raises(jacserve.ConfigurationError, match=where):
                    r.jacobians(Q_bad, method="fast", **case)
            with pytest.raises(jacserve.ConfigurationError, match="non-finite"):
                r.jacobians(Q_bad, method="fast", out=out)
            for method in ("pinocchio", "native", "auto"):
                with pytest.raises(jacserve.ConfigurationError, match="non-finite"):
                    r.jacobians(Q_bad[max(0, row - 3) : row + 1], method=method)
    # Streamed outputs check the same way.
    Q_big = r.random_configurations(fast.STREAM_MIN_BYTES // (8 * 36) + 1, rng)
    Q_big[-1, 2] = bad
    with pytest.raises(jacserve.ConfigurationError, match="non-finite"):
        r.jacobians(Q_big)


def test_huge_finite_values_are_not_taken_for_non_finite(robot):
    """The check multiplies by zero rather than summing: 1e308 values do not overflow into an error."""
    r = robot("ur5")
    Q = np.full((200, 6), 1.0e308)
    Q[::2] *= -1.0
    J = r.jacobians(Q, method="fast")
    assert np.all(np.isfinite(J))
    assert_close(J[::41], pin_reference(r, Q[::41], r.default_frame), TOL)


def test_without_numba_non_finite_values_are_found_first(robot, rng, no_numba):
    r = robot("panda")
    Q = r.random_configurations(100, rng)
    Q[57, 4] = np.nan
    out = np.zeros((100, 6, r.n))
    with pytest.raises(jacserve.ConfigurationError, match="row 57, joint panda_joint5"):
        r.jacobians(Q, method="fast", out=out)
    assert not out.any()  # checked before anything was written
