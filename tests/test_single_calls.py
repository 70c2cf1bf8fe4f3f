"""Single calls (robot.jacobian, robot.jacobian_matrix): their call plans against independent references.

The plan of a request is recalled from the thread's last request by the identity of its arguments;
these tests alternate requests, change rows in place, call from several threads, and check every
answer against Pinocchio through another algorithm (``computeJointJacobians`` + ``getFrameJacobian``)
and against the native NumPy reimplementation. The labelled result is built without the dataclass
``__init__``; it is compared field by field with the one ``__init__`` builds. Nothing is timed here.
"""

from __future__ import annotations

import collections
import dataclasses
import pickle
import threading
import types

import numpy as np
import pinocchio as pin
import pytest

import jacserve
from jacserve.analysis.result_warnings import annotate
from jacserve.core.results import JacobianResult
from jacserve.kinematics import single
from jacserve.kinematics.jacobian import jacobian_spec
from jacserve.verify import bench

from helpers import assert_close, run_threads

TOL = 1e-12
# Row labels of each form, in the order of its 6 rows (docs/conventions.md, "Twists: the three forms").
FORM_ROWS = {
    "conventional": ("vx", "vy", "vz", "wx", "wy", "wz"),
    "screw": ("wx", "wy", "wz", "vx", "vy", "vz"),
    "body": ("wx", "wy", "wz", "vx", "vy", "vz"),
}
_ANGULAR_FIRST = [3, 4, 5, 0, 1, 2]  # rows of Pinocchio's [v; w] in the angular-first order

ONE_JOINT = (
    "<robot name='one'><link name='base'/><link name='arm'/><link name='tip'/>"
    "<joint name='j1' type='revolute'><parent link='base'/><child link='arm'/><axis xyz='0 0 1'/>"
    "<origin xyz='0 0 0.1'/><limit lower='-2' upper='2' effort='1' velocity='1'/></joint>"
    "<joint name='tip_joint' type='fixed'><parent link='arm'/><child link='tip'/>"
    "<origin xyz='0.3 0.1 0'/></joint></robot>"
)
MIMIC = (
    "<robot name='mimic'><link name='base'/><link name='a'/><link name='b'/><link name='c'/>"
    "<link name='tip'/>"
    "<joint name='j1' type='revolute'><parent link='base'/><child link='a'/><axis xyz='0 0 1'/>"
    "<origin xyz='0 0 0.2'/><limit lower='-2' upper='2' effort='1' velocity='1'/></joint>"
    "<joint name='j2' type='prismatic'><parent link='a'/><child link='b'/><axis xyz='1 0 0'/>"
    "<origin xyz='0.1 0 0' rpy='0.2 0 0'/><limit lower='-1' upper='1' effort='1' velocity='1'/></joint>"
    "<joint name='j3' type='revolute'><parent link='b'/><child link='c'/><axis xyz='0 1 0'/>"
    "<origin xyz='0.3 0 0'/><limit lower='-2' upper='2' effort='1' velocity='1'/>"
    "<mimic joint='j1' multiplier='0.5' offset='0.1'/></joint>"
    "<joint name='tip_joint' type='fixed'><parent link='c'/><child link='tip'/>"
    "<origin xyz='0.2 0 0.05'/></joint></robot>"
)


def _model(robot, name):
    if name == "one-joint":
        return jacserve.load_urdf(ONE_JOINT, frame="tip")
    if name == "mimic":
        return jacserve.load_urdf(MIMIC, frame="tip")
    return robot(name)


def pin_other_algorithm(r, q, frame, form, expressed_in=None):
    """Pinocchio's 6×n Jacobian in ``form`` by ``computeJointJacobians`` + ``getFrameJacobian``."""
    model = r.model
    data = model.createData()
    q_pin = r.to_pinocchio(q)
    pin.computeJointJacobians(model, data, q_pin)  # also places every joint (a full forward pass)
    ref = {"conventional": pin.LOCAL_WORLD_ALIGNED, "screw": pin.WORLD, "body": pin.LOCAL}[form]
    J = pin.getFrameJacobian(model, data, r.frame_id(frame), ref).reshape(6, -1)
    if form != "conventional":
        return J[_ANGULAR_FIRST]  # [v; w] -> [w; v]
    if expressed_in is not None:
        R_k_0 = pin.updateFramePlacement(model, data, r.frame_id(expressed_in)).rotation.T
        J = np.vstack((R_k_0 @ J[:3], R_k_0 @ J[3:]))  # both blocks in {k}'s axes
    return J


