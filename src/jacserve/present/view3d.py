"""The interactive 3D view of the arm at q (plotly): links, joint axes, frames, ellipsoids, lost direction.

:func:`figure` draws an :class:`~jacserve.present.scene.ArmScene` as a plotly figure, in base
coordinates {0} [m] with equal axis scales; :func:`html_div` turns it into an HTML fragment that
embeds plotly's JavaScript (the gl3d partial bundle, compressed: :mod:`.embed3d`), so the report
works offline from one file. ``jacserve view`` sends :func:`figure`'s JSON to its page on every slider move.

Colours are fixed so a screenshot test can find them: links :data:`LINK_COLOUR`, velocity ellipsoid
blue, force ellipsoid orange, lost direction red, frame axes x red, y green, z blue.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from .scene import ArmScene

__all__ = ["DIV_ID", "LINK_COLOUR", "figure", "html_div", "plotly_js"]

#: The links' colour (tab:purple): used by nothing else in the view.
LINK_COLOUR = "rgb(148,103,189)"
#: The HTML id of the report's 3D view.
DIV_ID = "jacserve-3d"
_VELOCITY, _FORCE, _LOST, _JOINT = "rgb(31,119,180)", "rgb(255,127,14)", "rgb(214,39,40)", "rgb(60,60,60)"
_TRIAD = ("rgb(220,40,40)", "rgb(40,160,40)", "rgb(40,80,220)")


def _go():
    import plotly.graph_objects as go

    return go


def _surface(centre: np.ndarray, semi_axes: np.ndarray, colour: str, name: str, steps: int = 24):
    """An ellipsoid ``centre + A [cos u sin v, sin u sin v, cos v]`` with ``A``'s columns the semi-axes."""
    A = np.zeros((3, 3))
    A[:, : semi_axes.shape[1]] = semi_axes  # fewer than 3 rows: a flat ellipse in their plane
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, steps), np.linspace(0, np.pi, steps // 2 + 1))
    sphere = np.stack((np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)))
    pts = centre[:, None, None] + np.tensordot(A, sphere, axes=1)
    return _go().Surface(
        x=pts[0],
        y=pts[1],
        z=pts[2],
        opacity=0.35,
        colorscale=[[0, colour], [1, colour]],
        showscale=False,
        name=name,
        showlegend=True,
        hoverinfo="name",
    )


def _outline(centre: np.ndarray, semi_axes: np.ndarray, colour: str, steps: int = 120):
    """The outline ``centre + A [cos t, sin t]`` of a flat ellipse (two semi-axes, or one)."""
    A = np.zeros((3, 2))
    A[:, : semi_axes.shape[1]] = semi_axes[:, :2]
    t = np.linspace(0, 2 * np.pi, steps)
    pts = centre[:, None] + A @ np.vstack((np.cos(t), np.sin(t)))
    return _go().Scatter3d(
        x=pts[0],
        y=pts[1],
        z=pts[2],
        mode="lines",
        line={"color": colour, "width": 4},
        showlegend=False,
        hoverinfo="skip",
    )


def _segment(a: np.ndarray, b: np.ndarray, colour: str, name: str, width: int = 5, legend: bool = True):
    go = _go()
    return go.Scatter3d(
        x=[a[0], b[0]],
        y=[a[1], b[1]],
        z=[a[2], b[2]],
        mode="lines",
        line={"color": colour, "width": width},
        name=name,
        showlegend=legend,
        legendgroup=name,
        hoverinfo="name",
    )


def _triad(origin: np.ndarray, R: np.ndarray, length: float, label: str) -> list:
    """The frame's x, y, z axes (columns of R) as red, green, blue segments, labelled."""
    traces = [
        _segment(origin, origin + length * R[:, k], _TRIAD[k], f"{label} {'xyz'[k]}", 4, False)
        for k in range(3)
    ]
    tip = origin + 1.1 * length * R[:, 0]
    traces.append(
        _go().Scatter3d(
            x=[tip[0]], y=[tip[1]], z=[tip[2]], mode="text", text=[label], showlegend=False, hoverinfo="skip"
        )
    )
    return traces


def _joints(scene: ArmScene) -> list:
    """Each joint axis z_i as a dark segment through o_i, with the joint's name."""
    go = _go()
    h = scene.axis_length
    xs, ys, zs = [], [], []
    for o, z in zip(scene.joint_origins, scene.joint_axes):
        a, b = o - h * z, o + h * z
        xs += [a[0], b[0], None]
        ys += [a[1], b[1], None]
        zs += [a[2], b[2], None]
    axes = go.Scatter3d(
        x=xs,
        y=ys,
        z=zs,
        mode="lines",
        line={"color": _JOINT, "width": 3},
        name="joint axes z_i",
        hoverinfo="name",
    )
    ends = scene.joint_origins + h * scene.joint_axes
    labels = go.Scatter3d(
        x=ends[:, 0],
        y=ends[:, 1],
        z=ends[:, 2],
        mode="text",
        text=list(scene.joint_names),
        textposition="top center",
        showlegend=False,
        hoverinfo="skip",
    )
    return [axes, labels]


