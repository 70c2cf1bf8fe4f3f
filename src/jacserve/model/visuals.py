"""The ``<visual>`` elements of a URDF: what each link looks like, and where its mesh files are.

Local use only (the CLI, the library, the report, ``jacserve view``): the service never reads a
visual, and the canonical URDF (:mod:`jacserve.model.urdf`) drops them. :func:`read_visuals` reads
each link's visuals from the URDF text the model was loaded from (a xacro file's expansion): the
``<origin>`` (xyz [m], URDF roll-pitch-yaw [rad]) in the link's frame, and the geometry —

* ``<mesh filename="…" scale="sx sy sz"/>``: a mesh file (STL, DAE, OBJ), its vertices multiplied
  by ``scale`` in the mesh's own axes before the origin places it;
* ``<box size="x y z"/>``, ``<cylinder radius length/>`` (along the visual's z), ``<sphere radius/>``.

A mesh file name is resolved as ROS does: ``package://PKG/rest`` and ``$(find PKG)/rest`` by
:func:`jacserve.model.xacro.find_package` (the ``--package-path`` folders, then ``ROS_PACKAGE_PATH``,
then the model's own package folders: example-robot-data's share folder for its names, then the
folders above the URDF), ``file://`` as an absolute path, and a plain path relative to the URDF's
folder. A file that cannot be found keeps ``path = None`` (the drawing falls back to sticks).
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.errors import JacserveError
from . import xacro

__all__ = ["MESH_SUFFIXES", "Visual", "VisualSource", "origin_matrix", "read_visuals", "resolve_filename"]

#: The mesh file formats read (by trimesh; DAE through pycollada).
MESH_SUFFIXES = (".stl", ".dae", ".obj")
_PACKAGE = re.compile(r"^package://([^/]+)/?(.*)$")
_FIND = re.compile(r"^\$\(find\s+([^)\s]+)\)/?(.*)$")


@dataclass(frozen=True)
class VisualSource:
    """Where a model's visuals come from: the URDF text it was loaded from and its package folders.

    Attributes:
        text: the URDF text (a ``.xacro`` file's expansion).
        path: the file the model was loaded from (``None``: text).
        package_paths: the ``--package-path`` folders given, looked in first.
        package_dirs: the model's own package folders (example-robot-data's, for its names).
    """

    text: bytes
    path: Path | None = None
    package_paths: tuple[Path, ...] = ()
    package_dirs: tuple[Path, ...] = ()


@dataclass(frozen=True)
class Visual:
    """One ``<visual>`` of a link.

    Attributes:
        link: the link's name.
        kind: ``mesh``, ``box``, ``cylinder`` or ``sphere``.
        origin: 4×4 pose of the visual in the link's frame ([m]).
        size: box ``(x, y, z)``, cylinder ``(radius, length)``, sphere ``(radius,)`` [m]; ``()`` for a mesh.
        filename: the mesh file name as written; ``None`` for a primitive.
        scale: the mesh's scale per axis.
        path: the mesh file found, or ``None`` (missing, or a primitive).
    """

    link: str
    kind: str
    origin: np.ndarray = field(repr=False)
    size: tuple[float, ...] = ()
    filename: str | None = None
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    path: Path | None = None

    @property
    def missing(self) -> bool:
        """A mesh whose file was not found."""
        return self.kind == "mesh" and self.path is None


def origin_matrix(xyz: Iterable[float], rpy: Iterable[float]) -> np.ndarray:
    """The 4×4 pose of a URDF ``<origin xyz rpy>``: ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    T = np.eye(4)
    T[:3, :3] = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    T[:3, 3] = [float(a) for a in xyz]
    return T


def _numbers(text: str | None, count: int, default: float) -> tuple[float, ...]:
    """``count`` numbers from an attribute (missing: ``default``); a malformed one is ``default`` too."""
    if text is None:
        return (default,) * count
    try:
        values = tuple(float(t) for t in text.split())
    except ValueError:
        return (default,) * count
    if len(values) == 1 and count == 3:  # scale="2": the same for every axis
        values = values * 3
    return values if len(values) == count else (default,) * count


