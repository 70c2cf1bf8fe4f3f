"""Search for singular configurations: scans, Newton refinement, joint sweeps, the nearest along a joint.

Every decision is taken on the scaled, dimensionless Jacobian ``J_s`` of
:mod:`jacserve.core.numerics` (singular values ``sigma``, below, are of ``J_s``), so that where the
search looks and what it accepts do not depend on the unit of length. Unlimited joints are searched
over :meth:`~jacserve.model.tree.KinematicTree.sampling_range` (±π rad, or ±L m for a prismatic joint).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..core import numerics
from ..core.conventions import Form, select_rows
from ..core.errors import InputError
from ..core.results import NearestSingular, ScanResult, SingularPoint
from ..kinematics import jacobian
from .singularity import analyze

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.model import KinematicModel

__all__ = ["joint_sweep", "nearest_along_joints", "refine", "scaled_sigmas", "scan"]

_MAX_SAMPLES = 1_000_000
_MAX_STEP = 0.2  # largest Newton step [rad, or L·rad for a prismatic joint]
_DERIVATIVE_STEP = 1e-7  # central differences of J in refinement [rad or m]


def scaled_sigmas(model: KinematicModel, Q: np.ndarray, frame: str, rows, expressed_in=None) -> np.ndarray:
    """Singular values of ``J_s`` for a batch ``Q`` ``(N, n)`` -> ``(N, min(m, n))``, descending."""
    labels = select_rows(rows, Form.CONVENTIONAL)[1]
    J = jacobian.batch_jacobians(model, Q, frame, Form.CONVENTIONAL, expressed_in, rows, None, "auto")
    return np.linalg.svd(model.scaling(labels, frame).matrix(J), compute_uv=False)


def refine(
    model: KinematicModel,
    q: np.ndarray,
    frame: str,
    rows,
    expressed_in,
    free,
    tol: float,
    iterations: int = 40,
) -> tuple[np.ndarray, float, int]:
    """Move ``q`` (joints ``free`` only) onto the nearest singular configuration.

    Newton's method on ``sigma_min`` of ``J_s``: its gradient is ``u^T (dJ_s/dq_i) v`` for the
    smallest singular triple (u, sigma_min, v), with ``dJ_s/dq_i`` by central differences; each
    step is ``-sigma_min g / |g|^2`` (at most 0.2 rad or 0.2 L m). Stops when ``sigma_min <= tol``.
    """
    q = np.array(q, dtype=float)
    lo, hi = model.limits()
    spec = jacobian.jacobian_spec(model, frame, Form.CONVENTIONAL, expressed_in, rows)
    scale = model.scaling(spec.labels, frame)
    data = model.data()

    def J_s(qq):
        return scale.matrix(jacobian.pinocchio_matrix(model, data, model.q_pin(qq), spec))

    free = list(free)
    smin = np.inf
    for it in range(iterations):
        U, s, Vt = np.linalg.svd(J_s(q))
        k = min(U.shape[0], Vt.shape[0]) - 1
        smin = float(s[k])
        if smin <= tol:
            return q, smin, it
        u, v = U[:, k], Vt[k]
        g = np.zeros(len(free))
        for a, i in enumerate(free):
            e = np.zeros_like(q)
            e[i] = _DERIVATIVE_STEP
            g[a] = u @ ((J_s(q + e) - J_s(q - e)) / (2 * _DERIVATIVE_STEP)) @ v
        gg = float(g @ g)
        if gg < 1e-20:
            break
        step = -smin * g / gg
        limit = _MAX_STEP * scale.cols[free]  # per joint: radians, or metres in units of L
        step *= min(1.0, float(np.min(limit / np.maximum(np.abs(step), 1e-300))))
        q[free] = np.clip(q[free] + step, lo[free], hi[free])
    return q, smin, iterations


def _grid(model: KinematicModel, q: np.ndarray, grid, steps: int):
    """The configurations of a two-joint grid scan, the swept indices and the grid values."""
    if len(grid) != 2 or grid[0] == grid[1]:
        raise InputError("a grid scan sweeps two different joints, e.g. joint1,joint2", field="grid")
    for name in grid:
        if name not in model.joint_names:
            raise InputError(f"unknown joint {name!r}; joints: {', '.join(model.joint_names)}", field="grid")
    if not 3 <= steps <= 1001:
        raise InputError("a grid has between 3 and 1001 points per joint", field="steps")
    lo, hi = model.sampling_range()
    ia, ib = (model.joint_names.index(g) for g in grid)
    va, vb = np.linspace(lo[ia], hi[ia], steps), np.linspace(lo[ib], hi[ib], steps)
    A, B = np.meshgrid(va, vb, indexing="ij")
    Q = np.tile(q, (steps * steps, 1))
    Q[:, ia], Q[:, ib] = A.ravel(), B.ravel()
    return Q, [ia, ib], (va, vb)


def _local_minima(field_: np.ndarray) -> np.ndarray:
    """Where a 2-D field is at most each of its eight neighbours (flattened)."""
    steps = field_.shape[0]
    padded = np.pad(field_, 1, mode="edge")
    neighbours = np.stack(
        [padded[1 + da : 1 + da + steps, 1 + db : 1 + db + steps] for da in (-1, 0, 1) for db in (-1, 0, 1)]
    )
    return (field_ <= neighbours.min(axis=0) + 1e-15).ravel()


def _grid_info(model, Q, frame, rows, expressed_in, grid, values, smin_field) -> dict:
    """The grid scan's fields: manipulability of J (its units), det J (square), scaled sigma_min."""
    J = jacobian.batch_jacobians(model, Q, frame, Form.CONVENTIONAL, expressed_in, rows, None, "auto")
    steps = smin_field.shape[0]
    manip = np.prod(np.linalg.svd(J, compute_uv=False), axis=1).reshape(steps, steps)
    k = np.unravel_index(np.argmin(manip), manip.shape)
    va, vb = values
    return {
        "joints": list(grid),
        "values": [va, vb],
        "steps": steps,
        "min_manipulability": float(manip[k]),
        "min_manipulability_at": [float(va[k[0]]), float(vb[k[1]])],
        "sigma_min": smin_field,
        "manipulability": manip,
        "det": np.linalg.det(J).reshape(steps, steps) if J.shape[1] == J.shape[2] else None,
    }


