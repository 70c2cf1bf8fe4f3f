r"""xacro models: a ``.xacro`` file expanded to URDF text by the maintained ``xacro`` package (PyPI).

CLI and Python only, never over HTTP: expanding xacro reads files (includes, YAML) and the
environment, and evaluates the file's expressions. The expansion is xacro's own (macros,
properties, conditionals, includes, ``$(arg)``); jacserve supplies

* the arguments: ``name:=value`` strings (``--xacro-arg``) or a mapping, as ``$(arg name)``;
* the packages, for ``$(find PKG)`` and ``package://PKG/…`` (in include file names; meshes are
  dropped when the URDF is canonicalised, :mod:`jacserve.model.urdf`): PKG is looked for under each
  package path in turn — the ``package_paths`` given (``--package-path``), then the entries of
  ``ROS_PACKAGE_PATH`` — as a folder holding a ``package.xml`` whose ``<name>`` is PKG (searched
  :data:`SEARCH_DEPTH` levels deep), else a folder named PKG; then, walking up from the xacro
  file, a folder holding a ``package.xml`` that names PKG, else one named PKG.

A bad xacro (a syntax error, an undefined property or argument, a package that cannot be found,
a missing include) is one :class:`~jacserve.core.errors.URDFError` line naming the file and the problem.
What xacro prints while expanding (deprecation warnings and the like) is passed on to stderr
prefixed ``xacro:``, never to stdout.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import sys
import threading
import types
from collections.abc import Iterable, Mapping
from pathlib import Path

from ..core.errors import InputError, URDFError

__all__ = ["SEARCH_DEPTH", "expand", "find_package", "is_xacro", "package_roots", "parse_arguments"]

#: How many folder levels under a package path are searched for a ``package.xml``.
SEARCH_DEPTH = 4
_LOCK = threading.Lock()  # xacro keeps its state in module globals: one expansion at a time
_ARG = re.compile(r"^([A-Za-z_][\w.\-]*):=(.*)$", re.S)
_PACKAGE_URI = re.compile(r"^package://([^/]+)/?(.*)$")


def is_xacro(path: Path | str) -> bool:
    """Whether a MODEL path names a xacro file (``*.xacro``, e.g. ``arm.urdf.xacro``)."""
    return str(path).lower().endswith(".xacro")


def parse_arguments(args: Iterable[str] | Mapping[str, str] | None) -> dict[str, str]:
    """``name:=value`` strings (or a mapping) as xacro's argument mapping; a malformed one is an error."""
    if args is None:
        return {}
    if isinstance(args, Mapping):
        return {str(k): str(v) for k, v in args.items()}
    out = {}
    for arg in args:
        match = _ARG.match(str(arg))
        if match is None:
            raise InputError(f"a xacro argument is NAME:=VALUE, got {arg!r}", field="xacro_args")
        out[match.group(1)] = match.group(2)
    return out


