"""A golden snapshot recomputed and compared, quantity by quantity, with scaled tolerances.

For each quantity and frame of the snapshot (:mod:`jacserve.verify.snapshot`), every configuration
is recomputed by the same procedure and compared: the error at a configuration is the largest entry
of ``|now - golden|`` (for ``position``, the distance ``|Δp|`` [m]), and the *scaled* error divides
it by ``max(1, |golden|)``, the largest entry of the golden value there — the policy of
:mod:`jacserve.core.numerics`: an absolute error for values of order one or less, a relative one
beyond (metres or millimetres give the same decision on values above one). Infinite entries (an
unbounded capacity at a singularity) agree when both are the same infinity.

The tolerance of each quantity (:data:`DEFAULT_TOLERANCES`, overridable) is a multiple of
:data:`~jacserve.core.numerics.CROSSCHECK_RTOL` (1e-9): the pose and the Jacobians at 1e-9, as
Pinocchio against the native code; J̇ and the gravity torques, the sums of more rounded products,
at 1e-8; the singular values and the manipulability at 1e-8; the force capacity and its ellipsoid,
from eigenvalues and ratios, at :data:`~jacserve.core.numerics.LP_RTOL` (1e-7).

When the model compared is not the snapshot's own, its structure is compared first
(:func:`jacserve.verify.modeldiff.structure_diff`): joints added or removed leave no common
configuration, so no number is compared and the report says which joints differ; renamed joints
(same place, type, axis, origin) are compared by position; frames the model lacks are noted.
"""

from __future__ import annotations

import math

import numpy as np

from ..core import numerics
from ..core.errors import InputError, choices
from ..core.results import ModelChanges, RegressCheck, RegressReport
from . import modeldiff
from .snapshot import Snapshot, compute, model_of, versions

__all__ = ["DEFAULT_TOLERANCES", "QUANTITIES", "compare", "parse_tolerances"]

_BASE = numerics.CROSSCHECK_RTOL
#: The scaled error allowed per quantity (dimensionless; the module docstring says why each).
DEFAULT_TOLERANCES: dict[str, float] = {
    "position": _BASE,
    "pose": _BASE,
    "jacobian": _BASE,
    "jacobian_local": _BASE,
    "jacobian_screw": _BASE,
    "jacobian_body": _BASE,
    "jacobian_dot": 10 * _BASE,
    "gravity": 10 * _BASE,
    "singular_values": 10 * _BASE,
    "manipulability": 10 * _BASE,
    "capacity": numerics.LP_RTOL,
    "force_ellipsoid": numerics.LP_RTOL,
}
#: The quantity names (the ``--tol`` names), in the order a snapshot records them.
QUANTITIES = tuple(DEFAULT_TOLERANCES)


def parse_tolerances(items) -> dict[str, float]:
    """``["jacobian=1e-6", …]`` (or a mapping) -> ``{quantity: tolerance}``, each name and value checked."""
    out: dict[str, float] = {}
    pairs = items.items() if isinstance(items, dict) else (str(i).partition("=")[::2] for i in items or ())
    for name, value in pairs:
        name = str(name).strip()
        if name not in DEFAULT_TOLERANCES:
            raise InputError(
                f"unknown quantity {name!r} in a tolerance; valid quantities: {choices(QUANTITIES)}",
                field="tol",
            )
        try:
            tol = float(value)
        except (TypeError, ValueError):
            raise InputError(
                f"the tolerance of {name} must be a number, e.g. {name}=1e-6", field="tol"
            ) from None
        if not (math.isfinite(tol) and tol > 0):
            raise InputError(f"the tolerance of {name} must be a positive number, got {value!r}", field="tol")
        out[name] = tol
    return out


def _errors(now: np.ndarray, golden: np.ndarray, distance: bool) -> tuple[np.ndarray, np.ndarray]:
    """Per configuration: the error (largest entry, or the distance) and the scaled error."""
    N = golden.shape[0]
    a, b = now.reshape(N, -1), golden.reshape(N, -1)
    same = (a == b) | (np.isnan(a) & np.isnan(b))  # equal infinities (and NaNs) agree
    with np.errstate(invalid="ignore"):
        diff = np.where(same, 0.0, np.abs(a - b))
    diff = np.where(np.isnan(diff), np.inf, diff)  # one infinite, or NaN against a number
    err = np.sqrt((diff**2).sum(axis=1)) if distance else (diff.max(axis=1) if diff.size else np.zeros(N))
    finite = np.where(np.isfinite(b), np.abs(b), 0.0)
    scale = np.maximum(1.0, finite.max(axis=1) if finite.size else np.ones(N))
    return err, err / scale


