"""The Pinocchio model of a canonical URDF: the kinematic tree with Pinocchio attached.

:class:`KinematicModel` is a :class:`~jacserve.model.tree.KinematicTree` (joints, frames, limits,
configuration checks) plus what Pinocchio needs, built once from the canonical text:

* ``model``: the ``pin.Model`` (never modified after loading) and a gravity-free copy for statics;
* frame ids: each frame name of the tree mapped to its Pinocchio frame (a link's frame wins over a
  same-named joint frame);
* the one conversion of the public ``q`` (one value per joint variable) to Pinocchio's ``q``
  (a continuous joint stores ``(cos, sin)`` of its angle): :meth:`KinematicModel.to_pinocchio`;
* a ``pin.Data`` per thread (:meth:`KinematicModel.data`: never shared across threads);
* the batched kernels' chain plans, each built on first use.

The independent native model of the same text is not built here (kinematics/ never imports
:mod:`jacserve.native`): ``Robot.native`` and :func:`jacserve.verify.reference.native_model` give it.
"""

from __future__ import annotations

import math
import threading
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..core.conventions import LINEAR_FIRST
from ..core.errors import URDFError
from ..model.tree import KinematicTree
from ..model.urdf import CanonicalURDF
from .state import KinematicState

__all__ = ["KinematicModel"]

_FLOAT64 = np.dtype(np.float64)
_FRAME_TYPES = {pin.FrameType.BODY: 0, pin.FrameType.FIXED_JOINT: 1, pin.FrameType.JOINT: 2}


