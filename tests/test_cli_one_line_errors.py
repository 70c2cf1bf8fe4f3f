"""Bad input on models the CLI was not tuned on: one line on stderr, led by the flag the user gave.

The library names the argument an error is about (``frame`` for every frame); the CLI maps it to
the flag that was given (``--expressed-in``, ``--wrench-frame``), and flags that do not apply to
the problem asked (``--point`` with ``--capacity``) are refused rather than ignored.
"""

from __future__ import annotations

import pytest

from jacserve.cli import main


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize(
    "argv,flag",
    [
        (["jacobian", "kinova", "--expressed-in", "nope"], "--expressed-in"),
        (["statics", "ur10", "--wrench", "1,0,0,0,0,0", "--wrench-frame", "nope"], "--wrench-frame"),
        (["jacobian", "ur10", "--frame", "nope"], "--frame"),
        (["singularity", "ur10", "--rows", "vq"], "--rows"),
        (["statics", "ur5", "--capacity", "--point", "0,0,0.1"], "--point"),
        (["statics", "ur5", "--capacity", "--wrench-frame", "wrist_3_link"], "--wrench-frame"),
        (["statics", "xarm7", "--wrench", "1,0,0,0,0,0", "--direction", "1,0,0"], "--direction"),
        (["sweep", "z1", "--deg", "--grid", "joint9=0:90:3", "--out", "x.npz"], "--grid"),
        (["analyze", "ur10", "--report", "r.pdf"], "--report"),
        (
            ["acceleration", "ur10", "--qdot", "0,0,0,0,0,0", "--qddot", "0,0,0,0,0,0", "--rows", "bx"],
            "--rows",
        ),
    ],
)
def test_errors_name_the_flag_given(capsys, argv, flag):
    code, out, err = run(capsys, *argv)
    assert code == 1 and out == ""
    assert err.count("\n") == 1 and err.split(": error: ")[1].startswith(flag), err
