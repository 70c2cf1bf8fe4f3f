"""Results and robots behave like values: ``==`` by value, pickling, copying, a short ``repr``.

Every result type that the library builds is built here (each Robot method, the analyze use case,
a singularity scan, and the parts nested in them); each must compare equal to its pickled and
deep-copied twins and to itself, unequal to a result whose numbers differ, refuse ``hash``, and
show a one-line ``repr``. Robots pickle and deep-copy as their canonical URDF and options, so
``ProcessPoolExecutor.map(robot.jacobian, qs)`` works; the workers' answers are checked against
Pinocchio's ``computeFrameJacobian`` on a Data of this process. Nothing is timed here.
"""

from __future__ import annotations

import ast
import copy
import dataclasses
import inspect
import multiprocessing
import pickle
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pinocchio as pin
import pytest

import jacserve
import jacserve.robot
from jacserve.analysis.scan import scan
from jacserve.core import results
from jacserve.core.results import JacobianResult
from jacserve.usecases.analyze import analyze

from helpers import assert_close

Q_UR5 = np.array([0.3, -1.1, 1.4, -0.2, 0.9, 0.4])


@pytest.fixture(scope="module")
def ur5():
    return jacserve.load("ur5")


@pytest.fixture(scope="module")
def arm():
    return jacserve.load("planar-2r")


def _every_result(ur5, arm) -> list:
    """One result of every kind the library builds, nested parts included."""
    q, qdot = Q_UR5, np.linspace(-0.5, 0.5, 6)
    built = [
        ur5.jacobian(q),
        ur5.jacobian(q, rows="vx,wz", form="body"),
        ur5.jacobian(q, point=(0.0, 0.0, 0.1)),
        ur5.jacobian(q, form="analytical", orientation="rpy"),
        ur5.jacobian_dot(q, qdot),
        ur5.velocity(q, qdot),
        ur5.inverse_velocity(q, [0.1, 0, 0, 0, 0, 0]),
        ur5.statics(q, [0, 0, 10, 0, 0, 0], gravity=True, wrench_frame="wrist_3_link"),
        ur5.inverse_statics(q, np.ones(6)),
        ur5.singularity(q, gradient=True),
        arm.singularity([0.3, 0.0], gradient=True),  # NaN in its gradient
        ur5.force_capacity(q),
        ur5.acceleration(q, qdot, np.zeros(6)),
        ur5.inverse_acceleration(q, qdot, [0.1, 0, 0, 0, 0, 0]),
        analyze(arm, [0.3, 0.9]),
        scan(arm, np.array([0.3, 0.9]), arm.default_frame, "vx,vy", steps=9, samples=20, max_points=2),
    ]
    out, seen = [], set()

    def walk(value):
        if isinstance(value, results._Result):
            if id(value) not in seen:
                seen.add(id(value))
                out.append(value)
                for f in dataclasses.fields(value):
                    walk(getattr(value, f.name))
        elif isinstance(value, (tuple, list)):
            for v in value:
                walk(v)

    for res in built:
        walk(res)
    return out


@pytest.fixture(scope="module")
def every_result(ur5, arm):
    return _every_result(ur5, arm)


def test_every_kind_of_result_is_built(every_result):
    kinds = {type(r).__name__ for r in every_result}
    assert {
        "JacobianResult",
        "JacobianDotResult",
        "VelocityResult",
        "LinkVelocity",
        "InverseVelocityResult",
        "StaticsResult",
        "LinkForce",
        "InverseStaticsResult",
        "SingularityResult",
        "Direction",
        "Ellipsoid",
        "Measures",
        "SecondOrder",
        "CapacityResult",
        "AccelerationResult",
        "InverseAccelerationResult",
        "AnalyzeResult",
        "ScanResult",
        "SingularPoint",
    } <= kinds, kinds


def test_every_result_equals_its_pickled_and_copied_twins(every_result):
    for res in every_result:
        for twin in (pickle.loads(pickle.dumps(res)), copy.deepcopy(res), copy.copy(res)):
            assert type(twin) is type(res)
            assert twin == res and res == twin and not (twin != res), type(res).__name__
            assert twin.to_dict() == res.to_dict() and repr(twin) == repr(res)
        assert res == res


