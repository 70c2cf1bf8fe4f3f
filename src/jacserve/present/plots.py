"""Plots (PNG, matplotlib's Agg backend): manipulability maps, arm drawings with ellipses, sweeps.

The figures are made on the Agg canvas without pyplot (:mod:`.canvas`): the same pixels, without
importing pyplot or keeping them in its list of open figures.

Every figure has a title, axis labels with units and a legend. Functions return the PNG bytes
and, where a test needs them, the data drawn; they never decide anything the analyses did not.
"""

from __future__ import annotations

import io
from typing import TYPE_CHECKING

import numpy as np

from ..core.conventions import Form
from ..kinematics.jacobian import batch_jacobians, jacobian_matrix
from . import canvas

if TYPE_CHECKING:  # pragma: no cover
    from ..core.results import ScanResult
    from ..kinematics.model import KinematicModel as Robot
    from .scene import ArmScene

__all__ = [
    "KIND_COLOURS",
    "arm_drawing",
    "arm_figure",
    "is_planar",
    "joint_sweep",
    "manipulability_map",
    "png",
    "pyplot",
    "scan_figure",
    "workspace_map",
]


def _jacobians(robot: Robot, Q: np.ndarray, frame: str, rows) -> np.ndarray:
    """Conventional Jacobians ``(N, m, n)`` of the task rows (the batched path)."""
    return batch_jacobians(robot, Q, frame, Form.CONVENTIONAL, None, rows, None, "auto")


def pyplot():
    """Matplotlib's pyplot on the Agg backend (files only, no display); the plots here do not need it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def png(fig) -> bytes:
    """Render a figure to PNG bytes and close it."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    canvas.close(fig)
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


#: Marker colour of a singular point by kind (the report's table uses the same words).
KIND_COLOURS = {"boundary": "tab:red", "interior": "tab:orange", None: "0.6"}


def manipulability_map(scan: ScanResult, robot: Robot, ax=None, q: np.ndarray | None = None):
    """Manipulability over the two swept joints, the singular curves and the refined points.

    The refined singular configurations are numbered 1, 2, … in ``scan.points`` order (the
    report's table of singular points uses the same numbers) and coloured by kind; ``q``, when
    given, is marked with a white star.
    """
    g = scan.grid
    own = ax is None
    if own:
        _, ax = canvas.subplots(figsize=(6.4, 5.0), layout="constrained")  # the legend below fits in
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
    for k, p in enumerate(scan.points, 1):
        colour = KIND_COLOURS.get(p.kind, KIND_COLOURS[None])
        ax.plot(p.q[ia], p.q[ib], "o", color=colour, markeredgecolor="white", markersize=8)
        ax.annotate(
            str(k),
            (p.q[ia], p.q[ib]),
            xytext=(5, 4),
            textcoords="offset points",
            color="white",
            fontsize=8,
            fontweight="bold",
        )
    for kind in dict.fromkeys(p.kind for p in scan.points):
        ax.plot(
            [],
            [],
            "o",
            color=KIND_COLOURS.get(kind, KIND_COLOURS[None]),
            label=f"singular configuration: {kind or 'unclassified'} (numbered as in the table)",
        )
    if q is not None:
        ax.plot(
            q[ia], q[ib], "*", color="white", markeredgecolor="black", markersize=15, label="the current q"
        )
    ax.plot([], [], "r-", label="singular curve (det J = 0)" if g.get("det") is not None else "σ_min ≈ 0")
    ax.set_xlabel(f"{g['joints'][0]} [{_unit(robot, g['joints'][0])}]")
    ax.set_ylabel(f"{g['joints'][1]} [{_unit(robot, g['joints'][1])}]")
    ax.set_title(f"{robot.name}: manipulability, frame {scan.frame}, rows {','.join(scan.rows)}")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), fontsize=7, framealpha=0.8, ncol=1)
    return ax


def scan_figure(robot: Robot, q: np.ndarray, frame: str, scan: ScanResult, star: bool = True):
    """``singularity --grid … --plot``: the manipulability map and, for a planar arm, the arm at q.

    The figure is laid out by matplotlib's constrained layout, so the colour bar's label, the
    legend under the map and the right panel's axis labels never overlap.

    Args:
        robot: the model.
        q: the configuration the other joints are held at (and the arm is drawn at).
        frame: the end-effector frame.
        scan: the grid scan to map.
        star: mark ``q`` on the map with a white star (the CLI does when ``--q`` is given).
    """
    planar = is_planar(robot, q)
    fig, axes = canvas.subplots(
        1, 2 if planar else 1, figsize=(12.8 if planar else 6.4, 5.6), squeeze=False, layout="constrained"
    )
    fig.get_layout_engine().set(w_pad=0.1, wspace=0.08)
    manipulability_map(scan, robot, axes[0][0], q=q if star else None)
    if planar:
        arm_figure(robot, q, frame, axes[0][1])
    return fig


