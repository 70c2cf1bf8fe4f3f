"""The single calls' compiled hot path (kinematics/_singlecall.c) against the Python path and Pinocchio.

The C extension's ``Calls`` (the base of kinematics.single.SingleCalls) must take exactly the calls
that the Python path takes unchecked (this thread's remembered direct request, q a float64 ndarray
of n finite values) and hand every other call to the Python path with its arguments unchanged. The
dispatch is checked with recording stand-ins for Pinocchio and for the Python path; the answers on
real arms against Pinocchio on a Data of its own and against the Python path alone (a SingleCalls
with the compiled path off), bit for bit; and the whole single-call suite is run once more without
the extension. Nothing is timed here.
"""

from __future__ import annotations

import dataclasses
import gc
import inspect
import os
import pickle
import subprocess
import sys
import threading
import types
import weakref
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import jacserve
from jacserve.analysis.result_warnings import annotate, deferred_warnings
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
    r = jacserve.load("planar-2r")
    assert inspect.isfunction(Robot.jacobian) and inspect.isfunction(Robot.jacobian_matrix)  # plain methods
    if DISABLED:
        assert single.EXTENSION == "disabled by JACSERVE_DISABLE_EXTENSION"
        assert single.SingleCalls.__mro__[1].__name__ == "_Interpreted"
        return
    assert single.EXTENSION == "compiled", (
        f"the single-call C extension is not in use ({single.EXTENSION}): install a C compiler (gcc or "
        "clang) and reinstall (make test does), or set JACSERVE_DISABLE_EXTENSION=1 to test without it"
    )
    from jacserve.kinematics import _singlecall

    assert issubclass(single.SingleCalls, _singlecall.Calls) and isinstance(r._single, _singlecall.Calls)


# ------------------------------------------------------------------------------ the dispatch
def _dispatch(n=3, bound=True):
    """A ``Calls`` whose compute and Python path are recording stand-ins (Pinocchio's, the robot's)."""
    from jacserve.kinematics import _singlecall

    class Recording(_singlecall.Calls):
        def __init__(self):
            self.compute_calls, self.slow_calls = [], []

        def compute(self, *args):
            self.compute_calls.append(args)
            return ("computed", args)

        def _jacobian(self, *args, **kwargs):
            self.slow_calls.append(("jacobian", args, kwargs))
            return "slow"

        def _matrix(self, *args, **kwargs):
            self.slow_calls.append(("matrix", args, kwargs))
            return "slow"

    calls = Recording()
    model, data, reference = object(), object(), object()
    if bound:
        calls.bind(compute=calls.compute, model=model, reference=reference, result_type=JacobianResult, n=n)
    labels = {f.name: None for f in dataclasses.fields(JacobianResult)}
    labels["rows"], labels["warnings"] = ("a", "b"), ("a warning",)
    return types.SimpleNamespace(calls=calls, model=model, data=data, reference=reference, labels=labels)


CONV = Form.CONVENTIONAL
REQUEST = (None, CONV, None, None)  # frame, form, expressed_in, rows: the robot's defaults


@needs_extension
def test_the_remembered_request_and_a_checked_q_take_the_compiled_path():
    d = _dispatch()
    calls, data, labels = d.calls, d.data, d.labels
    q = np.array([0.1, -0.2, 0.3])
    assert calls.matrix(q, *REQUEST) == "slow" and calls.slow_calls == [("matrix", (q, *REQUEST), {})]
    calls.slow_calls.clear()
    calls.remember(*REQUEST, 17, data, labels)
    assert calls.matrix(q, *REQUEST) == ("computed", (d.model, data, q, 17, d.reference))  # on q itself
    res = calls.jacobian(q, *REQUEST)
    assert type(res) is JacobianResult
    assert list(vars(res)) == list(labels)  # the fields in order, matrix and q filled in
    assert res.rows == ("a", "b") and res.matrix[0] == "computed" and res.warnings == ("a warning",)
    assert res.q is res.matrix[1][2] and res.q is not q and np.array_equal(res.q, q)  # its own copy
    assert res.q.flags.c_contiguous and res.q.flags.writeable and res.q.dtype == np.float64
    assert labels["matrix"] is None and labels["q"] is None  # the labels are copied, never filled
    assert not calls.slow_calls


