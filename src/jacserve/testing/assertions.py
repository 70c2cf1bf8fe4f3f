r"""``assert_jacobian_close``: two Jacobians (or batches of them) compared, every failure labelled.

A Jacobian is compared entry by entry, each configuration ``k`` on its own scale:

    ``|J_actual - J_expected| <= atol + rtol · max(1, |J_expected,k|)``

where ``|J_expected,k|`` is the largest magnitude of the expected Jacobian at configuration ``k``.
That is the cross-check's policy (``jacserve check``, :mod:`jacserve.core.numerics`): the default
``rtol`` is :data:`~jacserve.core.numerics.CROSSCHECK_RTOL` (``1e-9``), ``atol`` is 0, and the
scale makes the bound hold whatever the unit of length (a Jacobian of a 2 m arm has entries near 2,
and a bound of ``1e-9`` on them would be ``5e-10`` relative). A NaN never passes.

The failure names the worst entry first, in the words of the result: the row (``vy``), the joint
(``elbow_joint``), the configuration (its index in a batch, and its q when known), the error and the
bound it broke::

    row vy, joint elbow_joint, configuration 3 (q = [0.1, -1, 1.2, -0.3, 0.8, 0.2]):
    |Δ| = 2.1e-06 > 1e-09 · max(1, |J|) = 1e-09 (actual 0.41, expected 0.41000210)

then the next worst few. Two Jacobians whose labels differ (rows, joints, form, frame,
expressed-in frame, reference point, configuration) are not compared at all: the message says
which label differs, since a difference of numbers between them means nothing.

This module imports NumPy only when called (pytest imports the plugin in every session).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = ["assert_jacobian_close"]

#: How many failing entries a message lists (the worst first).
SHOWN = 5
#: The labels a result carries that two compared Jacobians must share, in the order they are checked.
CONVENTION_LABELS = ("form", "frame", "expressed_in", "reference_point", "orientation")


@dataclass
class _Side:
    """One argument of the comparison, normalised: ``(N, m, n)`` matrices and whatever labels it has."""

    name: str  # "actual" or "expected"
    matrices: Any  # (N, m, n) float array
    batch: bool  # given as a batch (N, m, n) or a list of results, not one (m, n)
    rows: tuple[str, ...] | None = None
    joints: tuple[str, ...] | None = None
    q: Any = None  # (N, n) [rad or m] or None
    labels: dict[str, Any] = field(default_factory=dict)  # kind, form, frame, …: results only


def assert_jacobian_close(
    actual: Any,
    expected: Any,
    *,
    rtol: float | None = None,
    atol: float = 0.0,
    rows: str | Sequence[str] | None = None,
    joints: Sequence[str] | None = None,
    q: Any = None,
) -> None:
    """Assert that two Jacobians agree within the cross-check's scaled tolerance.

    Args:
        actual: a :class:`~jacserve.JacobianResult` (or J̇'s ``JacobianDotResult``), a list of them
            (a batch), an ``(m, n)`` array or an ``(N, m, n)`` batch of arrays.
        expected: the reference, in any of the same shapes; its magnitude sets the scale.
        rtol: relative tolerance, times ``max(1, |J_expected|)`` per configuration (dimensionless;
            default :data:`~jacserve.core.numerics.CROSSCHECK_RTOL`, ``1e-9``).
        atol: absolute tolerance added to it [the units of J's entries; default 0].
        rows: row labels for arrays (``"vx,vy"`` or a sequence); with results, the rows they must have.
        joints: joint (column) names for arrays; with results, the joints they must have.
        q: the configuration(s) [rad or m], ``(n,)`` or ``(N, n)``, for the message; with results,
            the configuration they must have been computed at.

    Raises:
        AssertionError: an entry beyond the tolerance (the worst ones listed, labelled), or
            labels, shapes or configurations that differ between the two.
        InputError: an argument that is not a Jacobian, labels that do not fit the matrix, a
            negative or non-finite tolerance (``field`` names the argument).
    """
    __tracebackhide__ = True
    import numpy as np

    rtol, atol = _tolerances(rtol, atol)
    a, b = _side(actual, "actual"), _side(expected, "expected")
    for side in (a, b):
        _apply_keywords(side, rows, joints, q)
    _require_comparable(a, b)

    err = np.abs(a.matrices - b.matrices)  # (N, m, n)
    peak = np.max(np.abs(b.matrices), axis=(1, 2), initial=0.0)  # |J_expected,k| per configuration
    bound = atol + rtol * np.maximum(1.0, peak)  # (N,)
    ok = err <= bound[:, None, None]  # NaN compares False: never passes
    if ok.all():
        return
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(ok, 0.0, np.where(np.isnan(err), np.inf, err / bound[:, None, None]))
    order = np.argsort(-ratio, axis=None, kind="stable")[: min(SHOWN, int((~ok).sum()))]
    where = [np.unravel_index(i, err.shape) for i in order]
    lines = [_entry_line(a, b, err, bound, peak, rtol, atol, tuple(int(i) for i in w)) for w in where]
    failing, total = int((~ok).sum()), err.size
    more = f"{failing} of {total} entries beyond the tolerance"
    tail = {1: "", 2: "; the next worst:"}.get(len(lines), f"; the {len(lines) - 1} next worst:")
    raise AssertionError("\n".join([lines[0], f"({more}{tail})", *("  " + line for line in lines[1:])]))


def _tolerances(rtol: float | None, atol: float) -> tuple[float, float]:
    """``rtol`` (default the cross-check's) and ``atol``, checked: finite and not negative."""
    from ..core.errors import InputError
    from ..core.numerics import CROSSCHECK_RTOL

    rtol = CROSSCHECK_RTOL if rtol is None else rtol
    for name, value in (("rtol", rtol), ("atol", atol)):
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise InputError(f"{name} must be a number, not {value!r}", field=name) from None
        if not number >= 0.0 or number == float("inf"):
            raise InputError(f"{name} must be finite and not negative, not {value!r}", field=name)
    return float(rtol), float(atol)


def _is_result(value: Any) -> bool:
    """A jacserve Jacobian result: a labelled ``matrix`` with ``rows`` and ``joints``."""
    return all(hasattr(value, name) for name in ("matrix", "rows", "joints"))


def _side(value: Any, name: str) -> _Side:
    """Normalise one argument: a result, a list of results, an ``(m, n)`` or ``(N, m, n)`` array."""
    if _is_result(value):
        return _from_results([value], name, batch=False)
    if isinstance(value, list | tuple) and value and all(_is_result(v) for v in value):
        return _from_results(list(value), name, batch=True)
    return _from_array(value, name)


def _from_array(value: Any, name: str) -> _Side:
    """An ``(m, n)`` matrix or an ``(N, m, n)`` batch, unlabelled."""
    import numpy as np

    from ..core.errors import InputError

    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} is not a Jacobian: {exc}", field=name) from None
    if array.ndim not in (2, 3):
        raise InputError(
            f"{name} has shape {array.shape}; a Jacobian is (m, n), a batch (N, m, n), or a "
            "jacserve JacobianResult",
            field=name,
        )
    return _Side(name, array[None] if array.ndim == 2 else array, batch=array.ndim == 3)


def _from_results(results: list, name: str, *, batch: bool) -> _Side:
    """One result, or a batch of results sharing every label (their q stacked)."""
    import numpy as np

    first = results[0]
    labels = {"kind": type(first).__name__}
    labels.update({key: getattr(first, key, None) for key in CONVENTION_LABELS})
    for key in ("point", "qdot"):  # arrays: a point Jacobian's point, J̇'s joint rates
        value = getattr(first, key, None)
        labels[key] = None if value is None else tuple(np.asarray(value, dtype=float).ravel().tolist())
    side = _Side(
        name,
        np.stack([np.asarray(r.matrix, dtype=float) for r in results]),
        batch=batch,
        rows=tuple(first.rows),
        joints=tuple(first.joints),
        labels=labels,
    )
    if all(getattr(r, "q", None) is not None for r in results):
        side.q = np.stack([np.asarray(r.q, dtype=float).ravel() for r in results])
    for k, other in enumerate(results[1:], start=1):
        theirs = _from_results([other], f"{name}[{k}]", batch=False)
        differ = _label_difference(side, theirs, first=f"{name}[0]")
        if differ:
            raise AssertionError(f"{name} is not one batch: {differ}")
    return side


def _as_labels(value: str | Sequence[str]) -> tuple[str, ...]:
    """``"vx,vy"`` or ``["vx", "vy"]`` -> ``("vx", "vy")``."""
    if isinstance(value, str):
        return tuple(token.strip() for token in value.split(",") if token.strip())
    return tuple(str(token) for token in value)


def _apply_keywords(side: _Side, rows: Any, joints: Any, q: Any) -> None:
    """Label an array with ``rows``/``joints``/``q``, or check that a result has those labels."""
    import numpy as np

    from ..core.errors import InputError

    _, m, n = side.matrices.shape
    for key, given, size, what in (("rows", rows, m, "rows"), ("joints", joints, n, "columns")):
        if given is None:
            continue
        labels = _as_labels(given)
        if len(labels) != size:
            raise InputError(
                f"{key}= names {len(labels)} labels but {side.name} has {size} {what}", field=key
            )
        mine = getattr(side, key)
        if mine is not None and mine != labels:
            raise AssertionError(
                f"{side.name}'s {key} are {', '.join(mine)}, not {', '.join(labels)} as {key}= says"
            )
        setattr(side, key, labels)
    if q is None:
        return
    Q = np.atleast_2d(np.asarray(q, dtype=float))
    if Q.shape[-1] != n or Q.shape[0] not in (1, side.matrices.shape[0]) or Q.ndim != 2:
        raise InputError(
            f"q has shape {np.shape(q)}; {side.name} needs ({n},) or ({side.matrices.shape[0]}, {n})",
            field="q",
        )
    Q = np.broadcast_to(Q, (side.matrices.shape[0], n))
    if side.q is not None and not np.array_equal(side.q, Q):
        k = int(np.argmax(np.any(side.q != Q, axis=1)))
        raise AssertionError(
            f"{side.name} was computed at q = {_vector(side.q[k])}, not at q = {_vector(Q[k])} as q= says"
        )
    side.q = Q


def _label_difference(a: _Side, b: _Side, first: str | None = None) -> str | None:
    """Which label differs between two sides, in words; None when every label both have agrees."""
    import numpy as np

    name_a = first or a.name
    for key in ("kind", *CONVENTION_LABELS, "point", "qdot"):
        if key in a.labels and key in b.labels and a.labels[key] != b.labels[key]:
            return f"{key} differs: {name_a} {a.labels[key]!r}, {b.name} {b.labels[key]!r}"
    if a.matrices.shape[1:] != b.matrices.shape[1:]:
        (_, m_a, n_a), (_, m_b, n_b) = a.matrices.shape, b.matrices.shape
        return f"shapes differ: {name_a} is {m_a}×{n_a}, {b.name} {m_b}×{n_b}"
    for key in ("rows", "joints"):
        mine, theirs = getattr(a, key), getattr(b, key)
        if mine is not None and theirs is not None and mine != theirs:
            return f"{key} differ: {name_a} {', '.join(mine)}; {b.name} {', '.join(theirs)}"
    if a.q is not None and b.q is not None and a.q.shape == b.q.shape and not np.array_equal(a.q, b.q):
        k = int(np.argmax(np.any(a.q != b.q, axis=1)))
        at = f"configuration {k}: " if a.batch or b.batch else ""
        return f"configurations differ: {at}{name_a} q = {_vector(a.q[k])}, {b.name} q = {_vector(b.q[k])}"
    return None


def _require_comparable(a: _Side, b: _Side) -> None:
    """Refuse two Jacobians whose labels, shapes or batch sizes differ; share the labels either has."""
    __tracebackhide__ = True
    differ = _label_difference(a, b)
    if differ is None and a.matrices.shape[0] != b.matrices.shape[0]:
        differ = f"batch sizes differ: {a.name} has {a.matrices.shape[0]}, {b.name} {b.matrices.shape[0]}"
    if differ is None and a.batch != b.batch and 1 in (a.matrices.shape[0], b.matrices.shape[0]):
        single = a if not a.batch else b
        differ = f"{single.name} is one Jacobian, the other a batch"
    if differ:
        raise AssertionError(f"Jacobians not compared: {differ}")
    for key in ("rows", "joints", "q"):
        if getattr(a, key) is None:
            setattr(a, key, getattr(b, key))


def _vector(values: Any) -> str:
    """``[0.1, -1, 1.2]``: a configuration for a message (6 significant digits)."""
    return "[" + ", ".join(f"{float(v):.6g}" for v in values) + "]"


def _entry_line(
    a: _Side, b: _Side, err: Any, bound: Any, peak: Any, rtol: float, atol: float, at: tuple[int, int, int]
) -> str:
    """One failing entry: ``row vy, joint elbow_joint, configuration 3 (q = …): |Δ| = … > …``."""
    k, i, j = at
    row = f"row {a.rows[i]}" if a.rows else f"row {i}"
    joint = f"joint {a.joints[j]}" if a.joints else f"column {j}"
    q = f"q = {_vector(a.q[k])}" if a.q is not None else ""
    if a.batch or b.batch:
        where = f"configuration {k}" + (f" ({q})" if q else "")
    else:
        where = f"at {q}" if q else ""
    place = ", ".join(part for part in (row, joint, where) if part)
    policy = f"{rtol:g} · max(1, |J|)" if not atol else f"{atol:g} + {rtol:g} · max(1, |J|)"
    scale = f" (|J| = {float(peak[k]):.3g})" if peak[k] > 1.0 else ""
    values = f"actual {float(a.matrices[at]):.12g}, expected {float(b.matrices[at]):.12g}"
    return f"{place}: |Δ| = {float(err[at]):.2g} > {policy} = {float(bound[k]):.2g}{scale} ({values})"
