"""The geometry of the arm at q that every drawing shows: links, joint axes, frames, ellipsoids.

:func:`arm_scene` computes, once, what the report's static drawing (:mod:`jacserve.present.plots`),
its interactive 3D view and ``jacserve view`` (:mod:`jacserve.present.view3d`) draw, so that all of
them show the same numbers at the same scale. Everything is in the base frame {0} [m].

The ellipsoids are those of the translational task rows (``vx``, ``vy``, ``vz`` among the task rows;
all three when the task has none) of the conventional Jacobian ``J_v`` (origin of {n}, base axes):

* velocity ellipsoid ``{J_v q̇ : |q̇| ≤ 1}``: semi-axes ``σ_i u_i`` [m/s per rad/s];
* force ellipsoid ``{f : |J_vᵀ f| ≤ 1}``: semi-axes ``u_i / σ_i`` [N per N·m];

with ``J_v = U Σ Vᵀ``. Both are drawn at ONE scale ``scale`` [m drawn per unit], chosen so that the
largest velocity semi-axis ``σ_1`` and the force semi-axis ``1/σ_1`` along the same direction are
at most a quarter of the arm's reach; a force semi-axis longer than :data:`CLIP` reaches is drawn
clipped and reported so (:meth:`ArmScene.force_label`): "clipped (longer than N m)" for a long but
bounded one, "unbounded" only where a semi-axis is infinite (σ_i = 0 at a singularity).

With ``meshes`` (:func:`jacserve.present.meshes.arm_meshes`), the scene also holds the links' meshes
placed at q (:attr:`ArmScene.meshes`, in {0}).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..analysis.singularity import analyze as singularity_analysis
from ..core.conventions import Form
from ..kinematics.jacobian import jacobian_matrix

if TYPE_CHECKING:  # pragma: no cover
    from ..core.results import SingularityResult
    from ..kinematics.model import KinematicModel
    from .meshes import ArmMeshes, PlacedMesh

__all__ = ["CLIP", "ArmScene", "Ellipsoid3", "arm_scene"]

#: Largest drawn force semi-axis, in reaches (the force ellipsoid is unbounded at a singularity).
CLIP = 1.5
_TRANSLATION = ("vx", "vy", "vz")
_AXIS_LENGTH = 0.12  # drawn joint-axis half-length and frame-triad length, in reaches
_PART = 0.05  # a lost direction's translation or rotation part shorter than this is not drawn
_ZERO = 1e-12  # a singular value below this [m/rad] is zero: its force semi-axis is unbounded


@dataclass(frozen=True)
class Ellipsoid3:
    """An ellipsoid at the tip, in base axes.

    Attributes:
        axes: ``(3, k)`` semi-axes in SI units (column i: unit direction times length), unscaled;
            an unbounded semi-axis has length ``inf`` along its unit direction.
        directions: ``(3, k)`` unit directions of the semi-axes.
        lengths: ``(k,)`` semi-axis lengths in SI units (``inf``: unbounded).
        unit: the unit of ``lengths`` (``m/s per rad/s`` or ``N per N·m``).
    """

    axes: np.ndarray
    directions: np.ndarray
    lengths: np.ndarray
    unit: str

    def drawn(self, scale: float, clip: float) -> np.ndarray:
        """``(3, k)`` semi-axes as drawn [m]: times ``scale``, each at most ``clip`` long."""
        length = np.minimum(self.lengths * scale, clip)
        return self.directions * length


@dataclass(frozen=True)
class ArmScene:
    """The arm at q, in base coordinates {0} [m], ready to draw.

    Attributes:
        model: the model's name; ``frame`` the end-effector frame {n}; ``base`` {0}'s name.
        q: the configuration [rad or m].
        links: ``(k, 3)`` origins of the links from the base to the frame's link, then {n}'s origin.
        link_names: the name of each point of ``links``.
        joint_names, joint_origins, joint_axes: the moving joints of the chain, their frame origins
            ``o_i`` ``(j, 3)`` and unit axes ``z_i`` ``(j, 3)`` in {0}; ``joint_types`` their types.
        R_0_n, p_0_n: the pose of the end-effector frame {n} in {0} (3×3, [m]).
        rows: the translational task rows of the ellipsoids.
        velocity, force: the two ellipsoids; ``scale`` [m drawn per unit] the one scale of both.
        reach: the arm's size [m] (largest distance of a chain origin from the base), for drawing.
        clipped: whether a force semi-axis was drawn clipped (unbounded or too long).
        singularity: the singularity report at q (task rows of the analysis).
        lost, lost_rotation: the first lost task direction's translation part and rotation part
            (each normalised, base axes), or ``None`` where that part is below :data:`_PART`.
        meshes: the links' meshes at q in {0} (empty: sticks only).
        unbounded: whether a force semi-axis is infinite (σ_i = 0).
    """

    model: str
    frame: str
    base: str
    q: np.ndarray
    links: np.ndarray
    link_names: tuple[str, ...]
    joint_names: tuple[str, ...]
    joint_types: tuple[str, ...]
    joint_origins: np.ndarray
    joint_axes: np.ndarray
    R_0_n: np.ndarray
    p_0_n: np.ndarray
    rows: tuple[str, ...]
    velocity: Ellipsoid3
    force: Ellipsoid3
    scale: float
    reach: float
    clipped: bool
    singularity: SingularityResult
    lost: np.ndarray | None
    lost_rotation: np.ndarray | None
    meshes: tuple[PlacedMesh, ...] = ()
    unbounded: bool = False

    @property
    def axis_length(self) -> float:
        """Drawn joint-axis half-length and frame-triad length [m]."""
        return _AXIS_LENGTH * self.reach

    @property
    def clip(self) -> float:
        """Largest drawn semi-axis [m]."""
        return CLIP * self.reach

    def force_label(self) -> str:
        """The force ellipsoid's name as drawn.

        "unbounded" where a semi-axis is infinite, else "clipped (longer than N m)" where one is too
        long to draw (N: the drawn limit :attr:`clip` [m]).
        """
        if self.unbounded:
            return f"force ellipsoid (unbounded; drawn clipped at {self.clip:.2g} m)"
        if self.clipped:
            return f"force ellipsoid, clipped (longer than {self.clip:.2g} m)"
        return "force ellipsoid"

    def scale_text(self) -> str:
        """The one scale of both ellipsoids, in words."""
        return f"1 m/s per rad/s = 1 N per N·m = {self.scale:.3g} m drawn"


def _ellipsoids(J_v: np.ndarray, rows: tuple[str, ...]) -> tuple[Ellipsoid3, Ellipsoid3]:
    """Velocity and force ellipsoids of the translational rows ``J_v`` (rows named ``rows``)."""
    U, s, _ = np.linalg.svd(J_v)
    k = len(rows)
    s = np.r_[s, np.zeros(k - len(s))]  # fewer joints than rows: the missing σ are zero
    # The rows may be a subset of vx, vy, vz: embed U's columns in base xyz coordinates.
    directions = np.zeros((3, k))
    for r, label in enumerate(rows):
        directions[_TRANSLATION.index(label)] = U[r]
    inverse = np.where(s > _ZERO, 1.0 / np.where(s > _ZERO, s, 1.0), np.inf)
    velocity = Ellipsoid3(directions * s, directions, s, "m/s per rad/s")
    with np.errstate(invalid="ignore"):
        force_axes = np.where(directions != 0.0, directions * inverse, 0.0)  # inf along u_i, 0 elsewhere
    force = Ellipsoid3(force_axes, directions, inverse, "N per N·m")
    return velocity, force


def arm_scene(
    model: KinematicModel, q: np.ndarray, frame: str, rows=None, meshes: ArmMeshes | None = None
) -> ArmScene:
    """The geometry of the arm at ``q`` (see the module docstring).

    Args:
        model: the model.
        q: joint positions [rad or m].
        frame: the end-effector frame {n}.
        rows: the task rows of the analysis (default: the model's default rows).
        meshes: the links' meshes to place at q (``None``: sticks only).
    """
    q = np.asarray(q, dtype=float)
    rows = model.default_rows if rows is None else rows
    st = model.state(q)
    chain = model.chain(frame)
    names = [*chain, frame] if frame != chain[-1] else list(chain)
    links = np.array([st.pose(name).p for name in names])
    moving = {j.child: j for j in model.joints}
    chain_joints = [moving[link] for link in chain if link in moving]
    # z_i in {0}: the joint axis (given in the joint frame = the child link's frame) rotated by R_0_child.
    origins = np.array([st.pose(j.child).p for j in chain_joints]).reshape(-1, 3)
    axes = np.array([st.pose(j.child).R @ np.asarray(j.axis, dtype=float) for j in chain_joints]).reshape(
        -1, 3
    )
    tip = st.pose(frame)
    sing = singularity_analysis(model, q, frame, rows)
    trans = tuple(r for r in sing.rows if r in _TRANSLATION) or _TRANSLATION
    J = jacobian_matrix(st, frame, Form.CONVENTIONAL)  # rows vx vy vz wx wy wz, origin of {n}, base axes
    J_v = J[[_TRANSLATION.index(r) for r in trans]]
    velocity, force = _ellipsoids(J_v, trans)
    reach = float(np.max(np.linalg.norm(links - links[0], axis=1))) or 1.0
    # One scale for both: the largest velocity semi-axis σ_1 and the force semi-axis 1/σ_1 along the
    # same direction u_1 are both at most a quarter reach; the other force semi-axes may be longer.
    sigma_1 = float(np.max(velocity.lengths))
    scale = 0.25 * reach / max(sigma_1, 1.0 / sigma_1 if sigma_1 > _ZERO else 1.0, 1e-12)
    clipped = bool(np.any(force.lengths * scale > CLIP * reach))
    lost_v, lost_w = _lost(sing)
    return ArmScene(
        model=model.name,
        frame=frame,
        base=model.base_frame,
        q=q,
        links=links,
        link_names=tuple(names),
        joint_names=tuple(j.name for j in chain_joints),
        joint_types=tuple(j.type for j in chain_joints),
        joint_origins=origins,
        joint_axes=axes,
        R_0_n=tip.R,
        p_0_n=tip.p,
        rows=trans,
        velocity=velocity,
        force=force,
        scale=scale,
        reach=reach,
        clipped=clipped,
        singularity=sing,
        lost=lost_v,
        lost_rotation=lost_w,
        meshes=meshes.placed(st) if meshes is not None else (),
        unbounded=bool(np.any(np.isinf(force.lengths))),
    )


def _lost(sing: SingularityResult) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The first lost task direction's translation and rotation parts, each normalised (``None``: absent)."""
    if not sing.lost_directions:
        return None, None
    d = sing.lost_directions[0]
    parts = {"v": np.zeros(3), "w": np.zeros(3)}
    for label, x in zip(d.labels, d.vector):
        parts[label[0]]["xyz".index(label[1])] = x  # labels vx … wz: the block, then the base axis
    out = []
    for v in (parts["v"], parts["w"]):
        size = float(np.linalg.norm(v))
        out.append(v / size if size > _PART else None)
    return out[0], out[1]
