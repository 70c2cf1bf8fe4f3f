"""Build hook: compile jacserve's one C extension, the single Jacobian call's hot path.

``src/jacserve/kinematics/_singlecall.c`` (see :mod:`jacserve.kinematics.single`) is compiled with the
C compiler that built this Python (``sysconfig``'s ``LDSHARED``: gcc or clang; the environment's
``LDSHARED``, or ``CC`` in its place, and ``CFLAGS`` / ``LDFLAGS`` override it, as for setuptools)
against Python's and NumPy's headers, into ``src/jacserve/kinematics/_singlecall<EXT_SUFFIX>``: in
place, so an editable install imports it from the source tree, and into the wheel for a regular one
(then tagged for this platform). Without a working compiler the package installs as pure Python
(pip shows the hook's message with ``-v``; ``jacserve.kinematics.single.EXTENSION`` says why at run
time) and any module left from an earlier build is removed, so that an editable install never
imports a stale one; the library then takes the same calls' Python path (same numbers, slower).

``python hatch_build.py`` recompiles it in place by hand (after editing the C source).
"""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
import sysconfig
from pathlib import Path

SOURCE = Path("src/jacserve/kinematics/_singlecall.c")

try:
    from hatchling.builders.hooks.plugin.interface import BuildHookInterface
except ImportError:  # run as a script, outside a build
    BuildHookInterface = object


def compile_extension(root: Path) -> Path:
    """Compile the extension next to its source; its path. ``RuntimeError`` saying why it failed."""
    import numpy  # a build requirement (pyproject.toml): its headers

    source = root / SOURCE
    target = source.with_name("_singlecall" + sysconfig.get_config_var("EXT_SUFFIX"))
    target.unlink(missing_ok=True)  # never an older build in place of this one, whatever happens next
    driver = _linker()
    partial = target.with_name(target.name + ".part")
    command = [
        *driver,
        *shlex.split(sysconfig.get_config_var("CCSHARED") or ""),
        "-O2",
        "-Wall",
        *shlex.split(os.environ.get("CFLAGS", "")),
        f"-I{sysconfig.get_paths()['include']}",
        f"-I{numpy.get_include()}",
        str(source),
        "-o",
        str(partial),
        *shlex.split(os.environ.get("LDFLAGS", "")),
    ]
    try:
        run = subprocess.run(command, capture_output=True, text=True, timeout=300)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise RuntimeError(f"{command[0]}: {exc}") from exc
    if run.returncode != 0:
        partial.unlink(missing_ok=True)
        raise RuntimeError(f"{shlex.join(command)} failed:\n{run.stderr.strip()}")
    os.replace(partial, target)  # never a half-written module in place
    return target


def _linker() -> list[str]:
    """The command that compiles and links a shared module: ``LDSHARED`` (environment, then sysconfig).

    ``CC`` in the environment replaces sysconfig's compiler in sysconfig's ``LDSHARED`` (its flags kept:
    ``-shared``, or ``-bundle -undefined dynamic_lookup`` on macOS).
    """
    if os.environ.get("LDSHARED"):
        return shlex.split(os.environ["LDSHARED"])
    ldshared = shlex.split(sysconfig.get_config_var("LDSHARED") or "")
    if not ldshared:
        raise RuntimeError("this Python names no C compiler (sysconfig LDSHARED); set CC or LDSHARED")
    if os.environ.get("CC"):
        ldshared = [*shlex.split(os.environ["CC"]), *ldshared[1:]]
    return ldshared


class SingleCallBuildHook(BuildHookInterface):
    """hatchling's custom build hook (``[tool.hatch.build.targets.wheel.hooks.custom]``)."""

    PLUGIN_NAME = "custom"

    def initialize(self, version: str, build_data: dict) -> None:
        """Compile before the wheel (or editable wheel) is assembled; carry the module in a wheel."""
        root = Path(self.root)
        try:
            target = compile_extension(root)
        except Exception as exc:  # any failure leaves a working pure-Python install
            print(
                f"jacserve: the C extension was not built ({exc}); single Jacobian calls take the "
                "Python path (same numbers, slower)",
                file=sys.stderr,
            )
            return
        build_data["pure_python"] = False
        build_data["infer_tag"] = True
        if version != "editable":  # an editable install imports it from the source tree
            build_data["force_include"][str(target)] = f"jacserve/kinematics/{target.name}"


if __name__ == "__main__":
    print(compile_extension(Path(__file__).resolve().parent))
