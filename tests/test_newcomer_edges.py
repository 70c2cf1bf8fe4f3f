"""Issue 26, item 5: the rough edges a newcomer hits, one test (or more) each.

The help texts are checked by walking every subcommand's argparse actions (no flag listed by
hand); output paths by giving paths that cannot be written together with a model that does not
exist, so the path's error can only come first if it is checked before any work; the listening
errors with real sockets on loopback; the plot's layout from matplotlib's rendered bounding boxes.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from chromium_support import CHROMIUM, needs_chromium
from jacserve.cli.main import get_argument_parser

from helpers import run_cli as run
from helpers import words


# ------------------------------------------------------------------ help texts
def _subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = get_argument_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def _options(p: argparse.ArgumentParser):
    """The options a user sets (not -h, not --version)."""
    skip = (argparse._HelpAction, argparse._VersionAction)
    return [a for a in p._actions if not isinstance(a, skip)]


def _default_spellings(default) -> list[str]:
    """How a help may write ``default``: 10.0 as 10, 10000 as 10000 or 10_000 or 10,000."""
    if isinstance(default, float):
        return [f"{default:g}", repr(default)]
    if isinstance(default, int):
        return [str(default), f"{default:_}", f"{default:,}"]
    return [str(default)]


def test_every_option_with_a_default_states_it_in_its_help():
    missing = []
    for name, p in _subcommands().items():
        for action in _options(p):
            flag = "/".join(action.option_strings) or action.metavar or action.dest
            if isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction)):
                continue  # a flag: off unless given
            if action.default is None or action.default == argparse.SUPPRESS:
                continue
            help_ = words(action.help or "")
            if "default" not in help_ or not any(s in help_ for s in _default_spellings(action.default)):
                missing.append(f"{name} {flag} (default {action.default!r}): {help_!r}")
    assert not missing, "options whose help does not state their default:\n" + "\n".join(missing)


def test_the_serve_options_state_the_settings_defaults_they_override():
    from jacserve.service.server import SETTING_OPTIONS
    from jacserve.service.settings import Settings

    defaults = {f.name: f.default for f in dataclasses.fields(Settings)}
    serve = _subcommands()["serve"]
    by_dest = {a.dest: a for a in _options(serve)}
    assert set(SETTING_OPTIONS) <= set(by_dest)
    for dest, field in SETTING_OPTIONS.items():
        default = defaults[field]
        if default == "":  # allowed_hosts: its help says what the empty default means
            continue
        help_ = words(by_dest[dest].help)
        assert any(f"default {s}" in help_ for s in _default_spellings(default)), (dest, help_)
    # the issue's own examples
    for dest, shown in (("request_timeout", "default 10"), ("log_level", "default: info")):
        assert shown in words(by_dest[dest].help), by_dest[dest].help


def test_every_flag_a_help_names_is_a_flag_of_the_command_line():
    """No help names a flag that does not exist (``{n}`` once came out as ``--n``)."""
    commands = _subcommands()
    flags = {s for p in commands.values() for a in p._actions for s in a.option_strings}
    unknown = []
    for name, p in commands.items():
        texts = [p.description or ""] + [a.help or "" for a in p._actions]
        for text in texts:
            named = re.findall(r"--[a-z][a-z-]*", text)
            unknown += [f"{name}: {f} in {text!r}" for f in named if f not in flags]
    assert not unknown, "\n".join(unknown)


def test_the_frame_help_keeps_the_frame_name_n_on_both_front_ends():
    from jacserve.usecases.declarations import FRAME

    assert "end-effector frame {n}" in FRAME.described("cli")
    assert "end-effector frame {n}" in FRAME.described("http")


def test_every_model_argument_says_it_may_be_a_xacro():
    missing = []
    for name, p in _subcommands().items():
        for action in p._actions:
            if not action.option_strings and action.metavar in ("MODEL", "A", "B"):
                help_ = action.help or ""
                if ".xacro" not in help_ and not (action.metavar == "B" and "as A" in help_):
                    missing.append(f"{name} {action.metavar}: {help_!r}")
    assert not missing, "\n".join(missing)
    for name in ("analyze", "sweep", "view", "check", "jacobian", "bench"):
        assert name in _subcommands()


def test_view_wide_says_what_it_does_on_a_page():
    (wide,) = [a for a in _subcommands()["view"]._actions if "--wide" in a.option_strings]
    assert "no effect" in wide.help and "100 columns" not in wide.help
    (table_wide,) = [a for a in _subcommands()["jacobian"]._actions if "--wide" in a.option_strings]
    assert "100 columns" in table_wide.help


# ------------------------------------------------------------------ output paths, refused first
#: Each command that writes a file, with its output flag. The model does not exist, so an error
#: about the path can only come first if the path is checked before the model is even loaded.
OUTPUTS = [
    ("analyze", "no-such-arm", "--report", "r.html"),
    ("singularity", "no-such-arm", "--grid", "joint1,joint2", "--plot", "map.png"),
    ("check", "no-such-arm", "--junit", "c.xml"),
    ("sweep", "no-such-arm", "--grid", "joint1=0:1:3", "--out", "s.npz"),
    ("snapshot", "no-such-arm", "--out", "g.npz"),
    ("bench", "no-such-arm", "--plot", "b.png"),
    ("regress", "no-such-golden.npz", "--junit", "r.xml"),
]


def _with_folder(argv: tuple, folder) -> list[str]:
    """``argv`` with its output file moved into ``folder``."""
    return [*argv[:-1], str(folder / argv[-1])]


@pytest.mark.parametrize("argv", OUTPUTS, ids=[f"{a[0]} {a[-2]}" for a in OUTPUTS])
def test_an_output_under_a_missing_folder_or_a_file_is_refused_before_any_work(capsys, tmp_path, argv):
    a_file = tmp_path / "a-file.txt"
    a_file.write_text("not a folder")
    creates = argv[-2] == "--junit"  # a JUnit report makes its missing folders itself
    cases = [(a_file / "sub", f"{a_file} is a file, not a folder")]
    if not creates:
        cases.append((tmp_path / "missing" / "dir", f"folder {tmp_path / 'missing' / 'dir'} does not exist"))
    for folder, why in cases:
        code, out, err = run(capsys, *_with_folder(argv, folder))
        assert code == 1 and out == "" and err.count("\n") == 1, err
        assert err.startswith(f"jacserve {argv[0]}: error: {argv[-2]} ") and why in err, err
        assert "no-such" not in err, err  # the path, not the missing model, is what it says


def test_an_output_path_that_is_a_folder_is_refused(capsys, tmp_path):
    code, _, err = run(capsys, "analyze", "no-such-arm", "--report", tmp_path)
    assert code == 1 and err.count("\n") == 1 and "is a folder; give a file path" in err, err


def test_a_report_dir_that_cannot_be_made_is_refused_before_the_model_loads(capsys, tmp_path):
    a_file = tmp_path / "a-file.txt"
    a_file.write_text("not a folder")
    for bad in (a_file, a_file / "reports"):
        code, _, err = run(capsys, "view", "no-such-arm", "--port", "0", "--report-dir", bad)
        assert code == 1 and err.count("\n") == 1, err
        assert err.startswith("jacserve view: error: --report-dir ") and "no-such" not in err, err


def test_a_plot_of_a_random_scan_is_refused_before_the_scan(capsys):
    code, _, err = run(capsys, "singularity", "no-such-arm", "--scan", "50", "--plot", "map.png")
    assert code == 1 and "--plot draws a grid scan" in err and "no-such" not in err, err


def test_an_output_in_an_existing_folder_is_written(capsys, tmp_path):
    out = tmp_path / "map.png"
    code, _, err = run(
        capsys, "singularity", "planar-2r", "--grid", "joint1,joint2", "--steps", "11", "--plot", out
    )
    assert code == 0 and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", err
    junit = tmp_path / "made" / "here" / "c.xml"  # --junit makes its folders, as before
    code, _, err = run(capsys, "check", "planar-2r", "--samples", "2", "--junit", junit)
    assert code == 0 and junit.read_text().startswith("<?xml"), err


# ------------------------------------------------------------------ serve and view: where they listen
#: An address no machine has (TEST-NET-1, RFC 5737): binding to it fails without any traffic.
FOREIGN_HOST = "192.0.2.1"
REPO = Path(__file__).resolve().parents[1]


def _jacserve(*argv, timeout: float = 120) -> subprocess.CompletedProcess:
    """``python -m jacserve ARGV`` in a subprocess with this checkout's sources (bounded in time)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO / "src"), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run(
        [sys.executable, "-m", "jacserve", *map(str, argv)],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        stdin=subprocess.DEVNULL,
    )


