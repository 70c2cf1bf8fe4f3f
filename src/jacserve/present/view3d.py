"""The interactive 3D view of the arm at q (plotly): links, joint axes, frames, ellipsoids, lost direction.

:func:`figure` draws an :class:`~jacserve.present.scene.ArmScene` as a plotly figure, in base
coordinates {0} [m] with equal axis scales; :func:`html_div` turns it into an HTML fragment that
embeds plotly's JavaScript (the gl3d partial bundle, compressed: :mod:`.embed3d`), so the report
works offline from one file. ``jacserve view`` sends :func:`figure`'s JSON to its page on every slider move.

The box of the axes is tight around the arm and the ellipsoids (:func:`bounds`), at equal scales,
and the camera looks at it, so the arm fills the view; a planar arm is seen from above. The
legend (right of the scene) toggles each part: the meshes, the links, the joint axes, each
frame, each ellipsoid (translucent, drawn at the tool). Names are shown on hover, never written
in the scene: a joint's at its origin's marker, a link's on its mesh and its stick.

Colours are fixed so a screenshot test can find them: links :data:`LINK_COLOUR`, meshes
:data:`MESH_COLOUR`, velocity ellipsoid blue, force ellipsoid orange, lost direction red, frame
axes x red, y green, z blue.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .meshes import MESH_COLOUR

if TYPE_CHECKING:  # pragma: no cover
    from .scene import ArmScene

__all__ = [
    "DIV_ID",
    "LINK_COLOUR",
    "MESH_COLOUR",
    "bounds",
    "camera_on",
    "figure",
    "html_div",
    "planar_window",
    "plotly_js",
    "view_box",
]

#: The links' colour (tab:purple): used by nothing else in the view.
LINK_COLOUR = "rgb(148,103,189)"
#: The HTML id of the report's 3D view.
DIV_ID = "jacserve-3d"
_VELOCITY, _FORCE, _LOST, _JOINT = "rgb(31,119,180)", "rgb(255,127,14)", "rgb(214,39,40)", "rgb(60,60,60)"
_TRIAD = ("rgb(220,40,40)", "rgb(40,160,40)", "rgb(40,80,220)")
_SCENE_WIDTH = 0.72  # the scene's share of the figure's width; the legend sits right of it
_EYE = np.array([1.0, 1.0, 0.6])  # the direction the camera looks from
_ASPECT = 1.35  # the plot's width / height the camera frames for (the report's; the view's is close)
_FILL = 0.65  # the share of the plot's height (or width) the arm spans
_BOX_FILL = 0.78  # seen from above: the share of the plot's height (or width) the box spans


def _go():
    import plotly.graph_objects as go

    return go


def _surface(
    centre: np.ndarray, semi_axes: np.ndarray, colour: str, name: str, steps: int = 24, opacity: float = 0.3
):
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
        opacity=opacity,
        colorscale=[[0, colour], [1, colour]],
        showscale=False,
        name=name,
        showlegend=True,
        legendgroup=name,
        hoverinfo="name",
    )


def _outline(centre: np.ndarray, semi_axes: np.ndarray, colour: str, group: str, steps: int = 120):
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
        legendgroup=group,  # toggled with its ellipse
        hoverinfo="skip",
    )


def _segment(
    a: np.ndarray,
    b: np.ndarray,
    colour: str,
    name: str,
    width: int = 5,
    legend: bool = True,
    group: str | None = None,
):
    go = _go()
    return go.Scatter3d(
        x=[a[0], b[0]],
        y=[a[1], b[1]],
        z=[a[2], b[2]],
        mode="lines",
        line={"color": colour, "width": width},
        name=name,
        showlegend=legend,
        legendgroup=group or name,
        hoverinfo="name",
    )


def _triad(origin: np.ndarray, R: np.ndarray, length: float, label: str) -> list:
    """The frame's x, y, z axes (columns of R) as red, green, blue segments: one legend entry, hover names."""
    return [
        _segment(
            origin,
            origin + length * R[:, k],
            _TRIAD[k],
            f"{label}: x red, y green, z blue" if k == 0 else f"{label} {'xyz'[k]}",
            4,
            k == 0,
            label,
        )
        for k in range(3)
    ]


