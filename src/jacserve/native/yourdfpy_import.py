"""yourdfpy, imported without trimesh's package: the native parser's start-up (issue 25 item 4).

yourdfpy's ``urdf`` module imports ``trimesh`` and ``trimesh.transformations`` at its top, and
trimesh's ``__init__`` pulls in SciPy's spatial package and networkx: about 0.8 s and 80 MB before
the first URDF is read. Reading a URDF with ``load_meshes=False`` and ``build_scene_graph=False``
(what :func:`.chain.parse` does) uses ``trimesh.transformations.compose_matrix`` alone (each
``<origin>``), and ``trimesh`` itself only in type annotations read at import.

:func:`import_yourdfpy` therefore imports yourdfpy with a stand-in for the ``trimesh`` package in
``sys.modules``: it has the real package's folder as its ``__path__``, so ``trimesh.transformations``
(and the three small modules it imports: ``typed``, ``util``, ``iteration``) load from trimesh's own
files, but trimesh's ``__init__`` does not run. Once yourdfpy is imported, the stand-in and those
modules leave ``sys.modules``, so any later ``import trimesh`` (by jacserve or anyone) gets the real
package, whole. yourdfpy keeps its ``transformations`` module; a name it reads from the stand-in
later (its mesh and scene-graph functions) comes from the real trimesh, imported then: those
functions keep working, at trimesh's cost, when someone calls them.

Where trimesh or yourdfpy is already imported, or yourdfpy cannot be imported this way, it is
imported as usual: the module is the same either way.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import threading
import types

__all__ = ["import_yourdfpy"]

_LOCK = threading.Lock()


class _Deferred(types.ModuleType):
    """The ``trimesh`` stand-in: placeholders while yourdfpy imports, then the real package's names."""

    def __init__(self, name: str, path: list[str], state: dict[str, bool]) -> None:
        super().__init__(name)
        self.__path__ = path
        self._jacserve_state = state  # {"importing": bool}, which import_yourdfpy updates

    def __getattr__(self, attr: str):
        # Only called for names the stand-in does not hold itself (its submodules it does hold).
        if attr.startswith("__") and attr.endswith("__"):
            raise AttributeError(attr)
        if self.__dict__["_jacserve_state"]["importing"]:
            return f"{self.__name__}.{attr}"  # an annotation, evaluated at yourdfpy's import
        return getattr(importlib.import_module(self.__name__), attr)


def import_yourdfpy() -> types.ModuleType:
    """The ``yourdfpy`` module, imported without running trimesh's ``__init__`` (module docstring)."""
    with _LOCK:
        if "yourdfpy" in sys.modules or "trimesh" in sys.modules:
            return importlib.import_module("yourdfpy")
        spec = importlib.util.find_spec("trimesh")  # a top-level name: found, not imported
        if spec is None or not spec.submodule_search_locations:
            return importlib.import_module("yourdfpy")  # yourdfpy's own error, as usual
        before = set(sys.modules)
        state = {"importing": True}
        stand_in = _Deferred("trimesh", list(spec.submodule_search_locations), state)
        sys.modules["trimesh"] = stand_in
        try:
            return importlib.import_module("yourdfpy")
        except Exception:  # a yourdfpy that uses trimesh at import: imported as usual below
            for name in set(sys.modules) - before:
                if name == "yourdfpy" or name.startswith("yourdfpy."):
                    del sys.modules[name]
        finally:
            state["importing"] = False
            for name in set(sys.modules) - before:
                if name == "trimesh" or name.startswith("trimesh."):
                    del sys.modules[name]
    return importlib.import_module("yourdfpy")