def test_every_result_type_is_a_frozen_dataclass_with_the_shared_methods():
    # Every result type in the module, built or not: frozen (assignment and deletion raise the dataclass
    # error), with _Result's ==, hash and repr, whatever the decorator was told to generate.
    named = [getattr(results, name) for name in results.__all__]  # those imported on first use too
    types = [obj for obj in named if isinstance(obj, type) and issubclass(obj, results._Result)]
    types = [obj for obj in types if obj is not results._Result]
    assert len(types) >= 35, [t.__name__ for t in types]
    for cls in types:
        assert dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen, cls.__name__
        for name in ("__eq__", "__hash__", "__repr__"):
            assert cls.__dict__[name] is results._Result.__dict__[name], (cls.__name__, name)


def test_assigning_or_deleting_a_field_of_a_result_raises(every_result):
    for res in every_result:
        name = dataclasses.fields(res)[0].name
        with pytest.raises(dataclasses.FrozenInstanceError, match=f"cannot assign to field '{name}'"):
            setattr(res, name, None)
        with pytest.raises(dataclasses.FrozenInstanceError, match=f"cannot delete field '{name}'"):
            delattr(res, name)
        with pytest.raises(dataclasses.FrozenInstanceError):
            res.warnings = ("x",)
        with pytest.raises(dataclasses.FrozenInstanceError):
            res.new_attribute = 1
        changed = res.with_(warnings=("x",))
        assert changed.warnings == ("x",) and changed != res and type(changed) is type(res)


def test_equality_is_by_value_and_tells_differences(ur5, arm):
    a, b = ur5.jacobian(Q_UR5), ur5.jacobian(Q_UR5.copy())
    assert a == b and a is not b and a.matrix is not b.matrix  # equal values, not the same arrays
    other = ur5.jacobian(Q_UR5 + 1e-9)
    assert a != other and not (a == other)  # one ulp-level difference in q is a difference
    assert a != a.with_(rows=("vx", "vy", "vz", "wx", "wy", "wy"))
    assert a != a.with_(matrix=a.matrix[:3])  # another shape: unequal, no broadcasting
    assert a != a.with_(warnings=("a warning",))
    assert (a == "not a result") is False and a != None  # noqa: E711
    s1, s2 = arm.singularity([0.3, 0.0], gradient=True), arm.singularity([0.3, 0.0], gradient=True)
    assert np.isnan(s1.manipulability_gradient).any() and s1 == s2  # NaN at the same place is equal
    assert s1 != arm.singularity([0.3, 1e-3], gradient=True)
    v = ur5.velocity(Q_UR5, np.ones(6))
    w = ur5.velocity(Q_UR5, np.ones(6))
    assert v == w and v != ur5.velocity(Q_UR5, 2 * np.ones(6))  # nested LinkVelocity tuples compared
    assert v.with_(links=v.links[:-1]) != v


def test_results_are_not_hashable_all_alike(every_result):
    for res in every_result:
        with pytest.raises(TypeError, match="unhashable"):
            hash(res)
    for cls in (getattr(results, name) for name in results.__all__):
        if isinstance(cls, type) and issubclass(cls, results._Result):
            assert cls.__eq__ is results._Result.__eq__ and cls.__hash__ is results._Result.__hash__
            assert cls.__repr__ is results._Result.__repr__, cls


def test_repr_is_a_short_labelled_summary(every_result, ur5):
    for res in every_result:
        text = repr(res)
        assert text.startswith(type(res).__name__ + "(") and text.endswith(")"), text
        assert "\n" not in text and "array(" not in text and len(text) < 600, text
        for f in dataclasses.fields(res):
            value = getattr(res, f.name)
            if isinstance(value, np.ndarray):
                assert f"{f.name} {'×'.join(map(str, value.shape))}" in text, (text, f.name)
    text = repr(ur5.jacobian(Q_UR5))
    assert text.startswith(
        "JacobianResult(matrix 6×6, rows vx..wz, joints shoulder_pan_joint..wrist_3_joint, "
        "form 'conventional', frame 'tool0', expressed_in "
    ), text


