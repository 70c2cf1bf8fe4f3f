r"""Native forward kinematics and Jacobians, batched over configurations (NumPy only).

Every function takes one configuration ``(n,)`` or a batch ``(N, n)`` and vectorizes over N
(the only Python loop is over the joints of the chain). Results for a single configuration
drop the batch axis.

Jacobian columns, straight from docs/conventions.md (``z_i``, ``o_i`` the joint axis and joint-frame
origin in {0}, ``p`` the origin of {n} in {0}):

* conventional ``[v; w]``: revolute ``[z_i x (p - o_i); z_i]``, prismatic ``[z_i; 0]``;
* screw ``[w; v_o]``: revolute ``[z_i; o_i x z_i]``, prismatic ``[0; z_i]``;
* body ``[w_b; v_b]``: the conventional columns rotated into {n}, blocks swapped.

A mimic joint's column is added to its primary's, times the multiplier.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import InputError
from .chain import FIXED, PRISMATIC, NativeJoint, NativeTree

__all__ = ["as_batch", "jacobian", "local_transform", "poses"]

_FORMS = ("conventional", "screw", "body")


def as_batch(tree: NativeTree, Q) -> tuple[np.ndarray, bool]:
    """``Q`` as ``(N, n)`` float64 and whether it was a single configuration."""
    Q = np.asarray(Q, dtype=float)
    single = Q.ndim == 1
    Q = np.atleast_2d(Q)
    if Q.ndim != 2 or Q.shape[1] != tree.n:
        raise InputError(f"expected configurations of {tree.n} joint values, got shape {np.shape(Q)}")
    return Q, single


def _skew(a: np.ndarray) -> np.ndarray:
    x, y, z = a
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def joint_value(joint: NativeJoint, Q: np.ndarray) -> np.ndarray:
    """The joint's own position ``(N,)`` [rad or m] (a mimic joint follows its primary)."""
    return joint.multiplier * Q[:, joint.source] + joint.offset


def local_transform(joint: NativeJoint, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``T_parent_child = T_origin · T_motion(q)`` for every configuration: ``R (N,3,3)``, ``p (N,3)``."""
    N = Q.shape[0]
    if joint.kind == FIXED:
        return np.broadcast_to(joint.R_origin, (N, 3, 3)), np.broadcast_to(joint.p_origin, (N, 3))
    q = joint_value(joint, Q)
    if joint.kind == PRISMATIC:
        # T_motion = (I, q axis): the child slides along the axis, expressed in the joint frame.
        p = joint.p_origin + (q[:, None] * joint.axis) @ joint.R_origin.T
        return np.broadcast_to(joint.R_origin, (N, 3, 3)), p
    # T_motion = (exp([axis] q), 0), by Rodrigues' formula.
    K = _skew(joint.axis)
    R_m = np.eye(3) + np.sin(q)[:, None, None] * K + (1.0 - np.cos(q))[:, None, None] * (K @ K)
    return joint.R_origin @ R_m, np.broadcast_to(joint.p_origin, (N, 3))


def poses(tree: NativeTree, Q, frames=None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``T_0_link`` for the links of ``frames`` (and their ancestors), or every link.

    Returns:
        link name -> ``(R_0_link (N,3,3), p_0_link (N,3))``, batch axis dropped for a single q.
    """
    Q, single = as_batch(tree, Q)
    N = Q.shape[0]
    if frames is None:
        joints = tree.joints
    else:
        wanted = {j.name for f in frames for j in tree.path(f)}
        joints = tuple(j for j in tree.joints if j.name in wanted)
    out = {tree.root: (np.broadcast_to(np.eye(3), (N, 3, 3)), np.zeros((N, 3)))}
    for j in joints:
        R_0_p, p_0_p = out[j.parent]
        R_p_c, p_p_c = local_transform(j, Q)
        # T_0_child = T_0_parent · T_parent_child
        out[j.child] = (R_0_p @ R_p_c, p_0_p + np.einsum("nij,nj->ni", R_0_p, p_p_c))
    if single:
        return {k: (R[0].copy(), p[0].copy()) for k, (R, p) in out.items()}
    return out


def jacobian(tree: NativeTree, Q, frame: str, form: str = "conventional", expressed_in: str | None = None):
    """The 6×n Jacobian of ``frame`` in ``form``, ``(6, n)`` or ``(N, 6, n)``.

    Args:
        tree: the native model.
        Q: configurations ``(n,)`` or ``(N, n)`` [rad or m].
        frame: end-effector frame {n} (a link or joint name).
        form: ``conventional``, ``screw`` or ``body``.
        expressed_in: conventional form only: the frame {k} whose axes the rows use (default {0}).
    """
    if form not in _FORMS:
        raise InputError(f"unknown form {form!r}; valid forms: {', '.join(_FORMS)}")
    Q, single = as_batch(tree, Q)
    N = Q.shape[0]
    frames = [frame] if expressed_in is None else [frame, expressed_in]
    T = poses(tree, Q, frames)
    R_0_n, p = T[tree.link_of(frame)]
    J = np.zeros((N, 6, tree.n))
    for j in tree.path(frame):
        if j.kind == FIXED:
            continue
        R_0_i, o = T[j.child]  # the joint frame is the child link's frame
        z = R_0_i @ j.axis
        if j.kind == PRISMATIC:
            top, bottom = (z, np.zeros_like(z)) if form != "screw" else (np.zeros_like(z), z)
        elif form == "screw":
            top, bottom = z, np.cross(o, z)  # joint screw [z; o x z]
        else:
            top, bottom = np.cross(z, p - o), z  # [z x (p - o); z]
        J[:, :3, j.source] += j.multiplier * top
        J[:, 3:, j.source] += j.multiplier * bottom
    if form == "body":
        R_n_0 = np.swapaxes(R_0_n, 1, 2)
        # Rotate [v; w] into {n}'s axes, then order angular first: [w_b; v_b].
        J = np.concatenate((R_n_0 @ J[:, 3:], R_n_0 @ J[:, :3]), axis=1)
    elif expressed_in is not None:
        if form != "conventional":
            raise InputError("expressed_in applies to the conventional form only")
        R_0_k = T[tree.link_of(expressed_in)][0]
        R_k_0 = np.swapaxes(R_0_k, 1, 2)
        J = np.concatenate((R_k_0 @ J[:, :3], R_k_0 @ J[:, 3:]), axis=1)
    return J[0] if single else J