def _seeds(model: KinematicModel, Q: np.ndarray, candidates: np.ndarray, inv_cond, count: int) -> list:
    """Farthest-point sampling among the candidates (range-normalised), from the most singular."""
    cand = np.flatnonzero(candidates)
    if not cand.size:
        return []
    lo, hi = model.sampling_range()
    X = Q[cand] / np.where(hi - lo > 0, hi - lo, 1.0)
    pick = [int(np.argmin(inv_cond[cand]))]
    dist = np.max(np.abs(X - X[pick[0]]), axis=1)
    while len(pick) < min(count, cand.size) and dist.max() > 1e-9:
        pick.append(int(np.argmax(dist)))
        dist = np.minimum(dist, np.max(np.abs(X - X[pick[-1]]), axis=1))
    return [Q[cand[i]] for i in pick]


def _classified(model, seeds, frame, rows, expressed_in, free, tol, max_points, progress) -> list:
    """Each seed refined; the distinct singular configurations, classified."""
    points: list[SingularPoint] = []
    for n_done, s0 in enumerate(seeds):
        if progress:
            progress(n_done, len(seeds))
        qs, sm, iters = refine(model, s0, frame, rows, expressed_in, free, tol * 1e-2)
        if sm > tol or any(np.max(np.abs(model.wrap(qs - p.q))) < 1e-3 for p in points):
            continue  # not singular, or the same configuration as one found (angles modulo 2π)
        rep = analyze(model, qs, frame, rows, expressed_in, tol)
        lost = rep.lost_directions[0] if rep.lost_directions else None
        null = rep.null_motions[0] if rep.null_motions else None
        points.append(
            SingularPoint(
                q=qs,
                sigma_min=sm,
                iterations=iters,
                kind=rep.kind,
                lost_direction=lost.text if lost else "",
                null_motion=null.text if null else "",
                collinear_axes=rep.collinear_axes,
                location=rep.location,
                dependent_joints=rep.dependent_joints,
                lost_direction_vector=lost.components if lost else None,
                null_motion_vector=null.components if null else None,
            )
        )
        if len(points) >= max_points:
            break
    if progress:
        progress(len(seeds), len(seeds))
    return points


