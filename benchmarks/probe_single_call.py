"""Where a single Jacobian call's time goes: the raw Pinocchio call, then the hot path step by step.

Usage: python benchmarks/probe_single_call.py [MODEL] [--rounds 200]

Times, interleaved in one process (A B C … A B C, ``--rounds`` rounds of 64 calls, best and
median), the raw ``computeFrameJacobian(model, data, q, fid, LOCAL_WORLD_ALIGNED)`` with model and
data made beforehand, then functions that each add one step of the path
:meth:`jacserve.Robot.jacobian_matrix` and :meth:`jacserve.Robot.jacobian` take, written as those
methods write it (a method of an object, the request recalled from a thread-local entry, the same
checks of q, :func:`jacserve.kinematics.single.labelled_result`'s result), and the two methods
themselves:

* ``forward``: a method that only calls Pinocchio (no request, no check);
* ``+ plan``: this thread's last request recalled (four identity tests) with its plan and ``Data``;
* ``+ array``: q is a float64 ndarray of shape (n,);
* ``+ finite``: its values are finite (``math.isfinite(sum(q.tolist(), 0.0))``): the whole of
  ``jacobian_matrix``'s work on its hot path;
* ``+ copy``: the result's own copy of q;
* ``+ result``: the frozen :class:`~jacserve.core.results.JacobianResult` built from the plan's
  labels: the whole of ``jacobian``'s work.

Each row gives the best run per call, its ratio to the raw call's best and what the step adds. The
steps mirror the Python path's code by hand (they are not imported from it), so the two
``…, Python`` rows (the robot's single calls with the compiled path off, as without the extension)
say how close those are to their own steps. The last two rows are the methods as users call them:
``robot.jacobian_matrix`` and ``robot.jacobian``, plain methods that call the robot's single calls
(:mod:`jacserve.kinematics.single`), through the compiled hot path where the C extension is in use.
Nothing is asserted.
"""

from __future__ import annotations

import argparse
import functools
import math
import platform
import statistics
import threading
import time

import numpy as np
import pinocchio as pin

import jacserve
from jacserve.analysis import result_warnings
from jacserve.core.conventions import Form
from jacserve.core.results import JacobianResult
from jacserve.kinematics import single
from jacserve.kinematics.jacobian import jacobian_spec

__all__ = ["Steps", "main", "time_paths"]

_FLOAT64 = np.dtype(np.float64)
_LWA = pin.LOCAL_WORLD_ALIGNED


class Steps:
    """The hot path of a single call, one step more in each method (see the module docstring)."""

    def __init__(self, robot, frame: str) -> None:
        self.model = robot.model
        self.plan = single.call_plan(robot, jacobian_spec(robot, frame, "conventional"))
        self._local = threading.local()
        self._local.last = (frame, "conventional", None, None, self.plan, robot.model.createData())
        self.data = self._local.last[5]
        self.fid = self.plan.direct

    def forward(self, q, frame=None):
        return pin.computeFrameJacobian(self.model, self.data, q, self.fid, _LWA)

    def plan_recalled(self, q, frame=None, form="conventional", expressed_in=None, rows=None):
        last_frame, last_form, last_in, last_rows, plan, data = self._local.last
        if (
            last_frame is not frame
            or last_form is not form
            or last_in is not expressed_in
            or last_rows is not rows
        ):
            raise RuntimeError("not the recalled request")
        return pin.computeFrameJacobian(self.model, data, q, plan.direct, _LWA)

    def array_checked(self, q, frame=None, form="conventional", expressed_in=None, rows=None):
        last_frame, last_form, last_in, last_rows, plan, data = self._local.last
        if (
            last_frame is not frame
            or last_form is not form
            or last_in is not expressed_in
            or last_rows is not rows
        ):
            raise RuntimeError("not the recalled request")
        if type(q) is not np.ndarray or q.dtype is not _FLOAT64 or q.shape != plan.q_shape:
            raise RuntimeError("not a checked q")
        return pin.computeFrameJacobian(self.model, data, q, plan.direct, _LWA)

    def finite_checked(self, q, frame=None, form="conventional", expressed_in=None, rows=None):
        last_frame, last_form, last_in, last_rows, plan, data = self._local.last
        if (
            last_frame is not frame
            or last_form is not form
            or last_in is not expressed_in
            or last_rows is not rows
        ):
            raise RuntimeError("not the recalled request")
        if (
            type(q) is not np.ndarray
            or q.dtype is not _FLOAT64
            or q.shape != plan.q_shape
            or not math.isfinite(sum(q.tolist(), 0.0))
        ):
            raise RuntimeError("not a checked q")
        return pin.computeFrameJacobian(self.model, data, q, plan.direct, _LWA)

    def copied(self, q, frame=None, form="conventional", expressed_in=None, rows=None):
        last_frame, last_form, last_in, last_rows, plan, data = self._local.last
        if (
            last_frame is not frame
            or last_form is not form
            or last_in is not expressed_in
            or last_rows is not rows
        ):
            raise RuntimeError("not the recalled request")
        if (
            type(q) is not np.ndarray
            or q.dtype is not _FLOAT64
            or q.shape != plan.q_shape
            or not math.isfinite(sum(q.tolist(), 0.0))
        ):
            raise RuntimeError("not a checked q")
        q = q.copy()
        return pin.computeFrameJacobian(self.model, data, q, plan.direct, _LWA), q

    def result(self, q, frame=None, form="conventional", expressed_in=None, rows=None):
        last_frame, last_form, last_in, last_rows, plan, data = self._local.last
        if (
            last_frame is not frame
            or last_form is not form
            or last_in is not expressed_in
            or last_rows is not rows
        ):
            raise RuntimeError("not the recalled request")
        if (
            type(q) is not np.ndarray
            or q.dtype is not _FLOAT64
            or q.shape != plan.q_shape
            or not math.isfinite(sum(q.tolist(), 0.0))
        ):
            raise RuntimeError("not a checked q")
        q = q.copy()
        matrix = pin.computeFrameJacobian(self.model, data, q, plan.direct, _LWA)
        out = object.__new__(JacobianResult)
        values = out.__dict__
        values.update(plan.labels)
        values["matrix"] = matrix
        values["q"] = q
        return out


