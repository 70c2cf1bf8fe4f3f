"""Single-configuration Jacobian calls: each request planned once, each call one Pinocchio call.

At one configuration, :meth:`jacserve.Robot.jacobian` and :meth:`jacserve.Robot.jacobian_matrix`
cost a fixed overhead around one Pinocchio ``computeFrameJacobian`` (~0.6 µs for the UR5 on a
quiet machine; one Python-level step costs ~0.02-0.1 µs). A robot's :class:`SingleCalls` answers
both: ``calls.jacobian(q, frame, form, expressed_in, rows)`` (the labelled
:class:`~jacserve.core.results.JacobianResult`) and ``calls.matrix(...)`` (the bare matrix).
Everything that does not depend on q is done once per request ``(frame, form, expressed_in, rows)``
and kept in a :class:`CallPlan`:

- ``spec``: the resolved :class:`~jacserve.kinematics.jacobian.JacobianSpec` (frame ids, Pinocchio
  reference frame, row mapping);
- ``direct``: Pinocchio's frame id of {n} when Pinocchio's ``LOCAL_WORLD_ALIGNED`` matrix is the
  answer as it is (conventional form ``[v; ω]`` in {0}, all six rows in order, n > 1, and the public q
  is Pinocchio's q: no continuous joint); then a call is that one Pinocchio call. ``None`` otherwise
  (:func:`~jacserve.kinematics.jacobian.pinocchio_matrix` does the rest);
- ``labels``: every field of the labelled result but its ``matrix`` and ``q``, in the result's
  field order, so that a result is one dict update away (:func:`labelled_result`). Its
  ``warnings`` is the request's recipe (``warnings(result) -> lines``, given by the robot), which
  the result keeps until they are first read (:class:`jacserve.core.result_base._Warnings`), or
  ``()`` where there is none: then the result is annotated as it is built;
- ``q_shape``: the shape a checked q has, ``(n,)``.

Plans are cached by value and shared between threads. A Pinocchio ``Data`` is scratch space written
by every call, so each thread uses its own (:meth:`~jacserve.kinematics.model.KinematicModel.data`).
Each thread's last request is recalled by the identity of its arguments (rows that may change in
place, a list, are looked up anew on every call), with its plan and its ``Data``.

A point's Jacobian and the analytical form are no plan's: :func:`variant_jacobian` computes them
(and :func:`variant_jacobian_dot` their rates ``J̇``, like every form's), each call anew.

The compiled hot path
---------------------
Even with the plan resolved, the interpreter's own work around the one Pinocchio call (the recall
of the request, the checks of q, the result's dict) costs as much as the call. Where the C extension
``_singlecall`` (``_singlecall.c``, compiled when the package is installed) is importable,
:class:`SingleCalls` is built on its ``Calls`` type, whose ``jacobian`` and ``matrix`` do that work
in C for the request that this thread last resolved to a ``direct`` plan (the Python path hands it
over) and a q that is a float64 ndarray of n finite values; every other call goes to the Python
path (``_jacobian`` / ``_matrix`` below) with its arguments unchanged. The numbers are Pinocchio's
either way; the result is the same object. ``JACSERVE_DISABLE_EXTENSION=1`` (or an extension that
did not build or import) leaves the Python path alone: :data:`EXTENSION` says which is in use.
"""

from __future__ import annotations

import math
import os
import threading
import weakref
from collections.abc import Callable
from dataclasses import MISSING, dataclass, fields

import numpy as np
import pinocchio as pin

from ..core.conventions import Form, parse_jacobian_form
from ..core.errors import InputError
from ..core.results import JacobianDotResult, JacobianResult
from . import analytical, jacobian, jacobian_dot
from .analytical import ANALYTICAL
from .jacobian import JacobianSpec
from .model import KinematicModel
from .point import point_jacobian
from .state import KinematicState

__all__ = [
    "EXTENSION",
    "CallPlan",
    "SingleCalls",
    "call_plan",
    "labelled_result",
    "variant_jacobian",
    "variant_jacobian_dot",
]


def _load_extension():
    """The ``_singlecall`` module and ``None``, or ``None`` and why it is not used."""
    if os.environ.get("JACSERVE_DISABLE_EXTENSION", "").strip() not in ("", "0"):
        return None, "disabled by JACSERVE_DISABLE_EXTENSION"
    try:
        from . import _singlecall
    except ImportError as exc:  # not built (no C compiler at install time) or built for another Python
        return None, f"not importable ({exc})"
    if getattr(_singlecall, "API", None) != _API:  # an in-place build left from an older source
        return None, "built from an older source: reinstall jacserve (pip install -e .) to rebuild it"
    return _singlecall, None