def arm_figure(robot: Robot, q: np.ndarray, frame: str, ax=None, planes=("xy",)):
    """The arm at q (links from FK, projected) with the translational velocity and force ellipses.

    Returns:
        (axes list, data) with ``data["velocity_axes"]``/``["force_axes"]``: the ellipse semi-axes
        drawn (columns: unit direction times length, in the projection plane).
    """
    chain = robot.chain(frame)
    st = robot.state(q)
    pts = np.array([st.pose(link).p for link in chain])
    J = jacobian_matrix(st, frame, Form.CONVENTIONAL)[:3]  # translational rows vx, vy, vz in {0}
    own = ax is None
    if own:
        _, axes = canvas.subplots(1, len(planes), figsize=(5.2 * len(planes), 4.8), squeeze=False)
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
    lo, hi = robot.sampling_range()
    n = robot.n
    cols = min(3, n)
    rows_n = -(-n // cols)
    fig, axes = canvas.subplots(rows_n, cols, figsize=(4.2 * cols, 3.0 * rows_n), squeeze=False)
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
    Q = robot.random_configurations(samples, np.random.default_rng(seed))
    pts = np.array([robot.state(q).pose(frame).p[:2] for q in Q])
    S = np.linalg.svd(_jacobians(robot, Q, frame, rows), compute_uv=False)
    w = np.prod(S, axis=1)
    fig, ax = canvas.subplots(figsize=(5.6, 5.0))
    sc = ax.scatter(pts[:, 0], pts[:, 1], c=w, s=4, cmap="viridis", label="reachable tip positions")
    fig.colorbar(sc, ax=ax, label="manipulability w (rows vx, vy)")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{robot.name}: workspace coloured by manipulability")
    ax.legend(loc="upper right", fontsize=8)
    return fig, {"points": pts, "manipulability": w}


def _ellipse_points(
    centre: np.ndarray, semi_axes: np.ndarray, dims: list[int], steps: int = 200
) -> np.ndarray:
    """``(2, steps)`` outline of the ellipse ``centre + A [cos t, sin t]`` in the plane of ``dims``."""
    t = np.linspace(0, 2 * np.pi, steps)
    A = semi_axes[dims][:, :2] if semi_axes.shape[1] >= 2 else np.c_[semi_axes[dims], np.zeros(2)]
    return centre[dims, None] + A @ np.vstack((np.cos(t), np.sin(t)))


def _wireframe(ax, centre: np.ndarray, semi_axes: np.ndarray, colour: str, label: str, cube=None) -> None:
    """A 3D ellipsoid as a light wireframe.

    Cut at the ``cube`` ``(centre, half side)`` [m] if given: matplotlib's 3D axes would draw it
    past their limits.
    """
    A = np.zeros((3, 3))
    A[:, : semi_axes.shape[1]] = semi_axes
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, np.pi, 13))
    sphere = np.stack((np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)))
    pts = centre[:, None, None] + np.tensordot(A, sphere, axes=1)
    if cube is not None:
        outside = np.any(np.abs(pts - np.asarray(cube[0])[:, None, None]) > cube[1], axis=0)
        pts = np.where(outside, np.nan, pts)
    ax.plot_wireframe(pts[0], pts[1], pts[2], color=colour, linewidth=0.5, alpha=0.6, label=label)


def _joint_axes(ax, scene: ArmScene, planar: bool) -> None:
    """Each joint axis in a colour of its own, named in the legend (the side list).

    Never written in the drawing, where joints that share an origin (a wrist) would be written
    over each other; a planar arm's axes are ⊙ (out of the page) or ⊗.
    """
    h = scene.axis_length
    colours = canvas.colormap("viridis")(np.linspace(0.0, 0.85, max(len(scene.joint_names), 1)))
    for i, (name, o, z) in enumerate(zip(scene.joint_names, scene.joint_origins, scene.joint_axes)):
        label = f"z_{i + 1} {name}"
        if planar:
            marker = "$\\odot$" if z[2] > 0 else "$\\otimes$"
            ax.plot(*o[:2], marker=marker, color=colours[i], markersize=12, ls="", label=label)
        else:
            ax.plot(*np.c_[o - h * z, o + h * z], color=colours[i], lw=1.6, label=label)


