"""The native parser imports yourdfpy without trimesh's package (issue 25 item 4: analyze's start-up).

Each check runs in a fresh interpreter, since what matters is what a process imports: the cross-check
of ``jacserve analyze`` loads neither trimesh's package nor networkx; the native trees read that way
equal those read with yourdfpy imported as usual (trimesh imported first); and afterwards trimesh
imports whole, and yourdfpy's scene graph (which needs it) still works and agrees.
"""

from __future__ import annotations

import json
import subprocess
import sys

from helpers import BUNDLED

MODELS = (*BUNDLED, "ur5", "panda")


def _run(code: str, *argv: str) -> dict:
    done = subprocess.run(
        [sys.executable, "-c", code, *argv], capture_output=True, text=True, timeout=180, check=False
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1])


_ANALYZE = """
import json, sys
from jacserve.cli.main import main
code = main(["analyze", "planar-2r", "--q", "0.3,0.9", "--json"])
print(json.dumps({"code": code, "modules": sorted(sys.modules)}))
"""


def test_analyze_cross_checks_without_importing_trimesh_or_networkx():
    found = _run(_ANALYZE)
    modules = set(found["modules"])
    assert found["code"] == 0  # verified: the native path ran
    assert {"yourdfpy", "jacserve.native"} <= modules
    assert not {m for m in modules if m.split(".")[0] in ("trimesh", "networkx")}


_TREES = """
import json, sys
if sys.argv[1] == "usual":
    import trimesh  # imported first: yourdfpy is then imported as usual
import jacserve
from jacserve.native.chain import parse
trees = {}
for name in sys.argv[2:]:
    t = parse(jacserve.load(name).urdf.xml)
    trees[name] = {
        "root": t.root,
        "columns": list(t.columns),
        "limits": [[None if x != x else x for x in row] for row in t.limits.tolist()],
        "joints": [
            [j.name, j.kind, j.urdf_type, j.parent, j.child, j.R_origin.tolist(), j.p_origin.tolist(),
             j.axis.tolist(), j.source, j.multiplier, j.offset]
            for j in t.joints
        ],
    }
print(json.dumps({"trees": trees, "trimesh": "trimesh.base" in sys.modules}))
"""


def test_the_native_trees_equal_those_of_yourdfpy_imported_as_usual():
    usual = _run(_TREES, "usual", *MODELS)
    light = _run(_TREES, "light", *MODELS)
    assert usual["trimesh"] and not light["trimesh"]
    assert light["trees"] == usual["trees"]  # bit for bit: the same parser, the same numbers


_AFTER = """
import io, json, sys
import numpy as np
import jacserve
from jacserve.native import NativeModel
xml = jacserve.load("ur5").urdf.xml
native = NativeModel(xml)
import trimesh, yourdfpy  # now the real package, whole
urdf = yourdfpy.URDF.load(io.BytesIO(xml.encode()), build_scene_graph=True, load_meshes=False,
                          build_collision_scene_graph=False, load_collision_meshes=False)
q = np.array([0.1, -1.0, 1.2, -0.3, 0.8, 0.2])
urdf.update_cfg(q)
R, p = native.poses(q)["tool0"]
T = urdf.get_transform("tool0")
print(json.dumps({"real": hasattr(trimesh, "Trimesh") and "trimesh.base" in sys.modules,
                  "same_scene_class": yourdfpy.urdf.trimesh.Scene is trimesh.Scene,
                  "error": float(max(np.max(np.abs(T[:3, :3] - R)), np.max(np.abs(T[:3, 3] - p))))}))
"""


def test_trimesh_imports_whole_afterwards_and_yourdfpys_scene_graph_agrees():
    found = _run(_AFTER)
    assert found["real"] and found["same_scene_class"]
    assert found["error"] < 1e-12  # yourdfpy's own forward kinematics (trimesh's transforms) vs native
