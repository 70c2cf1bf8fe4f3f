"""``Robot.jacobian`` carries its warnings on every path: q outside the joint limits, a singularity.

The paths: the compiled hot path (the default request recalled, q a float64 array), the Python
path (q a list; rows selected; another form; the compiled path off), a point's Jacobian and the
analytical form. On each, the warnings must be the lines that
:func:`jacserve.analysis.result_warnings.annotate` adds to the same result built without them,
and must say what they say: the joint, its value and range; the rank at the singularity (the
planar 2R arm is singular at q2 = 0: its two columns of rows vx, vy are then parallel, closed form).
Where they are computed on first read, they appear in ``to_dict()``, ``==``, pickling and ``repr``.
"""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

import jacserve
from jacserve.analysis import result_warnings
from jacserve.analysis.result_warnings import annotate
from jacserve.core.conventions import Form
from jacserve.core.results import JacobianResult
from jacserve.kinematics import single

OUTSIDE = [4.5, 0.3]  # joint1 beyond its limit of pi rad
SINGULAR = [0.3, 0.0]  # q2 = 0: the arm stretched out


@pytest.fixture(scope="module")
def arm():
    return jacserve.load("planar-2r")


def _annotated(model, res):
    """annotate's lines for ``res`` built without warnings (by the dataclass ``__init__``)."""
    bare = JacobianResult(
        **{f.name: getattr(res, f.name) for f in dataclasses.fields(res) if f.name != "warnings"}
    )
    return annotate(model, bare).warnings


def _paths(arm, q, rows=None):
    """(name, result) of every path Robot.jacobian takes at q (``rows`` given where it may be), one by one."""
    qa = np.array(q, dtype=float)
    if rows is None:  # the compiled path takes the default request
        yield "compiled, fresh", arm.jacobian(qa)
        yield "compiled, recalled", arm.jacobian(qa)
    yield "list q", arm.jacobian(list(q), rows=rows)
    yield "rows", arm.jacobian(qa, rows=rows or "vx,vy")
    yield "rows, recalled", arm.jacobian(qa, rows=rows or "vx,vy")
    yield "expressed in the tip", arm.jacobian(qa, expressed_in="tip", rows=rows)
    yield "screw form, rows", arm.jacobian(qa, form="screw", rows="vx,vy")  # all six: see test_contracts
    yield "body form, rows", arm.jacobian(qa, form="body", rows="vx,vy")
    yield "point", arm.jacobian(qa, point=(0.0, 0.0, 0.0), rows=rows)
    yield "analytical", arm.jacobian(qa, form="analytical", orientation="rpy", rows=rows)
    python = single.SingleCalls(arm, result_warnings.deferred_warnings, annotate, compiled=False)
    yield "python path", python.jacobian(qa, None, Form.CONVENTIONAL, None, rows)


def test_q_outside_the_limits_is_said_on_every_path(arm):
    lo, hi = arm.limits()
    assert OUTSIDE[0] > hi[0]  # the premise, from the URDF's limits
    for name, res in _paths(arm, OUTSIDE):
        assert res.warnings == _annotated(arm, res), name
        (line,) = [w for w in res.warnings if w.startswith("q outside the joint limits")]
        assert f"joint1 = 4.5 not in [{lo[0]:.6g}, {hi[0]:.6g}] rad" in line, (name, line)


def test_the_singularity_is_said_on_every_path(arm):
    J = arm.jacobian_matrix(np.array(SINGULAR), rows="vx,vy")
    assert abs(np.linalg.det(J)) < 1e-12  # closed form: det = L1 L2 sin(q2) = 0
    for name, res in _paths(arm, SINGULAR, "vx,vy"):
        assert res.warnings == _annotated(arm, res), name
        assert any(w.startswith("at a singularity: rank 1 < 2") for w in res.warnings), (name, res.warnings)
    assert arm.jacobian([0.3, 0.9], rows="vx,vy").warnings == ()


def test_the_singularity_is_said_on_the_compiled_path():
    # The UR5 with q5 = 0: the axes of joints 4 and 6 line up (its wrist singularity): rank 5 of 6.
    ur5 = jacserve.load("ur5")
    q = np.array([0.3, -1.1, 1.4, -0.2, 0.0, 0.4])
    assert np.linalg.matrix_rank(ur5.jacobian_matrix(q), tol=1e-9) == 5

    def paths():
        yield "fresh", ur5.jacobian(q)
        yield "recalled", ur5.jacobian(q)
        python = single.SingleCalls(ur5, result_warnings.deferred_warnings, annotate, compiled=False)
        yield "python path", python.jacobian(q, None, Form.CONVENTIONAL, None, None)

    for name, res in paths():
        assert res.warnings == _annotated(ur5, res), name
        assert any(w.startswith("at a singularity: rank 5 < 6") for w in res.warnings), (name, res.warnings)
    assert ur5.jacobian(q + np.array([0, 0, 0, 0, 0.5, 0])).warnings == ()


def test_jacobian_matrix_is_the_bare_array(arm):
    got = arm.jacobian_matrix(np.array(OUTSIDE))
    assert type(got) is np.ndarray  # no warnings: documented in its docstring
    assert "no warnings" in type(arm).jacobian_matrix.__doc__


def test_warnings_computed_on_first_read_show_everywhere(arm):
    def fresh():
        return arm.jacobian(np.array(OUTSIDE))

    res = fresh()
    assert callable(vars(res)["warnings"])  # not computed yet: the recipe
    expected = _annotated(arm, res)
    assert expected and res.to_dict()["warnings"] == list(expected)
    res = fresh()
    assert repr(res).endswith("1 warning)")
    res = fresh()
    twin = pickle.loads(pickle.dumps(res))
    assert vars(twin)["warnings"] == expected and twin == res
    res = fresh()
    built = JacobianResult(**{f.name: getattr(fresh(), f.name) for f in dataclasses.fields(res)})
    assert res == built and built.warnings == expected
    res = fresh()
    assert dataclasses.replace(res, model="x").warnings == expected
    assert res.with_warnings("another").warnings == (*expected, "another")