def test_listen_problem_names_a_busy_port_and_a_foreign_address():
    from jacserve.core.listening import listen_problem

    with socket.create_server(("127.0.0.1", 0)) as busy:
        port = busy.getsockname()[1]
        assert "is in use" in listen_problem("127.0.0.1", port)
    foreign = listen_problem(FOREIGN_HOST, 8050)
    assert f"{FOREIGN_HOST} is not an address of this machine" in foreign and "in use" not in foreign
    assert listen_problem("127.0.0.1", 0) is None  # any free port


def test_serve_on_a_port_in_use_is_one_line_and_starts_no_worker(tmp_path):
    with socket.create_server(("127.0.0.1", 0)) as busy:
        port = busy.getsockname()[1]
        done = _jacserve("serve", "--port", port, "--store", tmp_path / "models.sqlite")
    assert done.returncode == 1 and done.stdout == "", done.stderr
    assert done.stderr == (
        f"jacserve serve: error: cannot listen on 127.0.0.1:{port}: port {port} is in use; "
        "choose another --port (0: any free port)\n"
    )


def test_serve_on_an_address_not_on_this_machine_says_so(tmp_path):
    done = _jacserve("serve", "--host", FOREIGN_HOST, "--port", "0", "--store", tmp_path / "models.sqlite")
    assert done.returncode == 1 and done.stderr.count("\n") == 1, done.stderr
    assert f"{FOREIGN_HOST} is not an address of this machine" in done.stderr and "in use" not in done.stderr


