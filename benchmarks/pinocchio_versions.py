"""Another Pinocchio release against this one: a golden snapshot made here, recomputed there.

    python benchmarks/pinocchio_versions.py [--models ur5,panda,planar-2r] [--pin 'pin>=3.4,<4']
        [--venv DIR] [--samples N] [--timeout S] [--out FILE] [--keep DIR]

A compatibility check, not a benchmark (nothing is timed):

1. ``jacserve snapshot MODEL`` with the Pinocchio installed here (this interpreter, this source tree),
   one golden file per model;
2. a second virtual environment (``--venv``; by default under the user's cache directory, one per
   ``--pin`` spec and Python version) with the Pinocchio release ``--pin`` names from the package
   registry and jacserve's other dependencies. A Pinocchio 3.x wheel is also given the libraries it
   was built against (:data:`OLD_PIN_FIXES`): pip otherwise pairs it with cmeel-urdfdom 6, and
   ``import pinocchio`` fails (``liburdfdom_sensor.so.4.0`` missing; docs/pinocchio-versions.md);
3. this source tree, copied, built and installed there without the network (``--no-index --no-deps
   --no-build-isolation``: the single-call C extension is compiled with that environment's NumPy, or
   the package falls back to pure Python) -- the declared ``pin>=4`` is not asked of it;
4. ``jacserve regress FILE --json`` there on each golden, and a report: per model and quantity, the
   worst scaled error over frames and configurations, its tolerance, pass or fail.

An environment this script made is reused when it still imports the Pinocchio of the same spec,
so a second run needs no registry. The result is printed and written as JSON (``--out``, by default
``benchmarks/results/pinocchio_versions.json``); no absolute path goes into it. Every step is bounded
by ``--timeout`` (seconds, the whole run). Exit status: 0 when every quantity of every model is
within tolerance, 1 when one is not, 2 on an error (one line: an unknown model, a registry that
cannot be reached, a Pinocchio that does not import, a timeout).
"""

from __future__ import annotations

import argparse
import datetime as dt
import hashlib
import json
import math
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from packaging.requirements import InvalidRequirement, Requirement

__all__ = [
    "DEFAULT_MODELS",
    "DEFAULT_SPEC",
    "OLD_PIN_FIXES",
    "ScriptError",
    "build_report",
    "default_venv",
    "golden_facts",
    "main",
    "parse_args",
    "pyproject",
    "render",
    "summarize",
]

REPO = Path(__file__).resolve().parent.parent
DEFAULT_MODELS = ("ur5", "panda", "planar-2r")
DEFAULT_SPEC = "pin>=3.4,<4"
DEFAULT_OUT = REPO / "benchmarks" / "results" / "pinocchio_versions.json"
DEFAULT_TIMEOUT_S = 1800.0
#: What a Pinocchio 3.x wheel needs beside it to import: the urdfdom its libpinocchio links
#: (``liburdfdom_*.so.4.0``; pin 3.x declares only ``cmeel-urdfdom>=4``) and the tinyxml2 that urdfdom
#: 4 links (``libtinyxml2.so.10``). Pinocchio 4 requires ``cmeel-urdfdom>=6``: never given to it.
OLD_PIN_FIXES = ("cmeel-urdfdom>=4,<5", "cmeel-tinyxml2<11")
#: The tree copied into the other environment's build (what the wheel is made of).
SOURCES = ("pyproject.toml", "hatch_build.py", "README.md", "src", "models")
MARKER = ".jacserve-pinocchio-versions.json"


class ScriptError(Exception):
    """A failure the script reports as one line (exit status 2)."""


# ------------------------------------------------------------------------------------------ arguments
def _models(text: str) -> tuple[str, ...]:
    names = tuple(name.strip() for name in text.split(",") if name.strip())
    if not names:
        raise argparse.ArgumentTypeError("expected a comma-separated list of models, e.g. ur5,panda")
    return names


def _spec(text: str) -> str:
    try:
        requirement = Requirement(text)
    except InvalidRequirement as exc:
        reason = str(exc).splitlines()[0] if str(exc) else "unparsable"
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a requirement ({reason}), e.g. 'pin>=3.4,<4'"
        ) from None
    if requirement.name.lower() != "pin" or requirement.url or requirement.marker:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a spec of 'pin' (Pinocchio's wheels), e.g. 'pin==3.9.0'"
        )
    return text.strip()


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not value > 0 or math.isinf(value):
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text!r}")
    return value


def _samples(text: str) -> int:
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"expected a positive whole number of configurations, got {text!r}")
    return int(text)


