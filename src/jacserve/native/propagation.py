r"""Craig's link-to-link iterations (seed 001), batched over configurations.

Outward velocity propagation, each vector in its own link frame, with
``R_{i+1}_i = R_i_{i+1}^T`` and ``p_i_{i+1}`` from ``T_i_{i+1}(q)``:

    w_{i+1} = R_{i+1}_i w_i + θ̇_{i+1} z_{i+1}
    v_{i+1} = R_{i+1}_i (v_i + w_i x p_i_{i+1})  (+ ḋ_{i+1} z_{i+1} for a prismatic joint)

Inward static force propagation from the end effector, ``f_{n+1}``, ``n_{n+1}`` being the wrench
the end effector exerts on its environment (moment about the origin of {n}), in {n}:

    f_i = R_i_{i+1} f_{i+1}
    n_i = R_i_{i+1} n_{i+1} + p_i_{i+1} x f_i
    tau_i = n_i · z_i (revolute)  or  f_i · z_i (prismatic)
"""

from __future__ import annotations

import numpy as np

from ..core.errors import InputError
from .chain import FIXED, PRISMATIC, NativeTree
from .kinematics import as_batch, local_transform, poses

__all__ = ["inward_forces", "joint_torques", "outward_velocities"]


def _rates(tree: NativeTree, Qd, N: int) -> np.ndarray:
    Qd = np.atleast_2d(np.asarray(Qd, dtype=float))
    if Qd.shape[1] != tree.n or Qd.shape[0] not in (1, N):
        raise InputError(f"expected joint rates of shape ({N}, {tree.n}), got {Qd.shape}")
    return np.broadcast_to(Qd, (N, tree.n))


def outward_velocities(tree: NativeTree, Q, Qd, frame: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each link's ``(v, w)`` on the chain to ``frame``, in its own frame [m/s, rad/s].

    Returns:
        link name -> ``(v (N,3), w (N,3))`` (batch axis dropped for a single configuration),
        root first.
    """
    Q, single = as_batch(tree, Q)
    N = Q.shape[0]
    Qd = _rates(tree, Qd, N)
    w, v = np.zeros((N, 3)), np.zeros((N, 3))
    out = {tree.root: (v, w)}
    for j in tree.path(frame):
        R_i_c, p_i_c = local_transform(j, Q)
        R_c_i = np.swapaxes(R_i_c, 1, 2)
        v = np.einsum("nij,nj->ni", R_c_i, v + np.cross(w, p_i_c))
        w = np.einsum("nij,nj->ni", R_c_i, w)
        if j.kind != FIXED:
            rate = (j.multiplier * Qd[:, j.source])[:, None] * j.axis
            if j.kind == PRISMATIC:
                v = v + rate
            else:
                w = w + rate
        out[j.child] = (v, w)
    if single:
        return {k: (a[0].copy(), b[0].copy()) for k, (a, b) in out.items()}
    return out


def inward_forces(tree: NativeTree, Q, F, frame: str) -> list[dict]:
    """Craig's inward iteration for a wrench ``F = [f; n]`` (base axes, moment about the origin of {n}).

    Returns:
        For every joint on the path to ``frame``, root first: ``{"joint", "link", "f", "n", "tau"}``
        with ``f``, ``n`` the wrench exerted on the joint's child link by its parent, in the child
        link's frame (moment about its origin), and ``tau`` the joint's share ``n·z`` or ``f·z``
        (0 for a fixed joint). Arrays are ``(N, 3)`` / ``(N,)``, or unbatched for a single q.
    """
    Q, single = as_batch(tree, Q)
    N = Q.shape[0]
    F = np.atleast_2d(np.asarray(F, dtype=float))
    if F.shape[1] != 6 or F.shape[0] not in (1, N):
        raise InputError(f"expected wrenches of shape ({N}, 6), got {F.shape}")
    F = np.broadcast_to(F, (N, 6))
    R_0_n = poses(tree, Q, [frame])[tree.link_of(frame)][0]
    R_n_0 = np.swapaxes(R_0_n, 1, 2)
    # Start at {n}: the wrench the end effector exerts, re-expressed from base axes into {n}.
    f = np.einsum("nij,nj->ni", R_n_0, F[:, :3])
    n = np.einsum("nij,nj->ni", R_n_0, F[:, 3:])
    out = []
    for j in reversed(tree.path(frame)):
        tau = np.zeros(N)
        if j.kind == PRISMATIC:
            tau = f @ j.axis
        elif j.kind != FIXED:
            tau = n @ j.axis
        out.append(
            {
                "joint": j.name,
                "link": j.child,
                "f": f,
                "n": n,
                "tau": tau,
                "source": j.source,
                "multiplier": j.multiplier,
            }
        )
        R_p_c, p_p_c = local_transform(j, Q)
        # Across the joint into the parent link's frame: f_i = R f_{i+1}, n_i = R n_{i+1} + p x f_i.
        f = np.einsum("nij,nj->ni", R_p_c, f)
        n = np.einsum("nij,nj->ni", R_p_c, n) + np.cross(p_p_c, f)
    out.reverse()
    if single:
        for rec in out:
            for key in ("f", "n", "tau"):
                rec[key] = np.asarray(rec[key])[0].copy()
    return out


def joint_torques(tree: NativeTree, Q, F, frame: str) -> np.ndarray:
    """``tau`` ``(n,)`` or ``(N, n)`` from the inward iteration (mimic shares summed into the primary)."""
    Q_b, single = as_batch(tree, Q)
    records = inward_forces(tree, Q_b, F, frame)
    tau = np.zeros((Q_b.shape[0], tree.n))
    for rec in records:
        if rec["source"] >= 0:
            tau[:, rec["source"]] += rec["multiplier"] * rec["tau"]
    return tau[0] if single else tau