def _off_path_calls(q, frame_object):
    """(args, kwargs) that the compiled path must hand to the Python path unchanged."""
    big = q.astype(">f8")
    nan, inf = q.copy(), q.copy()
    nan[1], inf[2] = np.nan, -np.inf
    return [
        ((), {}),  # no q
        ((q,), {}),  # no request
        ((q, None, CONV, None), {}),  # too few
        ((q, *REQUEST, None), {}),  # too many
        ((q,), {"frame": None, "form": CONV, "expressed_in": None, "rows": None}),  # by keyword
        ((q.tolist(), *REQUEST), {}),  # a list
        ((tuple(q.tolist()), *REQUEST), {}),
        ((q.astype(np.int64), *REQUEST), {}),
        ((q.astype(np.float32), *REQUEST), {}),
        ((big, *REQUEST), {}),  # float64, not in native byte order
        ((q[:2], *REQUEST), {}),  # too short
        ((np.append(q, 0.0), *REQUEST), {}),  # too long
        ((q.reshape(3, 1), *REQUEST), {}),  # 2-d
        ((np.float64(0.5), *REQUEST), {}),  # 0-d
        ((nan, *REQUEST), {}),
        ((inf, *REQUEST), {}),
        ((q.view(np.matrix), *REQUEST), {}),  # an ndarray subclass
        ((q, frame_object, CONV, None, None), {}),  # an equal frame name, another object
        ((q, None, "conventional", None, None), {}),  # an equal form, another object
        ((q, None, CONV, "base", None), {}),
        ((q, None, CONV, None, "vx"), {}),
    ]


@needs_extension
def test_every_other_call_goes_to_the_python_path_unchanged():
    d = _dispatch()
    calls = d.calls
    q = np.array([0.1, -0.2, 0.3])
    calls.remember(*REQUEST, 17, d.data, d.labels)
    frame_object = "".join(["No", "ne"])  # not None: any frame but the remembered None
    for name in ("jacobian", "matrix"):
        for args, kwargs in _off_path_calls(q, frame_object):
            calls.slow_calls.clear()
            assert getattr(calls, name)(*args, **kwargs) == "slow", (args, kwargs)
            path, got_args, got_kwargs = calls.slow_calls[-1]
            assert path == name and len(got_args) == len(args), (args, kwargs)
            assert all(a is b for a, b in zip(got_args, args)) and got_kwargs.keys() == kwargs.keys()
            assert all(got_kwargs[k] is kwargs[k] for k in kwargs)
    assert not calls.compute_calls
    unbound = _dispatch(bound=False).calls  # nothing bound: every call is the Python path's
    unbound.remember(*REQUEST, 17, d.data, d.labels)
    assert unbound.matrix(q, *REQUEST) == "slow" and unbound.jacobian(q, *REQUEST) == "slow"


@needs_extension
def test_each_thread_has_its_own_entry():
    d = _dispatch()
    calls, data, labels = d.calls, d.data, d.labels
    q = np.zeros(3)
    calls.remember(*REQUEST, 17, data, labels)
    seen = []

    def other_thread():
        seen.append(calls.matrix(q, *REQUEST))  # this thread remembered nothing
        calls.remember(*REQUEST, 5, "its data", labels)
        seen.append(calls.matrix(q, *REQUEST))
        seen.append(calls.remembered()[4:6])

    t = threading.Thread(target=other_thread)
    t.start()
    t.join()
    assert seen[0] == "slow" and seen[1][1][1:4:2] == ("its data", 5) and seen[2] == (5, "its data")
    assert calls.matrix(q, *REQUEST)[1][1] is data  # ours kept
    assert calls.remembered()[4] == 17
    calls.forget()
    assert calls.remembered() is None and calls.matrix(q, *REQUEST) == "slow"