def time_paths(runs: dict, rounds: int) -> dict[str, list[float]]:
    """Wall times [s] of each zero-argument run: warmed up, then ``rounds`` interleaved rounds."""
    for run in runs.values():
        for _ in range(10):
            run()
    times: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(rounds):
        for name, run in runs.items():
            t0 = time.perf_counter()
            run()
            times[name].append(time.perf_counter() - t0)
    return times


def _loop(call, qs: list, frame: str):
    """A run: ``call(q, frame)`` for every q, in a bare loop."""

    def run():
        for q in qs:
            call(q, frame)

    return run


def main(argv: list[str] | None = None) -> str:
    """Time the steps on MODEL's default frame; print and return the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", nargs="?", default="ur5")
    parser.add_argument("--rounds", type=int, default=200)
    args = parser.parse_args(argv)
    robot = jacserve.load(args.model)
    frame = robot.default_frame
    if not robot.q_is_pinocchio:
        raise SystemExit(f"{args.model}: a continuous joint converts q; probe an arm without one")
    steps = Steps(robot, frame)
    model, data, fid = robot.model, robot.model.createData(), robot.frame_id(frame)
    raw = pin.computeFrameJacobian
    qs = list(robot.random_configurations(64, np.random.default_rng(0)))
    for q in qs[:3]:  # every path computes the same matrix
        want = raw(model, data, q, fid, _LWA)
        for got in (
            steps.result(q, frame).matrix,
            robot.jacobian(q, frame).matrix,
            robot.jacobian_matrix(q, frame),
        ):
            assert np.array_equal(got, want)

    def nothing(q, frame):
        return None

    def raw_loop():  # the raw call in the same bare loop, with no wrapper of its own
        for q in qs:
            raw(model, data, q, fid, _LWA)

    runs = {"loop alone": _loop(nothing, qs, frame), "raw Pinocchio": raw_loop}
    # The methods' Python path: the robot's single calls built again with the compiled path off,
    # called with the request as the methods pass it (without the methods' own Python frame).
    python = single.SingleCalls(robot, result_warnings.deferred_warnings, result_warnings.annotate, False)
    request = {"form": Form.CONVENTIONAL, "expressed_in": None, "rows": None}
    python_matrix = functools.partial(python.matrix, **request)
    python_jacobian = functools.partial(python.jacobian, **request)
    for name, call in (
        ("forward", steps.forward),
        ("+ plan", steps.plan_recalled),
        ("+ array", steps.array_checked),
        ("+ finite", steps.finite_checked),
        ("robot.jacobian_matrix, Python", python_matrix),
        ("+ copy", steps.copied),
        ("+ result", steps.result),
        ("robot.jacobian, Python", python_jacobian),
    ):
        runs[name] = _loop(call, qs, frame)
    runs["robot.jacobian_matrix"] = _loop(robot.jacobian_matrix, qs, frame)  # the methods as they are
    runs["robot.jacobian"] = _loop(robot.jacobian, qs, frame)
    times = {name: [1e6 * t / len(qs) for t in ts] for name, ts in time_paths(runs, args.rounds).items()}
    base = min(times["raw Pinocchio"])
    lines = [
        f"{args.model} {frame}: {args.rounds} interleaved rounds of {len(qs)} calls; µs per call "
        f"(Pinocchio {pin.__version__}, Python {platform.python_version()}; "
        f"single calls: {single.EXTENSION})",
        f"{'path':30s} {'best':>7s} {'median':>7s} {'x raw':>6s} {'step adds':>9s}",
    ]
    previous = None  # the best of the step before (a method row is compared with its last step)
    for name, ts in times.items():
        best = min(ts)
        adds = "" if previous is None or name.startswith("robot.") else f"{best - previous:+.3f}"
        lines.append(f"{name:30s} {best:7.3f} {statistics.median(ts):7.3f} {best / base:6.2f} {adds:>9s}")
        if name != "loop alone" and not name.startswith("robot."):
            previous = best
    text = "\n".join(lines)
    print(text)
    return text


if __name__ == "__main__":
    main()
