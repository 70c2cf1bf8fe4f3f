r"""Singularity analysis: rank, measures, lost directions, null motions, and boundary vs interior.

The analysis uses the conventional form ``[v; w]`` (in {0}, or any frame {k} with
``expressed_in``) restricted to the chosen task rows; m rows, n joints. With the SVD
``J = U diag(sigma) V^T``:

* rank = number of singular values above ``tol`` (default ``1e-8 * max(1, sigma_max)``);
  ``singular`` when rank < min(m, n);
* ``det J`` (square only), manipulability ``w = prod(sigma_i)`` (``sqrt(det(J J^T))`` for m <= n,
  ``sqrt(det(J^T J))`` for m > n), condition number ``sigma_max / sigma_min`` and its inverse;
* lost task directions: the left singular vectors of the vanishing singular values; null motions:
  a basis of the joint motions that move nothing (right singular vectors);
* translation (v rows) and rotation (w rows) are also measured apart: their units differ.

Kind, by the second-order test (CONVENTIONS.md). Let ``x(q) = [p_0_n(q); log(R_0_n(q) R_0_n(q*)^T)]``
(rotated into {k} at q*, rows selected), so that ``dx/dq = J`` at the singular q*. Along any joint
motion with tangent in the null space N, ``u^T x`` changes at second order by ``1/2 a^T (N^T H_u N) a``
where ``H_u`` is the Hessian of ``u^T x`` (central differences of forward kinematics, step 1e-3).
For a lost direction u, a non-zero semidefinite form means the end effector can move along u one
way only (stretched out or folded back): a *workspace-boundary* singularity; u is then oriented
(and reported signed) so that +u is the way the end effector cannot go. An indefinite or zero
form means motion stays possible both ways (typically joint axes lining up): an *interior* one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..core.conventions import Form, reference_point, select_rows
from ..core.errors import InputError
from ..core.results import _Result
from ..core.spatial import log3
from ..kinematics.jacobian import jacobian_matrix, natural_frame

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import Robot

__all__ = [
    "HESSIAN_STEP",
    "Direction",
    "Ellipsoid",
    "Measures",
    "ScanResult",
    "SingularityResult",
    "analyze",
    "case_of",
    "joint_sweep",
    "label",
    "measures",
    "nearest_along_joints",
    "refine",
    "scan",
]

HESSIAN_STEP = 1e-3
_CURVATURE_TOL = 1e-5  # |eigenvalue| of N^T H_u N below this (scaled) counts as zero [m or rad]


def case_of(m: int, n: int) -> str:
    """The m-vs-n case: ``iso-constrained`` (m = n), ``redundant`` (n > m), ``deficient`` (n < m)."""
    return "iso-constrained" if m == n else ("redundant" if n > m else "deficient")


def label(vector: np.ndarray, names, threshold: float = 0.05, signed: bool = False) -> str:
    """``"vx 0.71, vy 0.71"``: the components above ``threshold``, largest first.

    A direction's sign is arbitrary unless ``signed``: unsigned, the largest component is shown
    positive; signed, the vector is shown as it is.
    """
    v = np.asarray(vector, dtype=float)
    k = int(np.argmax(np.abs(v)))
    if v[k] < 0 and not signed:
        v = -v
    order = np.argsort(-np.abs(v))
    return ", ".join(f"{names[i]} {v[i]:.2f}" for i in order if abs(v[i]) >= threshold)


@dataclass(frozen=True)
class Direction(_Result):
    """A labelled unit direction: a task direction (rows) or a joint motion (joints)."""

    vector: np.ndarray
    labels: tuple[str, ...]
    sigma: float
    text: str


@dataclass(frozen=True)
class Ellipsoid(_Result):
    """Principal axes (unit vectors, one per row of ``axes``) and semi-axis lengths."""

    rows: tuple[str, ...]
    axes: np.ndarray
    lengths: np.ndarray


@dataclass(frozen=True)
class Measures(_Result):
    """SVD measures of a block of rows (all rows, translation rows or rotation rows)."""

    rows: tuple[str, ...]
    singular_values: np.ndarray
    rank: int
    manipulability: float
    condition_number: float
    inverse_condition: float
    velocity_ellipsoid: Ellipsoid
    force_ellipsoid: Ellipsoid


@dataclass(frozen=True)
class SingularityResult(_Result):
    """The singularity report (see the module docstring for every definition)."""

    rank: int
    singular: bool
    kind: str | None
    singular_values: np.ndarray
    det: float | None
    manipulability: float
    condition_number: float
    inverse_condition: float
    case: str
    tolerance: float
    rows: tuple[str, ...]
    joints: tuple[str, ...]
    frame: str
    expressed_in: str
    q: np.ndarray
    form: str = "conventional"
    reference_point: str = ""
    lost_directions: tuple[Direction, ...] = ()
    null_motions: tuple[Direction, ...] = ()
    second_order: tuple[dict, ...] = ()
    collinear_axes: tuple[tuple[str, str], ...] = ()
    parallel_axes: tuple[tuple[str, str], ...] = ()
    translation: Measures | None = None
    rotation: Measures | None = None
    velocity_ellipsoid: Ellipsoid | None = None
    force_ellipsoid: Ellipsoid | None = None
    kind_method: str = "second-order change of u_lost·x(q) along the null-space motions"
    notes: tuple[str, ...] = field(default=())
    model: str = ""


def measures(J: np.ndarray, rows: tuple[str, ...], tol: float | None = None) -> Measures:
    """SVD measures and both manipulability ellipsoids of ``J`` (m×n)."""
    U, s, _ = np.linalg.svd(J)
    k = min(J.shape)
    s = s[:k]
    smax = float(s[0]) if k else 0.0
    tol = 1e-8 * max(1.0, smax) if tol is None else tol
    smin = float(s[-1]) if k else 0.0
    cond = np.inf if smin <= 0.0 else smax / smin
    lengths = np.zeros(J.shape[0])
    lengths[:k] = s
    with np.errstate(divide="ignore"):
        force = np.where(lengths > 0, 1.0 / np.where(lengths > 0, lengths, 1.0), np.inf)
    return Measures(
        rows=rows,
        singular_values=s,
        rank=int(np.sum(s > tol)),
        manipulability=float(np.prod(s)),
        condition_number=float(cond),
        inverse_condition=0.0 if smax == 0 else smin / smax,
        # Velocity ellipsoid {J q̇ : |q̇| <= 1}: axes u_i, semi-axes sigma_i (0 beyond rank n).
        velocity_ellipsoid=Ellipsoid(rows, U.T.copy(), lengths),
        # Force ellipsoid {F : |J^T F| <= 1}: the same axes, semi-axes 1/sigma_i.
        force_ellipsoid=Ellipsoid(rows, U.T.copy(), force),
    )


def _task_x(robot: Robot, frame: str, idx, R_k_0: np.ndarray | None, R_ref: np.ndarray):
    """``x(q)``: position and rotation vector relative to ``R_ref`` (base axes, or {k}'s), rows ``idx``."""

    def x(q: np.ndarray) -> np.ndarray:
        T = robot.state(q).pose(frame)
        X = np.r_[T.p, log3(T.R @ R_ref.T)]
        if R_k_0 is not None:
            X = np.r_[R_k_0 @ X[:3], R_k_0 @ X[3:]]
        return X[idx]

    return x


def _hessians(x, q: np.ndarray, N: np.ndarray, h: float = HESSIAN_STEP) -> np.ndarray:
    """``(m, d, d)``: second derivatives of x(q + N a) in a at a = 0, by central differences."""
    d = N.shape[1]
    f0 = x(q)
    H = np.zeros((f0.size, d, d))
    for a in range(d):
        ea = N[:, a] * h
        H[:, a, a] = (x(q + ea) - 2 * f0 + x(q - ea)) / h**2
        for b in range(a + 1, d):
            eb = N[:, b] * h
            H[:, a, b] = H[:, b, a] = (x(q + ea + eb) - x(q + ea - eb) - x(q - ea + eb) + x(q - ea - eb)) / (
                4 * h**2
            )
    return H


def _axes(robot: Robot, q: np.ndarray, joints, tol: float = 1e-6):
    """Pairs of the given joints whose axes are collinear, and pairs that are parallel only."""
    st = robot.state(q)
    lines = {}
    for j in robot.joints:
        if j.name in joints:
            T = st.pose(j.child)  # joint frame = child link frame
            lines[j.name] = (T.R @ np.asarray(j.axis), T.p, j.type)
    collinear, parallel = [], []
    names = [n for n in robot.joint_names if n in lines]
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            za, oa, ta = lines[a]
            zb, ob, tb = lines[b]
            if np.linalg.norm(np.cross(za, zb)) > tol:
                continue
            if "prismatic" in (ta, tb) or np.linalg.norm(np.cross(ob - oa, za)) > tol:
                parallel.append((a, b))
            else:
                collinear.append((a, b))
    return tuple(collinear), tuple(parallel)


def analyze(
    robot: Robot,
    q: np.ndarray,
    frame: str,
    rows=None,
    expressed_in: str | None = None,
    tol: float | None = None,
) -> SingularityResult:
    """The singularity report of ``frame`` at ``q`` for the chosen rows (conventional form)."""
    natural = natural_frame(Form.CONVENTIONAL, frame, robot.base_frame, expressed_in)
    idx, labels = select_rows(rows, Form.CONVENTIONAL)
    st = robot.state(q)
    J = jacobian_matrix(st, frame, Form.CONVENTIONAL, expressed_in)[list(idx)]
    m, n = J.shape
    U, s_full, Vt = np.linalg.svd(J)
    k = min(m, n)
    s = s_full[:k]
    smax = float(s[0])
    if tol is None:
        tol = 1e-8 * max(1.0, smax)
    elif not np.isfinite(tol) or tol <= 0:
        raise InputError("--tol must be a positive number")
    rank = int(np.sum(s > tol))
    singular = rank < k
    allm = measures(J, labels, tol)

    def block(names):
        sel = [i for i, lab in enumerate(labels) if lab in names]
        return measures(J[sel], tuple(labels[i] for i in sel), tol) if sel else None

    lost_idx = [i for i in range(k) if s[i] <= tol]
    lost = tuple(Direction(U[:, i].copy(), labels, float(s[i]), label(U[:, i], labels)) for i in lost_idx)
    null_idx = lost_idx + list(range(k, n))  # vanishing singular values, then redundancy
    N = Vt[null_idx].T if null_idx else np.zeros((n, 0))
    null = tuple(
        Direction(
            Vt[i].copy(), robot.joint_names, float(s[i]) if i < k else 0.0, label(Vt[i], robot.joint_names)
        )
        for i in null_idx
    )

    kind, second, collinear, parallel, notes = None, (), (), (), []
    if singular:
        R_k_0 = None if natural == robot.base_frame else st.pose(natural).R.T
        x = _task_x(robot, frame, list(idx), R_k_0, st.pose(frame).R)
        H = _hessians(x, np.asarray(q, dtype=float), N)
        scale = max(1.0, float(np.max(np.abs(x(np.asarray(q, dtype=float))))))
        eta = _CURVATURE_TOL * scale
        records, one_sided, oriented = [], False, []
        for d in lost:
            Q = np.einsum("i,iab->ab", d.vector, H)
            eig = np.linalg.eigvalsh(0.5 * (Q + Q.T)) if Q.size else np.zeros(0)
            if eig.size == 0 or np.max(np.abs(eig)) <= eta:
                verdict = "zero"
            elif np.all(eig >= -eta) or np.all(eig <= eta):
                verdict = "semidefinite"
                one_sided = True
                vector = d.vector
                if np.all(eig >= -eta):  # orient u so that +u is the direction the tip cannot take
                    vector, eig = -vector, -eig[::-1]
                d = Direction(vector, d.labels, d.sigma, label(vector, d.labels, signed=True))
            else:
                verdict = "indefinite"
            oriented.append(d)
            records.append({"direction": d.text, "eigenvalues": eig, "verdict": verdict})
        lost = tuple(oriented)
        kind = "boundary" if one_sided else "interior"
        second = tuple(records)
        if kind == "interior":  # name the axes that line up: the usual cause of an interior singularity
            moving = {robot.joint_names[i] for v in N.T for i in np.flatnonzero(np.abs(v) > 0.05)}
            collinear, parallel = _axes(robot, np.asarray(q, dtype=float), moving)
        if collinear:
            notes.append("collinear joint axes: " + "; ".join(f"{a} and {b}" for a, b in collinear))
    return SingularityResult(
        rank=rank,
        singular=singular,
        kind=kind,
        singular_values=s,
        det=float(np.linalg.det(J)) if m == n else None,
        manipulability=allm.manipulability,
        condition_number=allm.condition_number,
        inverse_condition=allm.inverse_condition,
        case=case_of(m, n),
        tolerance=float(tol),
        rows=labels,
        joints=robot.joint_names,
        frame=frame,
        expressed_in=natural,
        q=np.array(q, dtype=float),
        form=Form.CONVENTIONAL.value,
        reference_point=reference_point(Form.CONVENTIONAL, frame, robot.base_frame),
        lost_directions=lost,
        null_motions=null,
        second_order=second,
        collinear_axes=collinear,
        parallel_axes=parallel,
        translation=block(("vx", "vy", "vz")),
        rotation=block(("wx", "wy", "wz")),
        velocity_ellipsoid=allm.velocity_ellipsoid,
        force_ellipsoid=allm.force_ellipsoid,
        notes=tuple(notes),
        model=robot.name,
    )


@dataclass(frozen=True)
class ScanResult(_Result):
    """Singular configurations found by a scan, refined and classified.

    Attributes:
        mode: ``grid`` (two joints swept, the others held at ``q``) or ``samples`` (random q).
        points: one record per distinct singular configuration: ``q``, ``sigma_min`` after
            refinement, ``kind``, the lost direction and null motion, collinear axes.
        grid: for a grid scan, the swept joints and values and where manipulability is smallest;
            the full fields are kept on the object (``fields``), not in JSON.
    """

    mode: str
    frame: str
    rows: tuple[str, ...]
    joints: tuple[str, ...]
    threshold: float
    candidates: int
    points: tuple[dict, ...]
    grid: dict | None = None
    samples: int = 0
    seed: int = 0
    model: str = ""

    def to_dict(self) -> dict:
        """JSON form (without the full grid fields)."""
        out = super().to_dict()
        if out.get("grid"):
            out["grid"] = {
                k: v for k, v in out["grid"].items() if k not in ("sigma_min", "manipulability", "det")
            }
        return out


def _wrapped(robot: Robot, dq: np.ndarray) -> np.ndarray:
    """Joint differences with revolute and continuous angles wrapped into [-π, π)."""
    angular = np.array([j.type != "prismatic" for j in robot.joints])
    return np.where(angular, (dq + np.pi) % (2 * np.pi) - np.pi, dq)


def _sigmas(J: np.ndarray) -> np.ndarray:
    """Singular values of a batch ``(N, m, n)`` -> ``(N, min(m, n))``, descending."""
    return np.linalg.svd(J, compute_uv=False)


def refine(
    robot: Robot, q: np.ndarray, frame: str, rows, expressed_in, free, tol: float, iterations: int = 40
) -> tuple[np.ndarray, float, int]:
    """Move ``q`` (joints ``free`` only) onto the nearest singular configuration.

    Newton's method on ``sigma_min``: its gradient is ``u^T (dJ/dq_i) v`` for the smallest singular
    triple (u, sigma_min, v), with ``dJ/dq_i`` by central differences; each step is
    ``-sigma_min g / |g|^2`` (at most 0.2 rad or m). Stops when ``sigma_min <= tol``.
    """
    q = np.array(q, dtype=float)
    lo, hi = robot.limits()
    h = 1e-7
    smin = np.inf
    for it in range(iterations):
        J = robot.jacobian(q, frame, rows=rows, expressed_in=expressed_in).matrix
        U, s, Vt = np.linalg.svd(J)
        k = min(J.shape) - 1
        smin = float(s[k])
        if smin <= tol:
            return q, smin, it
        u, v = U[:, k], Vt[k]
        g = np.zeros(len(free))
        for a, i in enumerate(free):
            e = np.zeros_like(q)
            e[i] = h
            dJ = (
                robot.jacobian(q + e, frame, rows=rows, expressed_in=expressed_in).matrix
                - robot.jacobian(q - e, frame, rows=rows, expressed_in=expressed_in).matrix
            ) / (2 * h)
            g[a] = u @ dJ @ v
        gg = float(g @ g)
        if gg < 1e-20:
            break
        step = -smin * g / gg
        norm = np.linalg.norm(step)
        if norm > 0.2:
            step *= 0.2 / norm
        q[list(free)] = np.clip(q[list(free)] + step, lo[list(free)], hi[list(free)])
    return q, smin, iterations


def scan(
    robot: Robot,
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
        robot: the model.
        q: the configuration the non-swept joints are held at (grid mode).
        frame: the end-effector frame.
        rows: task rows, as for :func:`analyze`.
        expressed_in: the frame whose axes the rows use.
        grid: two joint names to sweep over their limits (``[-pi, pi]`` when unlimited).
        samples: without ``grid``, this many random configurations within the limits.
        seed: the random seed for ``samples``.
        steps: grid points per swept joint.
        threshold: candidates are configurations whose inverse condition number
            ``sigma_min / sigma_max`` is below this and (grid) a local minimum of ``sigma_min``.
        max_points: at most this many distinct singular configurations, spread out.
        tol: the rank tolerance singular configurations are refined to.
        progress: optional callable ``(done, total)`` for long scans.
    """
    labels = select_rows(rows, Form.CONVENTIONAL)[1]
    q = np.asarray(q, dtype=float)
    lo, hi = robot.limits()
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    grid_info = None
    if grid is not None:
        if len(grid) != 2 or grid[0] == grid[1]:
            raise InputError("a grid scan sweeps two different joints, e.g. --grid joint1,joint2")
        for name in grid:
            if name not in robot.joint_names:
                raise InputError(f"unknown joint {name!r}; joints: {', '.join(robot.joint_names)}")
        if not 3 <= steps <= 1001:
            raise InputError("--steps must be between 3 and 1001")
        ia, ib = (robot.joint_names.index(g) for g in grid)
        va, vb = np.linspace(lo[ia], hi[ia], steps), np.linspace(lo[ib], hi[ib], steps)
        A, B = np.meshgrid(va, vb, indexing="ij")
        Q = np.tile(q, (steps * steps, 1))
        Q[:, ia], Q[:, ib] = A.ravel(), B.ravel()
        free = [ia, ib]
    else:
        if not 1 <= samples <= 1_000_000:
            raise InputError("--scan takes between 1 and 1000000 samples")
        Q = robot.random_configurations(samples, np.random.default_rng(seed))
        free = list(range(robot.n))
    J = robot.jacobians(Q, frame, rows=rows, expressed_in=expressed_in)
    S = _sigmas(J)
    smin, smax = S[:, -1], S[:, 0]
    inv_cond = np.where(smax > 0, smin / np.where(smax > 0, smax, 1.0), 0.0)
    is_candidate = inv_cond < threshold
    if grid is not None:
        field_ = smin.reshape(steps, steps)
        padded = np.pad(field_, 1, mode="edge")
        neighbours = np.stack(
            [
                padded[1 + da : 1 + da + steps, 1 + db : 1 + db + steps]
                for da in (-1, 0, 1)
                for db in (-1, 0, 1)
            ]
        )
        is_candidate &= (field_ <= neighbours.min(axis=0) + 1e-15).ravel()
        manip = np.prod(S, axis=1).reshape(steps, steps)
        k = np.unravel_index(np.argmin(manip), manip.shape)
        grid_info = {
            "joints": list(grid),
            "values": [va, vb],
            "steps": steps,
            "min_manipulability": float(manip[k]),
            "min_manipulability_at": [float(va[k[0]]), float(vb[k[1]])],
            "sigma_min": field_,
            "manipulability": manip,
            "det": np.linalg.det(J).reshape(steps, steps) if J.shape[1] == J.shape[2] else None,
        }
    # Seeds for refinement: farthest-point sampling among the candidates (range-normalised
    # coordinates), starting from the most singular, so that every singular curve is represented.
    cand = np.flatnonzero(is_candidate)
    scale = np.where(hi - lo > 0, hi - lo, 1.0)
    seeds: list[np.ndarray] = []
    if cand.size:
        X = Q[cand] / scale
        pick = [int(np.argmin(inv_cond[cand]))]
        dist = np.max(np.abs(X - X[pick[0]]), axis=1)
        while len(pick) < min(3 * max_points, cand.size) and dist.max() > 1e-9:
            pick.append(int(np.argmax(dist)))
            dist = np.minimum(dist, np.max(np.abs(X - X[pick[-1]]), axis=1))
        seeds = [Q[cand[i]] for i in pick]
    tol_ = 1e-8 * max(1.0, float(np.max(smax))) if tol is None else tol
    points: list[dict] = []
    for n_done, s0 in enumerate(seeds):
        if progress:
            progress(n_done, len(seeds))
        qs, sm, iters = refine(robot, s0, frame, rows, expressed_in, free, tol_ * 1e-2)
        if sm > tol_ or any(np.max(np.abs(_wrapped(robot, qs - p["q"]))) < 1e-3 for p in points):
            continue  # not singular, or the same configuration as one found (angles modulo 2π)
        rep = analyze(robot, qs, frame, rows, expressed_in, tol_)
        points.append(
            {
                "q": qs,
                "sigma_min": sm,
                "iterations": iters,
                "kind": rep.kind,
                "lost_direction": rep.lost_directions[0].text if rep.lost_directions else "",
                "null_motion": rep.null_motions[0].text if rep.null_motions else "",
                "collinear_axes": [list(p) for p in rep.collinear_axes],
            }
        )
        if len(points) >= max_points:
            break
    if progress:
        progress(len(seeds), len(seeds))
    return ScanResult(
        mode="grid" if grid is not None else "samples",
        frame=frame,
        rows=labels,
        joints=robot.joint_names,
        threshold=threshold,
        candidates=int(is_candidate.sum()),
        points=tuple(points),
        grid=grid_info,
        samples=0 if grid is not None else samples,
        seed=seed,
        model=robot.name,
    )


def joint_sweep(
    robot: Robot, q: np.ndarray, frame: str, joint: int, rows=None, steps: int = 181, expressed_in=None
) -> tuple[np.ndarray, np.ndarray]:
    """Singular values ``(steps, k)`` as joint ``joint`` sweeps its range (``[-pi, pi]`` if unlimited)."""
    lo, hi = robot.limits()
    lo_i = lo[joint] if np.isfinite(lo[joint]) else -np.pi
    hi_i = hi[joint] if np.isfinite(hi[joint]) else np.pi
    values = np.linspace(lo_i, hi_i, steps)
    Q = np.tile(np.asarray(q, dtype=float), (steps, 1))
    Q[:, joint] = values
    return values, _sigmas(robot.jacobians(Q, frame, rows=rows, expressed_in=expressed_in))


def nearest_along_joints(
    robot: Robot, q: np.ndarray, frame: str, rows=None, steps: int = 181, threshold: float = 0.05, tol=None
) -> list[dict]:
    """For each joint alone, the nearest singular configuration within its range (others at q).

    The joint is swept, local minima of ``sigma_min`` with ``sigma_min / sigma_max < threshold``
    are refined along that joint only (:func:`refine`), and the nearest one is reported with its
    signed distance [rad or m] and kind; ``None`` when the sweep finds none.
    """
    q = np.asarray(q, dtype=float)
    out = []
    for i, name in enumerate(robot.joint_names):
        values, S = joint_sweep(robot, q, frame, i, rows, steps)
        smin, smax = S[:, -1], S[:, 0]
        tol_ = 1e-8 * max(1.0, float(smax.max())) if tol is None else tol
        ratio = smin / np.where(smax > 0, smax, 1.0)
        best = None
        for k in range(steps):
            left = smin[k - 1] if k > 0 else np.inf
            right = smin[k + 1] if k + 1 < steps else np.inf
            if ratio[k] >= threshold or smin[k] > left or smin[k] > right:
                continue
            start = q.copy()
            start[i] = values[k]
            qs, sm, _ = refine(robot, start, frame, rows, None, [i], tol_ * 1e-2)
            if sm > tol_:
                continue
            d = float(qs[i] - q[i])
            if best is None or abs(d) < abs(best["distance"]):
                best = {"joint": name, "distance": d, "at": float(qs[i]), "sigma_min": sm}
        if best is not None:
            qs = q.copy()
            qs[i] = best["at"]
            best["kind"] = analyze(robot, qs, frame, rows, None, tol_).kind
        out.append(best or {"joint": name, "distance": None, "at": None, "sigma_min": None, "kind": None})
    return out


_MOVED_TO_SCAN = ("joint_sweep", "nearest_along_joints", "refine", "scan")


def __getattr__(name: str):
    """``jacserve.analysis.singularity.scan`` etc.: the search moved to :mod:`jacserve.analysis.scan`."""
    if name in _MOVED_TO_SCAN:
        from . import scan

        return getattr(scan, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