class _Parser(argparse.ArgumentParser):
    """argparse, its errors on one line (no usage block): ``pinocchio_versions.py: error: ...``, exit 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (--help lists the options)\n")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line; a one-line error (exit 2) for a bad value."""
    parser = _Parser(
        prog="pinocchio_versions.py",
        description="Snapshot with this Pinocchio, regress with another release in a second environment.",
    )
    parser.add_argument("--models", type=_models, default=DEFAULT_MODELS, help="comma-separated MODELs")
    parser.add_argument(
        "--pin", type=_spec, default=DEFAULT_SPEC, help=f"the other Pinocchio (default {DEFAULT_SPEC!r})"
    )
    parser.add_argument(
        "--venv", type=Path, default=None, help="the other environment (default: the cache dir)"
    )
    parser.add_argument(
        "--samples", type=_samples, default=None, help="seeded configurations (snapshot's default)"
    )
    parser.add_argument(
        "--timeout", type=_positive, default=DEFAULT_TIMEOUT_S, help="seconds for the whole run"
    )
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="the result JSON")
    parser.add_argument("--keep", type=Path, default=None, help="keep the golden files in this folder")
    return parser.parse_args(argv)


def default_venv(spec: str, cache: Path | None = None) -> Path:
    """Where the environment for ``spec`` lives by default: ``<cache>/jacserve/pinocchio-venvs/NAME``.

    NAME is the spec's characters, a hash of it (two specs never share a folder) and the Python
    version; ``cache`` is ``$XDG_CACHE_HOME`` or ``~/.cache`` unless given.
    """
    if cache is None:
        cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    slug = re.sub(r"[^A-Za-z0-9.]+", "_", spec).strip("_")[:40]
    digest = hashlib.sha256(spec.encode()).hexdigest()[:8]  # '>=3.4,<4' and '<=3.4,>4' differ
    python = f"py{sys.version_info[0]}{sys.version_info[1]}"
    return cache / "jacserve" / "pinocchio-venvs" / f"{slug}-{digest}-{python}"


# ------------------------------------------------------------------------------------------ processes
class Deadline:
    """The whole run's time budget (``--timeout``)."""

    def __init__(self, seconds: float):
        self.seconds = seconds
        self.end = time.monotonic() + seconds

    def run(self, command: list[str], what: str, **kwargs) -> subprocess.CompletedProcess:
        """``command`` (text, captured) within what is left; ``ScriptError`` when it runs out."""
        left = self.end - time.monotonic()
        if left <= 0:
            raise ScriptError(f"{what}: out of time (--timeout {self.seconds:g} s)")
        try:
            return subprocess.run(command, capture_output=True, text=True, timeout=left, **kwargs)
        except subprocess.TimeoutExpired:
            raise ScriptError(f"{what}: out of time (--timeout {self.seconds:g} s)") from None
        except OSError as exc:
            raise ScriptError(f"{what}: {exc}") from None


def last_line(output: str) -> str:
    """The line of a tool's output that says what went wrong: its last ``ERROR`` line, or its last line."""
    lines = [line.strip() for line in output.splitlines() if line.strip() and "is ignored" not in line]
    errors = [line for line in lines if re.match(r"(ERROR|error|\w*Error)\b", line)]
    return (errors or lines or ["(no output)"])[-1]


def _pip_failure(what: str, run: subprocess.CompletedProcess) -> ScriptError:
    line = last_line(run.stderr + "\n" + run.stdout)
    if re.search(r"connect|network|resolve|No matching distribution|Could not find a version", line, re.I):
        line += " (is the package registry reachable? an earlier run's environment is reused offline)"
    return ScriptError(f"{what}: {line}")


def _here_env() -> dict:
    """This interpreter's environment, with this source tree's ``src`` first on ``PYTHONPATH``."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO / "src"), env.get("PYTHONPATH")) if p)
    return env


def _there_env() -> dict:
    """The other environment's: nothing of this one's ``PYTHONPATH`` (it would import this tree)."""
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    env.pop("PYTHONHOME", None)
    return env


# ------------------------------------------------------------------------------------------ the steps
def make_snapshots(models, folder: Path, samples: int | None, deadline: Deadline) -> dict[str, Path]:
    """``jacserve snapshot MODEL --out FOLDER/MODEL.npz`` here, per model; the golden files."""
    goldens = {}
    for model in models:
        path = folder / (re.sub(r"[^A-Za-z0-9._-]+", "_", model) + ".npz")
        command = [sys.executable, "-m", "jacserve", "snapshot", model, "--out", str(path)]
        if samples is not None:
            command += ["--samples", str(samples)]
        run = deadline.run(command, f"snapshot {model}", env=_here_env())
        if run.returncode != 0:
            raise ScriptError(f"snapshot {model}: {last_line(run.stderr + run.stdout)}")
        goldens[model] = path
    return goldens


def _python(venv: Path) -> Path:
    return venv / ("Scripts/python.exe" if os.name == "nt" else "bin/python")


def pyproject() -> dict:
    """This source tree's pyproject.toml, parsed."""
    try:
        import tomllib
    except ImportError:  # Python 3.10: pip's own copy of the same parser
        from pip._vendor import tomli as tomllib
    return tomllib.loads((REPO / "pyproject.toml").read_text())


