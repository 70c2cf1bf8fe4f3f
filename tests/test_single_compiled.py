"""The single calls' compiled hot path (kinematics/_singlecall.c) against the Python path and Pinocchio.

The C extension must take exactly the calls that the Python methods' hot path takes unchecked (this
thread's remembered direct request, q a float64 ndarray of n finite values) and hand every other
call to the Python function with its arguments unchanged. The dispatch is checked with recording
stand-ins for Pinocchio and for the Python function; the answers on real arms against Pinocchio on
a Data of its own and against the Python function (``Robot.jacobian.__wrapped__``), bit for bit;
and the whole single-call suite is run once more without the extension. Nothing is timed here.
"""

from __future__ import annotations

import dataclasses
import gc
import os
import pickle
import subprocess
import sys
import threading
import types
import typing
import weakref
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import jacserve
from jacserve.core.conventions import Form
from jacserve.core.results import JacobianResult
from jacserve.kinematics import single
from jacserve.robot import Robot

from helpers import assert_close, run_threads

DISABLED = os.environ.get("JACSERVE_DISABLE_EXTENSION", "").strip() not in ("", "0")
needs_extension = pytest.mark.skipif(DISABLED, reason="JACSERVE_DISABLE_EXTENSION is set for this run")
LWA = pin.LOCAL_WORLD_ALIGNED


def test_the_extension_is_built_and_in_use():
    # A fresh install compiles it (hatch_build.py); only the variable turns it off.
    if DISABLED:
        assert single.EXTENSION == "disabled by JACSERVE_DISABLE_EXTENSION"
        assert Robot.jacobian.__class__.__name__ == "function"
        return
    assert single.EXTENSION == "compiled", (
        f"the single-call C extension is not in use ({single.EXTENSION}): install a C compiler (gcc or "
        "clang) and reinstall (make test does), or set JACSERVE_DISABLE_EXTENSION=1 to test without it"
    )
    from jacserve.kinematics import _singlecall

    assert type(Robot.jacobian) is _singlecall.Method and type(Robot.jacobian_matrix) is _singlecall.Method
    r = jacserve.load("planar-2r")
    assert type(vars(r)[single.STATE_KEY]) is _singlecall.State


# ------------------------------------------------------------------------------ the dispatch
class _Recorder:
    """Stand-ins for Pinocchio's call and for the Python function, recording what each was given."""

    def __init__(self):
        self.compute_calls, self.slow_calls = [], []

    def compute(self, *args):
        self.compute_calls.append(args)
        return ("computed", args)

    def slow_matrix(self, robot, *args, **kwargs):
        self.slow_calls.append((robot, args, kwargs))
        return "slow"

    def slow_jacobian(self, robot, *args, **kwargs):
        self.slow_calls.append((robot, args, kwargs))
        return "slow"


class _Holder:
    """A robot stand-in: an object whose instance dict holds a compiled State."""


def _dispatch(n=3):
    from jacserve.kinematics import _singlecall

    rec = _Recorder()
    model, data, reference = object(), object(), object()
    state = _singlecall.State(
        compute=rec.compute, model=model, reference=reference, form_default=Form.CONVENTIONAL, n=n
    )
    holder = _Holder()
    setattr(holder, single.STATE_KEY, state)
    labels = {f.name: None for f in dataclasses.fields(JacobianResult)}
    labels["rows"] = ("a", "b")
    return types.SimpleNamespace(
        rec=rec,
        state=state,
        holder=holder,
        matrix=_singlecall.Method(rec.slow_matrix, single.STATE_KEY),
        labelled=_singlecall.Method(rec.slow_jacobian, single.STATE_KEY, JacobianResult),
        model=model,
        data=data,
        reference=reference,
        labels=labels,
    )