def _joints(scene: ArmScene) -> list:
    """Each joint axis z_i as a dark segment through o_i; its name on hover (never written in the scene)."""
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
        name="joint axes z_i (names on hover)",
        legendgroup="joints",
        hoverinfo="skip",
    )
    O = scene.joint_origins
    names = [
        f"z_{i} {name} ({kind})"
        for i, (name, kind) in enumerate(zip(scene.joint_names, scene.joint_types), 1)
    ]
    origins = go.Scatter3d(
        x=O[:, 0],
        y=O[:, 1],
        z=O[:, 2],
        mode="markers",
        marker={"size": 5, "color": _JOINT, "symbol": "diamond"},
        hovertext=names,
        hoverinfo="text",
        showlegend=False,
        legendgroup="joints",
        name="joints",
    )
    return [axes, origins]


def _meshes(scene: ArmScene) -> list:
    """The links' meshes (one trace per link, one legend entry for all; the link's name on hover)."""
    go = _go()
    traces = []
    for k, part in enumerate(scene.meshes):
        V, F = part.vertices, part.faces
        traces.append(
            go.Mesh3d(
                x=V[:, 0],
                y=V[:, 1],
                z=V[:, 2],
                i=F[:, 0],
                j=F[:, 1],
                k=F[:, 2],
                color=MESH_COLOUR,
                flatshading=True,
                lighting={"ambient": 0.8, "diffuse": 0.5, "specular": 0.05, "roughness": 0.9},
                name="meshes (the URDF's visuals)",
                legendgroup="meshes",
                showlegend=k == 0,
                hovertemplate=f"{part.link}<extra></extra>",
            )
        )
    return traces


def figure(scene: ArmScene, height: int = 620, half: float | None = None, box=None, camera=None):
    """The plotly figure of ``scene`` (see the module docstring).

    Args:
        scene: what to draw.
        height: the figure's height [px].
        half: the axes span ``half`` [m] either side of the base; ``None``: tight around the arm.
        box: ``(lo, hi)`` corners [m] of the axes' box (``jacserve view`` keeps them still while the
            arm moves); ``None``: :func:`bounds` (or ``half``).
        camera: plotly's scene camera (``jacserve view`` keeps its first); ``None``: :func:`camera_on`
            the arm.
    """
    go = _go()
    P = scene.links
    velocity = scene.velocity.drawn(scene.scale, scene.clip)
    force = scene.force.drawn(scene.scale, scene.clip)
    traces = [
        *_meshes(scene),
        go.Scatter3d(
            x=P[:, 0],
            y=P[:, 1],
            z=P[:, 2],
            mode="lines+markers",
            line={"color": LINK_COLOUR, "width": 6 if scene.meshes else 9},
            marker={"size": 3, "color": LINK_COLOUR},
            name="links (forward kinematics)",
            text=list(scene.link_names),
            hoverinfo="text",
        ),
        *_joints(scene),
        *_triad(P[0], np.eye(3), scene.axis_length, f"{{0}} {scene.base}"),
        *_triad(scene.p_0_n, scene.R_0_n, scene.axis_length, f"{{n}} {scene.frame}"),
        _surface(scene.p_0_n, velocity, _VELOCITY, "velocity ellipsoid", opacity=0.25),
        _surface(scene.p_0_n, force, _FORCE, scene.force_label(), opacity=0.12),
    ]
    if scene.velocity.axes.shape[1] < 3:  # flat ellipses (planar rows): outlines, visible over each other
        traces += [
            _outline(scene.p_0_n, velocity, _VELOCITY, "velocity ellipsoid"),
            _outline(scene.p_0_n, force, _FORCE, scene.force_label()),
        ]
    if scene.lost is not None:
        end = scene.p_0_n + 0.5 * scene.reach * scene.lost
        traces.append(_segment(scene.p_0_n, end, _LOST, "lost direction (translation)", 8))
    if scene.lost_rotation is not None:
        end = scene.p_0_n + 0.5 * scene.reach * scene.lost_rotation
        traces.append(_segment(scene.p_0_n, end, "rgb(227,119,194)", "lost direction (rotation axis)", 8))
    if box is None and half is not None:
        box = (scene.links[0] - half, scene.links[0] + half)
    if box is None:
        box = planar_window(scene) if _planar(scene) else bounds(scene)
    lo, hi = (np.asarray(c, dtype=float) for c in box)
    title = (
        f"{scene.model} at q — ellipsoids of rows {','.join(scene.rows)} at one scale: {scene.scale_text()}"
    )
    layout = go.Layout(
        title={"text": title, "font": {"size": 13}},
        height=height,
        margin={"l": 0, "r": 0, "t": 40, "b": 0},
        legend={"x": _SCENE_WIDTH + 0.01, "y": 0.98, "xanchor": "left", "bgcolor": "rgba(255,255,255,0.85)"},
        scene=_scene_layout(scene, lo, hi, camera),
        uirevision="keep",  # jacserve view: the camera stays where the user put it across updates
    )
    return go.Figure(data=traces, layout=layout)