def _check(snapshot: Snapshot, key: str, now: np.ndarray, tolerances: dict) -> RegressCheck:
    meta = snapshot.header["quantities"][key]
    name = meta["quantity"]
    golden = snapshot.arrays[key]
    tol = tolerances.get(name, DEFAULT_TOLERANCES.get(name, _BASE))
    if now.shape != golden.shape:
        err = scaled = np.full(golden.shape[0], np.inf)
    else:
        err, scaled = _errors(now, golden, distance=name == "position")
    i = int(np.argmax(scaled)) if scaled.size else 0
    worst = float(scaled[i]) if scaled.size else 0.0
    return RegressCheck(
        quantity=name,
        frame=meta["frame"],
        max_error=worst,
        tolerance=tol,
        passed=bool(worst <= tol),
        configuration=i,
        q=np.asarray(snapshot.header["q"][i], dtype=float) if scaled.size else np.zeros(0),
        label=snapshot.header["configurations"][i] if scaled.size else "",
        max_abs_error=float(err[i]) if err.size else 0.0,
        unit=meta.get("unit", ""),
        key=key,
    )


def _frames(snapshot: Snapshot, model) -> tuple[list, list[str]]:
    """The snapshot's frames the model has (``None`` for one it lacks), and the notes on those it lacks."""
    have, notes = [], []
    for frame in snapshot.header["frames"]:
        if frame in model.frames:
            have.append(frame)
        else:
            have.append(None)
            notes.append(f"the model has no frame {frame!r}: its quantities were not compared")
    return have, notes


def _recomputed(snapshot: Snapshot, model, frames: list) -> dict[str, np.ndarray]:
    """The snapshot's quantities recomputed on ``model``, under the snapshot's keys."""
    header = snapshot.header
    present = [f for f in frames if f is not None]
    Q, Qdot = np.asarray(header["q"], dtype=float), np.asarray(header["qdot"], dtype=float)
    Q, Qdot = Q.reshape(-1, model.n), Qdot.reshape(-1, model.n)
    fresh = compute(model, Q, Qdot, present, ",".join(header["rows"]))
    out = {"gravity": fresh["gravity"]}
    for k, frame in enumerate(frames):  # the model's k-th present frame -> the snapshot's index k
        if frame is None:
            continue
        j = present.index(frame)
        out.update(
            {f"f{k}.{key.split('.', 1)[1]}": v for key, v in fresh.items() if key.startswith(f"f{j}.")}
        )
    return out


def compare(snapshot: Snapshot, robot=None, tolerances=None, name: str | None = None) -> RegressReport:
    """Recompute every quantity of ``snapshot`` and compare (see the module docstring).

    Args:
        snapshot: a golden snapshot (:func:`jacserve.verify.snapshot.load`).
        robot: the model to compare (a new revision of the file); ``None``: the snapshot's own
            canonical URDF, rebuilt.
        tolerances: ``{quantity: scaled tolerance}`` overriding :data:`DEFAULT_TOLERANCES`.
        name: how the report names the snapshot (its path; default its model's name).
    """
    tolerances = {**DEFAULT_TOLERANCES, **parse_tolerances(tolerances or {})}
    recorded = model_of(snapshot)
    model = recorded if robot is None else robot
    changes: ModelChanges | None = None if robot is None else modeldiff.structure_diff(recorded, model)
    notes: list[str] = []
    vers = {"snapshot": snapshot.header.get("versions", {}), "now": versions()}
    label = name or snapshot.header["model"]
    if changes is not None and (changes.joints_added or changes.joints_removed or model.n != recorded.n):
        notes.append(
            "the joints differ (added or removed): the configurations do not apply, numbers not compared"
        )
        return RegressReport(False, model.name, label, (), changes, vers, tuple(notes))
    frames, frame_notes = _frames(snapshot, model)
    notes += frame_notes
    if changes is not None and changes.joints_renamed:
        notes.append("renamed joints compared by their place in the configuration")
    fresh = _recomputed(snapshot, model, frames)
    lacking = {f"f{k}." for k, frame in enumerate(frames) if frame is None}
    checks = tuple(
        _check(snapshot, key, fresh.get(key, np.zeros(0)), tolerances)  # absent now (no efforts): fails
        for key in snapshot.header["quantities"]
        if not any(key.startswith(prefix) for prefix in lacking)
    )
    passed = (
        all(c.passed for c in checks) and not frame_notes and not (changes is not None and changes.structural)
    )
    return RegressReport(passed, model.name, label, checks, changes, vers, tuple(notes))