def test_view_on_a_port_in_use_says_so_before_loading_the_model(capsys):
    with socket.create_server(("127.0.0.1", 0)) as busy:
        port = busy.getsockname()[1]
        code, _, err = run(capsys, "view", "no-such-arm", "--port", port)
    assert code == 1 and err == (
        f"jacserve view: error: cannot listen on 127.0.0.1:{port}: port {port} is in use; "
        "choose another --port (0: any free port)\n"
    )


def test_view_on_an_address_not_on_this_machine_says_so_not_port_in_use(capsys):
    code, _, err = run(capsys, "view", "planar-2r", "--host", FOREIGN_HOST)
    assert code == 1 and err.count("\n") == 1, err
    assert f"{FOREIGN_HOST} is not an address of this machine" in err and "in use" not in err, err


# ------------------------------------------------------------------ singularity --grid … --plot
def _plotted(capsys, monkeypatch, tmp_path, *extra):
    """What ``singularity planar-2r --grid joint1,joint2 --plot`` draws, measured as matplotlib laid
    it out just before writing the PNG (``png()`` closes the figure)."""
    from jacserve.present import plots

    drawn = []
    real_png = plots.png

    def measure(fig):
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        (bar,) = [a for a in fig.axes if a.get_label() == "<colorbar>"]
        others = [a for a in fig.axes if a is not bar]
        drawn.append(
            {
                "dpi": fig.dpi,
                "bar_label": bar.yaxis.label.get_text(),
                "bar_label_box": bar.yaxis.label.get_window_extent(renderer),
                "right_label": others[-1].yaxis.label.get_text(),
                "right_axis_box": others[-1].yaxis.get_tightbbox(renderer),  # "y [m]" and its ticks
                "panels": [a.get_tightbbox(renderer) for a in others],
                "stars": [
                    (list(line.get_xdata()), list(line.get_ydata()))
                    for line in others[0].get_lines()
                    if line.get_marker() == "*" and len(line.get_xdata())
                ],
                "legend": [t.get_text() for t in others[0].get_legend().get_texts()],
            }
        )
        return real_png(fig)

    monkeypatch.setattr(plots, "png", measure)
    out = tmp_path / "map.png"
    argv = ("singularity", "planar-2r", "--grid", "joint1,joint2", "--steps", "21", "--plot", out, *extra)
    code, _, err = run(capsys, *argv)
    assert code == 0 and out.exists(), err
    (figure,) = drawn
    return figure


@pytest.mark.parametrize("q", ["0.3,0.9", "-2,-1", "2.5,0.9"])  # the last two: the right panel's y < 0
def test_the_colour_bar_label_keeps_clear_of_the_right_panel(capsys, monkeypatch, tmp_path, q):
    fig = _plotted(capsys, monkeypatch, tmp_path, f"--q={q}")
    label, right = fig["bar_label_box"], fig["right_axis_box"]
    assert fig["bar_label"].startswith("manipulability") and fig["right_label"] == "y [m]"
    assert label.width > 0 and right.width > 0
    assert not label.overlaps(right)
    gap_pt = (right.x0 - label.x1) / fig["dpi"] * 72
    assert gap_pt >= 10, f"only {gap_pt:.1f} pt between the colour-bar label and the right panel"
    the_map, arm = fig["panels"]
    assert not the_map.overlaps(arm)


