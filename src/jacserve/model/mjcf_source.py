"""MJCF text as one safe element tree: parsed under caps, includes expanded under the model's folder.

MuJoCo's own reader follows ``<include file="…">`` and reads mesh, texture, height-field and skin
files; Pinocchio's MJCF reader ignores ``<include>``. jacserve expands includes itself, before
anything reads the model, and refuses in one line what would read a file outside the model's
folder:

* every document (the model and each included file) is parsed with ``defusedxml`` (no DOCTYPE,
  no entities, no external references); the bytes of all of them together are under the
  :class:`~jacserve.model.urdf.ParseLimits` byte cap, at most :data:`MAX_INCLUDES` files are
  included, nested at most :data:`MAX_INCLUDE_DEPTH` deep, each once (as MuJoCo requires);
* an include's ``file`` is relative to the folder of the *main* model file (MuJoCo's rule, nested
  includes too); an absolute path, or one that leaves that folder (``../x.xml``, a symbolic link
  pointing outside), is refused;
* the ``file`` of each asset (``<mesh>``, ``<texture>``, ``<hfield>``, ``<skin>``, ``<model>``)
  must lie under the folder too, below ``<compiler meshdir|texturedir|assetdir>``; loading never
  opens it (geometry is dropped, as for a URDF), the rule is checked for whoever draws it;
* an upload (no folder: the service) may reference no file at all: an ``<include>`` or an asset
  ``file`` is refused.
"""

from __future__ import annotations

import re
from pathlib import Path
from xml.etree.ElementTree import Element

from ..core.errors import MJCFError
from .safe_xml import parse_untrusted
from .urdf import ParseLimits

__all__ = ["ASSET_TAGS", "MAX_INCLUDES", "MAX_INCLUDE_DEPTH", "is_mjcf", "parse"]

#: Most files one model may include (directly and through nested includes).
MAX_INCLUDES = 100
#: Deepest nesting of includes (an include in an included file is depth 2).
MAX_INCLUDE_DEPTH = 8
#: Asset elements whose ``file`` attribute names a file to read, and the compiler folder it is under.
ASSET_TAGS = {"mesh": "meshdir", "skin": "meshdir", "texture": "texturedir", "hfield": "assetdir"}
#: How far into a model text its first element is looked for [bytes].
_SNIFF_BYTES = 65536


def _quoted(name: str | None) -> str:
    """A file name as messages quote it: its repr, cut to 80 characters (a name may be megabytes long)."""
    return repr(name) if name is None or len(name) <= 80 else f"{name[:80]!r}…"


def is_mjcf(data: str | bytes) -> bool:
    """Whether a model text is MJCF: its first element is ``<mujoco>``.

    Scanned once, left to right, over the first :data:`_SNIFF_BYTES` bytes: a byte-order mark,
    white space, the XML declaration, comments and a DOCTYPE are skipped (no regular expression:
    one with repeated lazy comment groups backtracks for minutes on a URDF full of comments).
    """
    head = data[:_SNIFF_BYTES]
    if isinstance(head, str):
        head = head.encode("utf-8", errors="replace")
    k = 3 if head.startswith(b"\xef\xbb\xbf") else 0
    while True:
        while k < len(head) and head[k : k + 1].isspace():
            k += 1
        if head.startswith(b"<?", k):
            end, closing = head.find(b"?>", k), 2
        elif head.startswith(b"<!--", k):
            end, closing = head.find(b"-->", k + 4), 3
        elif head.startswith(b"<!DOCTYPE", k):
            bracket, end, closing = head.find(b"[", k), head.find(b">", k), 1
            if 0 <= bracket < end:  # an internal subset: up to its closing "]>"
                end = head.find(b"]", bracket)
                end = head.find(b">", end) if end >= 0 else -1
        else:
            break
        if end < 0:
            return False
        k = end + closing
    tag = head[k : k + 8]
    return tag.startswith(b"<mujoco") and (len(tag) == 7 or tag[7:8] in b" \t\r\n>/")


def _document(data: bytes, source: str, roots: tuple[str, ...] = ("mujoco",)) -> Element:
    """One MJCF document, parsed safely; its root must be one of ``roots``."""
    root = parse_untrusted(data, source, "an MJCF model", MJCFError)
    if root.tag not in roots:
        raise MJCFError(
            f"{source}: the root element is <{root.tag[:80]}>, an MJCF file needs <{'> or <'.join(roots)}>"
        )
    return root


def _inside(folder: Path, name: str, what: str, source: str) -> Path:
    """``folder / name``, refused unless it is a relative path that stays under ``folder``."""
    if not name.strip():
        raise MJCFError(f"{source}: {what} is empty")
    path = Path(name)
    if path.is_absolute() or name.startswith(("/", "\\")) or re.match(r"^[A-Za-z]:", name):
        raise MJCFError(
            f"{source}: {what} {_quoted(name)} is an absolute path; files are read only under the "
            f"model's folder {folder}, by relative paths"
        )
    base = folder.resolve()
    target = (base / path).resolve()
    if not target.is_relative_to(base):
        raise MJCFError(
            f"{source}: {what} {_quoted(name)} lies outside the model's folder {folder}; files are "
            "read only under it"
        )
    return target


