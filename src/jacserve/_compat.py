"""Old module paths, kept working: ``import jacserve.spatial`` still finds :mod:`jacserve.core.spatial`.

jacserve 0.1 was a flat package; its modules now live in layers (``docs/architecture.md``). Scripts
and notebooks written against the flat names keep working: a meta-path finder answers each old name
in :data:`MOVED` with the module that now holds it (the same module object, so ``isinstance`` checks
and monkeypatching behave exactly as before). New code imports the layered names.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys

__all__ = ["MOVED", "MOVED_NAMES", "install"]

#: Old module name -> the module that holds it now.
MOVED: dict[str, str] = {
    "jacserve.conventions": "jacserve.core.conventions",
    "jacserve.spatial": "jacserve.core.spatial",
    "jacserve.errors": "jacserve.core.errors",
    "jacserve.results": "jacserve.core.results",
    "jacserve.urdf": "jacserve.model.urdf",
    "jacserve.registry": "jacserve.model.registry",
    "jacserve.state": "jacserve.kinematics.state",
    "jacserve.forms": "jacserve.kinematics.jacobian",
    "jacserve.fast": "jacserve.kinematics.fast",
    "jacserve.velocity": "jacserve.analysis.velocity",
    "jacserve.statics": "jacserve.analysis.statics",
    "jacserve.singularity": "jacserve.analysis.singularity",
    "jacserve.sweep": "jacserve.analysis.sweep",
    "jacserve.analyze": "jacserve.usecases.analyze",
    "jacserve.crosscheck": "jacserve.verify.crosscheck",
    "jacserve.bench": "jacserve.cli.bench",
    "jacserve.render": "jacserve.present.text",
    "jacserve.plots": "jacserve.present.plots",
    "jacserve.report": "jacserve.present.report",
}

#: Names an old module held that live in another module now: old module -> {name: its module}.
#: They are set on the module when it is imported by its old name (the flat ``jacserve.singularity``
#: held the search, now :mod:`jacserve.analysis.scan`, which itself imports the singularity module).
MOVED_NAMES: dict[str, dict[str, str]] = {
    "jacserve.singularity": {
        "joint_sweep": "jacserve.analysis.scan",
        "nearest_along_joints": "jacserve.analysis.scan",
        "refine": "jacserve.analysis.scan",
        "scan": "jacserve.analysis.scan",
    },
}


class _MovedFinder:
    """Finds an old name and loads it as the new module itself.

    A meta-path finder and loader by its methods (``find_spec``; ``create_module`` and
    ``exec_module``), as the import system asks of one; not derived from :mod:`importlib.abc`, whose
    import (importlib.resources, tempfile, shutil, random) would cost every command's start-up.
    """

    def find_spec(self, fullname, path=None, target=None):
        """A spec for the old names only; every other import is left to the usual finders."""
        if fullname in MOVED:
            return importlib.util.spec_from_loader(fullname, self)
        return None

    def create_module(self, spec):
        """The new module (imported now), not a new empty one."""
        module = importlib.import_module(MOVED[spec.name])
        for name, holder in MOVED_NAMES.get(spec.name, {}).items():
            setattr(module, name, getattr(importlib.import_module(holder), name))
        self._own_spec = module.__spec__
        return module

    def exec_module(self, module) -> None:
        """Nothing to run; undo the import system's overwrite of the module's own ``__spec__``."""
        module.__spec__ = self._own_spec


def install() -> None:
    """Put the finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _MovedFinder) for f in sys.meta_path):
        sys.meta_path.append(_MovedFinder())