def test_the_map_stars_the_given_q_and_nothing_without_it(capsys, monkeypatch, tmp_path):
    fig = _plotted(capsys, monkeypatch, tmp_path, "--q", "0.3,0.9")
    assert fig["stars"] == [([0.3], [0.9])] and "the current q" in fig["legend"]
    fig = _plotted(capsys, monkeypatch, tmp_path)  # no --q: the scan holds nothing, no star
    assert fig["stars"] == [] and "the current q" not in fig["legend"]


# ------------------------------------------------------------------ the report's singular configurations
def _report_points(page: str) -> tuple[str, list[dict]]:
    """The summary line and the rows (by column name) of the report's table of singular configurations."""
    at = page.index("<h3>Singular configurations on the map</h3>")
    rest = page[at:]
    summary = re.sub(r"<[^>]+>", "", rest.split("<p>", 1)[1].split("</p>", 1)[0])
    table = rest.split("<table>", 1)[1].split("</table>", 1)[0]
    heads = [re.sub(r"<[^>]+>", "", h) for h in re.findall(r"<th>(.*?)</th>", table)]
    rows = [
        dict(zip(heads, (re.sub(r"<[^>]+>", "", c) for c in re.findall(r"<td>(.*?)</td>", row))))
        for row in re.findall(r"<tr>(.*?)</tr>", table.split("<tbody>", 1)[1])
    ]
    return summary, rows


@pytest.mark.parametrize("steps", [81, 21])  # 81: the report's own grid; 21: points at both θ2 = -π and π
def test_the_report_groups_the_singular_configurations_by_curve_with_their_location(robot, steps):
    from jacserve.present import report as html_report
    from jacserve.usecases.analyze import analyze

    r = robot("planar-2r")
    q = np.array([0.3, 0.9])
    page, data = html_report.build(r, analyze(r, q), steps=steps)
    summary, rows = _report_points(page)
    points = data["map"].points
    assert len(rows) == len(points) == 12
    assert [row["#"] for row in rows] == [str(k) for k in range(1, 13)]  # numbered as on the map
    # det J = l1 l2 sin θ2: the singular set is θ2 = 0 and θ2 = ±π (one angle), two curves
    theta2 = np.array([p.q[1] for p in points])
    on_zero = np.abs(theta2) < 1e-6
    assert np.all(on_zero | (np.abs(np.abs(theta2) - np.pi) < 1e-6))
    curves = [int(row["curve"]) for row in rows]
    assert {curves[k] for k in np.flatnonzero(on_zero)} != {curves[k] for k in np.flatnonzero(~on_zero)}
    assert len({curves[k] for k in np.flatnonzero(on_zero)}) == 1
    assert len({curves[k] for k in np.flatnonzero(~on_zero)}) == 1
    assert curves == sorted(curves)  # grouped: each curve's rows together
    if steps == 21:
        assert (theta2 > 3).any() and (theta2 < -3).any()  # θ2 = π and -π both found, one curve
    assert "12 singular configurations on 2 singular curves" in words(summary), summary
    # the location column is the one the CLI's scan shows for the same points
    assert [row["location"] for row in rows] == [p.location or "-" for p in points]
    assert {row["location"] for row in rows} == {"elbow"}  # the planar 2R's only singularity: its elbow


def test_the_report_location_matches_the_cli_scan_of_the_same_grid(capsys, robot):
    from jacserve.present import report as html_report
    from jacserve.usecases.analyze import analyze

    r = robot("ur5")
    q = np.array([0.1, -1.0, 1.2, -0.3, 0.8, 0.2])
    page, _ = html_report.build(r, analyze(r, q), map_joints=("elbow_joint", "wrist_2_joint"), steps=21)
    _, rows = _report_points(page)
    code, out, err = run(
        capsys,
        "singularity",
        "ur5",
        "--q",
        "0.1,-1.0,1.2,-0.3,0.8,0.2",
        "--grid",
        "elbow_joint,wrist_2_joint",
        "--steps",
        "21",
        "--json",
    )
    assert code == 0, err
    cli = json.loads(out)["scan"]["points"]  # the same grid scan: the same points, in another order
    assert len(rows) == len(cli) >= 2
    assert sorted(row["location"] for row in rows) == sorted(p["location"] or "-" for p in cli)
    assert sorted(row["kind"] for row in rows) == sorted(p["kind"] for p in cli)
    assert {"wrist", "elbow"} <= {row["location"] for row in rows}  # q5 = 0 or ±π, and q3 = 0 or ±π


