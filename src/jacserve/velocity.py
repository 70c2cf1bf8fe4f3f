"""The direct velocity problem through Pinocchio: end-effector twist and every link's velocity.

``twist = J(q) q̇`` in the chosen form (:mod:`jacserve.forms`). Each link on the chain from
the base to the end-effector frame also gets its own velocity, as Craig's outward iteration
gives it: ``^i v_i`` (linear velocity of the link frame's origin) and ``^i w_i``, expressed in the
link's frame, and the same vectors in base axes. Pinocchio computes them by
``forwardKinematics(q, q̇)`` and ``getFrameVelocity`` (``LOCAL`` and ``LOCAL_WORLD_ALIGNED``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .conventions import parse_form, reference_point, row_labels
from .forms import jacobian_matrix, natural_frame
from .results import LinkVelocity, VelocityResult

if TYPE_CHECKING:  # pragma: no cover
    from .state import KinematicState

__all__ = ["direct", "link_velocities"]


def link_velocities(state: KinematicState, qdot: np.ndarray, frame: str) -> tuple[LinkVelocity, ...]:
    """Velocity of every link from the base to ``frame`` (and of ``frame`` itself if it is not a link)."""
    robot = state.robot
    model, data = robot.model, state.data
    pin.forwardKinematics(model, data, state.q_pin, qdot)  # same q: placements unchanged, data.v set
    names = list(robot.chain(frame))
    if frame not in names:
        names.append(frame)
    out = []
    for name in names:
        fid = robot.frame_id(name)
        local = pin.getFrameVelocity(model, data, fid, pin.LOCAL)  # [v; w] in the link's own frame
        aligned = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED)  # same, base axes
        out.append(
            LinkVelocity(
                name=name,
                v=local.linear.copy(),
                w=local.angular.copy(),
                v_base=aligned.linear.copy(),
                w_base=aligned.angular.copy(),
                expressed_in=name,
            )
        )
    return tuple(out)


def direct(state: KinematicState, qdot: np.ndarray, frame: str, form) -> VelocityResult:
    """End-effector twist ``J q̇`` in ``form`` and the link-by-link velocities."""
    form = parse_form(form)
    robot = state.robot
    J = jacobian_matrix(state, frame, form)
    return VelocityResult(
        twist=J @ qdot,
        rows=row_labels(form),
        form=form.value,
        frame=frame,
        expressed_in=natural_frame(form, frame, robot.base_frame, None),
        reference_point=reference_point(form, frame, robot.base_frame),
        q=state.q.copy(),
        qdot=np.array(qdot, dtype=float),
        joints=robot.joint_names,
        links=link_velocities(state, qdot, frame),
        model=robot.name,
    )