def package_roots(package_paths: Iterable[str | Path] | None = None, environ=None) -> list[Path]:
    """The folders packages are looked for under: those given, then ``ROS_PACKAGE_PATH``'s entries."""
    environ = os.environ if environ is None else environ
    roots = [Path(p).expanduser() for p in package_paths or ()]
    missing = [str(p) for p in roots if not p.is_dir()]
    if missing:
        raise InputError(f"no such package path (a folder): {', '.join(missing)}", field="package_paths")
    roots += [Path(p).expanduser() for p in environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    return roots


def _package_name(folder: Path) -> str | None:
    """The ``<name>`` of ``folder/package.xml``, or ``None`` (none, or unreadable)."""
    manifest = folder / "package.xml"
    if not manifest.is_file():
        return None
    from xml.dom.minidom import parse  # on use: a plain URDF never looks for a package

    try:
        names = parse(str(manifest)).getElementsByTagName("name")
    except Exception:  # a broken manifest names nothing
        return None
    return names[0].firstChild.data.strip() if names and names[0].firstChild else None


def _under(root: Path, pkg: str) -> Path | None:
    """A folder under ``root`` whose package.xml names ``pkg``, else one named ``pkg``, else ``None``."""
    named = None
    level = [root]
    for _ in range(SEARCH_DEPTH + 1):
        below = []
        for folder in level:
            name = _package_name(folder)
            if name == pkg:
                return folder
            if named is None and folder.name == pkg:
                named = folder
            if name is not None:
                continue  # a package: its own folders hold no other package (as ROS searches)
            with contextlib.suppress(OSError):
                below += sorted(p for p in folder.iterdir() if p.is_dir() and not p.name.startswith("."))
        level = below
    return named


def find_package(pkg: str, roots: Iterable[Path], source: Path) -> Path:
    """The folder of package ``pkg`` (see the module docstring for the order).

    Raises:
        URDFError: not found; the message names the file, the package and where it looked.
    """
    roots = list(roots)
    for root in roots:
        hit = _under(root, pkg)
        if hit is not None:
            return hit.resolve()
    ancestors = list(Path(source).resolve().parents)
    for folder in ancestors:
        if _package_name(folder) == pkg:
            return folder
    for folder in ancestors:
        if folder.name == pkg:
            return folder
    looked = ", ".join(str(r) for r in roots) or "none given"
    raise URDFError(
        f"{source}: package {pkg!r} not found: no folder with a package.xml naming it, nor named it, "
        f"under the package paths ({looked}; add --package-path DIR or set ROS_PACKAGE_PATH), nor above "
        "the file"
    )


@contextlib.contextmanager
def _resolving(find):
    """Xacro's ``$(find PKG)`` and include file names ``package://PKG/…`` resolved by ``find``.

    xacro resolves ``$(find PKG)`` with ``ament_index_python.packages.get_package_share_directory``
    (ROS 2), imported when first needed: for the expansion, that module is one whose function is
    ``find`` (the real one, if installed, is put back afterwards). ``$(find PKG)`` itself goes
    through ``xacro.substitution_args._eval_find``, which another library may have replaced for the
    whole process (xacrodoc does on import, pulled in by roboticstoolbox, a bench peer): it is set
    to ``find`` for the expansion too, and put back afterwards.
    """
    import xacro
    from xacro import substitution_args

    names = ("ament_index_python", "ament_index_python.packages")
    saved = {name: sys.modules.get(name) for name in names}
    index = types.ModuleType(names[0])
    packages = types.ModuleType(names[1])
    packages.get_package_share_directory = find
    index.packages = packages
    original_abs = xacro.abs_filename_spec
    # xacro's own $(find) hook (private: absent in some future xacro, then left alone); another
    # library may have replaced it process-wide (xacrodoc does on import).
    original_find = getattr(substitution_args, "_eval_find", None)

    def abs_filename_spec(spec: str) -> str:
        match = _PACKAGE_URI.match(spec)
        if match:
            spec = os.path.join(find(match.group(1)), match.group(2))
        return original_abs(spec)

    sys.modules.update({names[0]: index, names[1]: packages})
    xacro.abs_filename_spec = abs_filename_spec
    if original_find is not None:
        substitution_args._eval_find = find
    try:
        yield
    finally:
        xacro.abs_filename_spec = original_abs
        # Put back only what is still ours: a hook someone installed meanwhile stays.
        if original_find is not None and substitution_args._eval_find is find:
            substitution_args._eval_find = original_find
        for name, module in saved.items():
            if module is None:
                sys.modules.pop(name, None)
            else:
                sys.modules[name] = module


def expand(
    path: str | Path,
    args: Iterable[str] | Mapping[str, str] | None = None,
    package_paths: Iterable[str | Path] | None = None,
    environ=None,
) -> str:
    """The URDF text of a xacro file, expanded by the ``xacro`` package.

    Args:
        path: the ``.xacro`` file.
        args: its arguments, ``name:=value`` strings or a mapping (``$(arg name)``).
        package_paths: folders to look for packages under, before ``ROS_PACKAGE_PATH``.
        environ: the environment to read ``ROS_PACKAGE_PATH`` from (default ``os.environ``).

    Raises:
        URDFError: one line naming the file and what is wrong with it.
    """
    source = Path(path).expanduser()
    mappings = parse_arguments(args)
    roots = package_roots(package_paths, environ)
    try:
        import xacro
    except ImportError:  # pragma: no cover - a base dependency
        raise URDFError(
            f"{source}: reading a .xacro model needs the xacro package (pip install xacro)"
        ) from None
    failures: list[URDFError] = []

    def find(pkg: str) -> str:
        try:
            return str(find_package(pkg, roots, source))
        except URDFError as exc:
            failures.append(exc)
            raise

    printed = io.StringIO()
    with _LOCK, _resolving(find), contextlib.redirect_stdout(printed), contextlib.redirect_stderr(printed):
        try:
            doc = xacro.process_file(str(source.resolve()), mappings=mappings)
            text = doc.toxml()
        except Exception as exc:  # xacro's own, XML, name and argument errors alike: one line
            if failures:
                raise failures[0] from None
            raise URDFError(f"{source}: xacro could not expand it: {_one_line(exc)}") from None
    _relay(printed.getvalue())
    return text


def _one_line(exc: BaseException) -> str:
    """Xacro's error as one line (an undefined argument says how to give it)."""
    cause = getattr(exc, "exc", None)  # XacroException wraps the original error
    if type(cause).__name__ == "ArgException":  # xacro names only the argument
        arg = " ".join(str(cause).split())
        return f"undefined argument {arg!r}: give it as --xacro-arg {arg}:=VALUE"
    name = type(exc).__name__
    message = " ".join(str(exc).split()) or name
    return message if name in ("XacroException", "ExpatError") else f"{name}: {message}"


def _relay(printed: str) -> None:
    """What xacro printed, on stderr, each line prefixed ``xacro:``."""
    for line in printed.splitlines():
        if line.strip():
            sys.stderr.write(f"xacro: {line.strip()}\n")