def _requests(r):
    """(kwargs, form, expressed_in, row labels) of the requests tried on a model."""
    middle = r.joints[len(r.joints) // 2].child
    out = [
        ({}, "conventional", None, None),
        ({"form": "screw"}, "screw", None, None),
        ({"form": "body", "rows": "wz,vx"}, "body", None, ("wz", "vx")),
        ({"expressed_in": middle}, "conventional", middle, None),
        ({"rows": ["vz", "wx", "vx"]}, "conventional", None, ("vz", "wx", "vx")),
        ({"rows": ("wy",), "form": "screw"}, "screw", None, ("wy",)),
        ({"frame": middle, "form": "conventional"}, "conventional", None, None),
    ]
    return out


@pytest.mark.parametrize(
    "name",
    ["ur5", "panda", "planar-2r", "cylindrical-rpp", "double_pendulum_continuous", "one-joint", "mimic"],
)
def test_single_calls_equal_pinocchio_by_another_algorithm_and_the_native_code(robot, rng, name):
    r = _model(robot, name)
    requests = _requests(r)
    Q = r.random_configurations(4, rng)
    for q in Q:
        # twice round, so that every request is met both fresh and recalled as this thread's last one
        for kwargs, form, expressed_in, rows in requests + requests[::-1] + [requests[0], requests[0]]:
            frame = kwargs.get("frame", r.default_frame)
            full = pin_other_algorithm(r, q, frame, form, expressed_in)
            native = r.native.jacobian(q, frame, form, expressed_in)
            labels = FORM_ROWS[form] if rows is None else rows
            idx = [FORM_ROWS[form].index(label) for label in labels]
            labelled = r.jacobian(q, **kwargs)
            bare = r.jacobian_matrix(q, **kwargs)
            what = f"{name} {kwargs}"
            assert type(labelled) is JacobianResult and isinstance(bare, np.ndarray)
            assert_close(labelled.matrix, full[idx], TOL, what)
            assert_close(labelled.matrix, native[idx], 1e-10, what + " vs native")
            assert_close(bare, labelled.matrix, 0.0, what)  # one Pinocchio call, both ways
            assert labelled.rows == labels and labelled.form == form and labelled.frame == frame
            assert labelled.joints == r.joint_names and labelled.model == r.name
            assert labelled.expressed_in == (expressed_in or (frame if form == "body" else r.base_frame))
            assert_close(labelled.q, q, 0.0)
            assert labelled.crosscheck is None and labelled.point is None
            # its warnings: the lines analysis.result_warnings.annotate adds to the same result
            assert labelled.warnings == annotate(r, labelled.with_(warnings=())).warnings, what


def test_equal_arguments_by_value_give_the_same_answer(robot):
    r = robot("ur5")
    q = np.array([0.3, -1.1, 1.4, -0.2, 0.9, 0.4])
    expected = pin_other_algorithm(r, q, "wrist_2_link", "conventional")
    first = "wrist_2" + "_link"  # equal strings, different objects: looked up by value
    second = "".join(["wrist_2", "_link"])
    assert first is not second
    for frame in (first, second, first, "tool0", second):
        want = expected if frame != "tool0" else pin_other_algorithm(r, q, "tool0", "conventional")
        assert_close(r.jacobian(q, frame).matrix, want, TOL, frame)
        assert_close(r.jacobian_matrix(q, frame), want, TOL, frame)


def test_rows_changed_in_place_are_seen_by_the_labelled_call_too(robot):
    r = robot("panda")
    q = r.neutral() + 0.2
    full = pin_other_algorithm(r, q, r.default_frame, "conventional")
    rows = ["vx", "wz"]
    res = r.jacobian(q, rows=rows)
    assert res.rows == ("vx", "wz")
    assert_close(res.matrix, full[[0, 5]], TOL)
    rows[:] = ["wy"]
    res = r.jacobian(q, rows=rows)
    assert res.rows == ("wy",)
    assert_close(res.matrix, full[[4]], TOL)


# ---------------------------------------------------------------------------------- bad q
BAD_Q = {
    "short": (np.zeros(5), "q has 5 values, model 'ur5' needs 6: shoulder_pan_joint"),
    "long list": ([0.0] * 7, "q has 7 values, model 'ur5' needs 6"),
    "2-d": (np.zeros((6, 1)), "q has (6, 1) values, model 'ur5' needs 6"),
    "0-d": (np.float64(0.5), "needs 6"),
    "nan": (np.array([0, 0, np.nan, 0, 0, 0.0]), "q is not finite for joint(s) elbow_joint"),
    "inf": (np.array([np.inf, 0, 0, 0, 0, 0.0]), "q is not finite for joint(s) shoulder_pan_joint"),
    "-inf and nan": (
        np.array([0, 0, 0, 0, -np.inf, np.nan]),
        "q is not finite for joint(s) wrist_2_joint, wrist_3_joint",
    ),
    "nan in a list": ([0, 0, 0, float("nan"), 0, 0], "q is not finite for joint(s) wrist_1_joint"),
    "string": ("abc", "q must be numbers, got the string 'abc'"),
    "None": (None, "model 'ur5' needs 6"),
}


@pytest.mark.parametrize("case", sorted(BAD_Q))
@pytest.mark.parametrize("primed", [False, True], ids=["fresh", "recalled"])
def test_bad_q_is_one_line_naming_what_is_valid(robot, case, primed):
    r = jacserve.load("ur5") if not primed else robot("ur5")
    if primed:  # the request recalled as this thread's last one: the q check still runs
        r.jacobian(np.zeros(6), "tool0")
        r.jacobian_matrix(np.zeros(6), "tool0")
    q, message = BAD_Q[case]
    for call in (r.jacobian, r.jacobian_matrix):
        with pytest.raises(jacserve.ConfigurationError) as err:
            call(q, "tool0")
        text = str(err.value)
        assert message in text and "\n" not in text, text
        assert err.value.field == "q"
        assert isinstance(err.value, jacserve.JacserveError)


def test_q_other_than_a_float_array_is_converted_as_before(robot):
    r = robot("ur5")
    q = np.array([1, -1, 2, 0, 1, -2])  # integers: valid numbers
    expected = pin_other_algorithm(r, q.astype(float), "tool0", "conventional")
    for given in (q, list(q), tuple(q.tolist()), q.astype(np.float32)):
        res = r.jacobian(given, "tool0")
        assert res.q.dtype == np.float64 and res.q.shape == (6,)
        assert_close(res.matrix, expected, TOL, type(given).__name__)
        assert_close(r.jacobian_matrix(given, "tool0"), expected, TOL)
    big = np.full(6, 1e200)  # finite though its sum overflows: checked in full, then accepted
    with np.errstate(over="ignore", invalid="ignore"):
        assert r.jacobian(big, "tool0").matrix.shape == (6, 6)


# ---------------------------------------------------------------------------------- the result
def _twin(res: JacobianResult) -> JacobianResult:
    """The same result built by the dataclass ``__init__``."""
    return JacobianResult(**{f.name: getattr(res, f.name) for f in dataclasses.fields(res)})


def test_the_single_call_result_is_the_dataclass_init_builds(robot):
    r = robot("ur5")
    q = np.array([0.1, -0.7, 1.1, 0.3, -0.5, 0.8])
    res = r.jacobian(q, rows="vx,wz")
    twin = _twin(res)
    assert type(res) is JacobianResult
    assert list(vars(res)) == list(vars(twin)) == [f.name for f in dataclasses.fields(JacobianResult)]
    assert repr(res) == repr(twin)
    assert res.to_dict() == twin.to_dict()
    assert str(res) == str(twin)
    assert res == res and res["rows"] == ("vx", "wz")
    same_arrays = dataclasses.replace(twin, matrix=res.matrix, q=res.q)
    assert res == same_arrays  # field-wise equality (the arrays compared by identity first)
    back = pickle.loads(pickle.dumps(res))
    assert type(back) is JacobianResult and repr(back) == repr(res)
    changed = dataclasses.replace(res, model="other")
    assert type(changed) is JacobianResult and changed.model == "other" and changed.rows == res.rows
    assert res.with_(frame="x").frame == "x" and res.frame == "tool0"


def test_the_single_call_result_is_read_only_like_any_result(robot):
    r = robot("ur5")
    q = np.full(6, 0.3)
    res = r.jacobian(q)
    for name in ("matrix", "rows", "q", "warnings", "new_attribute"):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(res, name, None)
    with pytest.raises(dataclasses.FrozenInstanceError):
        del res.matrix
    twin = _twin(res)  # its arrays as writeable as those of a result built by __init__
    assert res.matrix.flags.writeable == twin.matrix.flags.writeable
    assert res.q.flags.writeable == twin.q.flags.writeable
    q[:] = 0.0  # the caller's array changes: the result keeps its own q
    assert_close(res.q, np.full(6, 0.3), 0.0)
    other = r.jacobian(q)
    assert not np.shares_memory(res.matrix, other.matrix) and not np.shares_memory(res.q, other.q)


def test_call_plan_labels_follow_the_result_fields(robot):
    r = robot("panda")
    plan = single.call_plan(r, jacobian_spec(r, r.default_frame, "body", None, "wz,vy"))
    assert list(plan.labels) == [f.name for f in dataclasses.fields(JacobianResult)]
    assert plan.direct is None and plan.q_shape == (7,)  # rows selected: not Pinocchio's matrix as it is
    bare = single.call_plan(r, jacobian_spec(r, r.default_frame, "conventional"))
    assert bare.direct == r.frame_id(r.default_frame)
    matrix, q = np.ones((2, 7)), np.zeros(7)
    res = single.labelled_result(plan, matrix, q)
    assert res.matrix is matrix and res.q is q and res.rows == ("wz", "vy") and res.form == "body"
    assert (
        plan.labels["matrix"] is None and plan.labels["q"] is None
    )  # the plan's dict is copied, never filled


# ---------------------------------------------------------------------------------- threads
def test_threads_each_use_their_own_data_and_get_their_own_answers(robot):
    # Pinocchio holds the GIL through one call; a request in {k} takes three calls on one Data
    # (computeFrameJacobian, forwardKinematics, updateFramePlacement), which a shared Data would race.
    r = robot("ur5")
    rng = np.random.default_rng(7)
    Q = r.random_configurations(40, rng)
    requests = [
        ("tool0", None, None),
        ("tool0", "wrist_3_link", None),
        ("wrist_1_link", None, "vx,vy,wz"),
        ("wrist_2_link", "shoulder_link", "vx,vy,wz"),
    ]
    expected = {
        (i, k): pin_other_algorithm(r, Q[i], frame, "conventional", expressed_in)[
            slice(None) if rows is None else [0, 1, 5]
        ]
        for i in range(len(Q))
        for k, (frame, expressed_in, rows) in enumerate(requests)
    }
    failures, datas = [], []
    start = threading.Barrier(4)

    def work(shift: int) -> None:
        start.wait()
        datas.append(r.data())  # kept alive: their ids stay distinct
        for rep in range(100):
            for i in range(len(Q)):
                k = (i + shift + rep) % len(requests)  # every thread switches requests all the time
                frame, expressed_in, rows = requests[k]
                kwargs = {"expressed_in": expressed_in, "rows": rows}
                got = (
                    r.jacobian(Q[i], frame, **kwargs).matrix
                    if i % 2
                    else r.jacobian_matrix(Q[i], frame, **kwargs)
                )
                if np.max(np.abs(got - expected[i, k])) > TOL:
                    failures.append((shift, i, k))

    run_threads(work, 4)  # switching threads as often as possible
    assert not failures, failures[:5]
    assert len({id(d) for d in datas}) == 4  # one pin.Data per thread


# ---------------------------------------------------------------------------------- the bench
def test_the_bench_times_exactly_these_calls(robot):
    """The single-call figures time ``robot.jacobian(q, frame)``, ``robot.jacobian_matrix(q, frame)``
    and the raw ``computeFrameJacobian(model, data, q, fid, LOCAL_WORLD_ALIGNED)``, equally often."""
    r = robot("ur5")
    calls = collections.Counter()

    class Counting:  # the robot, counting the single calls made on it
        def __getattr__(self, name):
            return getattr(r, name)

        def jacobian(self, q, frame):
            calls["jacobian", frame, type(q), q.shape] += 1
            return r.jacobian(q, frame)

        def jacobian_matrix(self, q, frame):
            calls["jacobian_matrix", frame, type(q), q.shape] += 1
            return r.jacobian_matrix(q, frame)

    def frame_jacobian(model, data, q, fid, ref):
        assert model is r.model and data is not None and ref is pin.LOCAL_WORLD_ALIGNED
        calls["computeFrameJacobian", fid, type(q), q.shape] += 1
        return pin.computeFrameJacobian(model, data, q, fid, ref)

    case = bench.Case(Counting(), "tool0", np.random.default_rng(0), 64)
    case.pin = types.SimpleNamespace(
        computeFrameJacobian=frame_jacobian,
        computeJointJacobians=pin.computeJointJacobians,
        getFrameJacobian=pin.getFrameJacobian,
        LOCAL_WORLD_ALIGNED=pin.LOCAL_WORLD_ALIGNED,
    )
    out = bench._single_calls(case, 1)
    rounds = out["robot.jacobian"]["repeats"]
    assert rounds >= bench.SINGLE_ROUNDS and all(rec["repeats"] == rounds for rec in out.values())
    each = bench._SINGLE_CALLS * (rounds + 1)  # the warm-up run, then the timed rounds
    fid = r.frame_id("tool0")
    assert calls == {
        ("jacobian", "tool0", np.ndarray, (6,)): each,
        ("jacobian_matrix", "tool0", np.ndarray, (6,)): each,
        ("computeFrameJacobian", fid, np.ndarray, (6,)): each,
    }
    for rec in out.values():
        assert rec["best_us_per_call"] <= rec["us_per_call"] and 0 < rec["loop_us_per_call"]
        assert (
            rec["best_ratio_to_pinocchio"] == rec["best_us_per_call"] / out["pinocchio"]["best_us_per_call"]
        )
