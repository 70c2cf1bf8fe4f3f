"""The tasks a worker runs: build a model from URDF text, and the analyses on a built model.

This module is imported only inside worker processes (:mod:`jacserve.service.worker`), never by
the server process: it pulls in Pinocchio, the native path and yourdfpy. Each task is a JSON
object; :meth:`Engine.run` answers ``(status, code, body)`` with ``body`` the JSON response bytes:
the analysis result exactly as the CLI's ``--json`` prints it, or ``{"error": {"code",
"message"}}``. :class:`jacserve.core.errors.JacserveError` keeps its own code and status; running out of
the worker's memory cap is ``422 memory_limit_exceeded``; a numerical failure inside a library
(``ValueError``, ``ArithmeticError``, ``RuntimeError``, NumPy's ``LinAlgError``) is
``422 analysis_failed``; anything else is a bug, ``500 internal_error``.

Models are built from the canonical URDF (``build``) and kept in a per-worker LRU of
``Robot`` objects keyed by model id; a task for a model the worker has not built yet (another
worker built it, or the server restarted) rebuilds it from the stored canonical text.

Batches: when ``q`` is a list of lists, each other per-configuration vector is either one vector
(used for every configuration) or a list with one vector per configuration; the answer is
``{"results": [...]}``, one CLI result per configuration, in order.
"""

from __future__ import annotations

import ctypes
import json
import os
import time
from collections import OrderedDict

import numpy as np
import yourdfpy  # noqa: F401 - loaded now so that no task imports (opens files) later

from .. import native  # noqa: F401 - native: ditto
from ..core.errors import InputError, JacserveError, UnsupportedModelError
from ..core.results import jsonable
from ..model.mjcf import canonicalize_mjcf, is_mjcf
from ..model.urdf import ParseLimits, canonicalize
from ..robot import Robot
from ..usecases import commands
from ..usecases.catalog import analyses
from ..usecases.declarations import Analysis, call
from ..usecases.jacobian_batch import DocumentColumns
from . import npy  # loaded now: no task imports (opens files) later
from .codes import status_of
from .jsonout import ArrayDocument, Encoded, encode, encode_columns
from .store import model_id

__all__ = ["ANALYSES", "Engine", "handler"]  # noqa: F822

_WARM_UP_URDF = """<robot name="warm-up">
  <link name="base"/><link name="l1"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="continuous"><parent link="l1"/><child link="tip"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/><limit effort="2" velocity="1"/></joint>
</robot>"""


def _is_batch(value) -> bool:
    return isinstance(value, list) and bool(value) and isinstance(value[0], list)


def _per_config(params: dict, keys: tuple[str, ...]):
    """Yield ``(index, {key: value for configuration k})``; ``index`` is ``None`` for a single q."""
    q = params["q"]
    if not _is_batch(q):
        for key in keys:
            if _is_batch(params.get(key)):
                raise InputError(f"{key} is a batch (a list of lists) but q is one configuration")
        yield None, {key: params.get(key) for key in ("q", *keys)}
        return
    for key in keys:
        value = params.get(key)
        if _is_batch(value) and len(value) != len(q):
            raise InputError(f"{key} has {len(value)} vectors for a batch of {len(q)} configurations")
    for k, qk in enumerate(q):
        item = {"q": qk}
        for key in keys:
            value = params.get(key)
            item[key] = value[k] if _is_batch(value) else value
        yield k, item


def _batched(params: dict, keys: tuple[str, ...], one) -> dict:
    """Run ``one(item)`` per configuration; a single q answers its result, a batch ``{"results"}``."""
    results = []
    for k, item in _per_config(params, keys):
        if k is None:
            return one(item)
        try:
            results.append(one(item))
        except JacserveError as exc:
            raise type(exc)(f"batch item {k}: {exc}") from None
    return {"results": results}


def check(robot: Robot, p: dict) -> dict:
    """``POST /v1/models/{id}/check``: ``jacserve.verify.crosscheck.check(robot, samples, seed)``."""
    return commands.check(robot, int(p.get("samples", 20)), int(p.get("seed", 0))).to_dict()