@needs_extension
def test_the_remembered_request_and_a_checked_q_take_the_compiled_path():
    d = _dispatch()
    rec, state, holder, matrix, labelled = d.rec, d.state, d.holder, d.matrix, d.labelled
    data, labels = d.data, d.labels
    q = np.array([0.1, -0.2, 0.3])
    assert matrix(holder, q) == "slow" and rec.slow_calls == [(holder, (q,), {})]  # nothing remembered yet
    rec.slow_calls.clear()
    state.remember(None, Form.CONVENTIONAL, None, None, 17, data, labels)
    got = matrix(holder, q)
    assert got == (
        "computed",
        (d.model, data, q, 17, d.reference),
    )  # Pinocchio's matrix as it is, on q itself
    for kwargs in ({"frame": None}, {"form": Form.CONVENTIONAL}, {"expressed_in": None, "rows": None}):
        assert matrix(holder, q, **kwargs)[0] == "computed", kwargs
    assert matrix(holder, q=q)[0] == "computed"
    assert matrix(holder, q, None, Form.CONVENTIONAL, None, None)[0] == "computed"

    res = labelled(holder, q, point=None, orientation=None)
    assert type(res) is JacobianResult
    assert list(vars(res)) == list(labels)  # the fields in order, matrix and q filled in
    assert res.rows == ("a", "b") and res.matrix[0] == "computed"
    assert res.q is res.matrix[1][2] and res.q is not q and np.array_equal(res.q, q)  # its own copy
    assert res.q.flags.c_contiguous and res.q.flags.writeable and res.q.dtype == np.float64
    assert labels["matrix"] is None and labels["q"] is None  # the labels are copied, never filled
    assert not rec.slow_calls


def _off_path_calls(q, Q32, frame_object):
    """(args, kwargs) that the compiled path must hand to the Python function unchanged."""
    big = q.astype(">f8")
    nan, inf = q.copy(), q.copy()
    nan[1], inf[2] = np.nan, -np.inf
    return [
        ((), {}),  # no q
        ((q.tolist(),), {}),  # a list
        ((tuple(q.tolist()),), {}),
        ((q.astype(np.int64),), {}),
        ((Q32,), {}),  # float32
        ((big,), {}),  # float64, not in native byte order
        ((q[:2],), {}),  # too short
        ((np.append(q, 0.0),), {}),  # too long
        ((q.reshape(3, 1),), {}),  # 2-d
        ((np.float64(0.5),), {}),  # 0-d
        ((nan,), {}),
        ((inf,), {}),
        ((q.view(np.matrix),), {}),  # an ndarray subclass
        ((q, frame_object), {}),  # an equal frame name, another object: looked up again
        ((q,), {"form": "conventional"}),  # an equal form, another object
        ((q,), {"expressed_in": "base"}),
        ((q,), {"rows": "vx"}),
        ((q,), {"bogus": 1}),  # the Python function raises its own TypeError
        ((q, None), {"frame": None}),  # given twice
        ((q, None, None, None, None, None, None, None), {}),  # too many
    ]


@needs_extension
def test_every_other_call_goes_to_the_python_function_unchanged():
    d = _dispatch()
    rec, state, holder, matrix, labelled = d.rec, d.state, d.holder, d.matrix, d.labelled
    data, labels = d.data, d.labels
    q = np.array([0.1, -0.2, 0.3])
    state.remember(None, Form.CONVENTIONAL, None, None, 17, data, labels)
    frame_object = "".join(["No", "ne"])  # not None: any frame but the remembered None
    cases = _off_path_calls(q, q.astype(np.float32), frame_object)
    for method in (matrix, labelled):
        for args, kwargs in cases:
            rec.slow_calls.clear()
            assert method(holder, *args, **kwargs) == "slow", (args, kwargs)
            robot, got_args, got_kwargs = rec.slow_calls[-1]
            assert robot is holder and len(got_args) == len(args), (args, kwargs)
            assert all(a is b for a, b in zip(got_args, args)) and got_kwargs.keys() == kwargs.keys()
            assert all(got_kwargs[k] is kwargs[k] for k in kwargs)
    for extra in ({"point": (0, 0, 0.1)}, {"orientation": "rpy"}):  # the labelled call's variants
        assert labelled(holder, q, **extra) == "slow"
        assert matrix(holder, q, **extra) == "slow"  # not a parameter of jacobian_matrix
    assert not rec.compute_calls
    # no State, or another object under its key: the Python function answers
    for stranger in (_Holder(), 42, None):
        assert matrix(stranger, q) == "slow" and rec.slow_calls[-1][0] is stranger
    other = _Holder()
    setattr(other, single.STATE_KEY, "not a state")
    assert matrix(other, q) == "slow"
    assert not rec.compute_calls


