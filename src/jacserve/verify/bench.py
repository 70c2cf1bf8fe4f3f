"""The ``jacserve bench`` harness: Jacobian throughput of every path, measured in one process.

For each model, on the same seeded configurations within the joint limits:

* **single call** latency [µs per Jacobian] of Pinocchio's ``computeFrameJacobian``, of its
  ``computeJointJacobians`` + ``getFrameJacobian`` recipe, of :meth:`jacserve.Robot.jacobian`
  (the labelled result) and of :meth:`jacserve.Robot.jacobian_matrix` (the bare matrix);
* **batched** throughput [Jacobians/s] at each batch size N of the Pinocchio loop (both recipes,
  one call per configuration into a preallocated ``(N, 6, n)`` array), of the NumPy native path
  and of the fast path (:mod:`jacserve.kinematics.fast`) on all its threads and on one, each also as a
  ratio to the Pinocchio ``computeFrameJacobian`` loop, with its largest absolute difference
  from that loop's result;
* with ``--peers``, whichever of pytorch_kinematics, roboticstoolbox and MuJoCo is installed
  (each absent one is listed as skipped, with a note).

Every figure is the median of ``--repeats`` timed runs after one warm-up run (a run longer than
a second is timed once or three times, and the JSON says how many; it also keeps the fastest run,
which shows what a machine busy with other work hides), all in the conventional form
``[v; w]`` of the model's tip frame in {0}. The JSON also records the versions, the thread count,
the machine and the fast path's load costs. Timings are measurements of this machine at this
moment: compare ratios, and never assert them in a test.

This module times robots it is given (any objects with the facade's ``jacobian``, ``jacobians``,
``model``, ``frame_id``, … methods); the command line (arguments, model loading, text and figure)
is :mod:`jacserve.cli.bench`. ``run``, ``add_arguments`` and ``throughput_figure`` are still
reachable here for older callers, looked up lazily from there.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import platform
import statistics
import time
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from ..core.errors import InputError

__all__ = [
    "BATCH_PATHS",
    "DEFAULT_BATCHES",
    "DEFAULT_MODELS",
    "PEERS",
    "Case",
    "machine",
    "measure",
    "versions",
]

DEFAULT_MODELS = ("planar-2r", "ur5", "panda")
DEFAULT_BATCHES = (1000, 10_000, 100_000)
#: Peers timed with ``--peers``: import name -> how to install it.
PEERS = {
    "pytorch_kinematics": "pip install pytorch-kinematics",
    "roboticstoolbox": "pip install roboticstoolbox-python",
    "mujoco": "pip install mujoco",
}
_SINGLE_CALLS = 2000  # calls per timed single-call run
_LONG_RUN_S = 1.0  # a warm-up longer than this is timed once more only
_MEDIUM_RUN_S = 0.25  # ... longer than this, three times at most
#: The batched paths, in the order they are timed and drawn.
BATCH_PATHS = ("pinocchio", "pinocchio-joint-jacobians", "native", "fast", "fast-1-thread")


#: Names that moved to :mod:`jacserve.cli.bench`, still reachable here (looked up on first use).
# ---------------------------------------------------------------------------------- the harness
def _median_time(fn: Callable[[], object], repeats: int) -> tuple[float, int, float]:
    """Median wall time [s] of ``fn()`` over timed runs after one warm-up run; the runs; the fastest run."""
    t0 = time.perf_counter()
    fn()  # warm-up: compiles, allocates, fills caches
    warm = time.perf_counter() - t0
    if warm > _LONG_RUN_S:
        repeats = 1
    elif warm > _MEDIUM_RUN_S:
        repeats = min(repeats, 3)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), repeats, min(times)


def versions(jacserve_version: str | None = None) -> dict:
    """Versions of Python, NumPy, Pinocchio, numba (None if absent) and jacserve."""
    import pinocchio as pin

    out = {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "pinocchio": pin.__version__,
        "numba": None,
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

    def pin_joint_loop(self, N: int, out: np.ndarray) -> np.ndarray:
        """The first N Jacobians by ``computeJointJacobians`` + ``getFrameJacobian``, into out."""
        pin, model, data, fid, ref = self.pin, self.model, self.data, self.fid, self.pin.LOCAL_WORLD_ALIGNED
        for i, q in enumerate(self.Q_pin[:N]):
            pin.computeJointJacobians(model, data, q)
            out[i] = pin.getFrameJacobian(model, data, fid, ref).reshape(6, -1)
        return out


def _single_calls(case: Case, repeats: int) -> dict:
    """µs per call of each single-configuration path, cycling through 64 configurations."""
    pin, robot, frame = case.pin, case.robot, case.frame
    model, data, fid, ref = case.model, case.data, case.fid, pin.LOCAL_WORLD_ALIGNED
    qs_pin = list(case.Q_pin[:64])
    qs = list(case.Q[:64])
    k = len(qs)

    def loop(call, args):
        def run_calls():
            for i in range(_SINGLE_CALLS):
                call(args[i % k])

        return run_calls

    def joint_recipe(q):
        pin.computeJointJacobians(model, data, q)
        return pin.getFrameJacobian(model, data, fid, ref)

    paths = {
        "pinocchio": loop(lambda q: pin.computeFrameJacobian(model, data, q, fid, ref), qs_pin),
        "pinocchio-joint-jacobians": loop(joint_recipe, qs_pin),
        "robot.jacobian": loop(lambda q: robot.jacobian(q, frame), qs),
        "robot.jacobian_matrix": loop(lambda q: robot.jacobian_matrix(q, frame), qs),
    }
    out = {}
    for name, fn in paths.items():
        seconds, runs, best = _median_time(fn, repeats)
        out[name] = {
            "us_per_call": seconds / _SINGLE_CALLS * 1e6,
            "best_us_per_call": best / _SINGLE_CALLS * 1e6,
            "repeats": runs,
        }
    base = out["pinocchio"]["us_per_call"]
    for rec in out.values():
        rec["ratio_to_pinocchio"] = rec["us_per_call"] / base
    return out


def _one_thread(fn: Callable[[], object]) -> object:
    from ..kinematics import fast

    with fast.limited_threads(1):
        return fn()


def _batched(case: Case, batches: Sequence[int], repeats: int) -> dict:
    """Jacobians/s of every batched path at each N, ratios to the Pinocchio loop and errors."""
    robot, frame = case.robot, case.frame
    out: dict = {}
    for N in batches:
        Q = case.Q[:N]
        bufs = {name: np.empty((N, 6, robot.n)) for name in BATCH_PATHS}
        paths = {
            "pinocchio": lambda N=N, b=bufs: case.pin_loop(N, b["pinocchio"]),
            "pinocchio-joint-jacobians": lambda N=N, b=bufs: case.pin_joint_loop(
                N, b["pinocchio-joint-jacobians"]
            ),
            "native": lambda Q=Q, b=bufs: robot.jacobians(Q, frame, out=b["native"], method="native"),
            "fast": lambda Q=Q, b=bufs: robot.jacobians(Q, frame, out=b["fast"], method="fast"),
            "fast-1-thread": lambda Q=Q, b=bufs: _one_thread(
                lambda: robot.jacobians(Q, frame, out=b["fast-1-thread"], method="fast")
            ),
        }
        rec: dict = {}
        for name, fn in paths.items():
            seconds, runs, best = _median_time(fn, repeats)
            rec[name] = {
                "jacobians_per_s": N / seconds,
                "us_per_jacobian": seconds / N * 1e6,
                "seconds": seconds,
                "best_jacobians_per_s": N / best,
                "repeats": runs,
            }
        reference = bufs["pinocchio"]
        base = rec["pinocchio"]["jacobians_per_s"]
        for name, r in rec.items():
            r["ratio_to_pinocchio"] = r["jacobians_per_s"] / base
            r["max_abs_error"] = float(np.max(np.abs(bufs[name] - reference)))
        out[str(N)] = rec
    return out


# ---------------------------------------------------------------------------------- peers
def _peer_pytorch_kinematics(case: Case, N: int, reference: np.ndarray) -> Callable[[], np.ndarray]:
    import pytorch_kinematics as pk
    import torch

    chain = pk.build_serial_chain_from_urdf(case.robot.urdf.xml.encode(), case.robot.link_of(case.frame))
    chain = chain.to(dtype=torch.float64)
    if len(chain.get_joint_parameter_names()) != case.robot.n:
        raise InputError("its serial chain has other joints than the model's columns")
    th = torch.as_tensor(case.Q[:N], dtype=torch.float64)
    return lambda: chain.jacobian(th).numpy()  # [v; w] of the tip origin, base axes


def _peer_roboticstoolbox(case: Case, N: int, reference: np.ndarray) -> Callable[[], np.ndarray]:
    import tempfile

    import roboticstoolbox as rtb

    with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as fh:
        fh.write(case.robot.urdf.xml)
    try:
        arm = rtb.Robot.URDF(fh.name)
    finally:
        os.unlink(fh.name)
    end = case.robot.link_of(case.frame)
    Q = case.Q[:N]

    def run_peer():
        out = np.empty((N, 6, case.robot.n))
        for i, q in enumerate(Q):
            out[i] = arm.jacob0(q, end=end)  # [v; w] in the base frame
        return out

    return run_peer


def _peer_mujoco(case: Case, N: int, reference: np.ndarray) -> Callable[[], np.ndarray]:
    import mujoco

    robot = case.robot
    if any(j.mimics for j in robot.joints):
        raise InputError("mimic joints would need MuJoCo equality constraints")
    model = mujoco.MjModel.from_xml_string(robot.urdf.xml)
    data = mujoco.MjData(model)
    # MuJoCo fuses fixed links into their parents: the frame rides on the child link of the last
    # moving joint of its chain, at the fixed offset the fast path's chain plan holds (its tip).
    links = set(robot.chain(case.frame))
    moving = [j for j in robot.urdf.joints if j.moving and j.child in links]
    if not moving:
        raise InputError(f"no moving joint between the base and {case.frame!r}")
    from ..kinematics import fast

    body = model.body(moving[-1].child).id
    p_tip = fast.plan(robot, case.frame).tip[9:]  # origin of {n} in that link's frame [m]
    dofs = [model.joint(name).dofadr[0] for name in robot.joint_names]
    qadr = [model.joint(name).qposadr[0] for name in robot.joint_names]
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    Q = case.Q[:N]

    def run_peer():
        out = np.empty((N, 6, robot.n))
        for i, q in enumerate(Q):
            data.qpos[qadr] = q
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            point = data.xpos[body] + data.xmat[body].reshape(3, 3) @ p_tip  # origin of {n} in {0}
            mujoco.mj_jac(model, data, jacp, jacr, point, body)
            out[i, :3], out[i, 3:] = jacp[:, dofs], jacr[:, dofs]
        return out

    return run_peer


_PEER_RUNNERS = {
    "pytorch_kinematics": _peer_pytorch_kinematics,
    "roboticstoolbox": _peer_roboticstoolbox,
    "mujoco": _peer_mujoco,
}


def _peers(case: Case, batches: Sequence[int], repeats: int, base: dict) -> dict:
    """Each peer's throughput at each N, or why it was skipped."""
    out = {}
    for name, install in PEERS.items():
        if importlib.util.find_spec(name) is None:
            out[name] = {"status": "skipped", "note": f"not installed ({install})"}
            continue
        rec: dict = {"status": "ok", "version": None, "batches": {}}
        try:
            rec["version"] = getattr(importlib.import_module(name), "__version__", None)
            for N in batches:
                reference = case.pin_loop(N, np.empty((N, 6, case.robot.n)))
                fn = _PEER_RUNNERS[name](case, N, reference)
                result = {}
                seconds, runs, _ = _median_time(lambda fn=fn, result=result: result.update(J=fn()), repeats)
                J = np.asarray(result["J"], dtype=float)
                rate = N / seconds
                rec["batches"][str(N)] = {
                    "jacobians_per_s": rate,
                    "us_per_jacobian": seconds / N * 1e6,
                    "repeats": runs,
                    "ratio_to_pinocchio": rate / base[str(N)]["pinocchio"]["jacobians_per_s"],
                    "max_abs_error": (
                        float(np.max(np.abs(J - reference))) if J.shape == reference.shape else None
                    ),
                }
        except Exception as exc:  # a peer's own failure is reported, not raised: the bench goes on
            rec = {"status": "error", "note": f"{type(exc).__name__}: {exc}"}
        out[name] = rec
    return out


# ---------------------------------------------------------------------------------- the harness run
def measure(
    robots: Iterable[tuple[str, Any]],
    batches: Sequence[int],
    repeats: int,
    seed: int = 0,
    frame: str | None = None,
    peers: bool = False,
    jacserve_version: str | None = None,
) -> dict:
    """Time every path on each (name, robot) pair, already loaded; return the bench's JSON dict.

    ``frame`` is resolved by each robot (None: its tip); ``peers`` also times the installed peer
    libraries. The dict has no ``plot`` key: writing the figure is the caller's.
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
    for name, robot in robots:
        data["models"][name] = _model_entry(robot, frame, batches, repeats, seed, peers)
    return data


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
    }
    if peers:
        entry["peers"] = _peers(case, batches, repeats, entry["batched"])
    return entry