_API = 3  # the interface of _singlecall.c this module uses (its SINGLECALL_API)
_CACHED_SPECS = 256  # resolved requests (and their call plans) kept per robot
_NOT_RECALLED = object()  # in a thread's last request: no argument is this (rows that may change in place)


_singlecall, _NOT_USED = _load_extension()
#: ``"compiled"`` when the single calls take the C hot path, else why not (a sentence).
EXTENSION: str = "compiled" if _singlecall is not None else _NOT_USED


@dataclass(frozen=True, slots=True)
class CallPlan:
    """What a single Jacobian call needs besides q and this thread's Pinocchio ``Data``.

    Attributes:
        spec: the resolved request.
        direct: Pinocchio's frame id of {n} when ``computeFrameJacobian(..., LOCAL_WORLD_ALIGNED)`` is
            the answer as it is; ``None`` when the matrix needs its rows selected, re-expressed or q
            converted (continuous joints).
        labels: the labelled result's fields other than ``matrix`` and ``q`` (those two present, as
            ``None``), in :class:`~jacserve.core.results.JacobianResult`'s field order; ``warnings``
            the request's recipe, or ``()``. Never handed out: results copy it.
        q_shape: the shape of a checked public q, ``(n,)``.
    """

    spec: JacobianSpec
    direct: int | None
    labels: dict
    q_shape: tuple[int]


def call_plan(model: KinematicModel, spec: JacobianSpec, warnings: Callable | None = None) -> CallPlan:
    """The call plan of ``spec`` on ``model``; ``warnings``: the request's recipe (none: ``()``)."""
    known = {
        "matrix": None,  # filled per call
        "q": None,  # filled per call
        "rows": spec.labels,
        "joints": model.joint_names,
        "form": spec.form.value,
        "frame": spec.frame,
        "expressed_in": spec.expressed_in,
        "reference_point": spec.reference_point,
        "model": model.name,
        "warnings": () if warnings is None else warnings,
    }
    labels = {}
    for f in fields(JacobianResult):  # field order, and any field added later at its default
        if f.name in known:
            labels[f.name] = known[f.name]
        elif f.default is not MISSING:
            labels[f.name] = f.default
        else:  # pragma: no cover - a new required field must be added to `known`
            raise TypeError(f"CallPlan does not know JacobianResult's field {f.name!r}")
    direct = spec.fid if model.q_is_pinocchio and spec.bare else None
    return CallPlan(spec=spec, direct=direct, labels=labels, q_shape=(model.n,))


def labelled_result(plan: CallPlan, matrix, q) -> JacobianResult:
    """The :class:`JacobianResult` of ``plan`` for ``matrix`` at ``q`` (both kept as they are).

    Built without the frozen dataclass ``__init__`` (one ``object.__setattr__`` per field, ~1 µs):
    its instance dict is filled in one update, with the fields in ``__init__``'s order. It is the
    object ``JacobianResult(**fields)`` builds: same type, ``repr``, equality, pickling,
    :func:`dataclasses.replace`, and as frozen (setting a field raises). The compiled path builds
    it the same way.
    """
    result = object.__new__(JacobianResult)
    values = result.__dict__  # a frozen dataclass refuses setattr, not an update of its dict
    values.update(plan.labels)
    values["matrix"] = matrix
    values["q"] = q
    return result


class _Interpreted:
    """The compiled ``Calls`` type's stand-in without the extension: every call is the Python path."""

    __slots__ = ()

    def jacobian(self, q, frame, form, expressed_in, rows) -> JacobianResult:
        """The labelled Jacobian (see :meth:`SingleCalls._jacobian`)."""
        return self._jacobian(q, frame, form, expressed_in, rows)

    def matrix(self, q, frame, form, expressed_in, rows) -> np.ndarray:
        """The bare matrix (see :meth:`SingleCalls._matrix`)."""
        return self._matrix(q, frame, form, expressed_in, rows)

    def bind(self, **_) -> None:
        """Nothing to bind: there is no compiled path."""

    def remember(self, *entry) -> bool:
        """Nothing to remember: there is no compiled path."""
        return True

    def prune(self, live: set) -> None:
        """Nothing to prune."""


