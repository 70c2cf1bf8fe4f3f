r"""Native ``J̇ = d/dt J(q + t q̇)``, by differentiating the Jacobian's column formulas (NumPy only).

Link velocities in {0} from the base out (``ω_0 = v_0 = 0``; ``o`` a link frame's origin, ``z`` the
joint axis in {0}, ``m`` a mimic multiplier, ``q̇_s`` the rate of the joint variable driving it):

    ω_c = ω_p + m q̇_s z                          (revolute; unchanged across prismatic or fixed joints)
    ȯ_c = ȯ_p + ω_p x (o_c - o_p) + m q̇_s z      (the rate term for a prismatic joint only)

The axis turns with its link: ``ż = ω_c x z``. Differentiating each column of docs/conventions.md,
with ``p``, ``ṗ`` the origin of {n} and its velocity:

* conventional, revolute ``[z x (p - o); z]``: ``[ż x (p - o) + z x (ṗ - ȯ); ż]``; prismatic
  ``[z; 0]``: ``[ż; 0]``;
* screw, revolute ``[z; o x z]``: ``[ż; ȯ x z + o x ż]``; prismatic ``[0; z]``: ``[0; ż]``;
* conventional in {k} (``R_k_0 J``, both blocks): ``R_k_0 (J̇ - [ω_k]x J)`` since
  ``Ṙ_k_0 = -R_k_0 [ω_k]x``; body: that with k = n, blocks swapped.

A mimic joint's column derivative is added to its primary's, times the multiplier.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import InputError
from .chain import FIXED, PRISMATIC, NativeTree
from .kinematics import as_batch, jacobian, poses

__all__ = ["jacobian_dot", "link_velocities_world"]

_FORMS = ("conventional", "screw", "body")


def link_velocities_world(
    tree: NativeTree, Q: np.ndarray, Qd: np.ndarray, frames
) -> tuple[dict, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """Poses ``T_0_link`` and ``(ȯ, ω)`` in {0} axes ``(N, 3)`` of the links on the paths to ``frames``."""
    T = poses(tree, Q, frames)
    N = Q.shape[0]
    wanted = {j.name for f in frames for j in tree.path(f)}
    vel = {tree.root: (np.zeros((N, 3)), np.zeros((N, 3)))}
    for j in tree.joints:
        if j.name not in wanted:
            continue
        o_p, w_p = vel[j.parent]
        o_c = T[j.child][1]
        v = o_p + np.cross(w_p, o_c - T[j.parent][1])
        w = w_p
        if j.kind != FIXED:
            rate = (j.multiplier * Qd[:, j.source])[:, None] * (T[j.child][0] @ j.axis)
            if j.kind == PRISMATIC:
                v = v + rate
            else:
                w = w + rate
        vel[j.child] = (v, w)
    return T, vel


def _columns_dot(tree: NativeTree, T, vel, frame: str, screw: bool) -> np.ndarray:
    """``J̇`` ``(N, 6, n)`` of the conventional (or screw) form in {0}, column by column."""
    link = tree.link_of(frame)
    p, p_dot = T[link][1], vel[link][0]
    N = p.shape[0]
    J_dot = np.zeros((N, 6, tree.n))
    for j in tree.path(frame):
        if j.kind == FIXED:
            continue
        R_0_c, o = T[j.child]
        o_dot, w = vel[j.child]
        z = R_0_c @ j.axis
        z_dot = np.cross(w, z)  # the axis turns with its link
        if j.kind == PRISMATIC:
            top, bottom = (np.zeros_like(z), z_dot) if screw else (z_dot, np.zeros_like(z))
        elif screw:
            top, bottom = z_dot, np.cross(o_dot, z) + np.cross(o, z_dot)  # d/dt [z; o x z]
        else:
            top = np.cross(z_dot, p - o) + np.cross(z, p_dot - o_dot)  # d/dt z x (p - o)
            bottom = z_dot
        J_dot[:, :3, j.source] += j.multiplier * top
        J_dot[:, 3:, j.source] += j.multiplier * bottom
    return J_dot


def _rotate_dot(J: np.ndarray, J_dot: np.ndarray, R_0_k: np.ndarray, w_k: np.ndarray) -> np.ndarray:
    """``d/dt (R_k_0 J)`` blockwise for batches: ``R_k_0 (J̇ - [ω_k]x J)``."""
    R_k_0 = np.swapaxes(R_0_k, 1, 2)
    out = np.empty_like(J_dot)
    for block in (slice(0, 3), slice(3, 6)):
        cross = np.cross(w_k[:, :, None], J[:, block], axis=1)  # ω_k x (each column)
        out[:, block] = R_k_0 @ (J_dot[:, block] - cross)
    return out


def jacobian_dot(
    tree: NativeTree, Q, Qd, frame: str, form: str = "conventional", expressed_in: str | None = None
) -> np.ndarray:
    """``J̇`` of ``frame`` in ``form`` along the rates ``Qd``: ``(6, n)`` or ``(N, 6, n)``.

    Args:
        tree: the native model.
        Q: configurations ``(n,)`` or ``(N, n)`` [rad or m].
        Qd: joint rates, the same shape [rad/s or m/s].
        frame: end-effector frame {n}.
        form: ``conventional``, ``screw`` or ``body``.
        expressed_in: conventional form only: the frame {k} whose axes the rows use (default {0}).
    """
    if form not in _FORMS:
        raise InputError(f"unknown form {form!r}; valid forms: {', '.join(_FORMS)}")
    if expressed_in is not None and form != "conventional":
        raise InputError("expressed_in applies to the conventional form only")
    Q, single = as_batch(tree, Q)
    Qd = np.broadcast_to(np.atleast_2d(np.asarray(Qd, dtype=float)), Q.shape)
    k = frame if form == "body" else expressed_in
    T, vel = link_velocities_world(tree, Q, Qd, [frame] if k is None else [frame, k])
    J_dot = _columns_dot(tree, T, vel, frame, form == "screw")
    if k is not None:
        J = jacobian(tree, Q, frame, "conventional")
        link_k = tree.link_of(k)
        J_dot = _rotate_dot(J, J_dot, T[link_k][0], vel[link_k][1])
        if form == "body":
            J_dot = np.concatenate((J_dot[:, 3:], J_dot[:, :3]), axis=1)  # [v_b; ω_b] -> [ω_b; v_b]
    return J_dot[0] if single else J_dot
