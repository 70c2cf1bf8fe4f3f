r"""Frame velocities through Pinocchio: ``forwardKinematics(q, q̇)`` and ``getFrameVelocity``.

The velocity of a frame's origin and its angular velocity, as Craig's outward iteration gives
them: ``^i v_i`` and ``^i ω_i`` in the frame's own axes (Pinocchio's ``LOCAL``), and the same two
vectors in base axes (``LOCAL_WORLD_ALIGNED``). They run on the calling thread's scratch
``pin.Data`` (:meth:`KinematicModel.data <jacserve.kinematics.model.KinematicModel.data>`), never on
a :class:`~.state.KinematicState`'s own.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:  # pragma: no cover
    from .state import KinematicState

__all__ = ["FrameVelocity", "frame_velocities"]


class FrameVelocity(NamedTuple):
    """The velocity of one frame's origin [m/s] and its angular velocity [rad/s].

    Attributes:
        v: ``^i v_i``, in the frame's own axes.
        w: ``^i ω_i``, in the frame's own axes.
        v_base: the same ``v``, in base axes.
        w_base: the same ``ω``, in base axes.
    """

    v: np.ndarray
    w: np.ndarray
    v_base: np.ndarray
    w_base: np.ndarray


def frame_velocities(state: KinematicState, qdot: np.ndarray, frames: Iterable[str]) -> list[FrameVelocity]:
    """The :class:`FrameVelocity` of each of ``frames`` at the state's q and the joint rates ``qdot``.

    Args:
        state: kinematics at q.
        qdot: joint rates [rad/s or m/s], one per joint.
        frames: frame names, checked.
    """
    model = state.model
    pm, data = model.model, model.data()
    pin.forwardKinematics(pm, data, state.q_pin, np.asarray(qdot, dtype=float))  # data.oMi and data.v
    out = []
    for name in frames:
        fid = model.frame_id(name)
        local = pin.getFrameVelocity(pm, data, fid, pin.LOCAL)  # [v; w] in the frame's own axes
        aligned = pin.getFrameVelocity(pm, data, fid, pin.LOCAL_WORLD_ALIGNED)  # the same, base axes
        out.append(
            FrameVelocity(
                local.linear.copy(), local.angular.copy(), aligned.linear.copy(), aligned.angular.copy()
            )
        )
    return out
