"""The force-capacity figure: the force polytope (a polygon for a planar arm) and its ellipsoid.

For two force components (a planar arm, ``fx, fy``) the polygon ``{f : |J_vᵀ f| <= tau_max}`` is
drawn as it is, with the effort-weighted ellipse inside it and the weakest direction; for three,
its shadows on the xy, xz and yz planes (the convex hull of the projected vertices, and of the
projected ellipsoid). Forces in N, base axes, at the origin of the frame. The figure draws what
:func:`jacserve.analysis.capacity.force_capacity` computed and decides nothing itself.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..analysis.capacity import force_capacity, force_rows
from ..core.errors import JacserveError
from . import canvas, raster

if TYPE_CHECKING:  # pragma: no cover
    from ..core.results import CapacityResult
    from ..kinematics.model import KinematicModel as Robot

__all__ = ["convex_hull", "polytope_figure", "report_figure"]

_PLANES = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}


def convex_hull(points: np.ndarray) -> np.ndarray:
    """The 2-D convex hull of ``points`` ``(k, 2)``, counter-clockwise (Andrew's monotone chain)."""
    pts = sorted({(float(x), float(y)) for x, y in np.asarray(points, dtype=float)})
    if len(pts) < 3:
        return np.array(pts).reshape(-1, 2)

    def half(seq):
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2 and _cross(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out[:-1]

    return np.array(half(pts) + half(reversed(pts)))


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _ellipsoid_points(result: CapacityResult, count: int = 400) -> np.ndarray:
    """Points on the ellipsoid's surface (finite semi-axes only), in the force components."""
    e = result.ellipsoid
    lengths = np.where(np.isfinite(e.lengths), e.lengths, 0.0)
    d = len(lengths)
    rng = np.random.default_rng(0)
    if d == 2:
        t = np.linspace(0, 2 * np.pi, count)
        u = np.c_[np.cos(t), np.sin(t)]
    else:
        u = rng.normal(size=(count * 4, d))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
    return (u * lengths) @ e.axes


def _closed(P: np.ndarray) -> np.ndarray:
    return np.vstack((P, P[:1])) if len(P) else P


def polytope_figure(result: CapacityResult):
    """A capacity result's figure and the data drawn: ``(fig, {"outlines": {plane: (polygon, ellipse)}})``."""
    labels = result.force_labels
    planes = {"".join(lab[1] for lab in labels): (0, 1)} if len(labels) == 2 else _PLANES
    if len(labels) not in (2, 3):
        planes = {}
    panels = max(1, len(planes))
    fig, axes = canvas.subplots(1, panels, figsize=(5.2 * panels, 4.8), squeeze=False)
    E = _ellipsoid_points(result)
    data: dict = {"outlines": {}}
    for ax, (plane, (i, j)) in zip(axes[0], planes.items()):
        poly = None
        if result.polytope_vertices is not None:
            poly = convex_hull(result.polytope_vertices[:, [i, j]])
            P = _closed(poly)
            ax.fill(P[:, 0], P[:, 1], alpha=0.2, color="tab:blue")
            ax.plot(P[:, 0], P[:, 1], color="tab:blue", label="force polytope |J_vᵀ f| ≤ τ_max")
        ell = _closed(convex_hull(E[:, [i, j]]))
        ax.plot(ell[:, 0], ell[:, 1], color="tab:orange", label="effort-weighted ellipsoid")
        if result.limiting_joint is not None and len(labels) == 2:
            tip = result.direction[[_axis(labels[0]), _axis(labels[1])]] * result.max_force
            ax.annotate("", xy=tip, xytext=(0, 0), arrowprops={"arrowstyle": "->", "color": "tab:red"})
            ax.plot([], [], color="tab:red", label=f"{result.along} direction: {result.max_force:.4g} N")
        data["outlines"][plane] = (poly, ell)
        ax.set_xlabel(f"f{plane[0]} [N]")
        ax.set_ylabel(f"f{plane[1]} [N]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    title = f"Force capacity of {result.frame} from the effort limits"
    if result.polytope_vertices is None:
        title += " (polytope unbounded here)"
    fig.suptitle(title)
    return fig, data


def _axis(label: str) -> int:
    return {"fx": 0, "fy": 1, "fz": 2}[label]


def report_figure(robot: Robot, q: np.ndarray, frame: str, rows) -> tuple[dict, bytes] | None:
    """The report's capacity figure at q: ``(data, png)``, or ``None`` when the model has no effort limits."""
    try:  # the figure is of the task rows' force components (their linear part)
        result = force_capacity(
            robot.state(q), frame, rows=force_rows(robot.default_rows if rows is None else rows)
        )
    except JacserveError:  # no effort limits (or no linear task rows): no figure
        return None
    fig, data = polytope_figure(result)
    data["result"] = result
    return data, raster.compact_png(fig)
