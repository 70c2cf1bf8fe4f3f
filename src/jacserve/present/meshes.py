"""The robot's own meshes for the 3D view: read once per model, simplified, placed at each q.

Local use only (the report, ``jacserve view``, the library); the service never opens a mesh.
:func:`arm_meshes` reads the visuals of every link of the model (:mod:`jacserve.model.visuals`):
mesh files with trimesh (imported only here, when a mesh file is drawn; DAE through pycollada)
and the primitives (box, cylinder, sphere) built here. Each visual's vertices are taken to its
link's frame — ``origin · diag(scale) · v`` for a mesh-file vertex ``v`` — and a link's visuals
are merged and simplified by vertex clustering (:func:`simplify`) to at most
:data:`FACES_PER_LINK` triangles, so a report stays small. That result is kept in a disk cache
(:mod:`jacserve.present.mesh_cache`): the next drawing of the same files reads it, without trimesh.
:meth:`ArmMeshes.placed` puts them in
the base frame {0} at q by the links' poses ``T_0_link`` from Pinocchio's forward kinematics:
each vertex is ``T_0_link · origin · diag(scale) · v`` [m], Pinocchio's visual placement ``oMg``
applied to the file's vertex.

A mesh file that cannot be found or read is skipped, its link drawn as sticks only, and named in
:attr:`ArmMeshes.missing` (one warning per file, :meth:`ArmMeshes.warnings`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..model.visuals import Visual, VisualSource, read_visuals
from . import mesh_cache

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.model import KinematicModel
    from ..kinematics.state import KinematicState

__all__ = ["FACES_PER_LINK", "MESH_COLOUR", "ArmMeshes", "LinkMesh", "arm_meshes", "primitive", "simplify"]

#: The meshes' colour (a grey teal that no other trace of the view uses).
MESH_COLOUR = "rgb(120,170,160)"
#: The most triangles a link's meshes keep after simplification.
FACES_PER_LINK = 1500
_SEGMENTS = 24  # around a cylinder or a sphere


@dataclass(frozen=True)
class LinkMesh:
    """A link's visuals, merged: ``vertices`` ``(k, 3)`` [m] in the link's frame, float32; ``faces``."""

    link: str
    vertices: np.ndarray
    faces: np.ndarray


@dataclass(frozen=True)
class PlacedMesh:
    """A link's mesh at q: ``vertices`` ``(k, 3)`` [m] in {0} (float32), ``faces`` ``(f, 3)``."""

    link: str
    vertices: np.ndarray
    faces: np.ndarray


@dataclass(frozen=True)
class ArmMeshes:
    """Every link's mesh, and the mesh files that could not be drawn.

    Attributes:
        parts: one :class:`LinkMesh` per link that has visuals drawn.
        missing: ``(file name as written, why)`` of each mesh file not drawn.
    """

    parts: tuple[LinkMesh, ...]
    missing: tuple[tuple[str, str], ...] = ()

    def placed(self, state: KinematicState) -> tuple[PlacedMesh, ...]:
        """The meshes at the state's q, in {0}: ``T_0_link`` applied to each link's vertices."""
        out = []
        for part in self.parts:
            pose = state.pose(part.link)
            V = part.vertices @ np.asarray(pose.R, dtype=float).T + np.asarray(pose.p, dtype=float)
            out.append(PlacedMesh(part.link, V.astype(np.float32), part.faces))
        return tuple(out)

    def warnings(self) -> list[str]:
        """One line per mesh file not drawn, naming it."""
        return [f"mesh {name} {why}: its link is drawn as sticks" for name, why in self.missing]

    @property
    def faces(self) -> int:
        """The number of triangles drawn."""
        return sum(len(p.faces) for p in self.parts)