@needs_extension
def test_each_thread_has_its_own_entry():
    d = _dispatch()
    state, holder, matrix, data, labels = d.state, d.holder, d.matrix, d.data, d.labels
    q = np.zeros(3)
    state.remember(None, Form.CONVENTIONAL, None, None, 17, data, labels)
    seen = []

    def other_thread():
        seen.append(matrix(holder, q))  # this thread remembered nothing
        state.remember(None, Form.CONVENTIONAL, None, None, 5, "its data", labels)
        seen.append(matrix(holder, q))
        seen.append(state.remembered()[4:6])

    t = threading.Thread(target=other_thread)
    t.start()
    t.join()
    assert seen[0] == "slow" and seen[1][1][1:4:2] == ("its data", 5) and seen[2] == (5, "its data")
    assert matrix(holder, q)[1][1] is data  # ours kept
    assert state.remembered()[4] == 17
    state.forget()
    assert state.remembered() is None and matrix(holder, q) == "slow"


@needs_extension
def test_more_threads_than_slots_keep_their_entries_and_the_rest_take_the_python_path():
    from jacserve.kinematics import _singlecall

    d = _dispatch()
    rec, state, holder, matrix, labels = d.rec, d.state, d.holder, d.matrix, d.labels
    q = np.zeros(3)
    threads_n = _singlecall.SLOTS + 6
    kept, wrong, start = {}, [], threading.Barrier(threads_n)

    def work(k):
        start.wait()
        mine = f"data {k}"
        kept[k] = state.remember(None, Form.CONVENTIONAL, None, None, k, mine, labels)
        for _ in range(200):
            got = matrix(holder, q)
            if got == "slow" if kept[k] else got != "slow":  # its entry, never another thread's taken
                wrong.append((k, "path"))
            elif kept[k] and got[1][1:4:2] != (mine, k):  # the Data and frame id this call was given
                wrong.append((k, "data"))

    run_threads(work, threads_n)
    assert not wrong, wrong[:5]
    assert sum(kept.values()) == _singlecall.SLOTS and len(rec.compute_calls) == 200 * _singlecall.SLOTS
    # the table is full of ended threads: single.remember frees their slots and takes one
    plan = types.SimpleNamespace(direct=3, labels=labels)
    single.remember(state, None, Form.CONVENTIONAL, None, None, plan, d.data)
    assert state.remembered()[4] == 3 and matrix(holder, q)[1][1] is d.data


def test_many_threads_on_one_arm_get_pinocchios_answers(robot):
    r = robot("ur5")
    Q = r.random_configurations(8, np.random.default_rng(3))
    expected = [_pinocchio(r, q, "tool0") for q in Q]
    wrong, start = [], threading.Barrier(24)  # more threads than the compiled path has slots

    def work(k):
        start.wait()
        for rep in range(60):
            i = (k + rep) % len(Q)
            got = r.jacobian(Q[i], "tool0").matrix if rep % 2 else r.jacobian_matrix(Q[i], "tool0")
            if not np.array_equal(got, expected[i]):
                wrong.append((k, i))

    run_threads(work, 24)
    assert not wrong, wrong[:5]


@needs_extension
def test_remember_checks_what_it_is_given():
    d = _dispatch()
    state, data, labels = d.state, d.data, d.labels
    with pytest.raises(TypeError):
        state.remember(None, Form.CONVENTIONAL, None, None, "17", data, labels)  # fid: an int
    with pytest.raises(TypeError):
        state.remember(None, Form.CONVENTIONAL, None, None, 17, data, list(labels))  # labels: a dict
    with pytest.raises(TypeError):
        state.remember(None, Form.CONVENTIONAL, None, None, 17, data)
    with pytest.raises(TypeError):
        state.prune([threading.get_ident()])  # a set of thread identifiers
    assert state.remember(None, Form.CONVENTIONAL, None, None, 17, data, labels) is True
    state.prune({threading.get_ident()})  # this thread is alive: kept
    assert state.remembered()[4] == 17
    state.prune(set())
    assert state.remembered() is None