# ---------------------------------------------------------------------------------- robots
def _same_robot(a, b):
    assert type(b) is type(a) and b is not a
    assert (b.name, b.default_frame, b.default_rows, b.source) == (
        a.name,
        a.default_frame,
        a.default_rows,
        a.source,
    )
    assert b.joint_names == a.joint_names and b.urdf == a.urdf
    for frame in (a.default_frame, a.base_frame):
        want = pin.computeFrameJacobian(
            a.model, a.model.createData(), Q_UR5[: a.n], a.frame_id(frame), pin.LOCAL_WORLD_ALIGNED
        )
        assert_close(b.jacobian_matrix(Q_UR5[: a.n], frame), want, 0.0)
        assert b.jacobian(Q_UR5[: a.n], frame) == a.jacobian(Q_UR5[: a.n], frame)


def test_a_robot_pickles_and_copies_as_its_urdf_and_options(ur5):
    locked = jacserve.load("ur5", lock={"wrist_3_joint": 0.2}, frame="wrist_2_link")
    planar = jacserve.load("planar-2r")
    for r in (ur5, locked, planar):
        r.jacobian(Q_UR5[: r.n])  # a request planned, handed to the compiled path: not pickled
        for twin in (pickle.loads(pickle.dumps(r)), copy.deepcopy(r), copy.copy(r)):
            _same_robot(r, twin)
    assert locked.n == 5 and pickle.loads(pickle.dumps(locked)).n == 5  # the lock kept
    assert pickle.loads(pickle.dumps(planar)).default_rows == planar.default_rows == "vx,vy"


def _pool_jacobians(robot, qs, method: str):
    context = multiprocessing.get_context(method)
    with ProcessPoolExecutor(max_workers=2, mp_context=context) as pool:
        return list(pool.map(robot.jacobian, qs, timeout=240))


@pytest.mark.parametrize("method", ["spawn", "fork"])
def test_robot_jacobian_maps_over_a_process_pool(ur5, method):
    if method not in multiprocessing.get_all_start_methods():
        pytest.skip(f"no {method} start method on this platform")
    qs = list(ur5.random_configurations(6, np.random.default_rng(5)))
    got = _pool_jacobians(ur5, qs, method)
    data = ur5.model.createData()
    for q, res in zip(qs, got):
        assert type(res) is JacobianResult and res == ur5.jacobian(q)
        want = pin.computeFrameJacobian(ur5.model, data, q, ur5.frame_id("tool0"), pin.LOCAL_WORLD_ALIGNED)
        assert_close(res.matrix, want, 0.0)


# ---------------------------------------------------------------------------------- the facade
def test_the_robot_class_stays_under_300_lines():
    tree = ast.parse(inspect.getsource(jacserve.robot))
    (robot,) = [n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "Robot"]
    assert robot.end_lineno - robot.lineno + 1 <= 300


def test_assemble_is_gone():
    assert not hasattr(results._Result, "assemble")


def test_report_result_types_are_named_by_results_and_imported_on_first_use():
    # In a fresh interpreter: importing the results defines the analyses' types, not the reports';
    # the first report type asked for imports them all, the same objects as their own module's.
    probe = (
        "import pickle, sys\n"
        "from jacserve.core import results\n"
        "before = 'jacserve.core.report_results' in sys.modules\n"
        "scan = results.ScanResult\n"
        "from jacserve.core import report_results\n"
        "same = all(getattr(results, n) is getattr(report_results, n) for n in report_results.__all__)\n"
        # a pickle made before the move names the type by its old module: it loads the same type
        "old = pickle.loads(b'cjacserve.core.results\\nSnapshotResult\\n.')\n"
        "old = old is report_results.SnapshotResult\n"
        "named = set(report_results.__all__) <= set(results.__all__)\n"
        "print(before, same, old, 'ScanResult' in dir(results), named)\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "True", "True", "True", "True"]
    with pytest.raises(AttributeError, match="has no attribute 'NoSuchResult'"):
        results.NoSuchResult  # noqa: B018