def _scene_layout(scene: ArmScene, lo: np.ndarray, hi: np.ndarray, camera=None) -> dict:
    """The 3D scene: equal scales on the box ``lo``–``hi``, the camera on the arm (planar: from above)."""
    span = np.maximum(hi - lo, 1e-9)
    ratio = span / span.max()
    planar = _planar(scene)
    axes = {f"{a}axis": {"title": {"text": f"{a} [m]"}, "range": [lo[i], hi[i]]} for i, a in enumerate("xyz")}
    if planar:  # seen along z: its axis says nothing and its labels would sit on each other
        axes["zaxis"].update(showticklabels=False, title={"text": ""})
        camera, zoom = _from_above(lo, hi)
        ratio = ratio * zoom
    elif camera is None:
        camera = camera_on(scene, lo, hi)
    return {
        "domain": {"x": [0.0, _SCENE_WIDTH], "y": [0.0, 1.0]},
        "aspectmode": "manual",
        "aspectratio": dict(zip("xyz", (float(v) for v in ratio))),
        "camera": camera,
        **axes,
    }


def _planar(scene: ArmScene) -> bool:
    """Every joint axis along z of {0}: the arm is seen from above."""
    return bool(np.all(np.abs(np.abs(scene.joint_axes[:, 2]) - 1.0) < 1e-9))


def planar_window(
    scene: ArmScene, aspect: float = _ASPECT, fill: float = 0.7
) -> tuple[np.ndarray, np.ndarray]:
    """The box ``(lo, hi)`` [m] of a planar arm seen from above: its plot's window.

    Centred on the arm's points, shaped as the plot (``aspect``: width / height), sized so that
    the arm spans ``fill`` of it in x or in y (what the ellipses reach beyond it is cut at its
    edge, as the plot's edge would cut it); z spans the drawing's own box.
    """
    pts = _arm_points(scene)
    lo, hi = bounds(scene)
    centre = (pts.min(axis=0) + pts.max(axis=0)) / 2
    extent = np.ptp(pts, axis=0)
    half_y = max(extent[1], extent[0] / aspect, 1e-3) / (2 * fill)
    half = np.array([half_y * aspect, half_y])
    return np.r_[centre[:2] - half, lo[2]], np.r_[centre[:2] + half, hi[2]]


def _from_above(lo: np.ndarray, hi: np.ndarray, aspect: float = _ASPECT) -> tuple[dict, float]:
    """The orthographic camera from above, and the zoom that makes the box fill the plot.

    Plotly's orthographic view shows a box of aspect ratio ``r`` (largest 1) as ``r/2`` of the
    plot's height per unit, whatever the eye's distance: the box's aspect ratio is multiplied by
    ``zoom`` so that its x and y span :data:`_BOX_FILL` of the plot's width or height (its tick
    labels stay in view).
    """
    span = np.maximum(hi - lo, 1e-9)
    r = span / span.max()
    zoom = float(min(2 * _BOX_FILL / r[1], 2 * _BOX_FILL * aspect / r[0]))
    camera = {
        "eye": {"x": 0.0, "y": 0.0, "z": 2.0},
        "up": {"x": 0, "y": 1, "z": 0},
        "projection": {"type": "orthographic"},
    }
    return camera, zoom