def _runtime_requirements() -> list[str]:
    """jacserve's declared dependencies but Pinocchio's, and its build requirements (pyproject.toml)."""
    project = pyproject()
    dependencies = [d for d in project["project"]["dependencies"] if Requirement(d).name.lower() != "pin"]
    return dependencies + list(project["build-system"]["requires"])


def _installed(venv: Path, deadline: Deadline) -> dict:
    """The other environment's ``pin`` version and its ``import pinocchio`` (the version, or the error)."""
    probe = (
        "import importlib.metadata as m, json\n"
        "out = {'pin': m.version('pin')}\n"
        "try:\n    import pinocchio\n    out['pinocchio'] = pinocchio.__version__\n"
        "except Exception as exc:\n    out['error'] = f'{type(exc).__name__}: {exc}'\n"
        "print(json.dumps(out))\n"
    )
    run = deadline.run([str(_python(venv)), "-c", probe], "probe the other environment", env=_there_env())
    if run.returncode != 0:
        return {"error": last_line(run.stderr)}
    return json.loads(run.stdout.strip().splitlines()[-1])


def prepare_venv(venv: Path, spec: str, deadline: Deadline) -> dict:
    """The other environment, made (or reused) with ``spec``; ``{pin, pinocchio, fixes, reused}``."""
    marker, requirements = venv / MARKER, _runtime_requirements()
    if marker.is_file():
        recorded = json.loads(marker.read_text())
        same = recorded.get("spec") == spec and recorded.get("requirements") == requirements
        same = same and recorded.get("complete", False)
        if same and "error" not in (found := _installed(venv, deadline)):
            return {**recorded, "pinocchio": found["pinocchio"], "reused": True}
        shutil.rmtree(venv)  # made by this script for another spec or dependencies, unfinished or broken
    elif venv.exists() and any(venv.iterdir()):
        raise ScriptError(f"--venv {venv} exists and was not made by this script; name a new folder")
    made = deadline.run([sys.executable, "-m", "venv", str(venv)], "create the virtual environment")
    if made.returncode != 0:
        raise ScriptError(f"create {venv}: {last_line(made.stderr + made.stdout)}")
    marker.write_text(json.dumps({"spec": spec, "complete": False}))  # ours: a failed run's is made again
    pip = [str(_python(venv)), "-m", "pip", "install", "--quiet", "--disable-pip-version-check"]
    run = deadline.run([*pip, spec, *requirements], f"pip install {spec}", env=_there_env())
    if run.returncode != 0:
        raise _pip_failure(f"pip install {spec}", run)
    found = _installed(venv, deadline)
    fixes: list[str] = []
    if int(found.get("pin", "0").split(".")[0]) < 4:
        fixes = list(OLD_PIN_FIXES)
        run = deadline.run([*pip, *fixes], f"pip install {' '.join(fixes)}", env=_there_env())
        if run.returncode != 0:
            raise _pip_failure(f"pip install {' '.join(fixes)}", run)
        found = _installed(venv, deadline)
    if "error" in found:
        raise ScriptError(f"pin {found.get('pin', '?')} does not import in {venv}: {found['error']}")
    recorded = {
        "spec": spec,
        "requirements": requirements,
        "pin": found["pin"],
        "fixes": fixes,
        "complete": True,
    }
    marker.write_text(json.dumps(recorded))
    return {**recorded, "pinocchio": found["pinocchio"], "reused": False}