def _batch_answer(documents):
    """The answer ``{"results": documents}`` of a declaration's batch path.

    Documents held by column (:class:`~jacserve.usecases.jacobian_batch.DocumentColumns`) are
    encoded here, once (:func:`~jacserve.service.jsonout.encode_columns`: the bytes
    ``encode`` gives for them as dicts); a list of documents is encoded by ``encode``.
    """
    if isinstance(documents, DocumentColumns):
        return Encoded(encode_columns("results", documents.template, documents.columns))
    return ArrayDocument(results=documents)


def handler(analysis: Analysis):
    """The worker's function of a declared analysis: ``(robot, params) -> JSON document``.

    One configuration answers its result's ``to_dict()``; a batch (``q`` a list of lists) the
    declaration's batch path where it covers the request, else one result per configuration
    (each per-configuration parameter one vector for all, or one per configuration).
    """
    keys = tuple(p.name for p in analysis.http_params()[1:] if p.per_configuration)
    wide = tuple(p.name for p in analysis.http_params()[1:] if not p.per_configuration)

    def run(robot: Robot, p: dict):
        if isinstance(p["q"], np.ndarray):  # a raw batch (only for a declared batch path)
            documents = analysis.batch(robot, p) if analysis.batch is not None else None
            if documents is not None:
                return _batch_answer(documents)
            p = {**p, "q": p["q"].tolist()}  # one configuration at a time, from the JSON values
        elif analysis.batch is not None and _is_batch(p["q"]):
            documents = analysis.batch(robot, p)
            if documents is not None:
                return _batch_answer(documents)
        model_wide = {k: p[k] for k in wide if p.get(k) is not None}

        def one(item):
            given = {**model_wide, **{k: item[k] for k in keys}}
            return call(analysis, robot, item["q"], given).to_dict()

        return _batched(p, keys, one)

    run.__name__ = run.__qualname__ = analysis.name.replace("-", "_")
    run.__doc__ = f"``POST /v1/models/{{id}}/{analysis.name}``: {analysis.summary}."
    return run


def _analyses() -> dict:
    """Analysis name (the URL's last segment) -> function of (robot, params) returning the JSON result."""
    table = {name: handler(analysis) for name, analysis in analyses().items()}
    table["check"] = check
    return table


def __getattr__(name: str):
    """``ANALYSES``: the worker's dispatch table (derived from the declarations)."""
    if name == "ANALYSES":
        return _analyses()
    raise AttributeError(name)


def _attach_q(task: dict, payload: memoryview) -> None:
    """Put the raw batch ``payload`` in ``task["params"]["q"]``: an ``(N, n)`` float64 array."""
    params = task.setdefault("params", {})
    shape = params.pop("q_shape", None)
    if not (isinstance(shape, list) and len(shape) == 2 and all(isinstance(s, int) and s > 0 for s in shape)):
        raise InputError(f"a raw q needs its shape (N, n), not {shape!r}")
    if shape[0] * shape[1] * 8 != len(payload):
        raise InputError(f"a raw q of shape {shape} is {shape[0] * shape[1] * 8} bytes, not {len(payload)}")
    params["q"] = np.frombuffer(payload, dtype="<f8").reshape(shape)


def _error(status: int, code: str, message: str, field: str | None = None) -> tuple[int, str, dict]:
    error = {"code": code, "message": " ".join(str(message).split())}
    if field:
        error["field"] = field
    return status, code, {"error": error}