def primitive(kind: str, size: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    """A URDF primitive as triangles, centred on its frame.

    ``box``: size (x, y, z); ``cylinder``: (radius, length), along z; ``sphere``: (radius,) [m].
    """
    if kind == "box":
        half = np.asarray(size, dtype=float) / 2
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
        faces = [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1]]
        faces += [[2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
        return corners * half, np.array(faces)
    t = np.linspace(0, 2 * np.pi, _SEGMENTS, endpoint=False)
    ring = np.c_[np.cos(t), np.sin(t)]
    k = _SEGMENTS
    if kind == "cylinder":
        r, length = size
        V = np.vstack((np.c_[r * ring, np.full(k, -length / 2)], np.c_[r * ring, np.full(k, length / 2)]))
        V = np.vstack((V, [[0, 0, -length / 2], [0, 0, length / 2]]))
        i = np.arange(k)
        j = (i + 1) % k
        faces = np.vstack(
            (
                np.c_[i, j, k + j],
                np.c_[i, k + j, k + i],
                np.c_[np.full(k, 2 * k), j, i],
                np.c_[np.full(k, 2 * k + 1), k + i, k + j],
            )
        )
        return V, faces
    # sphere: latitude rings between the poles
    r = size[0]
    lat = np.linspace(0, np.pi, k // 2 + 1)[1:-1]
    V = [[0.0, 0.0, r]]
    for a in lat:
        V += [[r * np.sin(a) * c, r * np.sin(a) * s, r * np.cos(a)] for c, s in ring]
    V.append([0.0, 0.0, -r])
    V = np.array(V)
    rings = len(lat)
    faces = [[0, 1 + i, 1 + (i + 1) % k] for i in range(k)]
    for m in range(rings - 1):
        a, b = 1 + m * k, 1 + (m + 1) * k
        for i in range(k):
            n = (i + 1) % k
            faces += [[a + i, b + i, b + n], [a + i, b + n, a + n]]
    last, bottom = 1 + (rings - 1) * k, len(V) - 1
    faces += [[last + (i + 1) % k, last + i, bottom] for i in range(k)]
    return V, np.array(faces)


def _clustered(V: np.ndarray, F: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The vertices merged on an ``n``-cell grid over the mesh's extent; the surviving faces."""
    lo = V.min(axis=0)
    size = float(np.max(np.ptp(V, axis=0))) or 1.0
    cells = np.minimum(np.floor((V - lo) / size * n).astype(np.int64), n)
    keys = (cells[:, 0] * (n + 1) + cells[:, 1]) * (n + 1) + cells[:, 2]
    _, inverse = np.unique(keys, return_inverse=True)
    inverse = inverse.reshape(-1)
    G = inverse[F]
    G = G[(G[:, 0] != G[:, 1]) & (G[:, 1] != G[:, 2]) & (G[:, 0] != G[:, 2])]
    S = np.sort(G, axis=1)
    m = np.int64(inverse.max() + 1)
    _, first = np.unique((S[:, 0] * m + S[:, 1]) * m + S[:, 2], return_index=True)  # m < 2**21
    return inverse, G[np.sort(first)]


def simplify(V: np.ndarray, F: np.ndarray, max_faces: int = FACES_PER_LINK) -> tuple[np.ndarray, np.ndarray]:
    """The mesh with at most ``max_faces`` triangles, by vertex clustering.

    The vertices are merged on a grid over the mesh's extent, the finest of those tried that
    leaves at most ``max_faces`` distinct, non-degenerate triangles (the face count grows about as
    the square of the grid's cells per side: a guess from a coarse grid, then bisection); each
    merged vertex is the mean of those it replaces. A mesh already small enough has its duplicate
    vertices merged only.
    """
    V, F = np.asarray(V, dtype=float), np.asarray(F, dtype=np.int64).reshape(-1, 3)
    if len(F) == 0:
        return V[:0], F
    V, F = _merged(V, F, *_clustered(V, F, 1 << 20))  # duplicates only (finer than float32 shows)
    if len(F) > max_faces:
        coarse = 32
        best = _clustered(V, F, coarse)
        guess = int(coarse * np.sqrt(max_faces / max(len(best[1]), 1)))
        lo, hi = (coarse, max(guess * 2, coarse + 1)) if len(best[1]) <= max_faces else (1, coarse)
        if len(best[1]) > max_faces:
            best = _clustered(V, F, 1)
        for _ in range(8):  # bisection, bounded: the largest grid whose faces fit
            if hi - lo <= 1:
                break
            mid = (lo + hi) // 2 if hi - lo > 2 or guess <= lo or guess >= hi else guess
            trial = _clustered(V, F, mid)
            if len(trial[1]) <= max_faces:
                lo, best = mid, trial
            else:
                hi = mid
        V, F = _merged(V, F, *best)
    return V, F


def _merged(
    V: np.ndarray, F: np.ndarray, inverse: np.ndarray, G: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The clustered mesh: each cluster's vertex the mean of its own, only those the faces ``G`` use."""
    count = np.bincount(inverse)
    merged = np.stack([np.bincount(inverse, weights=V[:, d]) for d in range(3)], axis=1) / count[:, None]
    used = np.unique(G)
    index = np.full(len(merged), -1, dtype=np.int64)
    index[used] = np.arange(len(used))
    return merged[used], index[G]


def _read_mesh(visual: Visual) -> tuple[np.ndarray, np.ndarray]:
    """The vertices and triangles of a mesh file, as trimesh reads it (a DAE's nodes applied)."""
    import trimesh  # on use: only a model with mesh files pays for it

    mesh = trimesh.load(str(visual.path), force="mesh", process=False)
    V, F = np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int64)
    if V.ndim != 2 or len(F) == 0:
        raise ValueError("no triangles")
    return V, F


def _link_frame(visual: Visual, V: np.ndarray, scaled: bool) -> np.ndarray:
    """``origin · diag(scale) · v`` for each vertex (``scaled``: apply the mesh's scale)."""
    if scaled:
        V = V * np.asarray(visual.scale, dtype=float)
    return V @ visual.origin[:3, :3].T + visual.origin[:3, 3]


def arm_meshes(model: KinematicModel, max_faces: int = FACES_PER_LINK, *, cache: bool = True) -> ArmMeshes:
    """Every link's visuals, in its frame and simplified (see the module docstring).

    With ``cache`` (the default) the result is looked up in, and written to, the disk cache of
    :mod:`jacserve.present.mesh_cache` (keyed by the visuals, the files' sizes and times, and
    ``max_faces``); ``cache=False`` reads the files every time and writes nothing.

    A model without a :class:`~jacserve.model.visuals.VisualSource` (built from text alone) has
    none; one whose source is a file reads that file.
    """
    source = getattr(model, "visual_source", None)
    if source is None and model.source is not None:
        try:
            source = VisualSource(model.source.read_bytes(), model.source)
        except OSError:
            source = None
    if source is None:
        return ArmMeshes(())
    visuals = list(read_visuals(source, set(model.frames)))
    key = mesh_cache.cache_key(visuals, max_faces) if cache else None
    if key is not None and (hit := mesh_cache.load(key)) is not None:
        return ArmMeshes(tuple(LinkMesh(link, V, F) for link, V, F in hit))
    pieces: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    missing: dict[str, str] = {}
    for visual in visuals:
        if visual.kind == "mesh":
            if visual.path is None:
                missing.setdefault(visual.filename or "(no file name)", "not found")
                continue
            try:
                V, F = _read_mesh(visual)
            except Exception as exc:  # a broken or unreadable file: sticks for this link
                missing.setdefault(visual.filename or str(visual.path), f"unreadable ({type(exc).__name__})")
                continue
            V = _link_frame(visual, V, True)
        else:
            V, F = primitive(visual.kind, visual.size)
            V = _link_frame(visual, V, False)
        pieces.setdefault(visual.link, []).append((V, F))
    parts = []
    for link, items in pieces.items():
        offsets = np.cumsum([0] + [len(V) for V, _ in items[:-1]])
        V = np.vstack([V for V, _ in items])
        F = np.vstack([F + o for (_, F), o in zip(items, offsets)])
        V, F = simplify(V, F, max_faces)
        if len(F):
            F = F.astype(np.uint32 if len(V) > 65535 else np.uint16)
            parts.append(LinkMesh(link, V.astype(np.float32), F))
    if key is not None and not missing:  # a missing file is looked for, and named, every time
        mesh_cache.store(key, [(p.link, p.vertices, p.faces) for p in parts])
    return ArmMeshes(tuple(parts), tuple(missing.items()))