def install_repo(venv: Path, deadline: Deadline) -> dict:
    """This source tree, copied and installed in the other environment offline; ``{jacserve, extension}``."""
    with tempfile.TemporaryDirectory(prefix="jacserve-build-") as tmp:
        build = Path(tmp) / "jacserve"
        build.mkdir()
        for name in SOURCES:
            source = REPO / name
            if source.is_dir():
                shutil.copytree(
                    source, build / name, ignore=shutil.ignore_patterns("__pycache__", "*.so", "*.pyc")
                )
            else:
                shutil.copy2(source, build / name)
        command = [str(_python(venv)), "-m", "pip", "install", "--quiet", "--disable-pip-version-check"]
        command += ["--no-index", "--no-deps", "--no-build-isolation", "--force-reinstall", str(build)]
        run = deadline.run(command, "install jacserve in the other environment", env=_there_env(), cwd=tmp)
        if run.returncode != 0:
            raise ScriptError(f"install jacserve in {venv}: {last_line(run.stderr + run.stdout)}")
        probe = "import json, jacserve; from jacserve.kinematics.single import EXTENSION as E; "
        probe += "print(json.dumps({'jacserve': jacserve.__version__, 'extension': E}))"
        run = deadline.run(
            [str(_python(venv)), "-c", probe], "import jacserve there", env=_there_env(), cwd=tmp
        )
    if run.returncode != 0:
        raise ScriptError(f"import jacserve in {venv}: {last_line(run.stderr)}")
    return json.loads(run.stdout.strip().splitlines()[-1])


def golden_facts(golden: Path) -> dict:
    """What a golden file holds (its header, read with NumPy and JSON): configurations by kind, frames."""
    import numpy as np

    with np.load(golden) as archive:
        header = json.loads(str(archive["header"]))
    labels = list(header.get("configurations") or ())
    return {
        "configurations": len(labels),
        "by_kind": {kind: labels.count(kind) for kind in dict.fromkeys(labels)},
        "frames": list(header.get("frames") or ()),
    }


def regress_there(venv: Path, golden: Path, model: str, deadline: Deadline) -> dict:
    """``jacserve regress GOLDEN --json`` in the other environment; its report (a dict)."""
    command = [str(_python(venv)), "-m", "jacserve", "regress", str(golden), "--json"]
    with tempfile.TemporaryDirectory(prefix="jacserve-regress-") as tmp:
        run = deadline.run(command, f"regress {model}", env=_there_env(), cwd=tmp)
    if run.returncode in (0, 1):
        try:
            return json.loads(run.stdout)
        except json.JSONDecodeError:
            pass
    raise ScriptError(f"regress {model} (exit {run.returncode}): {last_line(run.stderr + run.stdout)}")


# ------------------------------------------------------------------------------------------ the report
def _ratio(check: dict) -> float:
    """How far a check is from its tolerance (error / tolerance; ``inf`` for NaN or a zero tolerance)."""
    error, tolerance = check.get("max_error"), check.get("tolerance")
    if error is None or not math.isfinite(error):
        return math.inf
    if not tolerance:
        return math.inf if error > 0 else 0.0
    return error / tolerance


def summarize(model: str, regress: dict, golden: dict | None = None) -> dict:
    """One model's regress report cut to what the comparison says.

    Args:
        model: the model's name as it was asked.
        regress: ``jacserve regress --json``'s document (``passed``, ``checks``, ``versions``, ``notes``).
        golden: :func:`golden_facts` of its golden file (copied into the summary).

    Returns:
        ``{model, passed, golden, checks, quantities, failed, notes}``: ``quantities`` has one entry per
        quantity, its worst check over the frames (the largest error / tolerance): ``max_error``
        (scaled, dimensionless), ``max_abs_error`` (in ``unit``), ``tolerance``, the ``frame``,
        ``configuration`` and ``label`` where it occurs, ``frames`` (how many were checked) and
        ``passed`` (all of them were); ``failed`` lists every failed check.
    """
    checks = list(regress.get("checks") or ())
    by_quantity: dict[str, list[dict]] = {}
    for check in checks:
        by_quantity.setdefault(check.get("quantity", "?"), []).append(check)
    rows = []
    for name, group in by_quantity.items():
        worst = max(group, key=_ratio)  # the first of equals: the snapshot's order
        rows.append(
            {
                "quantity": name,
                "passed": all(bool(c.get("passed")) for c in group),
                "max_error": worst.get("max_error"),
                "max_abs_error": worst.get("max_abs_error"),
                "unit": worst.get("unit", ""),
                "tolerance": worst.get("tolerance"),
                "frame": worst.get("frame"),
                "configuration": worst.get("configuration"),
                "label": worst.get("label"),
                "frames": len(group),
            }
        )
    failed = [
        {k: c.get(k) for k in ("quantity", "frame", "max_error", "tolerance", "configuration", "label")}
        for c in checks
        if not c.get("passed")
    ]
    return {
        "model": model,
        "passed": bool(regress.get("passed")) and not failed,
        "golden": golden or {},
        "checks": len(checks),
        "quantities": rows,
        "failed": failed,
        "notes": list(regress.get("notes") or ()),
        "versions": regress.get("versions") or {},
    }