class KinematicModel(KinematicTree):
    """A fixed-base URDF arm on Pinocchio (see the module docstring).

    Attributes:
        model: the Pinocchio model.
    """

    def __init__(
        self,
        urdf: CanonicalURDF,
        *,
        name: str | None = None,
        default_frame: str | None = None,
        source: Path | None = None,
        default_rows: str | None = None,
    ) -> None:
        super().__init__(
            urdf, name=name, default_frame=default_frame, source=source, default_rows=default_rows
        )
        self.model = _build(urdf)
        self._gravity_free: pin.Model | None = None
        self._map_joints()
        self._fids = self._frame_ids()
        self._local = threading.local()
        self._plans: dict = {}  # frame -> kinematics.fast.ChainPlan, built on first use
        self._moving_rows: dict[str, tuple[str, ...]] = {}  # frame -> the rows its joints move

    def _map_joints(self) -> None:
        """Map each column to Pinocchio's q/v indices and verify both agree on the joint order."""
        m = self.model
        pin_joints = [(m.names[i], m.joints[i]) for i in range(1, m.njoints) if m.joints[i].nv > 0]
        names = [n for n, _ in pin_joints]
        if names != list(self.joint_names):  # pragma: no cover - a canonicalisation bug
            raise URDFError(f"joint order mismatch between URDF and Pinocchio: {names}")
        idx_q = np.asarray([jm.idx_q for _, jm in pin_joints])
        nq = np.asarray([jm.nq for _, jm in pin_joints])
        if [jm.idx_v for _, jm in pin_joints] != list(range(len(names))) or m.nv != len(names):
            raise URDFError("unexpected Pinocchio velocity layout")  # pragma: no cover
        one = nq == 1
        self._single_cols, self._single_q = np.flatnonzero(one), idx_q[one]
        self._circle_cols, self._circle_q = np.flatnonzero(~one), idx_q[~one]  # continuous: (cos, sin)
        # Public q is Pinocchio's q as it is when every joint has one q entry, in column order.
        self._q_is_pin = bool(m.nq == len(idx_q) and np.array_equal(idx_q, np.arange(len(idx_q))))

    def _frame_ids(self) -> dict[str, int]:
        """Frame name -> Pinocchio frame id; a link's frame wins over a same-named joint frame."""
        best: dict[str, tuple[int, int]] = {}
        for fid, frame in enumerate(self.model.frames):
            if frame.name == "universe" or frame.type not in _FRAME_TYPES:
                continue
            r = _FRAME_TYPES[frame.type]
            if frame.name not in best or r < best[frame.name][0]:
                best[frame.name] = (r, fid)
        if set(best) != set(self.frames):  # pragma: no cover - a canonicalisation bug
            raise URDFError("the frames Pinocchio built differ from the URDF's links and joints")
        return {name: fid for name, (_, fid) in best.items()}

    # ------------------------------------------------------------------ Pinocchio handles
    def frame_id(self, frame: str) -> int:
        """Pinocchio frame id of ``frame``; :class:`~jacserve.core.errors.FrameError` listing the names."""
        try:
            return self._fids[frame]
        except (KeyError, TypeError):
            return self._fids[self.require_frame(frame)]  # ``Tool0`` -> ``tool0``, or a FrameError

    def data(self) -> pin.Data:
        """The calling thread's scratch Pinocchio Data (never shared across threads).

        Every call that uses it computes there what it reads (a single Jacobian, a batch loop, J̇,
        frame velocities, the RNEA), so nothing is left in it from one call to the next; a
        :class:`KinematicState` keeps its own Data, which nothing writes after it is built.
        """
        data = getattr(self._local, "data", None)
        if data is None:
            data = self._local.data = self.model.createData()
        return data

    def rigidly_attached(self, frame_a: str, frame_b: str) -> bool:
        """Whether two frames are on one rigid body (carried by the same Pinocchio joint)."""
        frames = self.model.frames
        return frames[self.frame_id(frame_a)].parentJoint == frames[self.frame_id(frame_b)].parentJoint

    @property
    def gravity_free(self) -> pin.Model:
        """A copy of the model with gravity off (statics: ``tau = J^T F`` alone)."""
        if self._gravity_free is None:
            model = self.model.copy()
            model.gravity = pin.Motion.Zero()
            self._gravity_free = model
        return self._gravity_free

    @property
    def q_is_pinocchio(self) -> bool:
        """Whether the public q is Pinocchio's q as it is (no continuous joint)."""
        return self._q_is_pin

    def to_pinocchio(self, q: np.ndarray) -> np.ndarray:
        """Public ``q`` (n,) or (N, n) to Pinocchio's ``q`` (nq,) or (N, nq)."""
        q = np.asarray(q, dtype=float)
        out = np.zeros(q.shape[:-1] + (self.model.nq,))
        out[..., self._single_q] = q[..., self._single_cols]
        angles = q[..., self._circle_cols]
        out[..., self._circle_q] = np.cos(angles)  # continuous joint: (cos, sin) of its angle
        out[..., self._circle_q + 1] = np.sin(angles)
        return out

    def q_pin(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's q for a checked public q (itself when no joint needs converting)."""
        return q if self._q_is_pin else self.to_pinocchio(q)

    # ------------------------------------------------------------------ checked inputs, fast
    def quick_configurations(self, Q) -> np.ndarray:
        """:meth:`configurations`, not copying ``Q`` when it is a finite float64 ``(N, n)`` array."""
        if type(Q) is np.ndarray and Q.dtype is _FLOAT64 and Q.ndim == 2 and Q.shape[1] == self.n:
            # A finite sum means every value is finite (NaN or inf anywhere makes it NaN or inf); one
            # pass, no temporary. A sum that overflows (huge finite values) takes the full check.
            with np.errstate(over="ignore", invalid="ignore"):
                total = Q.sum()
            if math.isfinite(total):
                return Q  # read only, never written
        return self.configurations(Q)

    def shaped_configurations(self, Q) -> tuple[np.ndarray, bool]:
        """``Q`` as a float64 ``(N, n)`` batch, and whether it was checked finite.

        A float64 ``(N, n)`` array is taken as it is, unchecked (``False``): the batched kernel
        checks its values on the way (:func:`jacserve.kinematics.fast.jacobians`), without a pass
        of its own over ``Q``. Anything else goes through :meth:`configurations` (``True``).
        """
        if type(Q) is np.ndarray and Q.dtype is _FLOAT64 and Q.ndim == 2 and Q.shape[1] == self.n:
            return Q, False
        return self.configurations(Q), True

    # ------------------------------------------------------------------ kinematics
    def state(self, q) -> KinematicState:
        """Kinematics at ``q``, computed once (joint Jacobians and every frame placement)."""
        return KinematicState(self, self.configuration(q))

    def pose(self, q, frame: str | None = None):
        """``T_0_frame``: pose of ``frame`` at ``q`` (a :class:`~jacserve.core.spatial.Pose`)."""
        return self.state(q).pose(self.resolve_frame(frame))

    def chain_plan(self, frame: str):
        """The batched kernels' :class:`~jacserve.kinematics.fast.ChainPlan` of ``frame`` (built once)."""
        plan = self._plans.get(frame)
        if plan is None:
            from .fast import build_plan

            plan = self._plans[frame] = build_plan(self, frame)
        return plan

    def moving_rows(self, frame: str) -> tuple[str, ...]:
        """The rows of the conventional Jacobian ``J_0`` of ``frame`` that some joint moves (once per frame).

        Decided from the structure, not by sampling Jacobians: the joint axes and origins on the
        frame's chain, at one seeded random configuration, in base axes. A revolute joint's column
        is ``[z x (p - o); z]`` (``o`` on its axis, ``p`` the frame's origin), a prismatic joint's
        ``[z; 0]``; a row moves when some column's entry is above 1e-12 (times L [m] for the v
        rows). Rotations about axes parallel to one base direction keep every later such axis
        parallel to it, so an arm whose revolute axes are all along base z and whose prismatic
        axes are normal to it moves ``vx, vy, wz`` only at every q: the planar arms. An entry that
        is non-zero somewhere (an analytic function of q) is non-zero at almost every q, so the
        random configuration sees every row that moves. Returns the labels in ``vx..wz`` order.
        """
        frame = self.require_frame(frame)
        rows = self._moving_rows.get(frame)
        if rows is None:
            rows = self._moving_rows[frame] = self._rows_moved(frame)
        return rows

    def _rows_moved(self, frame: str) -> tuple[str, ...]:
        """:meth:`moving_rows`, computed."""
        st = self.state(self.random_configurations(1, np.random.default_rng(0))[0])
        p = st.pose(frame).p  # the frame's origin in {0} [m]
        tol = np.r_[np.full(3, 1e-12 * max(1.0, self.characteristic_length(None))), np.full(3, 1e-12)]
        moved = np.zeros(6, dtype=bool)
        for joint in self.chain_joints(frame):
            if not joint.moving:
                continue
            T = st.pose(joint.child)  # the joint frame = its child link's frame, axis in its axes
            z = T.R @ np.asarray(joint.axis, dtype=float)  # the axis in {0}
            column = np.r_[z, 0, 0, 0] if joint.type == "prismatic" else np.r_[np.cross(z, p - T.p), z]
            moved |= np.abs(column) > tol
        return tuple(label for label, k in zip(LINEAR_FIRST, moved) if k)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, n={self.n}, default_frame={self.default_frame!r})"

    def __reduce__(self):
        """Pickled and copied as its canonical URDF and options; unpickling builds it anew.

        (Its Pinocchio model and each thread's ``Data`` are rebuilt, never pickled; locked joints are
        fixed joints of the canonical URDF.)
        """
        options = {
            "name": self.name,
            "default_frame": self.default_frame,
            "source": self.source,
            "default_rows": self.default_rows,
        }
        return _rebuilt, (type(self), self.urdf, options)