def resolve_filename(
    filename: str, source: VisualSource, roots: list[Path] | None = None, found: dict | None = None
) -> Path | None:
    """The mesh file ``filename`` names (see the module docstring), or ``None`` if it is not there.

    ``found``: the package folders found so far, by name (a package is looked for once per URDF).
    """
    base = source.path.resolve().parent if source.path is not None else Path.cwd()
    match = _PACKAGE.match(filename) or _FIND.match(filename)
    if match:
        roots = roots if roots is not None else _roots(source)
        found = {} if found is None else found
        pkg = match.group(1)
        if pkg not in found:
            try:
                found[pkg] = xacro.find_package(pkg, roots, source.path or base / "model.urdf")
            except JacserveError:
                found[pkg] = None
        if found[pkg] is None:
            return None
        path = found[pkg] / match.group(2)
    elif filename.startswith("file://"):
        path = Path(filename[len("file://") :])
    else:
        path = Path(filename).expanduser()
        path = path if path.is_absolute() else base / path
    return path if path.is_file() else None


def _roots(source: VisualSource) -> list[Path]:
    """The package folders, in order: ``--package-path``, ``ROS_PACKAGE_PATH``, the model's own."""
    try:
        roots = xacro.package_roots(source.package_paths)
    except JacserveError:  # a --package-path that is not a folder: the model's loading refused it
        roots = []
    return roots + [d for d in source.package_dirs if d not in roots]


def _geometry(link: str, origin: np.ndarray, geometry, source: VisualSource, roots, found) -> Visual | None:
    """The :class:`Visual` of one ``<geometry>`` element (``None``: none, or an unknown shape)."""
    for shape in geometry:
        tag = shape.tag
        if tag == "mesh":
            name = shape.get("filename") or ""
            scale = _numbers(shape.get("scale"), 3, 1.0)
            path = resolve_filename(name, source, roots, found) if name else None
            if path is not None and path.suffix.lower() not in MESH_SUFFIXES:
                path = None
            return Visual(link, "mesh", origin, (), name, scale, path)  # type: ignore[arg-type]
        if tag == "box":
            return Visual(link, "box", origin, _numbers(shape.get("size"), 3, 0.0))
        if tag == "cylinder":
            size = (_numbers(shape.get("radius"), 1, 0.0)[0], _numbers(shape.get("length"), 1, 0.0)[0])
            return Visual(link, "cylinder", origin, size)
        if tag == "sphere":
            return Visual(link, "sphere", origin, _numbers(shape.get("radius"), 1, 0.0))
    return None


def read_visuals(source: VisualSource, links: Iterable[str] | None = None) -> list[Visual]:
    """Every ``<visual>`` of the URDF's links (of ``links`` only, when given), in document order.

    A URDF that does not parse has no visuals here (the model loaded from it was checked already).
    """
    from defusedxml import ElementTree

    try:
        root = ElementTree.fromstring(source.text)
    except Exception:  # refused or malformed XML: nothing to draw
        return []
    wanted = None if links is None else set(links)
    roots = _roots(source)
    found: dict[str, Path | None] = {}
    out: list[Visual] = []
    for link in root.findall("link"):
        name = link.get("name")
        if not name or (wanted is not None and name not in wanted):
            continue
        for visual in link.findall("visual"):
            el = visual.find("origin")
            origin = origin_matrix(
                _numbers(el.get("xyz") if el is not None else None, 3, 0.0),
                _numbers(el.get("rpy") if el is not None else None, 3, 0.0),
            )
            geometry = visual.find("geometry")
            shape = None if geometry is None else _geometry(name, origin, geometry, source, roots, found)
            if shape is not None:
                out.append(shape)
    return out