def arm_drawing(scene: ArmScene):
    """The arm at q, joint axes, {0} and {n}, and both ellipsoids at one scale (2D for planar arms).

    A planar arm (every joint axis along the base z) is drawn in its xy plane, its joint axes as ⊙
    (pointing out of the page) or ⊗; any other arm in 3D. The legend sits below the drawing, the
    scale in the title.

    Returns:
        (figure, data) with ``data["velocity_axes"]``/``["force_axes"]`` the semi-axes drawn [m]
        (already times ``data["scale"]``, force axes clipped) and ``data["planar"]``.
    """
    planar = bool(np.all(np.abs(np.abs(scene.joint_axes[:, 2]) - 1.0) < 1e-9)) and scene.rows[-1] != "vz"
    vel = scene.velocity.drawn(scene.scale, scene.clip)
    force = scene.force.drawn(scene.scale, scene.clip)
    P, h = scene.links, scene.axis_length
    fig = canvas.figure(figsize=(10.0, 6.4))
    ax = fig.add_subplot(111) if planar else fig.add_subplot(111, projection="3d")
    dims = [0, 1] if planar else [0, 1, 2]
    ax.plot(*P[:, dims].T, "-o", color="0.25", lw=2.5, markersize=4, label="links (forward kinematics)")
    _joint_axes(ax, scene, planar)
    for R, origin in ((np.eye(3), P[0]), (scene.R_0_n, scene.p_0_n)):
        for k, colour in enumerate(("tab:red", "tab:green", "tab:blue")):
            ax.plot(*np.c_[origin, origin + h * R[:, k]][dims], color=colour, lw=1.5)
    ax.plot(
        [],
        [],
        color="tab:red",
        lw=1.5,
        label=f"{{0}} {scene.base}, {{n}} {scene.frame}: x red, y green, z blue",
    )
    if planar:
        e = _ellipse_points(scene.p_0_n, vel, dims)
        ax.plot(*e, color="tab:blue", label=f"velocity ellipse [{scene.velocity.unit}]")
        e = _ellipse_points(scene.p_0_n, force, dims)
        ax.plot(
            *e,
            color="tab:orange",
            label=scene.force_label().replace("ellipsoid", "ellipse", 1) + f" [{scene.force.unit}]",
        )
        ax.set_aspect("equal", adjustable="datalim")
    else:
        # A cube around the arm (its links and joint axes); the ellipsoids are cut at its faces.
        pts = np.vstack(
            (P, scene.joint_origins + h * scene.joint_axes, scene.joint_origins - h * scene.joint_axes)
        )
        c = (pts.min(axis=0) + pts.max(axis=0)) / 2
        half = 0.55 * float(np.max(np.ptp(pts, axis=0))) + 0.5 * h
        cube = (c, half)
        _wireframe(ax, scene.p_0_n, vel, "tab:blue", f"velocity ellipsoid [{scene.velocity.unit}]", cube)
        label = f"{scene.force_label()} [{scene.force.unit}]"
        _wireframe(ax, scene.p_0_n, force, "tab:orange", label, cube)
        ax.set(
            xlim=(c[0] - half, c[0] + half), ylim=(c[1] - half, c[1] + half), zlim=(c[2] - half, c[2] + half)
        )
        ax.set_box_aspect((1, 1, 1))
        ax.set_zlabel("z [m]", labelpad=6)
    if scene.lost is not None:
        end = scene.p_0_n + 0.5 * scene.reach * scene.lost
        ax.plot(*np.c_[scene.p_0_n, end][dims], color="tab:red", lw=2.5, label="lost direction (translation)")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(
        f"{scene.model} at q; ellipses of rows {','.join(scene.rows)}, one scale:\n{scene.scale_text()}",
        fontsize=9,
    )
    ax.grid(alpha=0.3)
    fig.legend(loc="center right", fontsize=7, frameon=False)
    fig.subplots_adjust(left=0.08, right=0.6)
    return fig, {"velocity_axes": vel, "force_axes": force, "scale": scene.scale, "planar": planar}