def _rebuilt(cls: type[KinematicModel], urdf: CanonicalURDF, options: dict) -> KinematicModel:
    """A model of class ``cls`` built anew from its canonical URDF and options (unpickling)."""
    return cls(urdf, **options)


def _build(urdf: CanonicalURDF) -> pin.Model:
    """Pinocchio's model of ``urdf``, its mimic joints Pinocchio's mimic joints; ``URDFError`` saying why not.

    ``mimic=True`` is passed only when a joint mimics another: Pinocchio 3.4's parser has no ``mimic``
    argument (3.7 and later have), so a model without mimic joints builds there too.
    """
    mimics = [j.name for j in urdf.joints if j.mimic is not None]
    try:
        return pin.buildModelFromXML(urdf.xml, mimic=True) if mimics else pin.buildModelFromXML(urdf.xml)
    except TypeError as exc:  # Boost.Python's ArgumentError: no such signature in this Pinocchio
        if not mimics or "mimic" in (pin.buildModelFromXML.__doc__ or ""):
            raise URDFError(f"Pinocchio could not build the model: {exc}") from None
        raise URDFError(
            f"this Pinocchio ({pin.__version__}) cannot build mimic joints ({', '.join(mimics)}): its URDF "
            "parser has no mimic argument; use pin 3.7 or later"
        ) from None
    except Exception as exc:  # Pinocchio's parser errors come as RuntimeError/ValueError
        raise URDFError(f"Pinocchio could not build the model: {exc}") from None
