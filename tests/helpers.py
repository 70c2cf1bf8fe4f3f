"""Shared assertions and independent reference math for the test suite."""

from __future__ import annotations

import numpy as np

ERD_ARMS = (
    "ur3",
    "ur3_limited",
    "ur3_gripper",
    "ur5",
    "ur5_limited",
    "ur5_gripper",
    "ur10",
    "ur10_limited",
    "panda",
    "kinova",
    "z1",
    "xarm7",
    "so100",
    "so101",
    "finger_edu",
    "talos_left_arm",
    "double_pendulum",
    "double_pendulum_continuous",
    "double_pendulum_simple",
    "asr_twodof",
)
BUNDLED = ("planar-2r", "planar-3r", "cylindrical-rpp", "spherical-wrist-6r")


def assert_close(actual, expected, tol: float = 1e-9, what: str = "") -> None:
    """Assert ``|actual - expected| <= tol * max(1, |expected|)`` entrywise, printing both on failure."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, f"{what}: shape {actual.shape} != {expected.shape}"
    scale = max(1.0, float(np.max(np.abs(expected))) if expected.size else 1.0)
    err = float(np.max(np.abs(actual - expected))) if actual.size else 0.0
    assert err <= tol * scale, (
        f"{what}: max abs error {err:.3e} > {tol:.1e} (scale {scale:.3g})\n"
        f"actual:\n{np.array2string(actual, precision=12)}\n"
        f"expected:\n{np.array2string(expected, precision=12)}"
    )


def skew(p) -> np.ndarray:
    """Independent of jacserve.spatial: [p]x."""
    x, y, z = p
    return np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]], dtype=float)


def exp_so3(w, theta) -> np.ndarray:
    K = skew(w)
    return np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K


def exp_se3(S, theta) -> np.ndarray:
    """Modern Robotics MatrixExp6 of a unit screw S = [w; v] (angular first) times theta."""
    w, v = np.asarray(S[:3], float), np.asarray(S[3:], float)
    T = np.eye(4)
    if np.linalg.norm(w) < 1e-12:
        T[:3, 3] = v * theta
        return T
    K = skew(w)
    T[:3, :3] = exp_so3(w, theta)
    G = np.eye(3) * theta + (1 - np.cos(theta)) * K + (theta - np.sin(theta)) * K @ K
    T[:3, 3] = G @ v
    return T


def adjoint(T) -> np.ndarray:
    """Modern Robotics Adjoint (angular-first)."""
    R, p = T[:3, :3], T[:3, 3]
    Z = np.zeros((3, 3))
    return np.block([[R, Z], [skew(p) @ R, R]])


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    """Run ``jacserve ARGV`` in-process: its exit code, stdout and stderr (arguments str()-ed)."""
    from jacserve.cli import main

    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def words(text: str) -> str:
    """The text with its line wrapping undone (the CLI wraps prose at 100 columns)."""
    return " ".join(text.split())


def run_threads(work, count: int) -> None:
    """``work(k)`` on ``count`` threads at once (k = 0 … count-1), switching between them as often as
    the interpreter can (switch interval 1 µs), until all have returned."""
    import sys
    import threading

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        threads = [threading.Thread(target=work, args=(k,)) for k in range(count)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(old)


def mujoco_compare(path, samples: int = 6, within_limits: bool = False, tol: float = 1e-9) -> float:
    """Worst difference between jacserve and MuJoCo itself (the ``mujoco`` package) on an MJCF model.

    At ``samples`` seeded random qpos — MuJoCo's ``qpos0`` ± 1 (rad or m), or with ``within_limits``
    uniform in each limited joint's range — every body's and site's conventional Jacobian ``[v; ω]``
    in {0} at its origin (``mj_jacBody``/``mj_jacSite`` after ``mj_kinematics`` and ``mj_comPos``)
    and its pose (``xpos``/``xmat``) are compared, columns matched by joint name. Asserts each
    difference is under ``tol``; returns the worst (m, rad, unitless).
    """
    import mujoco

    import jacserve

    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    robot = jacserve.load(path)
    names = robot.joint_names
    assert sorted(names) == sorted(m.joint(k).name for k in range(m.njnt))
    qadr = [int(m.joint(n).qposadr[0]) for n in names]
    dofs = [int(m.joint(n).dofadr[0]) for n in names]
    rng = np.random.default_rng(20261222)
    # an unnamed body or site is named by its kind and MuJoCo id
    frames = [("body", k, m.body(k).name or f"body{k}") for k in range(1, m.nbody)]
    frames += [("site", k, m.site(k).name or f"site{k}") for k in range(m.nsite)]
    worst, checked = 0.0, set()
    for _ in range(samples):
        d.qpos[:] = m.qpos0 + rng.uniform(-1.0, 1.0, m.nq)
        if within_limits:
            for j in range(m.njnt):
                if m.jnt_limited[j]:
                    lo, hi = m.jnt_range[j]
                    d.qpos[m.jnt_qposadr[j]] = rng.uniform(lo, hi)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        q = d.qpos[qadr]
        for kind, k, name in frames:
            jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
            if kind == "body":
                mujoco.mj_jacBody(m, d, jacp, jacr, k)
                p, R = d.xpos[k], d.xmat[k].reshape(3, 3)
            else:
                mujoco.mj_jacSite(m, d, jacp, jacr, k)
                p, R = d.site_xpos[k], d.site_xmat[k].reshape(3, 3)
            expected = np.vstack([jacp, jacr])[:, dofs]
            J = robot.jacobian(q, frame=name)
            assert J.expressed_in == robot.base_frame == "world"
            pose = robot.pose(q, name)
            error = max(
                float(np.max(np.abs(J.matrix - expected))),
                float(np.max(np.abs(pose.p - p))),
                float(np.max(np.abs(pose.R - R))),
            )
            assert error < tol, (str(path), kind, name, error)
            worst = max(worst, error)
            checked.add(name)
    assert checked == {n for *_, n in frames}
    return worst