@needs_extension
def test_a_result_type_must_be_a_plain_class_with_an_instance_dict():
    from jacserve.kinematics import _singlecall

    @dataclasses.dataclass(frozen=True, slots=True)
    class NoDict:
        matrix: object = None

    for bad in (Exception, type, int, dict, NoDict, "JacobianResult"):
        with pytest.raises(TypeError, match="result_type"):
            _singlecall.Method(len, single.STATE_KEY, bad)


# ------------------------------------------------------------------------------ real arms
def _pinocchio(r, q, frame):
    """Pinocchio's conventional Jacobian of ``frame`` on a Data of its own (the call the path makes)."""
    return pin.computeFrameJacobian(r.model, r.model.createData(), q, r.frame_id(frame), LWA)


def _pinocchio_other_algorithm(r, q, frame):
    """The same by another algorithm: ``computeJointJacobians`` + ``getFrameJacobian``."""
    data = r.model.createData()
    pin.computeJointJacobians(r.model, data, q)
    return pin.getFrameJacobian(r.model, data, r.frame_id(frame), LWA)


@pytest.mark.parametrize(
    "name", ["ur5", "panda", "planar-2r", "cylindrical-rpp", "double_pendulum_continuous"]
)
def test_compiled_answers_are_pinocchios_and_the_python_paths_bit_for_bit(robot, rng, name):
    r = robot(name)
    python_jacobian = Robot.jacobian.__wrapped__ if not DISABLED else Robot.jacobian
    python_matrix = Robot.jacobian_matrix.__wrapped__ if not DISABLED else Robot.jacobian_matrix
    middle = r.joints[len(r.joints) // 2].child
    for frame in (r.default_frame, middle):
        for q in r.random_configurations(20, rng):
            got, again = r.jacobian(q, frame), r.jacobian(q, frame)  # the second one recalled
            bare = r.jacobian_matrix(q, frame)
            want = python_jacobian(r, q, frame)
            if r.q_is_pinocchio:  # (continuous joints: q is converted first, never the direct call)
                assert_close(bare, _pinocchio(r, q, frame), 0.0, f"{name} {frame}")
                assert_close(bare, _pinocchio_other_algorithm(r, q, frame), 1e-12, f"{name} {frame}")
            for res in (got, again):
                assert type(res) is JacobianResult and list(vars(res)) == list(vars(want))
                assert repr(res) == repr(want) and res.to_dict() == want.to_dict()
                assert_close(res.matrix, want.matrix, 0.0, name)
            assert_close(bare, python_matrix(r, q, frame), 0.0, name)
            assert not np.shares_memory(got.q, q) and not np.shares_memory(got.matrix, again.matrix)
    if r.q_is_pinocchio and not DISABLED:
        assert vars(r)[single.STATE_KEY].remembered()[0] is middle  # the direct request, handed over
    if not r.q_is_pinocchio and not DISABLED:
        assert vars(r)[single.STATE_KEY].remembered() is None  # never direct: always the Python path


def test_strided_unaligned_and_read_only_q_equal_a_plain_copy(robot):
    r = robot("ur5")
    plain = np.array([0.3, -1.1, 1.4, -0.2, 0.9, 0.4])
    want = _pinocchio(r, plain, "tool0")
    strided = np.zeros(12)
    strided[::2] = plain
    raw = bytearray(6 * 8 + 1)
    unaligned = np.frombuffer(raw, dtype=np.float64, count=6, offset=1)  # read-only, not aligned
    unaligned_w = np.ndarray((6,), np.float64, buffer=memoryview(raw), offset=1)
    unaligned_w[:] = plain
    read_only = plain.copy()
    read_only.flags.writeable = False
    assert_close(want, _pinocchio_other_algorithm(r, plain, "tool0"), 1e-12)
    for given in (strided[::2], unaligned, read_only):
        for _ in range(2):
            res = r.jacobian(given, "tool0")
            assert_close(res.matrix, want, 0.0)
            assert_close(r.jacobian_matrix(given, "tool0"), want, 0.0)
            assert res.q.flags.c_contiguous and res.q.flags.writeable and not np.shares_memory(res.q, given)
            assert_close(res.q, plain, 0.0)


@needs_extension
def test_a_robot_is_still_freed_when_its_last_reference_goes():
    # The compiled methods live on the class and the State refers to no robot: no reference cycle.
    was = gc.isenabled()
    gc.disable()
    try:
        r = jacserve.load("planar-2r")
        r.jacobian(np.zeros(2)), r.jacobian_matrix(np.zeros(2))
        alive = weakref.ref(r)
        bound = r.jacobian_matrix  # a bound method keeps its robot, as a function's does
        del r
        assert alive() is not None
        assert bound(np.array([0.3, 0.9])).shape == (6, 2)
        del bound
        assert alive() is None  # freed by its reference count, without the cycle collector
    finally:
        if was:
            gc.enable()


def test_a_subclass_that_overrides_the_methods_is_called(robot):
    class Audited(Robot):
        def jacobian_matrix(self, q, frame=None, **kwargs):
            self.calls = getattr(self, "calls", 0) + 1
            return super().jacobian_matrix(q, frame, **kwargs)

    base = robot("planar-2r")
    r = Audited(base.urdf, name="audited", default_frame=base.default_frame)
    q = np.array([0.3, 0.9])
    for _ in range(3):
        assert_close(r.jacobian_matrix(q), _pinocchio(r, q, r.default_frame), 0.0)
    assert r.calls == 3


@needs_extension
def test_the_methods_read_like_the_python_ones():
    import inspect

    for name in ("jacobian", "jacobian_matrix"):
        method, function = getattr(Robot, name), getattr(Robot, name).__wrapped__
        assert inspect.isfunction(function) and function.__name__ == name
        assert method.__doc__ == function.__doc__ and method.__name__ == name
        assert method.__qualname__ == f"Robot.{name}"
        assert inspect.signature(method) == inspect.signature(function)
        r = jacserve.load("planar-2r")
        assert inspect.signature(getattr(r, name)) == inspect.signature(function.__get__(r))
        assert "compiled" in repr(method)
        assert method.__module__ == "jacserve.robot" and method.__defaults__ == function.__defaults__
        assert method.__annotations__ == function.__annotations__
        assert method.__kwdefaults__ == function.__kwdefaults__
        assert typing.get_type_hints(method) == typing.get_type_hints(function)
        assert pickle.loads(pickle.dumps(method)) is method  # by reference, as a function


def test_the_python_path_alone_passes_the_single_call_suite():
    # The whole single-call suite once more with the extension off: the fallback stays correct.
    env = dict(os.environ, JACSERVE_DISABLE_EXTENSION="1")
    here = Path(__file__).parent
    run = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "test_single_calls.py", __file__]
        + ["-k", "not python_path_alone"],  # not this test again
        cwd=here,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    tail = run.stdout[-2000:] + run.stderr[-2000:]
    assert run.returncode == 0, tail
    assert " passed" in run.stdout and " failed" not in run.stdout, tail


def test_a_module_built_from_an_older_source_is_not_used(monkeypatch):
    # An in-place build left from an older _singlecall.c: its interface number differs.
    import jacserve.kinematics

    stale = types.ModuleType("jacserve.kinematics._singlecall")
    monkeypatch.setitem(sys.modules, "jacserve.kinematics._singlecall", stale)
    monkeypatch.setattr(jacserve.kinematics, "_singlecall", stale, raising=False)
    monkeypatch.delenv("JACSERVE_DISABLE_EXTENSION", raising=False)
    module, why = single._load_extension()
    assert module is None and "older source" in why and "reinstall" in why
    stale.API = single._API
    assert single._load_extension() == (stale, None)
