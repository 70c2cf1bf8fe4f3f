"""A command imports what it uses, nothing more, and parses as the full parser does.

``jacserve jacobian`` builds the parser of its own subcommand alone and imports that command's
module alone (issue 25: start-up within 1.5× of a minimal Pinocchio script). These tests check the
correctness side of that, never a time: in a fresh interpreter, which modules a command line has
imported once it has answered; and, in this process, that each subcommand's parser built alone
says the same ``--help`` as the full parser's, and that the full command table still holds every
command's real function.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import subprocess
import sys

import pytest

from jacserve.cli import commands_analyze, commands_basic, commands_batch, commands_regress
from jacserve.cli import main as cli_main_function
from jacserve.cli.main import commands, get_argument_parser
from jacserve.usecases.catalog import analyses

Q = "0.1,0.2,0.3,0.4,0.5,0.6"

#: Modules no analysis command at one configuration uses: the benchmarks and their peers, the
#: service and the live view, the reports and plots, the cross-check's native path, the entry-point
#: machinery (no plug-in is installed here), the batch kernels and the other commands' modules.
NEVER_FOR_ONE_CONFIGURATION = (
    "jacserve.cli.bench",
    "jacserve.verify.bench",
    "jacserve.verify.peers",
    "jacserve.service",
    "jacserve.view",
    "jacserve.present.report",
    "jacserve.present.plots",
    "jacserve.native",
    "jacserve.analysis.sweep",
    "jacserve.analysis.scan",
    "jacserve.kinematics.fast_dot",
    "jacserve.core.report_results",
    "jacserve.cli.commands_analyze",
    "jacserve.cli.commands_batch",
    "jacserve.cli.commands_regress",
    "jacserve.cli.commands_view",
    "matplotlib",
    "plotly",
    "fastapi",
    "uvicorn",
    "starlette",
    "numba",
    "dask",
    "rich",
    "importlib.metadata",
    "xml.dom.minidom",
    "xml.sax.saxutils",
)

# Run a command line as `python -m jacserve` does, then report its exit code and the modules loaded.
_PROBE = """
import json, sys
from jacserve.cli.main import main
code = main(sys.argv[2:])
with open(sys.argv[1], "w") as out:
    json.dump({"code": code, "modules": sorted(sys.modules)}, out)
"""


def _imported(tmp_path, *argv: str) -> tuple[int, set[str]]:
    """The exit code of ``jacserve ARGV`` run in a fresh interpreter, and the modules it imported."""
    report = tmp_path / "modules.json"
    done = subprocess.run(
        [sys.executable, "-c", _PROBE, str(report), *argv], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    found = json.loads(report.read_text())
    return found["code"], set(found["modules"])


def _loaded(modules: set[str], prefixes) -> list[str]:
    """The modules of ``modules`` that are one of ``prefixes`` or inside one."""
    return sorted(m for m in modules if any(m == p or m.startswith(p + ".") for p in prefixes))


@pytest.mark.parametrize(
    "argv, own",
    [
        (("jacobian", "ur5", "--q", Q), ()),
        (("jacobian", "ur5", "--q", Q, "--json"), ()),
        (("singularity", "ur5", "--q", Q), ("jacserve.cli.commands_singularity",)),
        (("velocity", "planar-2r", "--q", "0.3,0.9", "--qdot", "1,0.5"), ()),
        (("statics", "planar-2r", "--q", "0.3,0.9", "--wrench", "1,0,0,0,0,0"), ()),
    ],
)
def test_an_analysis_at_one_configuration_imports_nothing_it_does_not_use(tmp_path, argv, own):
    code, modules = _imported(tmp_path, *argv)
    assert code == 0
    assert not _loaded(modules, NEVER_FOR_ONE_CONFIGURATION)
    assert set(own) <= modules  # the command's own module, when it has one
    assert {"pinocchio", "jacserve.robot", "jacserve.cli.derived"} <= modules  # the probe saw the work


def test_models_and_info_import_neither_the_benchmarks_nor_the_service(tmp_path):
    for argv in (("models",), ("info", "planar-2r")):
        code, modules = _imported(tmp_path, *argv)
        assert code == 0
        assert "jacserve.cli.commands_basic" in modules
        unused = ("jacserve.cli.bench", "jacserve.verify.bench", "jacserve.verify.peers", "jacserve.service")
        assert not _loaded(modules, (*unused, "fastapi", "plotly", "matplotlib"))


def test_a_command_that_needs_its_module_still_gets_it(tmp_path):
    # transform: commands_basic; check: the cross-check machinery of commands_batch.
    code, modules = _imported(tmp_path, "transform", "--pose", "0,0,0,0,0,0.5")
    assert code == 0 and "jacserve.cli.commands_basic" in modules
    code, modules = _imported(tmp_path, "check", "planar-2r", "--samples", "2")
    assert code == 0 and "jacserve.cli.commands_batch" in modules


def _help(parser: argparse.ArgumentParser, argv: list[str]) -> str:
    """What ``parser.parse_args(argv)`` prints before it exits (``--help``)."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as exited:
        parser.parse_args(argv)
    assert exited.value.code == 0
    return out.getvalue()


def test_each_subcommand_parsed_alone_says_what_the_full_parser_says(monkeypatch):
    monkeypatch.setenv("COLUMNS", "100")  # the same width for both help texts
    full = get_argument_parser()
    (sub,) = [a for a in full._actions if isinstance(a, argparse._SubParsersAction)]
    names = list(sub.choices)
    assert {"models", "info", "jacobian", "singularity", "analyze", "bench", "serve", "view"} <= set(names)
    assert set(analyses()) <= set(names)
    for name in names:
        alone = get_argument_parser(name)
        (own,) = [a for a in alone._actions if isinstance(a, argparse._SubParsersAction)]
        assert list(own.choices) == [name]
        assert _help(alone, [name, "--help"]) == _help(full, [name, "--help"]), name
    # No command, or one that is not a subcommand: the full parser, whose help and errors list them all.
    for command in (None, "no-such-command"):
        assert _help(get_argument_parser(command), ["--help"]) == _help(full, ["--help"])