def scan(
    model: KinematicModel,
    q: np.ndarray,
    frame: str,
    rows=None,
    expressed_in: str | None = None,
    grid: tuple[str, str] | None = None,
    steps: int = 121,
    samples: int = 2000,
    seed: int = 0,
    threshold: float = 0.02,
    max_points: int = 12,
    tol: float | None = None,
    progress=None,
) -> ScanResult:
    """Find, refine and classify singular configurations.

    Args:
        model: the model.
        q: the configuration the non-swept joints are held at (grid mode).
        frame: the end-effector frame.
        rows: task rows, as for :func:`jacserve.analysis.singularity.analyze`.
        expressed_in: the frame whose axes the rows use.
        grid: two joint names to sweep over their sampling range.
        steps: grid points per swept joint.
        samples: without ``grid``, this many random configurations within the limits.
        seed: the random seed for ``samples``.
        threshold: candidates are configurations whose scaled inverse condition number
            ``sigma_min / sigma_max`` is below this and (grid) a local minimum of ``sigma_min``.
        max_points: at most this many distinct singular configurations, spread out.
        tol: the rank tolerance singular configurations are refined to (scaled).
        progress: optional callable ``(done, total)`` for long scans.
    """
    labels = select_rows(rows, Form.CONVENTIONAL)[1]
    q = np.asarray(q, dtype=float)
    if grid is not None:
        Q, free, values = _grid(model, q, grid, steps)
    else:
        if not 1 <= samples <= _MAX_SAMPLES:
            raise InputError(
                f"a scan takes between 1 and {_MAX_SAMPLES} random configurations, got {samples}",
                field="samples",
            )
        Q = model.random_configurations(samples, np.random.default_rng(seed))
        free = list(range(model.n))
    S = scaled_sigmas(model, Q, frame, rows, expressed_in)
    smin, smax = S[:, -1], S[:, 0]
    inv_cond = np.where(smax > 0, smin / np.where(smax > 0, smax, 1.0), 0.0)
    is_candidate = inv_cond < threshold
    grid_info = None
    if grid is not None:
        is_candidate &= _local_minima(smin.reshape(steps, steps))
        grid_info = _grid_info(model, Q, frame, rows, expressed_in, grid, values, smin.reshape(steps, steps))
    seeds = _seeds(model, Q, is_candidate, inv_cond, 3 * max_points)
    tol_ = numerics.rank_tolerance(float(np.max(smax)), tol)
    points = _classified(model, seeds, frame, rows, expressed_in, free, tol_, max_points, progress)
    return ScanResult(
        mode="grid" if grid is not None else "samples",
        frame=frame,
        rows=labels,
        joints=model.joint_names,
        threshold=threshold,
        candidates=int(is_candidate.sum()),
        points=tuple(points),
        grid=grid_info,
        samples=0 if grid is not None else samples,
        seed=seed,
        model=model.name,
    )


def joint_sweep(
    model: KinematicModel,
    q: np.ndarray,
    frame: str,
    joint: int,
    rows=None,
    steps: int = 181,
    expressed_in=None,
) -> tuple[np.ndarray, np.ndarray]:
    """Scaled singular values ``(steps, k)`` as joint ``joint`` sweeps its sampling range."""
    lo, hi = model.sampling_range()
    values = np.linspace(lo[joint], hi[joint], steps)
    Q = np.tile(np.asarray(q, dtype=float), (steps, 1))
    Q[:, joint] = values
    return values, scaled_sigmas(model, Q, frame, rows, expressed_in)


def _nearest_along(model, q, frame, rows, i, steps, threshold, tol) -> NearestSingular:
    """The nearest singular configuration along joint ``i`` alone (see :func:`nearest_along_joints`)."""
    name = model.joint_names[i]
    values, S = joint_sweep(model, q, frame, i, rows, steps)
    smin, smax = S[:, -1], S[:, 0]
    tol_ = numerics.rank_tolerance(float(smax.max()), tol)
    ratio = smin / np.where(smax > 0, smax, 1.0)
    best = None
    for k in range(steps):
        left = smin[k - 1] if k > 0 else np.inf
        right = smin[k + 1] if k + 1 < steps else np.inf
        if ratio[k] >= threshold or smin[k] > left or smin[k] > right:
            continue
        start = q.copy()
        start[i] = values[k]
        qs, sm, _ = refine(model, start, frame, rows, None, [i], tol_ * 1e-2)
        if sm > tol_:
            continue
        d = float(qs[i] - q[i])
        if best is None or abs(d) < abs(best[0]):
            best = (d, float(qs[i]), sm)
    if best is None:
        return NearestSingular(name, None, None, None, None)
    qs = q.copy()
    qs[i] = best[1]
    return NearestSingular(name, best[0], best[1], best[2], analyze(model, qs, frame, rows, None, tol_).kind)


def nearest_along_joints(
    model: KinematicModel,
    q: np.ndarray,
    frame: str,
    rows=None,
    steps: int = 181,
    threshold: float = 0.05,
    tol=None,
) -> list[NearestSingular]:
    """For each joint alone, the nearest singular configuration within its range (others at q).

    The joint is swept, local minima of ``sigma_min`` with ``sigma_min / sigma_max < threshold``
    are refined along that joint only (:func:`refine`), and the nearest one is reported with its
    signed distance [rad or m] and kind; all ``None`` when the sweep finds none. When q itself is
    singular (the same rank decision as :func:`~jacserve.analysis.singularity.analyze`), the
    nearest singular configuration along every joint is q: distance 0, ``at`` the joint's value.
    """
    q = np.asarray(q, dtype=float)
    here = analyze(model, q, frame, rows, None, tol)
    if here.singular:
        smin = float(here.scaled_singular_values[-1])
        return [
            NearestSingular(name, 0.0, float(q[i]), smin, here.kind)
            for i, name in enumerate(model.joint_names)
        ]
    return [_nearest_along(model, q, frame, rows, i, steps, threshold, tol) for i in range(model.n)]
