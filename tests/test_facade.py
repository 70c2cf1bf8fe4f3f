"""The Robot facade and the package's public names: requests resolved by value, old paths kept."""

from __future__ import annotations

import subprocess
import sys

import numpy as np

from helpers import assert_close


def test_jacobian_matrix_sees_rows_changed_in_place(robot):
    r = robot("ur5")
    q = np.array([0.1, -1.0, 1.2, -0.3, 0.8, 0.2])
    full = r.jacobian(q).matrix  # conventional [v; w]: rows vx vy vz wx wy wz
    rows = ["vx", "vy"]
    assert_close(r.jacobian_matrix(q, rows=rows), full[[0, 1]], 0.0)
    rows[:] = ["wz", "vz"]  # the same list object, new contents
    assert_close(r.jacobian_matrix(q, rows=rows), full[[5, 2]], 0.0)
    rows.append("wx")
    assert_close(r.jacobian_matrix(q, rows=rows), full[[5, 2, 3]], 0.0)


def test_submodules_by_their_old_names_after_a_bare_import():
    code = (
        "import jacserve\n"
        "assert callable(jacserve.crosscheck.check) and callable(jacserve.sweep.run_sweep)\n"
        "assert jacserve.native.NativeModel and jacserve.spatial.twist_transform\n"
        "import jacserve.forms, jacserve.fast, jacserve.singularity\n"
        "from jacserve.singularity import scan\n"
        "from jacserve.analysis.scan import scan as new_scan\n"
        "assert scan is new_scan and jacserve.forms is jacserve.kinematics.jacobian\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "ok", out.stderr[-2000:]


def test_crosscheck_of_the_readme_runs_on_a_robot(robot):
    import jacserve

    report = jacserve.crosscheck.check(robot("planar-2r"), samples=2)
    assert report.passed and {q.name for q in report.quantities} >= {"fk", "jacobian_fd", "statics_rnea"}
