"""The ``jacserve bench`` harness: Jacobian throughput of every path, measured in one process.

For each model, on the same seeded configurations within the joint limits:

* **single call** latency [µs per Jacobian] of Pinocchio's ``computeFrameJacobian``, of its
  ``computeJointJacobians`` + ``getFrameJacobian`` recipe, of :meth:`jacserve.Robot.jacobian`
  (the labelled result) and of :meth:`jacserve.Robot.jacobian_matrix` (the bare matrix), where they
  take the compiled hot path also of their Python path (:mod:`jacserve.kinematics.single`), each
  bound once and called in the same bare loop, at least 25 interleaved rounds (:func:`_single_calls`);
* **batched** throughput [Jacobians/s] at each batch size N of the Pinocchio loop (one call per
  configuration into a preallocated ``(N, 6, n)`` array: ``computeFrameJacobian`` as users write it,
  the same call bound once without the reshape, the lowest-cost recipe from Python, and
  ``computeJointJacobians`` + ``getFrameJacobian``), of the NumPy native path and of the fast path
  (:mod:`jacserve.kinematics.fast`) into a reused line-aligned ``out=`` buffer on all its threads
  and on one, into an ``np.empty`` one, and with a fresh result per call; each also as a ratio to
  the ``computeFrameJacobian`` loop (median to median, best to best), with its largest absolute
  difference from that loop's result;
* **second order** throughput [per second] at each N: the batched ``J̇``
  (:meth:`jacserve.Robot.jacobians_dot` into a reused ``out=``, on all threads and on one) beside
  the Pinocchio loop of ``computeJointJacobiansTimeVariation`` + ``getFrameJacobianTimeVariation``
  (``LOCAL_WORLD_ALIGNED``, the conventional form), and the batched accelerations
  (:meth:`jacserve.Robot.accelerations`) beside the loop of ``forwardKinematics(q, q̇, q̈)`` +
  ``getFrameClassicalAcceleration``, each with its ratio to its loop (median to median, best to best)
  and its largest difference from it (:func:`second_order`; seeded joint rates and accelerations);
* with ``--peers``, whichever of pytorch_kinematics, roboticstoolbox and MuJoCo is installed
  (each absent one is listed as skipped, with a note), through the adapters of
  :mod:`jacserve.verify.peers`, each timed interleaved with a Pinocchio loop of its own rounds
  (best, median, spread, both ratios, its largest difference from Pinocchio), at most
  :data:`PEER_MAX_BATCH` configurations (figures per Jacobian above);
* on request, cost vs the number of joints (generated chains, :func:`chain_urdf`,
  :func:`scaling_joints`), vs the batch size in bounded memory (:func:`scaling_batch`) and the
  throughput of a whole sweep (:func:`sweep_rate`).

How: every path of a figure is warmed up once, then timed in interleaved rounds (A B C … A B C,
``--repeats`` rounds, fewer for runs over 0.5 s, at least 3), so that every path gets the same
share of whatever else the machine does. In the batched figures each timed run directly follows
an untimed run of the same path (``primed``), so that each path is timed in its own steady state,
not in the one the path before it left (on the 2-core machine of ``benchmarks/README.md``, the
two-thread ``fast``, timed right after the long one-thread NumPy loop, ran at 1.8e7 J/s unprimed
against 2.1e7 primed, best runs; the Pinocchio loop was unchanged). Each figure keeps
its median and its best run and their ``spread`` (``median / best - 1``); ``warnings`` names each
baseline figure that spread by more than :data:`BUSY_SPREAD` — a busy machine, whose medians are
not to be trusted (compare best with best there). All in the conventional form ``[v; w]`` of the
model's tip frame in {0}. The JSON also records the versions, the thread count, the machine and
the fast path's load costs. Timings are measurements of this machine at this moment: compare
ratios, and never assert them in a test.

This module times robots it is given (any objects with the facade's ``jacobian``, ``jacobians``,
``model``, ``frame_id``, … methods); the command line (arguments, model loading, text and figure)
is :mod:`jacserve.cli.bench`. ``run``, ``add_arguments`` and ``throughput_figure`` are still
reachable here for older callers, looked up lazily from there.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import platform
import statistics
import time
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from ..core.errors import UnsupportedModelError
from . import peers

__all__ = [
    "BATCH_PATHS",
    "BUSY_SPREAD",
    "DEFAULT_BATCHES",
    "DEFAULT_MODELS",
    "PEERS",
    "PEER_MAX_BATCH",
    "SECOND_ORDER_PATHS",
    "SINGLE_ROUNDS",
    "Case",
    "busy_warnings",
    "chain_urdf",
    "interleaved",
    "machine",
    "measure",
    "measure_peers",
    "scaling_batch",
    "scaling_joints",
    "second_order",
    "summary",
    "sweep_rate",
    "versions",
]

DEFAULT_MODELS = ("planar-2r", "ur5", "panda")
DEFAULT_BATCHES = (1000, 10_000, 100_000)
#: Peers timed with ``--peers``: import name -> how to install it (the adapters: :mod:`.peers`).
PEERS = peers.PEERS
#: The most configurations a peer is timed on; above, its figures are per Jacobian at this N.
PEER_MAX_BATCH = 100_000
_SINGLE_CALLS = 2000  # calls per timed single-call run
#: Interleaved single-call rounds at least, whatever ``repeats`` says (a round of the paths: ~10 ms).
SINGLE_ROUNDS = 25
_LONG_RUN_S = 1.0  # a round whose slowest warm-up took longer than this is timed 3 times at most
_MEDIUM_RUN_S = 0.5  # ... longer than this, 5 times at most (the NumPy path at N = 1e5: ~0.35 s)
#: The batched paths, in the order they are timed and drawn.
BATCH_PATHS = (
    "pinocchio",
    "pinocchio-lean",
    "pinocchio-joint-jacobians",
    "native",
    "fast",
    "fast-np-empty",
    "fast-fresh",
    "fast-1-thread",
)

#: The batched second-order paths, in the order they are timed, each with the Pinocchio loop its
#: ratios are to.
SECOND_ORDER_PATHS = {
    "pinocchio-jacobian-dot": "pinocchio-jacobian-dot",
    "fast-jacobians-dot": "pinocchio-jacobian-dot",
    "fast-jacobians-dot-1-thread": "pinocchio-jacobian-dot",
    "pinocchio-acceleration": "pinocchio-acceleration",
    "fast-accelerations": "pinocchio-acceleration",
}


#: A path whose median run is this much slower than its best marks the machine as busy.
BUSY_SPREAD = 0.10


# ---------------------------------------------------------------------------------- the harness
def _repeats_for(warm_s: float, repeats: int) -> int:
    """Timed runs for a path whose warm-up took ``warm_s`` [s]: fewer for long runs (at least 3)."""
    if warm_s > _LONG_RUN_S:
        return min(repeats, 3)
    if warm_s > _MEDIUM_RUN_S:
        return min(repeats, 5)
    return repeats


def interleaved(
    paths: dict[str, Callable[[], object]], repeats: int, primed: bool = False
) -> dict[str, list[float]]:
    """Wall times [s] of every path: each warmed up once, then ``repeats`` rounds of A B C … A B C.

    Interleaving gives every path the same share of whatever else the machine does (a path timed
    in one block would catch a busy second alone); the rounds are cut for long paths (see
    :func:`_repeats_for`, at least 3 each so that a spread exists). ``primed``: each timed run
    directly follows an untimed run of the same path, so that a path is timed in its own steady
    state, not in the one the path before it left (a multi-threaded path timed right after a long
    single-threaded one ran ~15% slower here).
    """
    warm = {}
    for name, fn in paths.items():
        t0 = time.perf_counter()
        fn()  # warm-up: compiles, allocates, fills caches
        warm[name] = time.perf_counter() - t0
    rounds = _repeats_for(max(warm.values(), default=0.0), repeats)
    times: dict[str, list[float]] = {name: [] for name in paths}
    for _ in range(rounds):
        for name, fn in paths.items():
            if primed:
                fn()
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return times


def summary(times: Sequence[float], count: int = 1) -> dict:
    """Rates of ``count`` items per run: median and best [items/s], spread of the runs, and the runs.

    ``spread`` is ``median / best - 1``: 0 on a quiet machine, above :data:`BUSY_SPREAD` when
    something else took the cores during some runs.
    """
    med, best = statistics.median(times), min(times)
    return {
        "median_s": med,
        "best_s": best,
        "median_per_s": count / med,
        "best_per_s": count / best,
        "spread": med / best - 1.0,
        "runs_s": list(times),
    }


def versions(jacserve_version: str | None = None) -> dict:
    """Versions of Python, NumPy, Pinocchio, numba (None if absent) and jacserve, and the single-call path."""
    import pinocchio as pin

    from ..kinematics import single

    out = {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "pinocchio": pin.__version__,
        "numba": None,
        "single_call": single.EXTENSION,  # "compiled" (the C hot path) or why not
    }
    if importlib.util.find_spec("numba") is not None:
        import numba

        out["numba"] = numba.__version__
    if jacserve_version is None:
        from importlib.metadata import version

        jacserve_version = version("jacserve")
    out["jacserve"] = jacserve_version
    return out


def machine() -> dict:
    """What this machine is: platform, architecture, processor, CPU count, Python implementation."""
    return {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "processor": platform.processor() or None,
        "cpu_count": os.cpu_count(),
        "python_implementation": platform.python_implementation(),
    }


class Case:
    """One model: its Pinocchio handles and the configurations every path is timed on."""

    def __init__(self, robot, frame: str, rng: np.random.Generator, n_max: int) -> None:
        import pinocchio as pin

        self.pin = pin
        self.robot = robot
        self.frame = frame
        self.model = robot.model
        self.data = robot.model.createData()
        self.fid = robot.frame_id(frame)
        self.Q = robot.random_configurations(n_max, rng)
        self.Q_pin = robot.to_pinocchio(self.Q)

    def pin_loop(self, N: int, out: np.ndarray) -> np.ndarray:
        """The first N Jacobians by ``computeFrameJacobian``, one call per configuration, into out."""
        pin, model, data, fid, ref = self.pin, self.model, self.data, self.fid, self.pin.LOCAL_WORLD_ALIGNED
        for i, q in enumerate(self.Q_pin[:N]):
            out[i] = pin.computeFrameJacobian(model, data, q, fid, ref).reshape(6, -1)
        return out

    def pin_lean_loop(self, N: int, out: np.ndarray) -> np.ndarray:
        """The lowest-cost Python recipe: ``computeFrameJacobian`` bound once, its 6×n result as it is."""
        if out.shape[2] == 1:  # Pinocchio returns a 6-vector for one joint
            return self.pin_loop(N, out)
        cfj, model, data, fid, ref = (
            self.pin.computeFrameJacobian,
            self.model,
            self.data,
            self.fid,
            self.pin.LOCAL_WORLD_ALIGNED,
        )
        for i, q in enumerate(self.Q_pin[:N]):
            out[i] = cfj(model, data, q, fid, ref)
        return out

    @functools.cached_property
    def rates(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint rates [rad/s or m/s] and accelerations [rad/s² or m/s²] ``(N, n)`` beside ``Q``, seeded."""
        rng = np.random.default_rng([len(self.Q), self.robot.n])
        return rng.normal(size=self.Q.shape), rng.normal(size=self.Q.shape)

    def pin_dot_loop(self, N: int, out: np.ndarray) -> np.ndarray:
        """The first N ``J̇`` by ``computeJointJacobiansTimeVariation`` + ``getFrameJacobianTimeVariation``."""
        pin, model, data, fid, ref = self.pin, self.model, self.data, self.fid, self.pin.LOCAL_WORLD_ALIGNED
        variation, get = pin.computeJointJacobiansTimeVariation, pin.getFrameJacobianTimeVariation
        Qd = self.rates[0]
        for i, q in enumerate(self.Q_pin[:N]):
            variation(model, data, q, Qd[i])
            out[i] = get(model, data, fid, ref)
        return out

    def pin_acceleration_loop(self, N: int, out: np.ndarray) -> np.ndarray:
        """The first N ``[a; α]`` by ``forwardKinematics(q, q̇, q̈)`` + ``getFrameClassicalAcceleration``."""
        pin, model, data, fid, ref = self.pin, self.model, self.data, self.fid, self.pin.LOCAL_WORLD_ALIGNED
        kinematics, classical = pin.forwardKinematics, pin.getFrameClassicalAcceleration
        Qd, Qdd = self.rates
        for i, q in enumerate(self.Q_pin[:N]):
            kinematics(model, data, q, Qd[i], Qdd[i])
            out[i] = classical(model, data, fid, ref).vector
        return out

    def pin_joint_loop(self, N: int, out: np.ndarray) -> np.ndarray:
        """The first N Jacobians by ``computeJointJacobians`` + ``getFrameJacobian``, into out."""
        pin, model, data, fid, ref = self.pin, self.model, self.data, self.fid, self.pin.LOCAL_WORLD_ALIGNED
        for i, q in enumerate(self.Q_pin[:N]):
            pin.computeJointJacobians(model, data, q)
            out[i] = pin.getFrameJacobian(model, data, fid, ref).reshape(6, -1)
        return out