def build_report(spec: str, environment: dict, summaries: list[dict], elapsed_s: float) -> dict:
    """The result document: the two Pinocchio versions, the other environment, and each model's summary.

    Args:
        spec: the ``--pin`` spec.
        environment: :func:`prepare_venv`'s and :func:`install_repo`'s answers, merged.
        summaries: :func:`summarize` per model.
        elapsed_s: the run's wall time [s].
    """
    versions = summaries[0]["versions"] if summaries else {}
    return {
        "script": "benchmarks/pinocchio_versions.py",
        "created": dt.datetime.now(dt.timezone.utc).replace(microsecond=0).isoformat(),
        "passed": bool(summaries) and all(s["passed"] for s in summaries),
        "spec": spec,
        "snapshot_versions": versions.get("snapshot", {}),
        "regress_versions": versions.get("now", {}),
        "other_environment": {
            "pin": environment.get("pin"),
            "fixes": list(environment.get("fixes") or ()),
            "jacserve": environment.get("jacserve"),
            "extension": environment.get("extension"),
            "reused": bool(environment.get("reused")),
        },
        "platform": f"{platform.system()} {platform.machine()}, Python {platform.python_version()}",
        "elapsed_s": round(elapsed_s, 1),
        "models": [{k: v for k, v in s.items() if k != "versions"} for s in summaries],
    }


def _number(value) -> str:
    return "-" if value is None else f"{value:.3g}"


def render(report: dict) -> str:
    """The report as text: the versions, then one line per model and quantity."""
    snap, now = report["snapshot_versions"], report["regress_versions"]
    lines = [
        f"snapshot: Pinocchio {snap.get('pinocchio', '?')}, NumPy {snap.get('numpy', '?')}"
        f"  ->  regress: Pinocchio {now.get('pinocchio', '?')}, NumPy {now.get('numpy', '?')}"
        f" ({report['spec']}; extra pins: {', '.join(report['other_environment']['fixes']) or 'none'})",
        f"{'model':<12} {'quantity':<24} {'worst error':>11} {'tolerance':>10}  {'result':<6} where",
    ]
    for model in report["models"]:
        for row in model["quantities"]:
            where = f"{row['frame'] or '-'} at q#{row['configuration']} ({row['label']})"
            verdict = "ok" if row["passed"] else "FAIL"
            lines.append(
                f"{model['model']:<12} {row['quantity']:<24} {_number(row['max_error']):>11} "
                f"{_number(row['tolerance']):>10}  {verdict:<6} {where}"
            )
        golden = model.get("golden") or {}
        if golden:
            kinds = ", ".join(f"{kind} {count}" for kind, count in golden["by_kind"].items())
            lines.append(
                f"{model['model']:<12} {model['checks']} checks at {golden['configurations']} q ({kinds})"
            )
        lines += [f"{model['model']:<12} note: {note}" for note in model["notes"]]
    lines.append("passed" if report["passed"] else "FAILED: differences beyond tolerance (see above)")
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------ main
def run(args: argparse.Namespace) -> dict:
    """The whole comparison for parsed arguments; the report (``ScriptError`` on a failure)."""
    start = time.monotonic()
    deadline = Deadline(args.timeout)
    venv = (args.venv or default_venv(args.pin)).expanduser().absolute()
    with tempfile.TemporaryDirectory(prefix="jacserve-goldens-") as tmp:
        folder = args.keep or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        goldens = make_snapshots(args.models, folder, args.samples, deadline)
        venv.parent.mkdir(parents=True, exist_ok=True)
        environment = prepare_venv(venv, args.pin, deadline)
        environment.update(install_repo(venv, deadline))
        summaries = [
            summarize(m, regress_there(venv, goldens[m], m, deadline), golden_facts(goldens[m]))
            for m in args.models
        ]
    return build_report(args.pin, environment, summaries, time.monotonic() - start)


def main(argv: list[str] | None = None) -> int:
    """Run and report; 0 all within tolerance, 1 a difference beyond it, 2 an error (one line)."""
    args = parse_args(argv)
    try:
        report = run(args)
    except ScriptError as exc:
        print(f"pinocchio_versions.py: error: {exc}", file=sys.stderr)
        return 2
    print(render(report))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0 if report["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
