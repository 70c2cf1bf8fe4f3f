"""Single-configuration Jacobian calls: the call plan of one request, resolved once.

At one configuration, :meth:`jacserve.Robot.jacobian` and :meth:`jacserve.Robot.jacobian_matrix`
cost a fixed Python overhead around one Pinocchio ``computeFrameJacobian`` (~0.6 µs for the UR5 on
a quiet machine; one Python-level step costs ~0.02-0.1 µs). Everything that does not depend on q is
therefore done once per request ``(frame, form, expressed_in, rows)`` and kept in a :class:`CallPlan`:

- ``spec``: the resolved :class:`~jacserve.kinematics.jacobian.JacobianSpec` (frame ids, Pinocchio
  reference frame, row mapping);
- ``direct``: Pinocchio's frame id of {n} when Pinocchio's ``LOCAL_WORLD_ALIGNED`` matrix is the
  answer as it is (conventional form ``[v; ω]`` in {0}, all six rows in order, n > 1, and the public q
  is Pinocchio's q: no continuous joint); then the hot path is that one call. ``None`` otherwise
  (:func:`~jacserve.kinematics.jacobian.pinocchio_matrix` does the rest);
- ``labels``: every field of the labelled :class:`~jacserve.core.results.JacobianResult` but its
  ``matrix`` and ``q``, in the result's field order (the order ``__init__`` stores them in), so that
  a result is one dict update away (:func:`labelled_result`);
- ``q_shape``: the shape a checked q has, ``(n,)``.

A plan holds no Pinocchio ``Data``: a ``Data`` is scratch space written by every call, so each
thread uses its own (:meth:`~jacserve.kinematics.model.KinematicModel.data`); the caller keeps a
plan together with its thread's ``Data``. Plans are immutable and may be shared between threads.

The compiled hot path
---------------------
Even with the plan resolved, the interpreter's own work around the one Pinocchio call (the method
call, the recall of the request, the checks of q, the result's dict) costs as much as the call. Where
the C extension ``_singlecall`` (``_singlecall.c``, compiled when the package is installed) is
importable, the robot class's ``jacobian`` and ``jacobian_matrix`` are its method descriptors
(:func:`compiled_methods`, around the Python methods' functions) and every robot keeps a state of
its own (:func:`compiled_state`: Pinocchio's model, each thread's request and ``Data``). A call does
in C exactly what the Python method's hot path does, for the request that this thread's Python
method last resolved to a ``direct`` plan (the Python method hands it over: :func:`remember`) and a
q that is a float64 ndarray of n finite values; every other call goes to the Python function with
its arguments unchanged. The numbers are Pinocchio's either way; the result is the
same object. ``JACSERVE_DISABLE_EXTENSION=1`` (or an extension that did not build or import) leaves
the Python methods alone: :data:`EXTENSION` says which is in use.
"""

from __future__ import annotations

import os
import threading
from dataclasses import MISSING, dataclass, fields

import pinocchio as pin

from ..core.conventions import Form
from ..core.results import JacobianResult
from .jacobian import JacobianSpec
from .model import KinematicModel

__all__ = [
    "EXTENSION",
    "STATE_KEY",
    "CallPlan",
    "call_plan",
    "compiled_methods",
    "compiled_state",
    "labelled_result",
    "remember",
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


_API = 2  # the interface of _singlecall.c this module uses (its SINGLECALL_API)


_singlecall, _NOT_USED = _load_extension()
#: ``"compiled"`` when the single calls take the C hot path, else why not (a sentence).
EXTENSION: str = "compiled" if _singlecall is not None else _NOT_USED

_new_instance = object.__new__


@dataclass(frozen=True, slots=True)
class CallPlan:
    """What a single Jacobian call needs besides q and this thread's Pinocchio ``Data``.

    Attributes:
        spec: the resolved request.
        direct: Pinocchio's frame id of {n} when ``computeFrameJacobian(..., LOCAL_WORLD_ALIGNED)`` is
            the answer as it is; ``None`` when the matrix needs its rows selected, re-expressed or q
            converted (continuous joints).
        labels: the labelled result's fields other than ``matrix`` and ``q`` (those two present, as
            ``None``), in :class:`~jacserve.core.results.JacobianResult`'s field order. Never handed
            out: results copy it.
        q_shape: the shape of a checked public q, ``(n,)``.
    """

    spec: JacobianSpec
    direct: int | None
    labels: dict
    q_shape: tuple[int]


def call_plan(model: KinematicModel, spec: JacobianSpec) -> CallPlan:
    """The call plan of ``spec`` on ``model``."""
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
        "warnings": (),  # the single call fills none (the use cases do: analysis.result_warnings)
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

    The result is built without the frozen dataclass ``__init__`` (one ``object.__setattr__`` per
    field, ~1 µs): its instance dict is filled in one update, with the fields in ``__init__``'s order.
    It is the same object ``JacobianResult(**fields)`` builds: same type, ``vars()``, ``repr``,
    equality, pickling, :func:`dataclasses.replace`, and as frozen (setting a field raises).
    :meth:`jacserve.Robot.jacobian` inlines these four lines (a call is ~5% of its cost).
    """
    result = _new_instance(JacobianResult)
    values = result.__dict__  # a frozen dataclass refuses setattr, not an update of its dict
    values.update(plan.labels)
    values["matrix"] = matrix
    values["q"] = q
    return result


#: The key of a robot's compiled-call state in its instance dict (see :func:`compiled_state`).
STATE_KEY = "_single_call_state"


def compiled_methods(jacobian_function, matrix_function) -> dict:
    """The compiled ``jacobian`` and ``jacobian_matrix`` for the robot class, by name.

    ``jacobian_function`` and ``matrix_function`` are the Python methods' functions: what every call
    off the compiled path runs, with its arguments unchanged. Empty without the extension.
    """
    if _singlecall is None:
        return {}
    return {
        "jacobian": _singlecall.Method(jacobian_function, STATE_KEY, JacobianResult),
        "jacobian_matrix": _singlecall.Method(matrix_function, STATE_KEY),
    }


def compiled_state(model: KinematicModel):
    """A new compiled-call state for ``model`` (kept in its instance dict under :data:`STATE_KEY`).

    ``None`` without the extension.
    """
    if _singlecall is None:
        return None
    return _singlecall.State(
        compute=pin.computeFrameJacobian,
        model=model.model,
        reference=pin.LOCAL_WORLD_ALIGNED,  # the conventional form's: [v; w] of {n}'s origin in {0}
        form_default=Form.CONVENTIONAL,
        n=model.n,
    )


def remember(state, frame, form, expressed_in, rows, plan: CallPlan, data) -> None:
    """Hand this thread's request, if ``direct``, with its ``Data`` to the compiled calls' ``state``.

    ``frame``, ``form``, ``expressed_in`` and ``rows`` are the call's own argument objects (the
    compiled call recalls them by identity, as the Python methods do); rows that may change in place
    (a list) must not be handed over. The state has a slot for each of ``_singlecall.SLOTS`` (16)
    threads; a thread beyond those takes the Python path.
    """
    if plan.direct is None:
        return
    entry = (frame, form, expressed_in, rows, plan.direct, data, plan.labels)
    if not state.remember(*entry):  # every slot is another thread's: free those of ended threads
        state.prune({thread.ident for thread in threading.enumerate()})
        state.remember(*entry)  # still full: this thread takes the Python path
