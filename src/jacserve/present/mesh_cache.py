"""A disk cache of a model's simplified, merged link meshes, so that only the first drawing reads files.

:func:`jacserve.present.meshes.arm_meshes` reads every mesh file (trimesh, pycollada for DAE: about a
second to import, more to read) and simplifies each link's meshes. The result — each link's vertices
[m] in the link's own frame (float32) and its triangles (uint16, or uint32 past 65535 vertices),
before any placement at q — is kept here as one ``.npz`` per model, so that the next drawing of the
same model reads one small file and never imports trimesh.

Where: ``$JACSERVE_CACHE_DIR/meshes`` if ``JACSERVE_CACHE_DIR`` is set, else
``$XDG_CACHE_HOME/jacserve/meshes``, else ``~/.cache/jacserve/meshes``. Deleting the folder clears
it; ``JACSERVE_CACHE_DIR=`` set to a folder of its own keeps a run apart.

The key (:func:`cache_key`) is a SHA-256 over everything that changes the result: the format version
:data:`FORMAT`, the triangle budget, and each visual in the URDF's order — its link, kind, origin
(the 4×4's bytes), size, scale, file name as written, resolved path, and that file's size [bytes] and
modification time [ns]. Touching or replacing a mesh file, or editing the URDF's visuals, gives a new
key. An entry is written to a temporary file in the folder and renamed into place
(:func:`os.replace`), so a reader never sees half a file; it is read with ``allow_pickle=False``.
An entry that is corrupt or unreadable counts as absent (it is rebuilt and rewritten); a folder that
cannot be created or written means no cache, said once on the ``jacserve.present`` debug log.
"""

from __future__ import annotations

import hashlib
import logging
import os
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from ..model.visuals import Visual

__all__ = ["FORMAT", "cache_dir", "cache_key", "load", "store"]

#: The entry format's version: part of every key, so a change of layout or algorithm starts afresh.
FORMAT = 1
_log = logging.getLogger("jacserve.present")
_said = {"unwritable": False}


def cache_dir() -> Path | None:
    """The mesh cache's folder (not created here), or ``None`` when no home or cache folder is known."""
    root = os.environ.get("JACSERVE_CACHE_DIR", "").strip()
    if root:
        return Path(root).expanduser() / "meshes"
    xdg = os.environ.get("XDG_CACHE_HOME", "").strip()
    if xdg and os.path.isabs(xdg):
        return Path(xdg) / "jacserve" / "meshes"
    try:
        return Path.home() / ".cache" / "jacserve" / "meshes"
    except (RuntimeError, KeyError):  # no home directory
        return None


def cache_key(visuals: Iterable[Visual], max_faces: int) -> str | None:
    """The entry's key (hex SHA-256), or ``None`` when a mesh file cannot be looked at (no caching)."""
    h = hashlib.sha256(f"jacserve-meshes {FORMAT} {int(max_faces)}\n".encode())
    for v in visuals:
        h.update(repr((v.link, v.kind, v.size, v.scale, v.filename)).encode())
        h.update(np.ascontiguousarray(v.origin, dtype=float).tobytes())
        if v.path is not None:
            try:
                resolved = v.path.resolve()
                st = resolved.stat()
            except OSError:
                return None
            h.update(repr((str(resolved), st.st_size, st.st_mtime_ns)).encode())
        h.update(b"\n")
    return h.hexdigest()


def _entry(key: str) -> Path | None:
    folder = cache_dir()
    return None if folder is None else folder / f"{key}.npz"


def load(key: str) -> list[tuple[str, np.ndarray, np.ndarray]] | None:
    """The entry's ``(link, vertices, faces)`` per link, or ``None`` when absent, corrupt or unreadable."""
    path = _entry(key)
    if path is None:
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z["key"][()]) != key:
                return None
            links = [str(s) for s in z["links"]]
            parts = []
            for i, link in enumerate(links):
                V, F = z[f"v{i}"], z[f"f{i}"]
                ok = V.dtype == np.float32 and V.ndim == 2 and V.shape[1] == 3 and np.isfinite(V).all()
                ok = ok and F.dtype in (np.uint16, np.uint32) and F.ndim == 2 and F.shape[1] == 3
                if not ok or (F.size and int(F.max()) >= len(V)):
                    return None
                parts.append((link, V, F))
            return parts
    except Exception:  # missing, truncated, not a zip, wrong arrays: rebuilt by the caller
        return None


def store(key: str, parts: Sequence[tuple[str, np.ndarray, np.ndarray]]) -> bool:
    """Write the entry atomically (temporary file, then :func:`os.replace`); ``False`` if it cannot be."""
    path = _entry(key)
    if path is None:
        return False
    links = np.array([p[0] for p in parts], dtype=str)
    arrays: dict[str, np.ndarray] = {"key": np.array(key), "links": links}
    for i, (_, V, F) in enumerate(parts):
        arrays[f"v{i}"], arrays[f"f{i}"] = V, F
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".npz")
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
        os.replace(tmp, path)
        return True
    except OSError as exc:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
        if not _said["unwritable"]:
            _said["unwritable"] = True
            _log.debug("mesh cache not written (%s): %s", path.parent, exc)
        return False