def _single_calls(case: Case, repeats: int) -> dict:
    """µs per call of each single-configuration path, cycling through 64 configurations, interleaved.

    Each path is the call as a tight user loop makes it: the function bound once
    (``f = robot.jacobian_matrix``, ``g = pin.computeFrameJacobian`` with its model, Data, frame id
    and ``LOCAL_WORLD_ALIGNED`` made beforehand), then called in a bare ``for q in qs`` loop of
    :data:`_SINGLE_CALLS` calls. The same loop calling a no-op with the same arguments is timed
    with them (``loop_us_per_call``, in every figure alike: a few % of the baseline). A run is a few
    ms, so at least :data:`SINGLE_ROUNDS` rounds are timed whatever ``repeats`` says.
    """
    pin, robot, frame = case.pin, case.robot, case.frame
    model, data, fid, ref = case.model, case.data, case.fid, pin.LOCAL_WORLD_ALIGNED
    cycles = -(-_SINGLE_CALLS // 64)
    qs_pin = (list(case.Q_pin[:64]) * cycles)[:_SINGLE_CALLS]
    qs = (list(case.Q[:64]) * cycles)[:_SINGLE_CALLS]
    frame_jacobian = pin.computeFrameJacobian
    joint_jacobians, get_frame_jacobian = pin.computeJointJacobians, pin.getFrameJacobian
    labelled, bare = robot.jacobian, robot.jacobian_matrix

    def nothing(q, frame):
        return None

    def loop():
        for q in qs:
            nothing(q, frame)

    def pinocchio():
        for q in qs_pin:
            frame_jacobian(model, data, q, fid, ref)

    def joint_recipe():
        for q in qs_pin:
            joint_jacobians(model, data, q)
            get_frame_jacobian(model, data, fid, ref)

    paths = {
        "pinocchio": pinocchio,
        "pinocchio-joint-jacobians": joint_recipe,
        "robot.jacobian": _call_loop(labelled, qs, frame),
        "robot.jacobian_matrix": _call_loop(bare, qs, frame),
    }
    # Where the methods take the compiled hot path (kinematics.single), their Python path beside them:
    # the robot's single calls built again with the compiled path off, called as the methods call them.
    from ..analysis import result_warnings
    from ..core.conventions import Form
    from ..kinematics import single

    if single.EXTENSION == "compiled":
        python = single.SingleCalls(robot, result_warnings.deferred_warnings, result_warnings.annotate, False)
        for name, method in (("jacobian", python.jacobian), ("jacobian_matrix", python.matrix)):
            request = functools.partial(method, form=Form.CONVENTIONAL, expressed_in=None, rows=None)
            paths[f"robot.{name} (Python path)"] = _call_loop(request, qs, frame)
    paths["loop"] = loop
    times = interleaved(paths, max(repeats, SINGLE_ROUNDS))
    loop_us = 1e6 * min(times.pop("loop")) / _SINGLE_CALLS
    out = {}
    for name, runs in times.items():
        st = summary(runs, _SINGLE_CALLS)
        out[name] = {
            "us_per_call": 1e6 / st["median_per_s"],
            "best_us_per_call": 1e6 / st["best_per_s"],
            "spread": st["spread"],
            "repeats": len(runs),
            "loop_us_per_call": loop_us,
        }
    base, best = out["pinocchio"]["us_per_call"], out["pinocchio"]["best_us_per_call"]
    for rec in out.values():
        rec["ratio_to_pinocchio"] = rec["us_per_call"] / base
        rec["best_ratio_to_pinocchio"] = rec["best_us_per_call"] / best
    return out


def _call_loop(method: Callable, qs: list, frame: str) -> Callable[[], None]:
    """A run of ``method(q, frame)`` over ``qs`` in the bare loop of :func:`_single_calls`."""

    def run() -> None:
        for q in qs:
            method(q, frame)

    return run


def _one_thread(fn: Callable[[], object]) -> object:
    from ..kinematics import fast

    with fast.limited_threads(1):
        return fn()


def _batched(case: Case, batches: Sequence[int], repeats: int) -> dict:
    """Jacobians/s of every batched path at each N (interleaved), ratios to the Pinocchio loop, errors.

    ``fast`` and ``fast-1-thread`` write into a reused ``out=`` buffer from
    :func:`jacserve.kinematics.fast.output_buffer` (it starts a cache line, as a previous result
    does), ``fast-np-empty`` into one from ``np.empty`` (usually 16 bytes into a line: staged a
    chunk at a time); ``fast-fresh`` allocates its result each call (what ``robot.jacobians(Q)``
    costs).
    """
    from ..kinematics import fast

    robot, frame = case.robot, case.frame
    out: dict = {}
    for N in batches:
        Q = case.Q[:N]
        bufs = {name: np.empty((N, 6, robot.n)) for name in BATCH_PATHS}
        bufs["fast"] = fast.output_buffer((N, 6, robot.n))
        bufs["fast-1-thread"] = fast.output_buffer((N, 6, robot.n))
        fresh: dict = {}
        paths = {
            "pinocchio": lambda N=N, b=bufs: case.pin_loop(N, b["pinocchio"]),
            "pinocchio-lean": lambda N=N, b=bufs: case.pin_lean_loop(N, b["pinocchio-lean"]),
            "pinocchio-joint-jacobians": lambda N=N, b=bufs: case.pin_joint_loop(
                N, b["pinocchio-joint-jacobians"]
            ),
            "native": lambda Q=Q, b=bufs: robot.jacobians(Q, frame, out=b["native"], method="native"),
            "fast": lambda Q=Q, b=bufs: robot.jacobians(Q, frame, out=b["fast"], method="fast"),
            "fast-np-empty": lambda Q=Q, b=bufs: robot.jacobians(
                Q, frame, out=b["fast-np-empty"], method="fast"
            ),
            "fast-fresh": lambda Q=Q, f=fresh: f.update(J=robot.jacobians(Q, frame, method="fast")),
            "fast-1-thread": lambda Q=Q, b=bufs: _one_thread(
                lambda: robot.jacobians(Q, frame, out=b["fast-1-thread"], method="fast")
            ),
        }
        times = interleaved(paths, repeats, primed=True)
        bufs["fast-fresh"] = fresh["J"]
        rec: dict = {}
        for name, runs in times.items():
            st = summary(runs, N)
            rec[name] = {
                "jacobians_per_s": st["median_per_s"],
                "us_per_jacobian": st["median_s"] / N * 1e6,
                "seconds": st["median_s"],
                "best_jacobians_per_s": st["best_per_s"],
                "spread": st["spread"],
                "repeats": len(runs),
                "primed": True,
            }
        reference = bufs["pinocchio"]
        base, best = rec["pinocchio"]["jacobians_per_s"], rec["pinocchio"]["best_jacobians_per_s"]
        for name, r in rec.items():
            r["ratio_to_pinocchio"] = r["jacobians_per_s"] / base
            r["best_ratio_to_pinocchio"] = r["best_jacobians_per_s"] / best
            r["max_abs_error"] = float(np.max(np.abs(bufs[name] - reference)))
        out[str(N)] = rec
    return out


def second_order(case: Case, batches: Sequence[int], repeats: int) -> dict:
    """Per second of each :data:`SECOND_ORDER_PATHS` path at each N (interleaved, primed), ratios, errors.

    ``J̇`` in the conventional form of the case's frame; the batched paths write into reused
    buffers. Each record: ``per_s`` (median), ``best_per_s``, ``us_per_item``, ``spread``, ``repeats``,
    ``baseline`` (the Pinocchio loop it is compared with), ``ratio_to_baseline``,
    ``best_ratio_to_baseline`` and ``max_abs_error`` (against that loop's result).
    """
    robot, frame, n = case.robot, case.frame, case.robot.n
    out: dict = {}
    for N in batches:
        Q, (Qd, Qdd) = case.Q[:N], (a[:N] for a in case.rates)
        bufs = {name: np.empty((N, 6, n) if "dot" in name else (N, 6)) for name in SECOND_ORDER_PATHS}
        acc: dict = {}
        paths = {
            "pinocchio-jacobian-dot": lambda N=N, b=bufs: case.pin_dot_loop(N, b["pinocchio-jacobian-dot"]),
            "fast-jacobians-dot": lambda Q=Q, Qd=Qd, b=bufs: robot.jacobians_dot(
                Q, Qd, frame, out=b["fast-jacobians-dot"]
            ),
            "fast-jacobians-dot-1-thread": lambda Q=Q, Qd=Qd, b=bufs: _one_thread(
                lambda: robot.jacobians_dot(Q, Qd, frame, out=b["fast-jacobians-dot-1-thread"])
            ),
            "pinocchio-acceleration": lambda N=N, b=bufs: case.pin_acceleration_loop(
                N, b["pinocchio-acceleration"]
            ),
            "fast-accelerations": lambda Q=Q, Qd=Qd, Qdd=Qdd, acc=acc: acc.update(
                A=robot.accelerations(Q, Qd, Qdd, frame)
            ),
        }
        times = interleaved(paths, repeats, primed=True)
        bufs["fast-accelerations"] = acc["A"]
        rec = {}
        for name, runs in times.items():
            st = summary(runs, N)
            rec[name] = {
                "per_s": st["median_per_s"],
                "best_per_s": st["best_per_s"],
                "us_per_item": st["median_s"] / N * 1e6,
                "spread": st["spread"],
                "repeats": len(runs),
                "baseline": SECOND_ORDER_PATHS[name],
                "max_abs_error": float(np.max(np.abs(bufs[name] - bufs[SECOND_ORDER_PATHS[name]]))),
            }
        out[str(N)] = _second_order_ratios(rec)
    return out


def _second_order_ratios(rec: dict) -> dict:
    """``rec`` with each path's ratios to its baseline (median to median, best to best) set."""
    for r in rec.values():
        base = rec[r["baseline"]]
        r["ratio_to_baseline"] = r["per_s"] / base["per_s"]
        r["best_ratio_to_baseline"] = r["best_per_s"] / base["best_per_s"]
    return rec


# ---------------------------------------------------------------------------------- peers
def _peer_batch(case: Case, N: int, repeats: int, names: Sequence[str]) -> dict:
    """One N: each peer's adapter (:mod:`jacserve.verify.peers`) timed interleaved with the Pinocchio loop.

    The peers are timed at ``min(N, PEER_MAX_BATCH)`` configurations (``n_timed``; a Python loop
    at 1e7 would take minutes per run), each figure per Jacobian. The baseline is the Pinocchio loop
    of the same rounds, so every ratio compares runs that shared the machine. Returns name ->
    its figures, or ``{"status": ..., "note": ...}`` when it could not be built or run.
    """
    n_timed = min(N, PEER_MAX_BATCH)
    reference = case.pin_loop(n_timed, np.empty((n_timed, 6, case.robot.n)))
    baseline = np.empty_like(reference)
    paths: dict[str, Callable[[], object]] = {"pinocchio": lambda: case.pin_loop(n_timed, baseline)}
    results: dict[str, dict] = {}
    failed: dict[str, dict] = {}
    for name in names:
        try:
            fn = peers.build(name, case.robot, case.frame, case.Q[:n_timed])
        except UnsupportedModelError as exc:
            failed[name] = {"status": "unsupported", "note": str(exc)}
            continue
        except Exception as exc:  # a peer's own failure is reported, not raised: the bench goes on
            failed[name] = {"status": "error", "note": f"{type(exc).__name__}: {exc}"}
            continue
        results[name] = {}
        paths[name] = lambda fn=fn, res=results[name]: _guarded(fn, res)
    times = interleaved(paths, repeats)
    base = summary(times["pinocchio"], n_timed)
    out: dict = dict(failed)
    for name, res in results.items():
        if "error" in res:
            out[name] = {"status": "error", "note": res["error"]}
            continue
        st = summary(times[name], n_timed)
        J = np.asarray(res["J"], dtype=float)
        out[name] = {
            "n_timed": n_timed,
            "jacobians_per_s": st["median_per_s"],
            "best_jacobians_per_s": st["best_per_s"],
            "us_per_jacobian": st["median_s"] / n_timed * 1e6,
            "best_us_per_jacobian": st["best_s"] / n_timed * 1e6,
            "spread": st["spread"],
            "repeats": len(times[name]),
            "ratio_to_pinocchio": st["median_per_s"] / base["median_per_s"],
            "best_ratio_to_pinocchio": st["best_per_s"] / base["best_per_s"],
            "pinocchio_jacobians_per_s": base["median_per_s"],
            "pinocchio_best_jacobians_per_s": base["best_per_s"],
            "pinocchio_spread": base["spread"],
            "max_abs_error": float(np.max(np.abs(J - reference))) if J.shape == reference.shape else None,
        }
    return out


def _guarded(fn: Callable[[], np.ndarray], res: dict) -> None:
    """Run a peer's call, keeping its last result in ``res["J"]`` or its first failure in ``res["error"]``."""
    if "error" in res:
        return
    try:
        res["J"] = fn()
    except Exception as exc:  # reported as the peer's error, the other paths go on
        res["error"] = f"{type(exc).__name__}: {exc}"


def _peers(case: Case, batches: Sequence[int], repeats: int) -> dict:
    """Each peer's figures at each N (see :func:`_peer_batch`), or why it was skipped."""
    out: dict = {}
    names = []
    for name, install in PEERS.items():
        if not peers.installed(name):
            out[name] = {"status": "skipped", "note": f"not installed ({install})"}
        else:
            names.append(name)
            out[name] = {"status": "ok", "version": peers.peer_version(name), "api": peers.APIS[name]}
            out[name]["runtime"] = peers.runtime_note(name)
            out[name]["batches"] = {}
    for N in batches if names else ():
        for name, rec in _peer_batch(case, N, repeats, names).items():
            if "status" in rec:  # unsupported or failed at this N: the peer's whole entry says so
                out[name] = {**rec, "version": out[name].get("version"), "api": peers.APIS[name]}
                names.remove(name)
            else:
                out[name]["batches"][str(N)] = rec
    return out


def measure_peers(
    robots: Iterable[tuple[str, Any]],
    batches: Sequence[int],
    repeats: int,
    seed: int = 0,
    frame: str | None = None,
    jacserve_version: str | None = None,
) -> dict:
    """The peers alone on each (name, robot) pair: :func:`_peers` per model, with versions and machine.

    What ``benchmarks/run_all.py --only peers`` writes; the same records as ``measure(...,
    peers=True)`` gives under each model's ``peers``.
    """
    data: dict = {
        "versions": versions(jacserve_version),
        "machine": machine(),
        "form": "conventional",
        "repeats": repeats,
        "batches": list(batches),
        "peer_max_batch": PEER_MAX_BATCH,
        "seed": seed,
        "models": {},
    }
    for name, robot in robots:
        f = robot.resolve_frame(frame)
        case = Case(robot, f, np.random.default_rng(seed), min(max(batches), PEER_MAX_BATCH))
        entry = {"model": robot.name, "frame": f, "n": robot.n, "peers": _peers(case, batches, repeats)}
        data["models"][name] = entry
    data["warnings"] = busy_warnings(data)
    return data


# ---------------------------------------------------------------------------------- the harness run
def measure(
    robots: Iterable[tuple[str, Any]],
    batches: Sequence[int],
    repeats: int,
    seed: int = 0,
    frame: str | None = None,
    peers: bool = False,
    jacserve_version: str | None = None,
    passes: int = 2,
) -> dict:
    """Time every path on each (name, robot) pair, already loaded; return the bench's JSON dict.

    ``passes`` (default 2) times the models that many times, every other pass in reverse order; each
    path reports its faster pass (best run), and the ratios are recomputed from those.

    ``frame`` is resolved by each robot (None: its tip); ``peers`` also times the installed peer
    libraries. The dict has no ``plot`` key: writing the figure is the caller's. ``warnings`` lists
    the figures whose runs spread by more than :data:`BUSY_SPREAD` (a busy machine).
    """
    from ..kinematics import fast

    status = fast.warm_up()  # compile or load the kernel before anything is timed
    data: dict = {
        "versions": versions(jacserve_version),
        "machine": machine(),
        "threads": {"fast": fast.threads(), "cpu_count": os.cpu_count()},
        "fast_path": status,
        "form": "conventional",
        "repeats": repeats,
        "batches": list(batches),
        "seed": seed,
        "models": {},
    }
    # Two passes over the models, the second in reverse order, each path keeping its better pass: a
    # machine that is slow for a while (the first model timed often is) then slows one model's
    # baseline in one pass only, and no ratio rests on a baseline caught in a slow spell alone.
    robots = list(robots)
    data["passes"] = passes
    for k in range(passes):
        for name, robot in robots if k % 2 == 0 else robots[::-1]:
            entry = _model_entry(robot, frame, batches, repeats, seed, peers and k == 0)
            data["models"][name] = _better(data["models"][name], entry) if k else entry
    data["warnings"] = busy_warnings(data)
    return data


def _better(a: dict, b: dict) -> dict:
    """One model's entries of two passes merged: each path's faster pass, ratios recomputed from them."""
    out = dict(a)
    out["single"] = {
        name: min(rec, b["single"][name], key=lambda r: r["best_us_per_call"])
        for name, rec in a["single"].items()
    }
    base = out["single"]["pinocchio"]
    for rec in out["single"].values():
        rec["ratio_to_pinocchio"] = rec["us_per_call"] / base["us_per_call"]
        rec["best_ratio_to_pinocchio"] = rec["best_us_per_call"] / base["best_us_per_call"]
    out["batched"] = {}
    for N, recs in a["batched"].items():
        merged = {
            name: dict(max(rec, b["batched"][N][name], key=lambda r: r["best_jacobians_per_s"]))
            for name, rec in recs.items()
        }
        base = merged["pinocchio"]
        for name, rec in merged.items():
            rec["ratio_to_pinocchio"] = rec["jacobians_per_s"] / base["jacobians_per_s"]
            rec["best_ratio_to_pinocchio"] = rec["best_jacobians_per_s"] / base["best_jacobians_per_s"]
            rec["max_abs_error"] = max(recs[name]["max_abs_error"], b["batched"][N][name]["max_abs_error"])
        out["batched"][N] = merged
    if "second_order" in a and "second_order" in b:
        out["second_order"] = {
            N: _second_order_ratios(
                {
                    name: dict(max(rec, b["second_order"][N][name], key=lambda r: r["best_per_s"]))
                    for name, rec in recs.items()
                }
            )
            for N, recs in a["second_order"].items()
        }
    return out


def busy_warnings(data: dict) -> list[str]:
    """One line per baseline figure whose median run is more than :data:`BUSY_SPREAD` above its best."""
    out = []
    for name, entry in data.get("models", {}).items():
        for N, rec in entry.get("batched", {}).items():
            r = rec["pinocchio"]
            if r["spread"] > BUSY_SPREAD:
                out.append(
                    f"{name} N={N}: the Pinocchio loop's runs spread by {r['spread']:.0%} (best "
                    f"{r['best_jacobians_per_s']:.3g}, median {r['jacobians_per_s']:.3g} J/s): the machine "
                    "was busy; compare best with best, and rerun on a quiet machine"
                )
        for N, rec in entry.get("second_order", {}).items():
            r = rec["pinocchio-jacobian-dot"]
            if r["spread"] > BUSY_SPREAD:
                out.append(
                    f"{name} N={N}: the Pinocchio J̇ loop's runs spread by {r['spread']:.0%}: busy machine; "
                    "compare best with best"
                )
        spreads = {  # one baseline per N, shared by the peers timed in its rounds
            N: r["pinocchio_spread"]
            for prec in entry.get("peers", {}).values()
            for N, r in prec.get("batches", {}).items()
        }
        for N, spread in spreads.items():
            if spread > BUSY_SPREAD:
                out.append(
                    f"{name} N={N}, peers: the Pinocchio loop timed beside them spread by {spread:.0%}: "
                    "busy machine; compare best with best"
                )
        r = entry.get("single", {}).get("pinocchio")
        if r is not None and r["spread"] > BUSY_SPREAD:
            out.append(
                f"{name} single call: the Pinocchio call's runs spread by {r['spread']:.0%}: busy machine"
            )
    return out


# ---------------------------------------------------------------------------------- scaling
def chain_urdf(n: int, seed: int = 0) -> str:
    """A generated serial arm of ``n`` revolute joints (URDF text), for the cost-vs-n study.

    Each joint sits 0.1 m along its parent's z, turned by a random rpy, with its axis along x, y or
    z in turn: a general chain with nothing for a solver to exploit.
    """
    rng = np.random.default_rng([seed, n])
    links = ['<link name="link0"/>']
    joints = []
    for i in range(1, n + 1):
        r, p, y = rng.uniform(-np.pi, np.pi, 3)
        axis = ("1 0 0", "0 1 0", "0 0 1")[i % 3]
        links.append(f'<link name="link{i}"/>')
        joints.append(
            f'<joint name="j{i}" type="revolute"><parent link="link{i - 1}"/><child link="link{i}"/>'
            f'<origin xyz="0 0 0.1" rpy="{r:.6f} {p:.6f} {y:.6f}"/><axis xyz="{axis}"/>'
            '<limit lower="-3.14" upper="3.14" effort="1" velocity="1"/></joint>'
        )
    return f'<robot name="chain-{n}">' + "".join(links + joints) + "</robot>"


def scaling_joints(robots: Iterable[tuple[int, Any]], N: int, repeats: int, seed: int = 0) -> dict:
    """Cost vs the number of joints n: the Pinocchio loop and the fast path (fresh and ``out=``) at N.

    ``robots`` gives (n, robot) pairs (e.g. :func:`chain_urdf` models); each figure as in
    :func:`_batched`, plus ns per Jacobian per joint.
    """
    out = {}
    for n, robot in robots:
        case = Case(robot, robot.resolve_frame(None), np.random.default_rng(seed), N)
        buf = np.empty((N, 6, robot.n))
        paths = {
            "pinocchio": lambda c=case, b=buf: c.pin_loop(N, b),
            "fast": lambda c=case, b=buf: c.robot.jacobians(c.Q, c.frame, out=b, method="fast"),
            "fast-fresh": lambda c=case: c.robot.jacobians(c.Q, c.frame, method="fast"),
        }
        rec = {}
        for name, runs in interleaved(paths, repeats).items():
            st = summary(runs, N)
            rec[name] = {
                "jacobians_per_s": st["median_per_s"],
                "best_jacobians_per_s": st["best_per_s"],
                "ns_per_jacobian_per_joint": st["best_s"] / N / n * 1e9,
                "spread": st["spread"],
                "repeats": len(runs),
            }
        for r in rec.values():
            r["best_ratio_to_pinocchio"] = (
                r["best_jacobians_per_s"] / rec["pinocchio"]["best_jacobians_per_s"]
            )
        out[str(n)] = rec
    return out


def scaling_batch(robot, Ns: Sequence[int], repeats: int, chunk: int = 100_000, seed: int = 0) -> dict:
    """Cost vs the batch size N in bounded memory: the fast path, whole and in chunks into ``out=``.

    Up to ``chunk`` configurations a batch is one call (``fresh``: a new result; ``out``: a reused
    buffer); above, it is streamed as chunks of ``chunk`` configurations through one reused
    ``(chunk, 6, n)`` buffer (what a consumer that reduces each chunk does; memory stays at one
    chunk whatever N). Eight distinct chunks of configurations are cycled through, so the input
    never sits in a cache. The Pinocchio loop, whose cost per Jacobian does not depend on N, is
    timed up to ``chunk`` only.
    """
    frame = robot.resolve_frame(None)
    rng = np.random.default_rng(seed)
    pool = [robot.random_configurations(chunk, rng) for _ in range(8)]
    buf = np.empty((chunk, 6, robot.n))
    case = Case(robot, frame, rng, chunk)
    out = {}
    for N in Ns:
        if N <= chunk:
            Q, b = pool[0][:N], buf[:N]
            paths = {
                "pinocchio": lambda N=N, b=b: case.pin_loop(N, b),
                "fast-out": lambda Q=Q, b=b: robot.jacobians(Q, frame, out=b, method="fast"),
                "fast-fresh": lambda Q=Q: robot.jacobians(Q, frame, method="fast"),
            }
        else:

            def streamed(N=N):
                whole, rest = divmod(N, chunk)
                for k in range(whole):
                    robot.jacobians(pool[k % len(pool)], frame, out=buf, method="fast")
                if rest:
                    robot.jacobians(pool[whole % len(pool)][:rest], frame, out=buf[:rest], method="fast")

            paths = {"fast-out": streamed}
        rec = {}
        for name, runs in interleaved(paths, repeats if N <= 10 * chunk else 1).items():
            st = summary(runs, N)
            rec[name] = {
                "jacobians_per_s": st["median_per_s"],
                "best_jacobians_per_s": st["best_per_s"],
                "spread": st["spread"],
                "repeats": len(runs),
            }
        out[str(N)] = rec
    return {"model": robot.name, "frame": frame, "chunk": chunk, "batches": out}


# ---------------------------------------------------------------------------------- sweeps
def sweep_rate(robot, samples: int, measures: Sequence[str], chunk: int = 50_000, seed: int = 0) -> dict:
    """Configurations/s of a whole random sweep (:func:`jacserve.analysis.sweep.run_sweep`) in this process.

    Wall time from the spec to the written ``.npz`` and its summary (the refinement of the closest
    configurations included), after one small warm-up sweep.
    """
    import tempfile
    from pathlib import Path

    from ..analysis.sweep import compute_chunk, make_spec, run_sweep

    with tempfile.TemporaryDirectory() as tmp:
        warm = make_spec(robot, samples=2 * chunk, seed=seed + 1, chunk=chunk, measures=tuple(measures))
        run_sweep(warm, Path(tmp, "warm.npz"), robot)
        spec = make_spec(robot, samples=samples, seed=seed, chunk=chunk, measures=tuple(measures))
        t0 = time.perf_counter()
        run_sweep(spec, Path(tmp, "sweep.npz"), robot)
        seconds = time.perf_counter() - t0
    # The measures alone: every chunk computed (configurations, Jacobians, singular values, the
    # closest ones), without writing the parts, assembling the output or the summary's refinement.
    t0 = time.perf_counter()
    for c in range(spec.n_chunks):
        compute_chunk(spec, c)
    compute_s = time.perf_counter() - t0
    return {
        "model": robot.name,
        "samples": samples,
        "chunk": chunk,
        "measures": list(measures),
        "seconds": seconds,
        "configurations_per_s": samples / seconds,
        "compute_seconds": compute_s,
        "compute_configurations_per_s": samples / compute_s,
    }


def _model_entry(
    robot, frame: str | None, batches: Sequence[int], repeats: int, seed: int, peers: bool
) -> dict:
    frame = robot.resolve_frame(frame)
    case = Case(robot, frame, np.random.default_rng(seed), max(max(batches), 64))
    entry = {
        "model": robot.name,
        "frame": frame,
        "n": robot.n,
        "single": _single_calls(case, repeats),
        "batched": _batched(case, batches, repeats),
        "second_order": second_order(case, batches, repeats),
    }
    if peers:
        entry["peers"] = _peers(case, batches, repeats)
    return entry
