"""Contracts that hold by construction: walked over every declared analysis and every result type.

* every declared analysis answers, through the CLI and through :func:`declarations.call`, a result
  with the same ``warnings`` (and its JSON carries them);
* every result type of :mod:`jacserve.core.results` prints as a labelled table of its own;
* every CLI flag with choices refuses a bad value listing exactly the declared choices, and the
  library's own error for a bad form lists the forms the Jacobian's parser accepts.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import jacserve
from jacserve.core import results, tables
from jacserve.core.errors import InputError
from jacserve.usecases import catalog, declarations
from jacserve.usecases.declarations import Kind

from helpers import run_cli

# planar-2r, outside joint1's limits and stretched (q2 = 0): both warnings are due on every result.
_Q = (4.5, 0.0)
_VECTORS = {
    Kind.JOINT_RATES: "0.1,0.2",
    Kind.JOINT_EFFORTS: "1,2",
    Kind.TASK_VECTOR: "0.1,0.2",
    Kind.WRENCH: "1,0,0,0,0,0",
}


def _argv(analysis) -> list[str]:
    argv = [analysis.name, "planar-2r", "--q", ",".join(map(str, _Q))]
    for p in analysis.cli_params()[1:]:
        if p.required:
            argv += [p.option, _VECTORS[p.kind]]
    if analysis.name == "statics":
        argv += ["--wrench", _VECTORS[Kind.WRENCH]]
    return argv


@pytest.mark.parametrize("name", list(catalog.analyses()))
def test_every_declared_analysis_carries_its_warnings_on_every_path(name, capsys):
    analysis = catalog.get(name)
    code, out, err = run_cli(capsys, *_argv(analysis), "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert any(w.startswith("q outside the joint limits: joint1 = 4.5") for w in doc["warnings"]), doc
    robot = jacserve.load("planar-2r")
    given = {}
    for p in analysis.params[1:]:
        if p.required:
            given[p.name] = np.array(_VECTORS[p.kind].split(","), dtype=float)
    if name == "statics":
        given["wrench"] = np.array(_VECTORS[Kind.WRENCH].split(","), dtype=float)
    result = declarations.call(analysis, robot, np.array(_Q), given)
    assert list(result.warnings) == doc["warnings"]
    code, text, err = run_cli(capsys, *_argv(analysis))
    assert code == 0 and text.strip()
    assert [line.removeprefix("warning: ") for line in err.splitlines()] == doc["warnings"]


def _result_types():
    for name in results.__all__:
        cls = getattr(results, name)
        if cls is results.Result:  # the base class
            continue
        if isinstance(cls, type) and dataclasses.is_dataclass(cls) and name.endswith(("Result", "Report")):
            yield cls


@pytest.mark.parametrize("cls", list(_result_types()), ids=lambda c: c.__name__)
def test_every_result_type_has_a_labelled_table_of_its_own(cls):
    # The generic table (one row per scalar field) is for parts and for analyses declared elsewhere.
    assert tables.has_table(cls), f"{cls.__name__} prints only the generic field table"


@pytest.mark.parametrize(
    ("name", "param"),
    [(a.name, p.name) for a in catalog.analyses().values() for p in a.cli_params() if p.kind is Kind.CHOICE],
)
def test_every_choice_error_lists_the_declared_choices(name, param, capsys):
    analysis = catalog.get(name)
    p = analysis.param(param)
    with pytest.raises(SystemExit):
        run_cli(capsys, *_argv(analysis), p.option, "bogus")
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "(choose from " + ", ".join(f"'{c}'" for c in p.choices) + ")" in err, err


def test_the_library_lists_the_forms_its_jacobian_accepts():
    forms = catalog.get("jacobian").param("form").choices
    robot = jacserve.load("planar-2r")
    with pytest.raises(InputError) as raised:
        robot.jacobian([0.1, 0.2], form="scre")
    assert str(raised.value).endswith("valid forms: " + ", ".join(forms)), raised.value
    for accepted in forms:
        kwargs = {"orientation": "rpy"} if accepted == "analytical" else {}
        robot.jacobian([0.1, 0.2], form=accepted, **kwargs)  # each listed form is accepted
    with pytest.raises(InputError) as raised:
        robot.jacobian_dot([0.1, 0.2], [1.0, 0.5], form="scre")
    assert str(raised.value).endswith(
        "valid forms: " + ", ".join(catalog.get("jacobian-dot").param("form").choices)
    )
    velocity_forms = catalog.get("velocity").param("form").choices
    with pytest.raises(InputError) as raised:
        robot.velocity([0.1, 0.2], [1.0, 0.5], form="scre")
    assert str(raised.value).endswith("valid forms: " + ", ".join(velocity_forms)), raised.value


_PLANAR_4R = """<robot name="planar_4r">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="l4"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="40" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="30" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="20" velocity="1"/></joint>
  <joint name="j4" type="revolute"><parent link="l3"/><child link="l4"/>
    <origin xyz="0.2 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
  <joint name="t" type="fixed"><parent link="l4"/><child link="tip"/><origin xyz="0.1 0 0"/></joint>