def _arm_points(scene: ArmScene) -> np.ndarray:
    """The points the camera frames [m]: the links' origins and the meshes' vertices."""
    return np.vstack([scene.links, scene.joint_origins, *(m.vertices.astype(float) for m in scene.meshes)])


def camera_on(
    scene: ArmScene, lo: np.ndarray, hi: np.ndarray, aspect: float = _ASPECT, fill: float = _FILL
) -> dict:
    """A plotly camera that frames the arm in the box ``lo``–``hi``.

    Plotly's 3D scene maps the box to ``[-r/2, r/2]`` per axis (``r``: the aspect ratio, largest 1)
    and looks from ``eye`` at ``center`` with a vertical field of view of 45°. The camera looks at
    the centre of the arm's points from the direction :data:`_EYE`, from the distance at which
    they span ``fill`` of the plot's height, or of its width (``aspect``: width / height),
    whichever is reached first.
    """
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    span = np.maximum(hi - lo, 1e-9)
    ratio = span / span.max()
    pts = (_arm_points(scene) - (lo + hi) / 2) / span * ratio  # plotly's normalised scene units
    centre = (pts.min(axis=0) + pts.max(axis=0)) / 2
    forward = -_EYE / np.linalg.norm(_EYE)
    side = np.cross(forward, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    up = np.cross(side, forward)
    t = np.tan(np.pi / 8)

    def share(distance: float) -> float:  # the larger of the arm's height and width shares
        d = pts - (centre - distance * forward)
        depth = np.maximum(d @ forward, 1e-6)
        x, y = (d @ side) / depth, (d @ up) / depth
        return max(np.ptp(y) / (2 * t), np.ptp(x) / (2 * t * aspect))

    near, far = 1e-3, 50.0
    for _ in range(40):  # bisection on the distance: the share falls as the camera backs away
        mid = (near + far) / 2
        near, far = (mid, far) if share(mid) > fill else (near, mid)
    eye = centre - far * forward
    return {
        "eye": dict(zip("xyz", (float(v) for v in eye))),
        "center": dict(zip("xyz", (float(v) for v in centre))),
        "up": {"x": 0.0, "y": 0.0, "z": 1.0},
    }


def view_box(scene: ArmScene, box=None) -> tuple[np.ndarray, np.ndarray]:
    """The axes' box of ``scene``, grown to hold ``box`` too.

    :func:`planar_window` for an arm seen from above, else :func:`bounds`; ``jacserve view`` keeps
    its axes still, growing them only when the arm leaves them.
    """
    lo, hi = planar_window(scene) if _planar(scene) else bounds(scene)
    if box is None:
        return lo, hi
    return np.minimum(lo, box[0]), np.maximum(hi, box[1])


def bounds(scene: ArmScene, margin: float = 0.06) -> tuple[np.ndarray, np.ndarray]:
    """The axes' box ``(lo, hi)`` [m].

    Tight around the arm (links, meshes, joint axes, frames) and the ellipsoids as drawn, with
    ``margin`` of the largest span added on each side.
    """
    ends = [scene.links, scene.joint_origins + scene.axis_length * scene.joint_axes]
    ends += [scene.joint_origins - scene.axis_length * scene.joint_axes]
    ends += [scene.p_0_n + scene.axis_length * scene.R_0_n.T, scene.links[:1] + scene.axis_length * np.eye(3)]
    ends += [m.vertices.astype(float) for m in scene.meshes]
    for e in (scene.velocity, scene.force):
        d = e.drawn(scene.scale, scene.clip)
        ends += [scene.p_0_n + d.T, scene.p_0_n - d.T]
    pts = np.vstack(ends)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = margin * float(np.max(hi - lo)) + 1e-3
    return lo - pad, hi + pad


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