def figure(scene: ArmScene, height: int = 620, half: float | None = None):
    """The plotly figure of ``scene`` (see the module docstring).

    Args:
        scene: what to draw.
        height: the figure's height [px].
        half: the axes span ``half`` [m] either side of the base (``jacserve view`` keeps them still
            while the arm moves); ``None``: a cube tight around everything drawn.
    """
    go = _go()
    P = scene.links
    traces = [
        go.Scatter3d(
            x=P[:, 0],
            y=P[:, 1],
            z=P[:, 2],
            mode="lines+markers",
            line={"color": LINK_COLOUR, "width": 9},
            marker={"size": 4, "color": LINK_COLOUR},
            name="links (forward kinematics)",
            text=list(scene.link_names),
            hoverinfo="text",
        ),
        *_joints(scene),
        *_triad(P[0], np.eye(3), scene.axis_length, f"{{0}} {scene.base}"),
        *_triad(scene.p_0_n, scene.R_0_n, scene.axis_length, f"{{n}} {scene.frame}"),
        _surface(scene.p_0_n, scene.velocity.drawn(scene.scale, scene.clip), _VELOCITY, "velocity ellipsoid"),
        _surface(
            scene.p_0_n,
            scene.force.drawn(scene.scale, scene.clip),
            _FORCE,
            "force ellipsoid" + (" (clipped: unbounded)" if scene.clipped else ""),
        ),
    ]
    if scene.velocity.axes.shape[1] < 3:  # flat ellipses (planar rows): outlines, visible over each other
        traces += [
            _outline(scene.p_0_n, scene.velocity.drawn(scene.scale, scene.clip), _VELOCITY),
            _outline(scene.p_0_n, scene.force.drawn(scene.scale, scene.clip), _FORCE),
        ]
    if scene.lost is not None:
        end = scene.p_0_n + 0.5 * scene.reach * scene.lost
        traces.append(_segment(scene.p_0_n, end, _LOST, "lost direction (translation)", 8))
    if scene.lost_rotation is not None:
        end = scene.p_0_n + 0.5 * scene.reach * scene.lost_rotation
        traces.append(_segment(scene.p_0_n, end, "rgb(227,119,194)", "lost direction (rotation axis)", 8))
    lo, hi = _bounds(scene, half)
    # A planar arm (every joint axis along z of {0}) is seen from above, x to the right.
    planar = bool(np.all(np.abs(np.abs(scene.joint_axes[:, 2]) - 1.0) < 1e-9))
    camera = (
        {
            "eye": {"x": 0.0, "y": 0.0, "z": 2.0},
            "up": {"x": 0, "y": 1, "z": 0},
            "projection": {"type": "orthographic"},
        }
        if planar
        else None
    )
    title = (
        f"{scene.model} at q — ellipsoids of rows {','.join(scene.rows)} at one scale: {scene.scale_text()}"
    )
    layout = go.Layout(
        title={"text": title, "font": {"size": 13}},
        height=height,
        margin={"l": 0, "r": 0, "t": 40, "b": 0},
        legend={"x": 0.0, "y": 0.95, "bgcolor": "rgba(255,255,255,0.7)"},
        scene={
            "aspectmode": "cube",
            "xaxis": {"title": {"text": "x [m]"}, "range": [lo[0], hi[0]]},
            "yaxis": {"title": {"text": "y [m]"}, "range": [lo[1], hi[1]]},
            "zaxis": {"title": {"text": "z [m]"}, "range": [lo[2], hi[2]]},
            **({"camera": camera} if camera else {}),
        },
        uirevision="keep",  # jacserve view: the camera stays where the user put it across updates
    )
    return go.Figure(data=traces, layout=layout)


def _bounds(scene: ArmScene, half: float | None) -> tuple[np.ndarray, np.ndarray]:
    """The axes' cube: ``half`` [m] around the base when given, else tight around all that is drawn."""
    if half is not None:
        return scene.links[0] - half, scene.links[0] + half
    ends = [scene.links, scene.joint_origins + scene.axis_length * scene.joint_axes]
    for e in (scene.velocity, scene.force):
        d = e.drawn(scene.scale, scene.clip)
        ends += [scene.p_0_n + d.T, scene.p_0_n - d.T]
    pts = np.vstack(ends)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, size = (lo + hi) / 2, 0.55 * float(np.max(hi - lo)) + 0.5 * scene.axis_length
    return centre - size, centre + size


def html_div(fig, div_id: str = DIV_ID, include_js: bool = True) -> str:
    """The figure as an HTML fragment, plotly's JavaScript embedded compressed (works offline).

    See :func:`jacserve.present.embed3d.html_fragment`.
    """
    from .embed3d import html_fragment

    return html_fragment(fig, div_id, include_js)


def plotly_js() -> str:
    """The plotly JavaScript bundle: the vendored gl3d partial bundle (:mod:`.plotly_bundle`), no CDN."""
    from .plotly_bundle import javascript

    return javascript()