</robot>"""


@pytest.mark.parametrize("flags", [["--capacity"], ["--tau", "1,2,3,4"]], ids=["capacity", "tau"])
def test_statics_warnings_judge_the_selected_rows(flags, tmp_path, capsys):
    """Rows vx,vy of a planar 4R from its path: regular (rank 2 = m), as singularity says; all rows not."""
    urdf = tmp_path / "planar_4r.urdf"
    urdf.write_text(_PLANAR_4R)
    q = "0.3,0.5,-0.4,0.6"
    code, out, err = run_cli(capsys, "singularity", urdf, "--q", q, "--rows", "vx,vy", "--json")
    assert code == 0 and json.loads(out)["rank"] == 2 and not json.loads(out)["singular"]
    code, out, err = run_cli(capsys, "statics", urdf, "--q", q, *flags, "--rows", "vx,vy", "--json")
    assert code == 0, err
    assert not any("singularity" in w for w in json.loads(out)["warnings"]), json.loads(out)["warnings"]
    # Without rows: all of them (six, or the capacity's fx,fy,fz), where a planar arm is singular.
    code, out, err = run_cli(capsys, "statics", urdf, "--q", q, *flags, "--json")
    assert code == 0, err
    assert any(w.startswith("at a singularity: rank") for w in json.loads(out)["warnings"])


@pytest.mark.parametrize(
    ("name", "param", "call", "words"),
    [
        (
            "jacobian",
            "orientation",
            lambda r: r.jacobian([0.1, 0.2], form="analytical", orientation="x"),
            "orientations",
        ),
        (
            "inverse-velocity",
            "method",
            lambda r: r.inverse_velocity([0.1, 0.2], [0.1, 0.2], method="x"),
            "methods",
        ),
        ("statics", "pairing", lambda r: r.statics([0.1, 0.2], [1, 0, 0, 0, 0, 0], pairing="x"), "pairings"),
        ("velocity", "form", lambda r: r.velocity([0.1, 0.2], [1.0, 0.5], form="x"), "forms"),
    ],
)
def test_the_library_errors_list_what_the_declarations_offer(name, param, call, words):
    """The library's parser and the front ends' choices are one list: the error names exactly it."""
    choices = catalog.get(name).param(param).choices
    with pytest.raises(InputError) as raised:
        call(jacserve.load("planar-2r"))
    message = str(raised.value)
    assert f"valid {words}: " + ", ".join(choices) in message, message
    assert raised.value.field == param


def test_the_acceleration_table_gives_alpha_in_rad_per_s2():
    table = jacserve.load("planar-2r").acceleration([0.3, 0.9], [1, 2], [0.1, 0.2]).as_table()
    units = dict(zip(table.index, (row[-1] for row in table.cells)))
    assert units == {"ax": "m/s²", "ay": "m/s²", "az": "m/s²"} | {f"alpha{c}": "rad/s²" for c in "xyz"}


@pytest.mark.parametrize("q", [(0.3, 0.0), (0.3, 0.9)])
def test_the_singularity_warning_does_not_depend_on_the_twist_form(q):
    """All six rows of any twist form are one invertible transform of the conventional six."""
    robot = jacserve.load("planar-2r")
    singular = catalog.get("singularity").run(robot, q, rows="all").singular
    for form in ("conventional", "screw", "body"):
        warned = any("singularity" in w for w in robot.jacobian(q, form=form, rows="all").warnings)
        assert warned == singular, (form, q)


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (
            ["singularity", "planar-2r", "--scan", "5", "--seed", "-1"],
            "--seed: -1 is out of range; it must be >= 0",
        ),
        (["singularity", "planar-2r", "--scan", "5", "--max-points", "0"], "--max-points: 0 is out of range"),
        (
            ["singularity", "planar-2r", "--grid", "joint1,joint2", "--steps", "2"],
            "--steps: a grid has between 3",
        ),
        (
            ["statics", "planar-2r", "--direction", "1,0,0"],
            "--direction: direction applies to the force capacity",
        ),
        (
            ["statics", "planar-2r", "--capacity", "--rows", "vx,wz"],
            "--rows: force capacity is of a pure force",
        ),
        (["view", "planar-2r", "--q", "1,2,3"], "jacserve view: error: --q: q has 3 values"),
    ],
)
def test_declared_bounds_and_rules_hold_on_every_command(argv, line, capsys):
    code, out, err = run_cli(capsys, *argv)
    assert code == 1 and out == "" and err.count("\n") == 1
    assert line in err, err


def test_the_statics_use_case_still_takes_the_keywords_of_the_one_it_was_split_from():
    from jacserve.usecases import commands

    robot = jacserve.load("planar-2r")
    q = [0.3, 0.9]
    assert commands.statics(robot, q, tau=[1.0, 2.0]) == commands.inverse_statics(robot, q, [1.0, 2.0])
    assert commands.statics(robot, q, capacity=True) == commands.force_capacity(robot, q)
    with pytest.raises(TypeError, match="unexpected keyword argument 'bogus'"):
        commands.statics(robot, q, bogus=1)
