"""benchmarks/pinocchio_versions.py without the network: its arguments, its report, its one-line errors.

The real run (a second virtual environment with Pinocchio 3.x from the package registry) is recorded in
benchmarks/results/pinocchio_versions.json and docs/pinocchio-versions.md, not run here. What is tested:
the argument parsing, the per-quantity report built from a fake ``jacserve regress --json`` document
(the expected worst errors are the fake's own numbers, picked here by hand), the text table, ``main``'s
exit codes and file, the time budget, and the declared Pinocchio range against the installed
Pinocchio's own metadata. Also the bundled models' folder in a wheel's layout, which the script's
other environment (a wheel install) needs.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from packaging.requirements import Requirement

import jacserve
from jacserve.core.errors import URDFError
from jacserve.model import registry
from test_jacobian_dot import MIMIC

ROOT = Path(__file__).resolve().parent.parent


def _script():
    spec = importlib.util.spec_from_file_location(
        "pinocchio_versions", ROOT / "benchmarks" / "pinocchio_versions.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


pv = _script()


def check(quantity, frame, error, tolerance, passed, configuration=0, label="seeded"):
    return {
        "quantity": quantity,
        "frame": frame,
        "max_error": error,
        "tolerance": tolerance,
        "passed": passed,
        "configuration": configuration,
        "q": [0.0, 0.0],
        "label": label,
        "max_abs_error": error,
        "unit": "m",
        "key": f"{frame}.{quantity}",
    }


FAKE = {
    "passed": False,
    "model": "planar-2r",
    "snapshot": "planar-2r.npz",
    "checks": [
        check("gravity", None, 0.0, 1e-8, True),
        check("jacobian", "tip", 2e-16, 1e-9, True, 3),
        check("jacobian", "elbow", 5e-10, 1e-9, True, 7, "corner"),  # the worst of the two
        check("pose", "tip", 3e-9, 1e-9, False, 11, "singular"),
        check("pose", "elbow", 1e-12, 1e-9, True, 2),
    ],
    "model_changes": None,
    "versions": {
        "snapshot": {"jacserve": "0.1.0", "pinocchio": "4.1.0", "numpy": "2.4.6", "python": "3.11.7"},
        "now": {"jacserve": "0.1.0", "pinocchio": "3.9.0", "numpy": "2.3.5", "python": "3.11.7"},
    },
    "notes": ["a note"],
}
GOLDEN = {
    "configurations": 10,
    "by_kind": {"seeded": 8, "neutral": 1, "corner": 1},
    "frames": ["tip", "elbow"],
}
ENVIRONMENT = {"pin": "3.9.0", "fixes": list(pv.OLD_PIN_FIXES), "jacserve": "0.1.0", "extension": "compiled"}


# ------------------------------------------------------------------------------------------ arguments
def test_defaults():
    args = pv.parse_args([])
    assert args.models == ("ur5", "panda", "planar-2r")
    assert args.pin == "pin>=3.4,<4"
    assert args.venv is None and args.samples is None and args.keep is None
    assert args.timeout > 0
    assert args.out == ROOT / "benchmarks" / "results" / "pinocchio_versions.json"


def test_options():
    args = pv.parse_args(
        [
            "--models",
            "ur5, ,planar-2r",
            "--pin",
            "pin==3.9.0",
            "--venv",
            "v",
            "--samples",
            "8",
            "--timeout",
            "60",
        ]
    )
    assert args.models == ("ur5", "planar-2r")
    assert args.pin == "pin==3.9.0"
    assert args.venv == Path("v") and args.samples == 8 and args.timeout == 60.0


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--models", " , "], "comma-separated list of models"),
        (["--pin", "numpy>=2"], "is not a spec of 'pin'"),
        (["--pin", "pin>>3"], "is not a requirement"),
        (["--timeout", "0"], "positive number of seconds"),
        (["--timeout", "nan"], "positive number of seconds"),
        (["--samples", "-3"], "positive whole number"),
        (["--bogus"], "unrecognized arguments"),
    ],
)
def test_bad_arguments_one_line(argv, says, capsys):
    with pytest.raises(SystemExit) as exit_:
        pv.parse_args(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("pinocchio_versions.py: error: ")
    assert says in err


def test_default_venv_per_spec_and_python(tmp_path):
    a = pv.default_venv("pin>=3.4,<4", cache=tmp_path)
    b = pv.default_venv("pin==3.9.0", cache=tmp_path)
    assert a.parent == b.parent == tmp_path / "jacserve" / "pinocchio-venvs"
    assert a != b
    assert a.name.endswith(f"-py{sys.version_info[0]}{sys.version_info[1]}")
    assert all(c.isalnum() or c in "._-" for c in a.name)


# ------------------------------------------------------------------------------------------ the report
def test_summarize_takes_each_quantitys_worst_check():
    summary = pv.summarize("planar-2r", FAKE, GOLDEN)
    rows = {row["quantity"]: row for row in summary["quantities"]}
    assert list(rows) == ["gravity", "jacobian", "pose"]  # the snapshot's order
    assert rows["jacobian"]["max_error"] == 5e-10 and rows["jacobian"]["frame"] == "elbow"
    assert rows["jacobian"]["configuration"] == 7 and rows["jacobian"]["label"] == "corner"
    assert rows["jacobian"]["passed"] and rows["jacobian"]["frames"] == 2
    assert rows["pose"]["max_error"] == 3e-9 and rows["pose"]["tolerance"] == 1e-9
    assert not rows["pose"]["passed"]
    assert rows["gravity"]["frame"] is None and rows["gravity"]["passed"]
    assert summary["failed"] == [
        {
            "quantity": "pose",
            "frame": "tip",
            "max_error": 3e-9,
            "tolerance": 1e-9,
            "configuration": 11,
            "label": "singular",
        }
    ]
    assert not summary["passed"] and summary["checks"] == 5 and summary["golden"] == GOLDEN


def test_nan_error_is_the_worst():
    nan = {
        **FAKE,
        "checks": [
            check("pose", "tip", 1e-12, 1e-9, True),
            check("pose", "elbow", float("nan"), 1e-9, False),
        ],
    }
    (row,) = pv.summarize("m", nan)["quantities"]
    assert row["frame"] == "elbow" and not row["passed"]


def test_report_and_table():
    passing = {**FAKE, "passed": True, "checks": FAKE["checks"][:3]}
    summaries = [pv.summarize("planar-2r", FAKE, GOLDEN), pv.summarize("ur5", passing)]
    report = pv.build_report("pin>=3.4,<4", ENVIRONMENT, summaries, 12.34)
    assert not report["passed"]  # one model failed
    assert report["snapshot_versions"]["pinocchio"] == "4.1.0"
    assert report["regress_versions"]["pinocchio"] == "3.9.0"
    assert report["other_environment"]["fixes"] == list(pv.OLD_PIN_FIXES)
    assert [m["model"] for m in report["models"]] == ["planar-2r", "ur5"]
    assert all("versions" not in m for m in report["models"])
    text = json.dumps(report)
    assert json.loads(text) == report
    assert str(Path.home()) not in text and str(ROOT) not in text  # nothing machine-specific
    table = pv.render(report)
    assert "Pinocchio 4.1.0" in table and "Pinocchio 3.9.0" in table
    pose = [line for line in table.splitlines() if line.startswith("planar-2r") and " pose " in line]
    assert len(pose) == 1 and "FAIL" in pose[0] and "tip at q#11 (singular)" in pose[0]
    assert "5 checks at 10 q (seeded 8, neutral 1, corner 1)" in table
    assert table.splitlines()[-1].startswith("FAILED")
    assert pv.build_report("pin==3.9.0", ENVIRONMENT, summaries[1:], 1.0)["passed"]


def test_main_writes_the_result_and_exit_codes(tmp_path, monkeypatch, capsys):
    out = tmp_path / "results" / "r.json"
    passing = {**FAKE, "passed": True, "checks": FAKE["checks"][:3]}
    for regress, code in ((passing, 0), (FAKE, 1)):
        report = pv.build_report("pin>=3.4,<4", ENVIRONMENT, [pv.summarize("planar-2r", regress)], 1.0)
        monkeypatch.setattr(pv, "run", lambda args, report=report: report)
        assert pv.main(["--out", str(out)]) == code
        assert json.loads(out.read_text()) == report
    capsys.readouterr()

    message = "pip install pin>=3.4,<4: ERROR: No matching distribution found for pin"

    def unreachable(args):
        raise pv.ScriptError(message)

    monkeypatch.setattr(pv, "run", unreachable)
    out.unlink()
    assert pv.main(["--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == f"pinocchio_versions.py: error: {message}\n"
    assert not out.exists()


# ------------------------------------------------------------------------------------------ one-line errors
def test_pip_failure_names_the_registry():
    import subprocess

    stderr = (
        "WARNING: Location 'file:///x/simple/pin/' is ignored: it is neither a file nor a directory.\n"
        "ERROR: Could not find a version that satisfies the requirement pin<4 (from versions: none)\n"
        "ERROR: No matching distribution found for pin<4\n"
    )
    failure = pv._pip_failure("pip install pin<4", subprocess.CompletedProcess([], 1, "", stderr))
    message = str(failure)
    assert "\n" not in message
    assert message.startswith("pip install pin<4: ERROR: No matching distribution found for pin<4")
    assert "package registry reachable" in message


def test_time_budget_is_one_line():
    deadline = pv.Deadline(0.2)
    with pytest.raises(pv.ScriptError, match=r"^sleep: out of time \(--timeout 0.2 s\)$"):
        deadline.run([sys.executable, "-c", "import time; time.sleep(30)"], "sleep")


def test_refuses_a_folder_it_did_not_make(tmp_path):
    (tmp_path / "mine.txt").write_text("keep me")
    with pytest.raises(pv.ScriptError, match="was not made by this script"):
        pv.prepare_venv(tmp_path, "pin>=3.4,<4", pv.Deadline(10))
    assert (tmp_path / "mine.txt").read_text() == "keep me"


# ------------------------------------------------------------------------------------------ what is declared
def test_declared_pinocchio_range_installs_as_declared():
    """pyproject's ``pin`` range holds the installed Pinocchio and no 3.x (whose wheels need OLD_PIN_FIXES).

    Every pin 3.x wheel declares ``cmeel-urdfdom>=4`` but links urdfdom 4's libraries, so pip pairs it
    with urdfdom 6 and ``import pinocchio`` fails; pin 4 requires ``cmeel-urdfdom>=6`` (its own metadata,
    read here), so the fixes cannot be jacserve's dependencies and the range stops at 4.
    """
    project = pv.pyproject()["project"]
    (declared,) = [Requirement(d) for d in project["dependencies"] if Requirement(d).name == "pin"]
    assert declared.specifier.contains(importlib.metadata.version("pin"))
    assert not any(declared.specifier.contains(v) for v in ("3.4.0", "3.9.0"))
    needs = [Requirement(r) for r in importlib.metadata.requires("pin") if not Requirement(r).marker]
    (urdfdom,) = [r for r in needs if r.name == "cmeel-urdfdom"]
    (fix,) = [Requirement(f) for f in pv.OLD_PIN_FIXES if Requirement(f).name == "cmeel-urdfdom"]
    installed = importlib.metadata.version("cmeel-urdfdom")
    assert urdfdom.specifier.contains(installed) and not fix.specifier.contains(installed)


def test_bundled_models_in_a_wheels_layout(tmp_path, monkeypatch):
    """A wheel has the seed URDFs in ``jacserve/_models`` (pyproject's force-include), not in ``model/``."""
    package = tmp_path / "site-packages" / "jacserve"
    (package / "model").mkdir(parents=True)
    (package / "_models").mkdir()
    monkeypatch.setattr(registry, "__file__", str(package / "model" / "registry.py"))
    assert registry.bundled_dir() == package.resolve() / "_models"


def test_bundled_models_in_the_source_tree():
    assert registry.bundled_dir() == ROOT / "models"
    assert (registry.bundled_dir() / "planar_2r.urdf").is_file()


# ------------------------------------------------------------------------------------------ Pinocchio 3.4
def _pinocchio_3_4_parser(monkeypatch):
    """``pin.buildModelFromXML`` as Pinocchio 3.4 binds it: no ``mimic`` keyword (Boost: a TypeError)."""
    real, calls = pin.buildModelFromXML, []

    def old_parser(xml, *args, **kwargs):
        calls.append(kwargs)
        if kwargs:
            raise TypeError(
                "Python argument types in None.buildModelFromXML(str) did not match C++ signature"
            )
        return real(xml, *args)

    old_parser.__doc__ = "buildModelFromXML( (str)urdf_xml_stream) -> Model :"
    monkeypatch.setattr(pin, "buildModelFromXML", old_parser)
    return calls


def test_a_model_without_mimic_joints_builds_on_pinocchio_3_4(monkeypatch):
    calls = _pinocchio_3_4_parser(monkeypatch)
    robot = jacserve.load_urdf((ROOT / "models" / "planar_2r.urdf").read_text(), name="old-parser-2r")
    assert calls == [{}]
    q1, q2, l1, l2 = 0.3, 0.9, 0.5, 0.3  # the URDF's link lengths [m]
    J_closed = [  # planar 2R tip: v_x, v_y rows, closed form
        [-l1 * np.sin(q1) - l2 * np.sin(q1 + q2), -l2 * np.sin(q1 + q2)],
        [l1 * np.cos(q1) + l2 * np.cos(q1 + q2), l2 * np.cos(q1 + q2)],
    ]
    J_0 = np.asarray(robot.jacobian([q1, q2]).matrix)
    assert np.allclose(J_0[:2], J_closed, atol=1e-12)


def test_mimic_joints_on_pinocchio_3_4_one_line(monkeypatch):
    _pinocchio_3_4_parser(monkeypatch)
    with pytest.raises(URDFError) as error:
        jacserve.load_urdf(MIMIC, name="old-parser-mimic")
    message = str(error.value)
    assert "\n" not in message
    assert "cannot build mimic joints (j4)" in message and "pin 3.7 or later" in message


def test_a_failed_runs_folder_is_made_again(tmp_path):
    venv = tmp_path / "venv"
    venv.mkdir()
    (venv / pv.MARKER).write_text(json.dumps({"spec": "pin>=3.4,<4", "complete": False}))
    (venv / "half-installed").write_text("")
    deadline = pv.Deadline(1e-9)  # spent: nothing is installed
    with pytest.raises(pv.ScriptError, match="out of time"):
        pv.prepare_venv(venv, "pin>=3.4,<4", deadline)
    assert not venv.exists()  # not refused as someone else's folder