def test_an_unknown_command_still_lists_every_command(capsys):
    with pytest.raises(SystemExit) as exited:
        cli_main_function(["jacobain", "ur5"])
    assert exited.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("jacserve: error: argument COMMAND: invalid choice: 'jacobain'")
    for name in ("jacobian", "singularity", "analyze", "serve", "view", "transform"):
        assert repr(name) in err, name


def test_the_command_table_holds_every_command_s_own_function():
    table = commands()
    assert table["models"] is commands_basic.cmd_models
    assert table["transform"] is commands_basic.cmd_transform
    assert table["analyze"] is commands_analyze.cmd_analyze
    assert table["bench"] is commands_batch.cmd_bench and table["sweep"] is commands_batch.cmd_sweep
    assert table["diff"] is commands_regress.cmd_diff
    assert set(analyses()) <= set(table)
    assert table["jacobian"].func.__name__ == "run_command" and table["jacobian"].args[0].name == "jacobian"
    module = sys.modules["jacserve.cli.main"]
    assert set(module.COMMANDS) == set(table)


def test_analyze_and_a_default_scan_leave_numba_unloaded(tmp_path):
    # A CLI command at one configuration is a short-lived process: its small batches (the audit's
    # samples, the joint sweeps, a default scan) run on the Pinocchio loop, not on numba's kernels.
    code, modules = _imported(tmp_path, "analyze", "ur5", "--q", Q, "--json")
    assert code == 0 and "jacserve.usecases.analyze" in modules
    assert not _loaded(modules, ("numba", "llvmlite", "jacserve.kinematics._fastkernels", "matplotlib"))
    code, modules = _imported(tmp_path, "singularity", "ur5", "--q", Q, "--scan", "--json")
    assert code == 0 and "jacserve.analysis.scan" in modules
    assert not _loaded(modules, ("numba", "jacserve.kinematics._fastkernels"))


def test_a_report_imports_neither_scipy_nor_pyplot(tmp_path, monkeypatch):
    # analyze --report with a warm mesh cache: the capacity check solves its LPs by their duals (no
    # scipy.optimize), the PNGs are drawn on matplotlib's Agg canvas without pyplot. (A cold mesh
    # cache reads the files through trimesh, which imports SciPy: the first run fills the cache.)
    monkeypatch.setenv("JACSERVE_CACHE_DIR", str(tmp_path / "cache"))
    argv = ("analyze", "ur5", "--q", Q, "--report", str(tmp_path / "r.html"))
    _imported(tmp_path, *argv)
    code, modules = _imported(tmp_path, *argv)
    assert code == 0 and {"jacserve.present.report", "matplotlib.figure"} <= modules
    assert not _loaded(modules, ("scipy", "matplotlib.pyplot", "numba", "trimesh"))


def test_a_command_at_one_configuration_collects_less_often_and_restores_the_collector(monkeypatch):
    # A short-lived command (analyze, the declared analyses) runs with a first collector threshold of
    # 50 000 allocations instead of CPython's 700 (0.1 s of collections in a report); a long command
    # (check) and the process after the command keep the thresholds they had.
    import gc

    from jacserve.usecases import analyze as analyze_module
    from jacserve.verify import crosscheck

    seen: dict[str, tuple[int, ...]] = {}
    real_analyze, real_check = analyze_module.analyze, crosscheck.check

    def analyze(*args, **kwargs):
        seen["analyze"] = gc.get_threshold()
        return real_analyze(*args, **kwargs)

    def check(*args, **kwargs):
        seen["check"] = gc.get_threshold()
        return real_check(*args, **kwargs)

    monkeypatch.setattr(analyze_module, "analyze", analyze)
    monkeypatch.setattr(crosscheck, "check", check)
    before = gc.get_threshold()
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert cli_main_function(["analyze", "planar-2r", "--q", "0.3,0.9"]) == 0
        assert gc.get_threshold() == before
        assert cli_main_function(["check", "planar-2r", "--samples", "1"]) == 0
    assert seen["analyze"][0] >= 50_000 and seen["analyze"][1:] == before[1:]
    assert seen["check"] == before and gc.get_threshold() == before


def test_a_grid_past_the_cold_batch_loads_the_kernels(tmp_path):
    pytest.importorskip("numba")
    # 500 × 500 configurations: past FAST_COLD_BATCH, the kernel is worth loading.
    grid = ("--grid", "shoulder_lift_joint,elbow_joint", "--steps", "500", "--json")
    code, modules = _imported(tmp_path, "singularity", "ur5", "--q", Q, *grid)
    assert code == 0 and "jacserve.kinematics._fastkernels" in modules


@pytest.mark.parametrize("columns", [None, "100", "57", "0", "wide"])
def test_the_help_is_as_wide_as_argparse_s_own(monkeypatch, columns):
    import shutil

    module = sys.modules["jacserve.cli.main"]
    if columns is None:
        monkeypatch.delenv("COLUMNS", raising=False)
    else:
        monkeypatch.setenv("COLUMNS", columns)
    expected = shutil.get_terminal_size().columns - 2  # what argparse.HelpFormatter would take
    assert module._Formatter("jacserve")._width == expected
    assert module._Formatter("jacserve", width=40)._width == 40
    parser = get_argument_parser("jacobian")
    own = argparse.ArgumentParser(prog="jacserve jacobian", description=parser.description)
    assert parser._get_formatter()._width == own._get_formatter()._width == expected
