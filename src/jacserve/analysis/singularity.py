r"""Singularity analysis: rank, measures, lost directions, null motions, and boundary vs interior.

The analysis uses the conventional form ``[v; w]`` (in {0}, or any frame {k} with
``expressed_in``) restricted to the chosen task rows; m rows, n joints.

* Measures of ``J`` itself, in its own units, from ``J = U diag(sigma) V^T``: ``det J`` (square
  only), manipulability ``w = prod(sigma_i)`` (``sqrt(det(J J^T))`` for m <= n, ``sqrt(det(J^T J))``
  for m > n), condition number ``sigma_max / sigma_min`` and its inverse; translation (v rows) and
  rotation (w rows) are also measured apart, since their units differ.
* Decisions on the dimensionless ``J_s = S_r J S_c`` (:mod:`jacserve.core.numerics`: linear rows
  over the arm's characteristic length L, prismatic columns times L), so that none depends on the
  unit of length: rank = number of scaled singular values above ``tol`` (default
  ``1e-8 * max(1, sigma_s,max)``), ``singular`` when rank < min(m, n); the lost task directions (left
  singular vectors of the vanishing scaled singular values) and the joint motions that move
  nothing (right singular vectors), mapped back to J's rows and joints.

Kind, by the second-order test (``docs/conventions.md``). Let ``x(q) = [p_0_n(q) - p_0_n(q*);
log(R_0_n(q) R_0_n(q*)^T)]`` (rotated into {k} at q*, rows selected, linear rows over L), so that
``dx/dq = J_s`` at the singular q* in the scaled joint coordinates. Along any joint motion with
tangent in the null space N, ``u^T x`` changes at second order by ``1/2 a^T (N^T H_u N) a`` where
``H_u`` is the Hessian of ``u^T x`` (central differences of forward kinematics). For a lost
direction u, a non-zero semidefinite form means the end effector can move along u one way only
(stretched out or folded back): a *workspace-boundary* singularity; u is then oriented (and
reported signed) so that +u is the way the end effector cannot go. An indefinite or zero form
means motion stays possible both ways (typically joint axes lining up): an *interior* one. Since
``x`` is taken relative to ``x(q*)`` and scaled by L, the verdict does not depend on where the
base is mounted nor on the unit of length.

Location, from the geometry of the singular configuration (:func:`locate`), the textbook cases.
Number the revolute joints that move the frame 1..n from the base; when n >= 5 the last three are
the *wrist* (w1, w2, w3), the joints before it the *arm*; the *shoulder point* S is the point of
the joint-2 axis nearest the joint-1 axis, the *wrist point* W the point of the w1 axis nearest
the w2 axis (the wrist centre of a spherical wrist, UR's wrist-2 origin) and the *wrist centre*
C the point of the w2 axis nearest the w3 axis (the same point for a spherical wrist; UR's
wrist-3 origin, Panda's joint-6 origin). Each test holds at q* and at none of three seeded random
configurations (so a property of the arm itself, e.g. an axis through S, never counts):

* ``wrist``: two wrist axes line up (a spherical wrist's joints 4 and 6 collinear; UR's wrist 1
  and wrist 3 parallel);
* ``elbow``: the arm is stretched out or folded back: ``|W - S|`` is stationary in an arm joint
  after joint 1 (``(W - S) . (z_e x (W - o_e)) = 0``), so that joint's motion along the arm is
  lost (a KR6-like arm with its elbow offset a3 an angle atan2(a3, d4) away from its nominal
  stretched pose);
* ``shoulder``: the wrist centre C on the joint-1 axis; with a shoulder offset (UR), on the
  plane through the joint-1 axis parallel to the joint-2 axis (the shoulder cylinder).

An arm with fewer than five moving joints has no wrist: W and C are the frame's origin, and the
elbow and shoulder tests apply (a planar arm stretched or folded is an ``elbow`` singularity).
Tested in that order; none holds (or a prismatic joint takes part): ``None``. The *dependent
joints*, reported beside it, are the smallest set of columns of ``J_s`` that is rank deficient
at q* (at the rank tolerance) but not at every q (three seeded random configurations).

Only the joints that can move the frame count (:meth:`~jacserve.model.tree.KinematicTree.moving_columns`):
on a tree, the m-vs-n case, the rank decision and the measures use that branch's columns.
Likewise the axis pairs reported as collinear or parallel are those that line up at q* and not at
every q (UR's shoulder-lift, elbow and wrist-1 axes are parallel everywhere: never reported).
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import numpy as np

from ..core import numerics
from ..core.conventions import Form, reference_point, select_rows
from ..core.numerics import case_of
from ..core.results import Direction, Ellipsoid, Measures, SecondOrder, SingularityResult
from ..core.spatial import log3
from ..kinematics.jacobian import jacobian_matrix, natural_frame

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.model import KinematicModel
    from ..kinematics.state import KinematicState

__all__ = ["HESSIAN_STEP", "LOCATIONS", "analyze", "case_of", "label", "locate", "location", "measures"]

HESSIAN_STEP = numerics.HESSIAN_STEP
#: The names :func:`location` gives a singularity.
LOCATIONS = ("shoulder", "elbow", "wrist")
_STRUCTURE_SAMPLES = 3  # random configurations a dependency must fail on to count as this q's
_MAX_SUBSET_JOINTS = 12  # the dependent-joint search enumerates subsets of at most this many joints
_GEOMETRY_TOL = 1e-6  # the location tests: sines of angles, and distances in units of L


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


def measures(J: np.ndarray, rows: tuple[str, ...], tol: float | None = None) -> Measures:
    """SVD measures and both manipulability ellipsoids of ``J`` (m×n), in J's own units.

    ``rank`` counts the singular values above ``tol`` (default: the rank tolerance of
    :mod:`jacserve.core.numerics` applied to J's own singular values).
    """
    U, s, _ = np.linalg.svd(J)
    k = min(J.shape)
    s = s[:k]
    smax = float(s[0]) if k else 0.0
    tol = numerics.rank_tolerance(smax) if tol is None else tol
    smin = float(s[-1]) if k else 0.0
    rank = int(np.sum(s > tol))
    # Rank deficient (at the tolerance): sigma_min is round-off, the condition number infinite.
    cond = np.inf if smin <= 0.0 or rank < k else smax / smin
    lengths = np.zeros(J.shape[0])
    lengths[:k] = s
    with np.errstate(divide="ignore"):
        force = np.where(lengths > 0, 1.0 / np.where(lengths > 0, lengths, 1.0), np.inf)
    return Measures(
        rows=rows,
        singular_values=s,
        rank=rank,
        manipulability=float(np.prod(s)),
        condition_number=float(cond),
        inverse_condition=0.0 if smax == 0 or rank < k else smin / smax,
        # Velocity ellipsoid {J q̇ : |q̇| <= 1}: axes u_i, semi-axes sigma_i (0 beyond rank n).
        velocity_ellipsoid=Ellipsoid(rows, U.T.copy(), lengths),
        # Force ellipsoid {F : |J^T F| <= 1}: the same axes, semi-axes 1/sigma_i.
        force_ellipsoid=Ellipsoid(rows, U.T.copy(), force),
    )


def _task_x(model: KinematicModel, frame: str, idx, R_k_0, T_star, row_scale):
    """``x(q)``: position and rotation vector relative to ``T_star``, in base axes (or {k}'s), scaled."""

    def x(q: np.ndarray) -> np.ndarray:
        T = model.state(q).pose(frame)
        X = np.r_[T.p - T_star.p, log3(T.R @ T_star.R.T)]
        if R_k_0 is not None:
            X = np.r_[R_k_0 @ X[:3], R_k_0 @ X[3:]]
        return X[idx] * row_scale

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


def _structure_samples(model: KinematicModel) -> np.ndarray:
    """The seeded random configurations that tell "here" from "everywhere"."""
    return model.random_configurations(_STRUCTURE_SAMPLES, np.random.default_rng(0))


def _axes(model: KinematicModel, q: np.ndarray, joints, tol: float = 1e-6):
    """Pairs of the given joints whose axes line up at ``q`` but not at every configuration.

    Returns the collinear pairs and the pairs that are parallel only; a pair that is parallel
    (or collinear) at every one of the seeded random configurations too is structural — UR's
    parallel shoulder, elbow and wrist-1 axes — and is not reported as the cause.
    """
    here = _axis_pairs(model, q, joints, tol)
    for other in _structure_samples(model):
        if not any(here):
            break
        there = _axis_pairs(model, other, joints, tol)
        seen = set(there[0]) | set(there[1])
        here = tuple(tuple(p for p in pairs if p not in seen) for pairs in here)
    return here


def _axis_pairs(model: KinematicModel, q: np.ndarray, joints, tol: float):
    """Pairs of the given joints whose axes are collinear, and pairs that are parallel only.

    Directions compare at ``tol`` [rad]; the distance between parallel lines at ``tol`` times L.
    """
    st = model.state(q)
    length = model.characteristic_length(None)
    lines = {}
    for j in model.joints:
        if j.name in joints:
            T = st.pose(j.child)  # joint frame = child link frame
            lines[j.name] = (T.R @ np.asarray(j.axis), T.p, j.type)
    collinear, parallel = [], []
    names = [n for n in model.joint_names if n in lines]
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            za, oa, ta = lines[a]
            zb, ob, tb = lines[b]
            if np.linalg.norm(np.cross(za, zb)) > tol:
                continue
            if "prismatic" in (ta, tb) or np.linalg.norm(np.cross(ob - oa, za)) > tol * length:
                parallel.append((a, b))
            else:
                collinear.append((a, b))
    return tuple(collinear), tuple(parallel)


class _Decomposition:
    """The scaled SVD of a task Jacobian: rank, lost directions and null motions, in J's terms."""

    def __init__(
        self, model: KinematicModel, J: np.ndarray, labels, frame: str, tol: float | None, cols
    ) -> None:
        self.scale = model.scaling(labels, frame)
        cols = list(cols)
        U, s_full, Vt_cols = np.linalg.svd(self.scale.matrix(J)[:, cols])  # the joints that move the frame
        m, n = J.shape
        Vt = np.zeros((len(cols), n))
        Vt[:, cols] = Vt_cols  # right singular vectors embedded back into all n joints
        k = min(m, len(cols))
        self.Js = self.scale.matrix(J)
        self.s = s_full[:k]
        self.tol = numerics.rank_tolerance(float(self.s[0]), tol)
        self.rank = int(np.sum(self.s > self.tol))
        lost_idx = [i for i in range(k) if self.s[i] <= self.tol]
        self.lost = tuple(
            Direction(u, labels, float(self.s[i]), label(u, labels))
            for i in lost_idx
            for u in [self.scale.task_direction(U[:, i])]
        )
        null_idx = lost_idx + list(range(k, len(cols)))  # vanishing singular values, then redundancy
        self.N_s = Vt[null_idx].T if null_idx else np.zeros((n, 0))  # in scaled joint coordinates
        self.null = tuple(
            Direction(v, model.joint_names, float(self.s[i]) if i < k else 0.0, label(v, model.joint_names))
            for i in null_idx
            for v in [self.scale.joint_motion(Vt[i])]
        )
        self.lost_scaled = tuple(U[:, i] for i in lost_idx)  # u_s, for the second-order test


def _second_order(model: KinematicModel, st: KinematicState, frame, idx, natural, dec: _Decomposition):
    """The kind (``boundary``/``interior``), the per-direction records and the oriented lost directions."""
    R_k_0 = None if natural == model.base_frame else st.pose(natural).R.T
    x = _task_x(model, frame, list(idx), R_k_0, st.pose(frame), dec.scale.rows)
    q = np.asarray(st.q, dtype=float)
    # Steps in scaled joint coordinates q_s = S_c^-1 q: a prismatic joint steps L·h [m].
    H = _hessians(lambda qs: x(q + dec.scale.cols * (qs - q)), q, dec.N_s)
    eta = numerics.CURVATURE_RTOL
    records, one_sided, oriented = [], False, []
    for d, u_s in zip(dec.lost, dec.lost_scaled):
        Q = np.einsum("i,iab->ab", u_s, H)
        eig = np.linalg.eigvalsh(0.5 * (Q + Q.T)) if Q.size else np.zeros(0)
        if eig.size == 0 or np.max(np.abs(eig)) <= eta:
            verdict = "zero"
        elif np.all(eig >= -eta) or np.all(eig <= eta):
            verdict, one_sided = "semidefinite", True
            vector = -d.vector if np.all(eig >= -eta) else d.vector  # +u: the way the tip cannot go
            if np.all(eig >= -eta):
                eig = -eig[::-1]
            d = Direction(vector, d.labels, d.sigma, label(vector, d.labels, signed=True))
        else:
            verdict = "indefinite"
        oriented.append(d)
        records.append(SecondOrder(d.text, eig, verdict))
    return ("boundary" if one_sided else "interior"), tuple(records), tuple(oriented)


def analyze(
    model: KinematicModel,
    q: np.ndarray,
    frame: str,
    rows=None,
    expressed_in: str | None = None,
    tol: float | None = None,
) -> SingularityResult:
    """The singularity report of ``frame`` at ``q`` for the chosen rows (conventional form)."""
    natural = natural_frame(Form.CONVENTIONAL, frame, model.base_frame, expressed_in)
    idx, labels = select_rows(rows, Form.CONVENTIONAL)
    st = model.state(q)
    J = jacobian_matrix(st, frame, Form.CONVENTIONAL, expressed_in)[list(idx)]
    m = J.shape[0]
    # On a tree: the frame's branch only (a frame no joint moves, e.g. the base: every column).
    cols = list(model.moving_columns(frame)) or list(range(model.n))
    n = len(cols)
    dec = _Decomposition(model, J, labels, frame, tol, cols)
    singular = dec.rank < min(m, n)
    allm = measures(J[:, cols], labels)

    def block(names):
        sel = [i for i, lab in enumerate(labels) if lab in names]
        return measures(J[sel][:, cols], tuple(labels[i] for i in sel)) if sel else None

    kind, second, lost, collinear, parallel, notes = None, (), dec.lost, (), (), []
    where, dependent = None, ()
    if singular:
        kind, second, lost = _second_order(model, st, frame, idx, natural, dec)
        if kind == "interior":  # name the axes that line up: the usual cause of an interior singularity
            moving = {model.joint_names[i] for d in dec.null for i in np.flatnonzero(np.abs(d.vector) > 0.05)}
            collinear, parallel = _axes(model, np.asarray(q, dtype=float), moving)
        if collinear:
            notes.append("collinear joint axes: " + "; ".join(f"{a} and {b}" for a, b in collinear))
        dependent = dependent_joints(model, frame, list(idx), expressed_in, dec, cols)
        where = locate(model, np.asarray(q, dtype=float), frame)
    # At a singularity (rank decided on J_s) J's own sigma_min is round-off: the condition is inf.
    condition = np.inf if singular else allm.condition_number
    return SingularityResult(
        rank=dec.rank,
        singular=singular,
        kind=kind,
        singular_values=allm.singular_values,
        det=float(np.linalg.det(J[:, cols])) if m == n else None,
        manipulability=allm.manipulability,
        condition_number=float(condition),
        inverse_condition=0.0 if singular else allm.inverse_condition,
        case=case_of(m, n),
        tolerance=float(dec.tol),
        rows=labels,
        joints=model.joint_names,
        frame=frame,
        expressed_in=natural,
        q=np.array(q, dtype=float),
        form=Form.CONVENTIONAL.value,
        reference_point=reference_point(Form.CONVENTIONAL, frame, model.base_frame),
        lost_directions=lost,
        null_motions=dec.null,
        second_order=second,
        collinear_axes=collinear,
        parallel_axes=parallel,
        translation=block(("vx", "vy", "vz")),
        rotation=block(("wx", "wy", "wz")),
        velocity_ellipsoid=allm.velocity_ellipsoid,
        force_ellipsoid=allm.force_ellipsoid,
        notes=tuple(notes),
        model=model.name,
        length_scale=dec.scale.length,
        scaled_singular_values=dec.s,
        location=where,
        dependent_joints=tuple(model.joint_names[i] for i in dependent),
        moving_joints=tuple(model.joint_names[i] for i in cols),
    )


def dependent_joints(model: KinematicModel, frame: str, idx, expressed_in, dec, cols) -> tuple[int, ...]:
    """The smallest set of columns of ``J_s`` (of ``cols``) dependent at q but not at every q.

    Subsets are tried by size; a rank-deficient one (smallest scaled singular value at most the
    rank tolerance) counts only if it has full column rank at one of the seeded random
    configurations. Returns the column indices, or ``()`` (none found, or too many joints).
    """
    if len(cols) > _MAX_SUBSET_JOINTS:
        return ()
    others = None
    for size in range(1, len(cols) + 1):
        for subset in itertools.combinations(cols, size):
            sub = list(subset)
            if np.linalg.svd(dec.Js[:, sub], compute_uv=False)[-1] > dec.tol:
                continue
            if others is None:  # J_s at the random configurations, computed once on first need
                others = [
                    dec.scale.matrix(
                        jacobian_matrix(model.state(x), frame, Form.CONVENTIONAL, expressed_in)[idx]
                    )
                    for x in _structure_samples(model)
                ]
            if any(np.linalg.svd(J[:, sub], compute_uv=False)[-1] > dec.tol for J in others):
                return subset
    return ()


def location(positions, n: int) -> str | None:
    """The earlier rule, by the dependent joints' positions (0-based, of n); kept for callers.

    Joint 1 with a wrist (n >= 5) is the shoulder; two of the last three joints the wrist;
    anything else the elbow. It names only the UR arms' singularities right (a stretched elbow
    with a spherical wrist comes out ``wrist``): :func:`analyze` uses :func:`locate`.
    """
    positions = set(positions)
    if not positions:
        return None
    wrist = set(range(n - 3, n)) if n >= 5 else set()
    if 0 in positions and wrist:
        return "shoulder"
    if len(positions & wrist) >= 2:
        return "wrist"
    return "elbow"


class _Lines:
    """The axis lines of the revolute joints that move a frame, at one configuration, in {0}."""

    def __init__(self, model: KinematicModel, q: np.ndarray, frame: str, names) -> None:
        st = model.state(q)
        specs = {j.name: j for j in model.joints}
        self.z, self.o = [], []
        for name in names:
            T = st.pose(specs[name].child)  # joint frame = child link frame
            self.z.append(T.R @ np.asarray(specs[name].axis, dtype=float))
            self.o.append(T.p)
        self.tip = st.pose(frame).p

    def nearest(self, i: int, k: int) -> np.ndarray:
        """The point of axis ``i`` nearest axis ``k`` (its origin when the two are parallel) [m]."""
        zi, zk, d = self.z[i], self.z[k], self.o[k] - self.o[i]
        c = float(zi @ zk)
        if 1.0 - c * c < _GEOMETRY_TOL**2:
            return self.o[i]
        return self.o[i] + zi * float((d @ zi - c * (d @ zk)) / (1.0 - c * c))


def _tests(lines: _Lines, n: int, length: float) -> dict[str, list[float]]:
    """The location tests' values at one configuration (dimensionless; zero where one holds).

    ``wrist``: the sines between wrist axes; ``elbow``: for each arm joint after joint 1, the
    sine of the angle between ``W - S`` and the plane normal to that joint's motion of W;
    ``shoulder``: the wrist centre's distance (over L) from the joint-1 axis, or from the plane
    through it parallel to the joint-2 axis. See the module docstring.
    """
    z, o = lines.z, lines.o
    wrist = list(range(n - 3, n)) if n >= 5 else []
    if wrist:
        S, W, C = lines.nearest(1, 0), lines.nearest(wrist[0], wrist[1]), lines.nearest(wrist[1], wrist[2])
    else:
        S = lines.nearest(0, 1) if n > 1 else o[0]
        W = C = lines.tip
    out: dict[str, list[float]] = {"wrist": [], "elbow": [], "shoulder": []}
    for a, b in itertools.combinations(wrist, 2):
        out["wrist"].append(float(np.linalg.norm(np.cross(z[a], z[b]))))
    for e in range(1, wrist[0] if wrist else n):
        motion = np.cross(z[e], W - o[e])  # W's velocity per unit rate of joint e [m/rad]
        scale = np.linalg.norm(W - S) * np.linalg.norm(motion)
        out["elbow"].append(float((W - S) @ motion / scale) if scale > _GEOMETRY_TOL * length**2 else np.inf)
    if n > 1 and np.linalg.norm(np.cross(z[0], z[1])) > _GEOMETRY_TOL:
        normal = np.cross(z[0], z[1])  # the plane through the joint-1 axis parallel to joint 2's
        out["shoulder"].append(float((C - o[0]) @ normal / np.linalg.norm(normal)) / length)
    else:
        out["shoulder"].append(float(np.linalg.norm(np.cross(C - o[0], z[0]))) / length)
    return out


def locate(model: KinematicModel, q: np.ndarray, frame: str) -> str | None:
    """``wrist``, ``elbow`` or ``shoulder``: the textbook singularity at ``q``, from its geometry.

    The tests and their order are the module docstring's; a test counts where it holds at ``q``
    (within 1e-6) and at none of the seeded random configurations. ``None`` when none does, or
    when a prismatic joint moves the frame (the textbook cases are of revolute arms).
    """
    cols = list(model.moving_columns(frame)) or list(range(model.n))
    names = [model.joint_names[i] for i in cols]
    types = {j.name: j.type for j in model.joints}
    if any(types[name] == "prismatic" for name in names):
        return None
    length = model.characteristic_length(None)
    here, *elsewhere = (
        _tests(_Lines(model, x, frame, names), len(names), length) for x in (q, *_structure_samples(model))
    )
    for where in ("wrist", "elbow", "shoulder"):
        for k, value in enumerate(here[where]):
            if abs(value) <= _GEOMETRY_TOL and all(abs(t[where][k]) > _GEOMETRY_TOL for t in elsewhere):
                return where
    return None