class Engine:
    """Runs tasks in a worker, with a bounded LRU of built models.

    Config keys: ``max_urdf_bytes``, ``max_links``, ``max_depth`` (the :class:`ParseLimits` of
    uploads), ``max_dof``, ``robot_cache_size``, ``memory_mb`` (for messages), ``debug_hooks``.
    """

    def __init__(self, config: dict) -> None:
        self.config = config
        self.limits = ParseLimits(config["max_urdf_bytes"], config["max_links"], config["max_depth"])
        self.robots: OrderedDict[str, Robot] = OrderedDict()
        self.analyses = _analyses()  # the declared analyses (plug-ins loaded now, before the audit)

    # ------------------------------------------------------------------ entry point
    def run(self, task: dict, payload: memoryview | None = None) -> tuple[int, str | None, bytes]:
        """Run one task; never raises (a failure is an error body).

        ``payload``: an ``analyse`` task's batch ``q`` as raw little-endian float64 bytes, of the
        shape ``params["q_shape"]`` (:func:`jacserve.service.routers.dispatch.run_analysis`).
        """
        try:
            if payload is not None:
                _attach_q(task, payload)
            status, code, body = self._run(task)
            text = encode(body)  # orjson: the standard library's document (jsonout)
        except Exception as exc:
            return self.error_reply(exc)
        return status, code, text

    def error_reply(self, exc: Exception) -> tuple[int, str | None, bytes]:
        """The ``(status, code, JSON body)`` answering an exception a task raised."""
        if isinstance(exc, JacserveError):
            status, code, body = _error(status_of(exc), exc.code, str(exc), exc.field)
        elif isinstance(exc, UnicodeError):  # e.g. a lone surrogate escaped in the JSON text
            status, code, body = _error(422, "invalid_input", "the text is not valid Unicode (UTF-8)")
        elif isinstance(exc, MemoryError):
            status, code, body = _error(
                422,
                "memory_limit_exceeded",
                f"the request needed more memory than a worker may use ({self.config['memory_mb']} MiB)",
            )
        elif isinstance(exc, RecursionError):
            status, code, body = _error(422, "too_complex", "the request nests too deeply to analyse")
        elif isinstance(exc, (ValueError, ArithmeticError, RuntimeError)):  # NumPy's LinAlgError too
            status, code, body = _error(
                422,
                "analysis_failed",
                f"the analysis failed on this input: {type(exc).__name__}: {exc}"[:500],
            )
        else:  # a bug: say what, without a traceback
            status, code, body = _error(
                500, "internal_error", f"internal error: {type(exc).__name__}: {exc}"[:500]
            )
        return status, code, json.dumps(body).encode()

    def run_binary(self, task: dict, payload: memoryview) -> tuple[int, str | None, bytes, dict]:
        """Run a ``jacobians`` task on a ``.npy`` payload (:mod:`jacserve.service.npy`); never raises.

        Returns:
            ``(status, code, body, headers)``: the ``.npy`` answer and its labels, or a JSON error
            body and no labels.
        """
        try:
            body, labels = npy.compute(self.robot(task["model"]), task.get("params", {}), payload)
        except Exception as exc:
            return (*self.error_reply(exc), {})
        return 200, None, body, labels

    def _run(self, task: dict) -> tuple[int, str | None, dict]:
        op = task.get("op")
        if op == "build":
            return 200, None, self.build(task)
        if op == "analyse":
            analysis = self.analyses.get(task.get("analysis"))
            if analysis is None:
                raise InputError(
                    f"unknown analysis {task.get('analysis')!r}; analyses: {', '.join(self.analyses)}"
                )
            return 200, None, analysis(self.robot(task["model"]), task.get("params", {}))
        if op == "debug" and self.config.get("debug_hooks"):
            return 200, None, self.debug(task)
        raise InputError(f"unknown task {op!r}")

    # ------------------------------------------------------------------ models
    def build(self, task: dict) -> dict:
        """Validate and canonicalise URDF text (or MJCF text), build the model, and describe it.

        An MJCF text (a ``<mujoco>`` root) is compiled into a canonical URDF
        (:func:`jacserve.model.mjcf.canonicalize_mjcf`) with no folder: it may reference no file
        (no ``<include>``, no mesh or texture), and one that does is refused (422).

        Task keys: ``urdf`` (text), ``name`` (``None``: the URDF's robot name), ``frame`` (default
        end-effector frame, ``None``: the tip), ``lock`` (name -> value), ``rows`` (default task
        rows), ``source`` (``upload`` or ``registry``).
        """
        if is_mjcf(task["urdf"]):
            canonical = canonicalize_mjcf(
                task["urdf"], source=task.get("name") or "MJCF", lock=task.get("lock"), limits=self.limits
            )
        else:
            canonical = canonicalize(
                task["urdf"], source=task.get("name") or "URDF", lock=task.get("lock"), limits=self.limits
            )
        robot = self._robot(canonical, task.get("name"), task.get("frame"), task.get("rows"))
        self._check_names(robot)
        info = robot.info()
        info["source"] = task.get("source", "upload")
        id = model_id(canonical.xml, robot.name, robot.default_frame, getattr(robot, "default_rows", None))
        self._remember(id, robot)
        return {
            "id": id,
            "urdf": canonical.xml,
            "name": robot.name,
            "default_frame": robot.default_frame,
            "default_rows": getattr(robot, "default_rows", None),
            "info": info,
            "urdf_sha256": canonical.sha256,
        }

    def _check_names(self, robot: Robot) -> None:
        """Names are copied into every result: refuse one over ``max_name_chars`` (bounds reply sizes)."""
        cap = int(self.config.get("max_name_chars", 256))
        for what, names in (("robot", [robot.name]), ("joint", robot.joint_names), ("frame", robot.frames)):
            for name in names:
                if len(name) > cap:
                    raise InputError(
                        f"the {what} name {name[:40]!r}… is {len(name)} characters; this server takes "
                        f"names of at most {cap} (names are repeated in every answer)",
                        field="urdf",
                    )

    def _robot(self, canonical, name, frame, rows) -> Robot:
        kwargs = {"default_rows": rows} if rows else {}
        robot = Robot(canonical, name=name, default_frame=frame, **kwargs)
        if robot.n > self.config["max_dof"]:
            raise UnsupportedModelError(
                f"model {robot.name!r} has {robot.n} joint variables; this server analyses at most "
                f"{self.config['max_dof']}"
            )
        return robot

    def robot(self, model: dict) -> Robot:
        """The built model of a record (``id``, ``urdf``, ``name``, ``default_frame``, ``default_rows``)."""
        id = model["id"]
        robot = self.robots.get(id)
        if robot is not None:
            self.robots.move_to_end(id)
            return robot
        canonical = canonicalize(model["urdf"], source=model["name"], limits=self.limits)
        robot = self._robot(canonical, model["name"], model.get("default_frame"), model.get("default_rows"))
        self._remember(id, robot)
        return robot

    def _remember(self, id: str, robot: Robot) -> None:
        self.robots[id] = robot
        self.robots.move_to_end(id)
        while len(self.robots) > self.config["robot_cache_size"]:
            self.robots.popitem(last=False)

    # ------------------------------------------------------------------ warm-up and test hooks
    def warm_up(self) -> None:
        """Run every analysis once on a small model, so that no later task imports a module."""
        task = {"op": "build", "urdf": _WARM_UP_URDF, "name": "warm-up", "frame": "tip", "source": "upload"}
        built = self.build(task)
        model = {k: built[k] for k in ("id", "urdf", "name", "default_frame", "default_rows")}
        q = [[0.3, 0.4], [0.1, -0.2]]
        tasks = [{"op": "analyse", "analysis": "check", "model": model, "params": {"samples": 1, "seed": 0}}]
        for name, analysis in analyses().items():
            for extra in analysis.warm_up or ({},):
                params = {"q": q, **jsonable(dict(extra))}
                tasks.append({"op": "analyse", "analysis": name, "model": model, "params": params})
        for t in tasks:
            status, _, body = self.run(t)
            if status != 200:  # an API drift between the service and the library: fail loudly, at start
                raise RuntimeError(f"worker warm-up failed on {t['analysis']}: {body[:300]!r}")
        # Batches of 16 configurations and more run the compiled kernel: import numba and load the
        # kernel from its disk cache now, so that no task opens those files under the audit hook.
        from ..kinematics import fast

        fast.warm_up()
        self.robots.clear()

    def debug(self, task: dict) -> dict:
        """Test hooks (``debug_hooks`` setting only): crash the worker, sleep, or open a file."""
        action = task.get("action")
        if action == "abort":
            os.abort()
        if action == "segfault":
            ctypes.string_at(0)  # reads address 0: SIGSEGV, as a native parser bug would
        if action == "sleep":
            time.sleep(float(task.get("seconds", 1.0)))
            return {"slept_s": float(task.get("seconds", 1.0))}
        if action == "open":
            with open(os.devnull, "rb"):
                pass
            return {"opened": os.devnull}
        if action == "allocate":
            block = bytearray(int(task.get("megabytes", 1)) * 1024 * 1024)
            return {"allocated_mb": len(block) // (1024 * 1024)}
        raise InputError(f"unknown debug action {action!r}")
