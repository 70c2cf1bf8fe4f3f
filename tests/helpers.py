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