class SingleCalls(_singlecall.Calls if _singlecall is not None else _Interpreted):
    """One robot's single Jacobian calls: ``jacobian`` and ``matrix`` (see the module docstring).

    Args:
        model: the robot (held weakly: the robot holds its calls).
        warnings: ``warnings(model, frame, form, rows)``: a request's recipe for its results'
            warnings (computed from the result alone, first read), or ``None`` where it has none.
        annotate: ``annotate(model, result)``: ``result`` with its warnings, for the requests
            without a recipe.
        compiled: take the compiled path where the extension is in use (``False``: every call the
            Python path, as without the extension; the benchmarks time it so).
    """

    __slots__ = ("_annotate", "_local", "_model", "_plans", "_specs", "_warnings")

    def __init__(
        self, model: KinematicModel, warnings: Callable, annotate: Callable, compiled: bool = True
    ) -> None:
        self._model = weakref.ref(model)
        self._warnings, self._annotate = warnings, annotate
        self._specs: dict = {}  # (frame, form, expressed_in, rows) -> JacobianSpec
        self._plans: dict = {}  # id(spec) -> CallPlan
        self._local = threading.local()  # .last_call: this thread's last request (see _recall)
        if not compiled:
            return  # never bound: the compiled path hands every call to the Python path
        self.bind(
            compute=pin.computeFrameJacobian,
            model=model.model,
            reference=pin.LOCAL_WORLD_ALIGNED,  # the conventional form's: [v; w] of {n}'s origin in {0}
            result_type=JacobianResult,
            n=model.n,
        )

    def variant(self, q, frame, form, expressed_in, rows, point, orientation) -> JacobianResult:
        """A point's Jacobian or the analytical form (:func:`variant_jacobian`), with its warnings."""
        model = self._model()
        st, frame = model.state(q), model.resolve_frame(frame)
        res = variant_jacobian(st, frame, form, expressed_in, rows, point, orientation)
        return self._annotate(model, res)

    def jacobian_dot(self, q, qdot, frame, form, expressed_in, rows, point, orientation) -> JacobianDotResult:
        """``J̇`` along ``qdot`` in any form (:func:`variant_jacobian_dot`), with its warnings."""
        model = self._model()
        st, frame = model.state(q), model.resolve_frame(frame)
        res = variant_jacobian_dot(st, frame, qdot, form, expressed_in, rows, point, orientation)
        return self._annotate(model, res)

    def _jacobian(self, q, frame, form, expressed_in, rows) -> JacobianResult:
        """The labelled Jacobian, on the Python path (every call the compiled path does not take)."""
        model = self._model()
        plan, data = self._recall(frame, form, expressed_in, rows)
        q = self._checked(model, plan, q).copy()  # the result keeps its own q
        result = labelled_result(plan, self._compute(model, plan, data, q), q)
        return result if callable(plan.labels["warnings"]) else self._annotate(model, result)

    def _matrix(self, q, frame, form, expressed_in, rows) -> np.ndarray:
        """The bare matrix, on the Python path."""
        model = self._model()
        plan, data = self._recall(frame, form, expressed_in, rows)
        return self._compute(model, plan, data, self._checked(model, plan, q))

    @staticmethod
    def _checked(model: KinematicModel, plan: CallPlan, q) -> np.ndarray:
        """``q`` checked as by ``configuration()``, in one cheap test for the common case.

        A float64 array of n values whose sum is finite is a valid q (NaN or inf anywhere makes the
        sum non-finite; so does an overflowing sum of finite values, which configuration() accepts).
        """
        if (
            type(q) is not np.ndarray
            or q.dtype != np.float64
            or q.shape != plan.q_shape
            or not math.isfinite(sum(q.tolist(), 0.0))
        ):
            q = model.configuration(q)
        return q

    @staticmethod
    def _compute(model: KinematicModel, plan: CallPlan, data: pin.Data, q: np.ndarray) -> np.ndarray:
        """The plan's matrix at the public ``q``: one Pinocchio call, rows and axes as requested."""
        if plan.direct is not None:
            return pin.computeFrameJacobian(model.model, data, q, plan.direct, pin.LOCAL_WORLD_ALIGNED)
        return jacobian.pinocchio_matrix(model, data, model.q_pin(q), plan.spec)

    def _recall(self, frame, form, expressed_in, rows) -> tuple[CallPlan, pin.Data]:
        """This thread's last request's plan and ``Data`` when these are its arguments, else planned."""
        last = getattr(self._local, "last_call", None)
        if (
            last is not None
            and last[0] is frame
            and last[1] is form
            and last[2] is expressed_in
            and last[3] is rows
        ):
            return last[4], last[5]
        return self._plan(frame, form, expressed_in, rows)

    def _plan(self, frame, form, expressed_in, rows) -> tuple[CallPlan, pin.Data]:
        """A request's plan and this thread's ``Data``, kept as this thread's last request.

        A direct plan is handed to the compiled path too (with the call's own argument objects,
        which it recalls by identity); a thread beyond its slots takes the Python path.
        """
        spec = self._spec(frame, form, expressed_in, rows)
        plan = self._plans.get(id(spec))
        if plan is None or plan.spec is not spec:
            if len(self._plans) >= _CACHED_SPECS:
                self._plans.clear()
            model = self._model()
            recipe = self._warnings(model, spec.frame, spec.form.value, spec.labels)
            # the plan keeps its spec alive, so the id stays unique while the plan is cached
            plan = self._plans[id(spec)] = call_plan(model, spec, recipe)
        data = self._model().data()
        recalled = rows if rows is None or type(rows) is str else _NOT_RECALLED
        self._local.last_call = (frame, form, expressed_in, recalled, plan, data)
        if plan.direct is not None and recalled is not _NOT_RECALLED:
            entry = (frame, form, expressed_in, recalled, plan.direct, data, plan.labels)
            if not self.remember(*entry):  # every slot is another thread's: free those of ended threads
                self.prune({thread.ident for thread in threading.enumerate()})
                self.remember(*entry)  # still full: this thread takes the Python path
        return plan, data

    def _spec(self, frame, form, expressed_in, rows) -> JacobianSpec:
        """The resolved request, cached by value per (frame, form, expressed_in, rows)."""
        if form is not Form.CONVENTIONAL and form == ANALYTICAL:
            raise InputError(
                "the analytical form needs an orientation: rpy, quaternion or exponential",
                field="orientation",
            )
        try:
            key = (frame, form, expressed_in, rows if rows is None or isinstance(rows, str) else tuple(rows))
            spec = self._specs.get(key)
        except TypeError:  # unhashable row labels: resolve without the cache
            key, spec = None, None
        if spec is None:
            parse_jacobian_form(form)  # a bad form's error lists every form a Jacobian takes
            model = self._model()
            spec = jacobian.jacobian_spec(model, model.resolve_frame(frame), form, expressed_in, rows)
            if key is not None:
                if len(self._specs) >= _CACHED_SPECS:
                    self._specs.clear()
                self._specs[key] = spec
        return spec


