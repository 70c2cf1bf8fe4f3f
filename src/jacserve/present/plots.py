"""Plots (PNG, matplotlib's Agg backend): manipulability maps, arm drawings with ellipses, sweeps.

Every figure has a title, axis labels with units and a legend. Functions return the PNG bytes
and, where a test needs them, the data drawn; they never decide anything the analyses did not.
"""

from __future__ import annotations

import io
from typing import TYPE_CHECKING

import numpy as np

from ..core.conventions import Form
from ..kinematics.jacobian import batch_jacobians, jacobian_matrix

if TYPE_CHECKING:  # pragma: no cover
    from ..core.results import ScanResult
    from ..kinematics.model import KinematicModel as Robot

__all__ = ["arm_figure", "is_planar", "joint_sweep", "manipulability_map", "png", "pyplot", "workspace_map"]


def _jacobians(robot: Robot, Q: np.ndarray, frame: str, rows) -> np.ndarray:
    """Conventional Jacobians ``(N, m, n)`` of the task rows (the batched path)."""
    return batch_jacobians(robot, Q, frame, Form.CONVENTIONAL, None, rows, None, "auto")


def pyplot():
    """Matplotlib's pyplot on the Agg backend (files only, no display)."""
    return _plt()


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def png(fig) -> bytes:
    """Render a figure to PNG bytes and close it."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    _plt().close(fig)
    return buf.getvalue()


def _unit(robot: Robot, joint: str) -> str:
    j = robot.joints[robot.joint_names.index(joint)]
    return "m" if j.type == "prismatic" else "rad"


def is_planar(robot: Robot, q: np.ndarray) -> bool:
    """Whether every joint axis is along the base z axis (a planar arm in the xy plane)."""
    st = robot.state(q)
    for j in robot.joints:
        z = st.pose(j.child).R @ np.asarray(j.axis)
        if j.type == "prismatic" or abs(abs(z[2]) - 1.0) > 1e-9:
            return False
    return True


def manipulability_map(scan: ScanResult, robot: Robot, ax=None):
    """Manipulability over the two swept joints, the singular curves and the refined points."""
    plt = _plt()
    g = scan.grid
    own = ax is None
    if own:
        _, ax = plt.subplots(figsize=(6.4, 5.0))
    va, vb = g["values"]
    im = ax.pcolormesh(va, vb, g["manipulability"].T, shading="auto", cmap="viridis")
    ax.figure.colorbar(im, ax=ax, label="manipulability w = ∏σ")
    if g.get("det") is not None:
        ax.contour(va, vb, g["det"].T, levels=[0.0], colors="red", linewidths=1.5)
    else:
        ax.contour(
            va,
            vb,
            g["sigma_min"].T,
            levels=[scan.threshold * float(np.max(g["sigma_min"]))],
            colors="red",
            linewidths=1.5,
        )
    ia, ib = (robot.joint_names.index(j) for j in g["joints"])
    if scan.points:
        pts = np.array([p.q for p in scan.points])
        ax.plot(pts[:, ia], pts[:, ib], "wx", markersize=8, label="refined singular configurations")
    ax.plot([], [], "r-", label="singular curve (det J = 0)" if g.get("det") is not None else "σ_min ≈ 0")
    ax.set_xlabel(f"{g['joints'][0]} [{_unit(robot, g['joints'][0])}]")
    ax.set_ylabel(f"{g['joints'][1]} [{_unit(robot, g['joints'][1])}]")
    ax.set_title(f"{robot.name}: manipulability, frame {scan.frame}, rows {','.join(scan.rows)}")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.8)
    return ax


def arm_figure(robot: Robot, q: np.ndarray, frame: str, ax=None, planes=("xy",)):
    """The arm at q (links from FK, projected) with the translational velocity and force ellipses.

    Returns:
        (axes list, data) with ``data["velocity_axes"]``/``["force_axes"]``: the ellipse semi-axes
        drawn (columns: unit direction times length, in the projection plane).
    """
    plt = _plt()
    chain = robot.chain(frame)
    st = robot.state(q)
    pts = np.array([st.pose(link).p for link in chain])
    J = jacobian_matrix(st, frame, Form.CONVENTIONAL)[:3]  # translational rows vx, vy, vz in {0}
    own = ax is None
    if own:
        _, axes = plt.subplots(1, len(planes), figsize=(5.2 * len(planes), 4.8), squeeze=False)
        axes = list(axes[0])
    else:
        axes = [ax]
    data = {}
    dims = {"x": 0, "y": 1, "z": 2}
    reach = float(np.max(np.linalg.norm(pts - pts[0], axis=1))) or 1.0
    for a, plane in zip(axes, planes):
        i, j = dims[plane[0]], dims[plane[1]]
        a.plot(pts[:, i], pts[:, j], "-o", color="0.25", markersize=4, label="links (FK)")
        tip = pts[-1]
        Jp = J[[i, j]]
        U, s, _ = np.linalg.svd(Jp)
        s = np.r_[s, np.zeros(2 - len(s))]
        t = np.linspace(0, 2 * np.pi, 200)
        vel = U @ np.diag(s)
        with np.errstate(divide="ignore"):
            inv = np.where(s > 1e-9 * max(1.0, s[0]), 1.0 / np.where(s > 0, s, 1.0), np.nan)
        scale = 0.25 * reach / max(float(np.nanmax(s)), 1e-12)
        ell = tip[[i, j], None] + scale * vel @ np.vstack((np.cos(t), np.sin(t)))
        a.plot(
            ell[0],
            ell[1],
            color="tab:blue",
            label=f"velocity ellipse σᵢuᵢ [m/s per rad/s], drawn ×{scale:.2g}",
        )
        fscale = 0.25 * reach / max(float(np.nanmax(inv)) if np.any(np.isfinite(inv)) else 1.0, 1e-12)
        if np.all(np.isfinite(inv)):
            fe = tip[[i, j], None] + fscale * (U @ np.diag(inv)) @ np.vstack((np.cos(t), np.sin(t)))
            a.plot(
                fe[0],
                fe[1],
                color="tab:orange",
                label=f"force ellipse uᵢ/σᵢ [N per N·m], drawn ×{fscale:.2g}",
            )
        else:
            a.plot([], [], color="tab:orange", label="force ellipse (unbounded: singular)")
        data[plane] = {"velocity_axes": vel, "force_axes": U @ np.diag(inv), "tip": tip[[i, j]]}
        a.set_aspect("equal", adjustable="datalim")
        a.set_xlabel(f"{plane[0]} [m]")
        a.set_ylabel(f"{plane[1]} [m]")
        a.set_title(f"{robot.name} at q, {plane} projection")
        a.legend(loc="best", fontsize=7, framealpha=0.8)
        a.grid(alpha=0.3)
    return axes, data


def joint_sweep(robot: Robot, q: np.ndarray, frame: str, rows=None, steps: int = 181):
    """Singular values and manipulability as each joint sweeps its range, the others at q.

    Returns:
        (figure, data) with ``data[joint] = (values, sigmas (steps, k), manipulability)``.
    """
    plt = _plt()
    lo, hi = robot.sampling_range()
    n = robot.n
    cols = min(3, n)
    rows_n = -(-n // cols)
    fig, axes = plt.subplots(rows_n, cols, figsize=(4.2 * cols, 3.0 * rows_n), squeeze=False)
    data = {}
    for k, joint in enumerate(robot.joint_names):
        ax = axes[k // cols][k % cols]
        vals = np.linspace(lo[k], hi[k], steps)
        Q = np.tile(q, (steps, 1))
        Q[:, k] = vals
        S = np.linalg.svd(_jacobians(robot, Q, frame, rows), compute_uv=False)
        w = np.prod(S, axis=1)
        data[joint] = (vals, S, w)
        for i in range(S.shape[1]):
            ax.plot(vals, S[:, i], lw=1, label=f"σ{i + 1}")
        ax.plot(vals, w, "k--", lw=1.5, label="manipulability")
        ax.axvline(q[k], color="red", lw=0.8, label="q")
        ax.set_xlabel(f"{joint} [{_unit(robot, joint)}]")
        ax.set_ylabel("σ, w")
        ax.set_title(f"sweep of {joint}", fontsize=9)
        ax.grid(alpha=0.3)
        if k == 0:
            ax.legend(fontsize=6, ncol=2)
    for k in range(n, rows_n * cols):
        axes[k // cols][k % cols].axis("off")
    fig.suptitle(f"{robot.name}: singular values along each joint (frame {frame})")
    fig.tight_layout()
    return fig, data


def workspace_map(robot: Robot, frame: str, samples: int = 4000, seed: int = 0, rows="vx,vy"):
    """Planar workspace: random reachable tip positions coloured by manipulability (rows vx, vy).

    Returns:
        (figure, data) with ``data = {"points": (N, 2), "manipulability": (N,)}``.
    """
    plt = _plt()
    Q = robot.random_configurations(samples, np.random.default_rng(seed))
    pts = np.array([robot.state(q).pose(frame).p[:2] for q in Q])
    S = np.linalg.svd(_jacobians(robot, Q, frame, rows), compute_uv=False)
    w = np.prod(S, axis=1)
    fig, ax = plt.subplots(figsize=(5.6, 5.0))
    sc = ax.scatter(pts[:, 0], pts[:, 1], c=w, s=4, cmap="viridis", label="reachable tip positions")
    fig.colorbar(sc, ax=ax, label="manipulability w (rows vx, vy)")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{robot.name}: workspace coloured by manipulability")
    ax.legend(loc="upper right", fontsize=8)
    return fig, {"points": pts, "manipulability": w}