class _Expander:
    """Replaces each ``<include>`` by the children of the file it names (under the caps)."""

    def __init__(self, folder: Path | None, limits: ParseLimits, source: str, size: int) -> None:
        self.folder, self.limits, self.source = folder, limits, source
        self.total = size
        self.seen: set[Path] = set()

    def expand(self, parent: Element, depth: int) -> None:
        stack = [parent]
        while stack:
            el = stack.pop()
            k = 0
            while k < len(el):
                child = el[k]
                if child.tag == "include":
                    inserted = self._included(child, depth)
                    el[k : k + 1] = inserted
                    k += len(inserted)
                    continue
                stack.append(child)
                k += 1

    def _included(self, el: Element, depth: int) -> list[Element]:
        name = el.get("file")
        if self.folder is None:
            raise MJCFError(
                f"{self.source}: <include file={_quoted(name)}> is not allowed in an uploaded MJCF model; "
                "upload one self-contained file (locally, includes under the model's folder are read)"
            )
        if name is None:
            raise MJCFError(f"{self.source}: an <include> has no file attribute")
        if depth >= MAX_INCLUDE_DEPTH:
            raise MJCFError(f"{self.source}: includes nested deeper than {MAX_INCLUDE_DEPTH}")
        path = _inside(self.folder, name, "<include> file", self.source)
        if path in self.seen:
            raise MJCFError(
                f"{self.source}: {_quoted(name)} is included twice; MuJoCo includes each file once"
            )
        self.seen.add(path)
        if len(self.seen) > MAX_INCLUDES:
            raise MJCFError(f"{self.source}: more than {MAX_INCLUDES} included files")
        try:
            with path.open("rb") as stream:  # no more than the cap leaves (the file may be huge)
                data = stream.read(self.limits.max_bytes - self.total + 1)
        except OSError as exc:
            raise MJCFError(
                f"{self.source}: cannot read included file {_quoted(name)}: {exc.strerror}"
            ) from None
        self.total += len(data)
        if self.total > self.limits.max_bytes:
            raise MJCFError(
                f"{self.source}: the model and its includes are over the {self.limits.max_bytes}-byte "
                f"limit (reading {_quoted(name)})"
            )
        # an included file's root only wraps what it adds: <mujoco>, or the older <mujocoinclude>
        root = _document(data, f"{self.source} (included {_quoted(name)})", ("mujoco", "mujocoinclude"))
        self.expand(root, depth + 1)
        return list(root)


def _check_assets(root: Element, folder: Path | None, source: str) -> None:
    """Each asset ``file`` under the model's folder (below the compiler's directories); none for uploads."""
    dirs: dict[str, str] = {}
    for compiler in root.iter("compiler"):
        for key in ("meshdir", "texturedir", "assetdir"):
            if compiler.get(key) is not None:
                dirs[key] = compiler.get(key)
    for el in root.iter():
        name = el.get("file") if isinstance(el.tag, str) else None
        if name is None:
            continue
        what = f"<{el.tag[:80]}> file"
        if folder is None:
            raise MJCFError(
                f"{source}: {what[:-5]} names file {_quoted(name)}; an uploaded MJCF model may reference no "
                "file (meshes, textures, includes): upload one self-contained file without assets"
            )
        key = ASSET_TAGS.get(el.tag, "assetdir")
        key = key if dirs.get(key) else "assetdir"
        sub = dirs.get(key) or ""
        if sub:
            _inside(folder, sub, f"<compiler {key}>", source)  # an absolute or outside directory
        _inside(folder, str(Path(sub, name)) if sub else name, what, source)


def parse(
    data: str | bytes, *, source: str, folder: Path | None, limits: ParseLimits | None = None
) -> Element:
    """The MJCF model as one tree, includes expanded (see the module docstring).

    Args:
        data: the main model's text (untrusted).
        source: how to name it in messages.
        folder: the folder files may be read under (the main file's); ``None`` for an upload,
            which may reference no file.
        limits: the byte cap (and the caps the caller applies to the tree).

    Raises:
        MJCFError: unsafe or malformed XML, a file outside the folder, too many or too large includes.
    """
    limits = limits or ParseLimits()
    raw = data.encode() if isinstance(data, str) else bytes(data)
    if len(raw) > limits.max_bytes:
        raise MJCFError(f"{source}: MJCF is {len(raw)} bytes, over the {limits.max_bytes}-byte limit")
    root = _document(raw, source)
    _Expander(folder, limits, source, len(raw)).expand(root, 0)
    _check_assets(root, folder, source)
    return root