@needs_extension
def test_more_threads_than_slots_keep_their_entries_and_the_rest_take_the_python_path(robot):
    from jacserve.kinematics import _singlecall

    d = _dispatch()
    calls, labels = d.calls, d.labels
    q = np.zeros(3)
    threads_n = _singlecall.SLOTS + 6
    kept, wrong, start = {}, [], threading.Barrier(threads_n)

    def work(k):
        start.wait()
        mine = f"data {k}"
        kept[k] = calls.remember(*REQUEST, k, mine, labels)
        for _ in range(200):
            got = calls.matrix(q, *REQUEST)
            if got == "slow" if kept[k] else got != "slow":  # its entry, never another thread's taken
                wrong.append((k, "path"))
            elif kept[k] and got[1][1:4:2] != (mine, k):  # the Data and frame id this call was given
                wrong.append((k, "data"))

    run_threads(work, threads_n)
    assert not wrong, wrong[:5]
    assert sum(kept.values()) == _singlecall.SLOTS and len(calls.compute_calls) == 200 * _singlecall.SLOTS
    # On a robot: its table full of ended threads, a new request frees their slots and takes one.
    r = robot("planar-2r")
    ended = [
        threading.Thread(target=r._single.remember, args=(*REQUEST, k, f"data {k}", labels))
        for k in range(_singlecall.SLOTS)
    ]
    for t in ended:
        t.start()
        t.join()
    r.jacobian_matrix(np.zeros(2), "base")  # a request of its own: handed over
    assert r._single.remembered()[0] == "base"


@needs_extension
def test_remember_and_bind_check_what_they_are_given():
    d = _dispatch()
    calls, data, labels = d.calls, d.data, d.labels
    with pytest.raises(TypeError):
        calls.remember(*REQUEST, "17", data, labels)  # fid: an int
    with pytest.raises(TypeError):
        calls.remember(*REQUEST, 17, data, list(labels))  # labels: a dict
    with pytest.raises(TypeError):
        calls.remember(*REQUEST, 17, data)
    with pytest.raises(TypeError):
        calls.prune([threading.get_ident()])  # a set of thread identifiers
    assert calls.remember(*REQUEST, 17, data, labels) is True
    calls.prune({threading.get_ident()})  # this thread is alive: kept
    assert calls.remembered()[4] == 17
    calls.prune(set())
    assert calls.remembered() is None

    @dataclasses.dataclass(frozen=True, slots=True)
    class NoDict:
        matrix: object = None

    for bad in (Exception, type, int, dict, NoDict, "JacobianResult"):
        with pytest.raises(TypeError, match="result_type"):
            calls.bind(compute=len, model=None, reference=None, result_type=bad, n=3)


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
    python = single.SingleCalls(r, deferred_warnings, annotate, compiled=False)  # the Python path alone
    middle = r.joints[len(r.joints) // 2].child
    for frame in (r.default_frame, middle):
        for q in r.random_configurations(20, rng):
            got, again = r.jacobian(q, frame), r.jacobian(q, frame)  # the second one recalled
            bare = r.jacobian_matrix(q, frame)
            want = python.jacobian(q, frame, Form.CONVENTIONAL, None, None)
            if r.q_is_pinocchio:  # (continuous joints: q is converted first, never the direct call)
                assert_close(bare, _pinocchio(r, q, frame), 0.0, f"{name} {frame}")
                assert_close(bare, _pinocchio_other_algorithm(r, q, frame), 1e-12, f"{name} {frame}")
            for res in (got, again):
                assert type(res) is JacobianResult and list(vars(res)) == list(vars(want))
                assert repr(res) == repr(want) and res.to_dict() == want.to_dict()
                assert_close(res.matrix, want.matrix, 0.0, name)
            assert_close(bare, python.matrix(q, frame, Form.CONVENTIONAL, None, None), 0.0, name)
            assert not np.shares_memory(got.q, q) and not np.shares_memory(got.matrix, again.matrix)
    if r.q_is_pinocchio and not DISABLED:
        assert r._single.remembered()[0] is middle  # the direct request, handed over
    if not r.q_is_pinocchio and not DISABLED:
        assert r._single.remembered() is None  # never direct: always the Python path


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


def test_the_methods_are_the_classs_own_plain_functions():
    # Nothing replaces Robot's methods at import: the class reads as its source says.
    import jacserve.robot as module

    source = inspect.getsource(module)
    for name in ("jacobian", "jacobian_matrix"):
        function = Robot.__dict__[name]
        assert inspect.isfunction(function) and function.__qualname__ == f"Robot.{name}"
        assert f"    def {name}(" in source and inspect.getsourcefile(function) == inspect.getsourcefile(
            module
        )
    assert not hasattr(module, "_install_compiled_methods")
    r = jacserve.load("planar-2r")
    assert pickle.loads(pickle.dumps(r.jacobian)).__name__ == "jacobian"  # a bound method, pickled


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