def variant_jacobian(
    state: KinematicState, frame: str, form, expressed_in: str | None, rows, point, orientation: str | None
) -> JacobianResult:
    """The Jacobian of ``point`` on ``frame`` (x, y, z [m] in its coordinates), or in the analytical form.

    ``orientation`` (``rpy``, ``quaternion`` or ``exponential``) goes with the analytical form, and
    the analytical form needs one (:mod:`jacserve.kinematics.analytical`); the result has no warnings.
    """
    if form == ANALYTICAL:
        if orientation is None:
            raise InputError(
                "the analytical form needs an orientation: rpy, quaternion or exponential",
                field="orientation",
            )
        return analytical.analytical_jacobian(state, frame, orientation, rows, point, expressed_in)
    if orientation is not None:
        raise InputError("orientation applies to the analytical form only", field="orientation")
    return point_jacobian(state, frame, point, form, expressed_in, rows)


def variant_jacobian_dot(
    state: KinematicState, frame: str, qdot, form, expressed_in: str | None, rows, point, orientation
) -> JacobianDotResult:
    """``J̇`` along ``qdot`` [rad/s or m/s] in any form (the analytical one with its ``orientation``).

    See :mod:`jacserve.kinematics.jacobian_dot`; the result has no warnings.
    """
    parse_jacobian_form(form)  # a bad form's error lists every form J̇ takes
    if form == ANALYTICAL or orientation is not None:
        if form != ANALYTICAL or orientation is None:
            raise InputError(
                "orientation (rpy, quaternion or exponential) goes with the analytical form, and "
                "the analytical form needs one",
                field="orientation",
            )
        qdot = state.model.configuration(qdot, what="qdot")
        return analytical.analytical_jacobian_dot(state, frame, qdot, orientation, rows, point, expressed_in)
    return jacobian_dot.jacobian_dot(state, frame, qdot, form, expressed_in, rows, point)