# ------------------------------------------------------------------ make demo and the README
LONG_STEPS = ("-m venv", "pip install", "jacserve analyze", "pytest")


@pytest.mark.skipif(
    shutil.which("make") is None, reason="make is not installed (the README's set-up needs it)"
)
@pytest.mark.parametrize("target", ["demo", "test"])
def test_make_says_what_it_does_before_each_long_step(target):
    """``make -n -B`` lists every recipe line without running it: each long step follows an echo."""
    done = subprocess.run(
        ["make", "-n", "-B", target, "VENV=.venv-dry-run"],  # -n: nothing is made, not even the venv
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    lines = done.stdout.splitlines()
    long_steps = [
        i
        for i, line in enumerate(lines)
        if not line.startswith("echo ") and any(step in line for step in LONG_STEPS)
    ]
    assert len(long_steps) >= 3, lines  # the venv, pip twice (and the demo's analysis or the tests)
    for i in long_steps:
        assert i > 0 and lines[i - 1].startswith("echo ") and "jacserve:" in lines[i - 1], lines[
            i - 1 : i + 1
        ]


def _setup_section() -> str:
    text = (REPO / "README.md").read_text(encoding="utf-8")
    return text.split("## Set-up", 1)[1].split("\n## ", 1)[0]


def test_the_readme_says_make_test_needs_chromium_and_how_to_install_it():
    setup = words(_setup_section())
    assert "`make test` also needs **Chromium** for its browser tests" in setup
    assert "skipped" in setup and "`.ci/run` installs it" in setup
    assert "`sudo apt-get install chromium`" in setup
    ci = (REPO / ".ci" / "run").read_text(encoding="utf-8")
    assert "apt-get install -y -qq chromium" in ci  # what the README says .ci/run does, it does
    # the browser tests skip without it, as the README says: one mark, on each of them
    support = (REPO / "tests" / "chromium_support.py").read_text(encoding="utf-8")
    assert "needs_chromium = pytest.mark.skipif(" in support and "JACSERVE_REQUIRE_CHROMIUM" in support
    for name in ("test_analyze.py", "test_view.py", "test_report_light.py", "test_scene_screenshots.py"):
        source = (REPO / "tests" / name).read_text(encoding="utf-8")
        assert "needs_chromium" in source, name


# ------------------------------------------------------------------ docs/img: made by a script
def _screenshots_script():
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "make_screenshots", REPO / "scripts" / "make_screenshots.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", path
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def test_every_screenshot_in_the_readme_is_made_by_the_script_from_the_readme_command():
    script = _screenshots_script()
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    images = set(re.findall(r"\]\(docs/img/(\w+)\.png\)", readme))
    assert images == set(script.SHOTS) == {p.stem for p in (REPO / "docs" / "img").glob("*.png")}
    for name, (size, argv) in script.SHOTS.items():
        assert "jacserve " + " ".join(argv) in readme, argv  # the command the README shows beside it
        assert _png_size(REPO / "docs" / "img" / f"{name}.png") == size
    assert script.VIEW_READOUTS["condition_number"] == "∞" and script.VIEW_READOUTS["rank"] == "5"


@pytest.mark.skipif(
    shutil.which("make") is None, reason="make is not installed (the README's set-up needs it)"
)
def test_make_screenshots_runs_the_script():
    done = subprocess.run(
        ["make", "-n", "-B", "screenshots", "VENV=.venv-dry-run"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    assert ".venv-dry-run/bin/python scripts/make_screenshots.py" in done.stdout, done.stdout


@needs_chromium
def test_the_view_screenshot_is_shot_at_the_wrist_singularity_showing_infinity(tmp_path):
    assert CHROMIUM, "JACSERVE_REQUIRE_CHROMIUM is set but chromium is missing"
    done = subprocess.run(
        [
            sys.executable,
            str(REPO / "scripts" / "make_screenshots.py"),
            "--only",
            "view",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=400,
    )
    assert done.returncode == 0, done.stderr
    assert _png_size(tmp_path / "view.png") == (1200, 700)
    assert "'condition_number': '∞'" in done.stdout and "'rank': '5'" in done.stdout, done.stdout
