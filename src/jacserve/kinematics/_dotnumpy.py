r"""The NumPy twin of :mod:`jacserve.kinematics._dotkernels`: batched ``J̇`` and accelerations without numba.

The same algorithm (joint screws and their rates ``Ṡ_j = V_j x S_j``, then the conventional form
at a point, then another frame's axes; see :mod:`jacserve.kinematics._dotkernels`) as whole-array
operations over blocks of :data:`BLOCK` configurations, on the block forward kinematics of
:mod:`jacserve.kinematics._fastnumpy`. What ``robot.jacobians_dot`` and ``robot.accelerations``
run where numba is not installed or ``JACSERVE_DISABLE_NUMBA=1`` is set.
"""

from __future__ import annotations

import numpy as np

from ._fastnumpy import cross, forward_kinematics

__all__ = ["BLOCK", "accelerations", "jacobians_dot"]

#: Configurations per block.
BLOCK = 4096


def _screws(Qd: np.ndarray, chain, zs, os, n: int):
    """Screw-form ``J``, ``J̇`` ``(6, n, nb)`` (rows ``[w; m]``) and the end body's twist ``(6, nb)``."""
    nb = Qd.shape[0]
    J, D = np.zeros((6, n, nb)), np.zeros((6, n, nb))
    V = np.zeros((6, nb))  # [ω; v_o] of the body carrying the current joint
    for (kind, col, _), mul, z, o in zip(chain.ints, chain.geom[:, 12], zs, os):
        s, u = (np.zeros_like(z), z) if kind == 1 else (z, cross(o, z))
        a = cross(V[:3], s)  # Ṡ = V x S = [ω x s; v_o x s + ω x u]
        c = cross(V[3:], s) + cross(V[:3], u)
        J[:, col] += mul * np.concatenate((s, u))
        D[:, col] += mul * np.concatenate((a, c))
        V = V + (mul * Qd[:, col]) * np.concatenate((s, u))
    return J, D, V


def _conventional(J: np.ndarray, D: np.ndarray, V: np.ndarray, p: np.ndarray):
    """Screw-form ``J``, ``J̇`` to the conventional ``[v_P; ω]`` at P (``p`` (3, nb) [m] in {0})."""
    p_dot = V[3:] + cross(V[:3], p)  # velocity of P [m/s]
    pn = p[:, None, :]
    v = J[3:] - cross(pn, J[:3])
    v_dot = D[3:] - cross(pn, D[:3]) - cross(p_dot[:, None, :], J[:3])
    return np.concatenate((v, J[:3])), np.concatenate((v_dot, D[:3]))


def _in_frame(J0, D0, R_0_k, w_k, swap: bool):
    """``R_k_0 (J̇_0 - [ω_k]x J_0)`` blockwise (``R_0_k`` (3, 3, nb), ``w_k`` (3, nb)).

    ``swap``: the angular block first (the body form).
    """
    w = w_k[:, None, :]
    blocks = []
    for sl in (slice(0, 3), slice(3, 6)):
        e = D0[sl] - cross(w, J0[sl])  # (3, n, nb)
        blocks.append(np.einsum("jib,jcb->icb", R_0_k, e))  # R_k_0 e
    return np.concatenate(blocks[::-1] if swap else blocks)


def _point(R_0_n: np.ndarray, p: np.ndarray, point) -> np.ndarray:
    """P in {0}: ``p_0_n + R_0_n r`` (``r`` [m] in the frame's coordinates), or ``p_0_n``."""
    return p if point is None else p + np.einsum("ijb,j->ib", R_0_n, np.asarray(point, dtype=float))


def _block(Qb, Qdb, chain, point):
    """The block's conventional ``J_0``, ``J̇_0`` ``(6, n, nb)``, the end twist, ``R_0_n`` and FK pieces."""
    R_0_n, p, zs, os = forward_kinematics(Qb, chain.geom, chain.ints, chain.kernel_tip)
    J, D, V = _screws(Qdb, chain, zs, os, chain.n)
    return J, D, V, R_0_n, _point(R_0_n, p, point)


def jacobians_dot(Q, Qd, chain, k_chain, variant: int, rows: np.ndarray, point, out: np.ndarray):
    """``out[i] = J̇(Q[i], Qd[i])[rows]``.

    ``variant`` as in :func:`jacserve.kinematics._dotkernels.dot_kernel`.
    """
    for i0 in range(0, Q.shape[0], BLOCK):
        Qb, Qdb = Q[i0 : i0 + BLOCK], Qd[i0 : i0 + BLOCK]
        J, D, V, R_0_n, p = _block(Qb, Qdb, chain, point)
        if variant != 1:
            J0, D0 = _conventional(J, D, V, p)
            if variant == 0:
                D = D0
            elif variant == 2:  # body: {n}'s axes, ω_n of the end body, angular first
                D = _in_frame(J0, D0, R_0_n, V[:3], True)
            else:
                R_0_k, w_k = _frame_motion(Qb, Qdb, k_chain)
                D = _in_frame(J0, D0, R_0_k, w_k, False)
        out[i0 : i0 + Qb.shape[0]] = np.moveaxis(D, 2, 0)[:, rows]
    return out


def _frame_motion(Qb, Qdb, k_chain):
    """``R_0_k`` (3, 3, nb) and ``ω_k`` (3, nb) [rad/s] of {k}: ``Σ q̇_j z_j`` over its revolute joints."""
    R_0_k, _, zs, _ = forward_kinematics(Qb, k_chain.geom, k_chain.ints, k_chain.kernel_tip)
    w = np.zeros((3, Qb.shape[0]))
    for (kind, col, _), mul, z in zip(k_chain.ints, k_chain.geom[:, 12], zs):
        if kind == 0:
            w = w + (mul * Qdb[:, col]) * z
    return R_0_k, w


def accelerations(Q, Qd, Qdd, chain, k_chain, in_k: bool, rows: np.ndarray, point, out: np.ndarray):
    """``out[i] = (J_0 q̈ + J̇_0 q̇)[rows]``, in {k}'s axes (``R_k_0`` times it) when ``in_k``."""
    for i0 in range(0, Q.shape[0], BLOCK):
        Qb, Qdb, Qddb = Q[i0 : i0 + BLOCK], Qd[i0 : i0 + BLOCK], Qdd[i0 : i0 + BLOCK]
        J, D, V, _, p = _block(Qb, Qdb, chain, point)
        J0, D0 = _conventional(J, D, V, p)
        acc = np.einsum("rcb,bc->rb", J0, Qddb) + np.einsum("rcb,bc->rb", D0, Qdb)  # (6, nb)
        if in_k:
            R_0_k = forward_kinematics(Qb, k_chain.geom, k_chain.ints, k_chain.kernel_tip)[0]
            acc = np.concatenate([np.einsum("jib,jb->ib", R_0_k, acc[s]) for s in (slice(0, 3), slice(3, 6))])
        out[i0 : i0 + Qb.shape[0]] = acc.T[:, rows]
    return out
