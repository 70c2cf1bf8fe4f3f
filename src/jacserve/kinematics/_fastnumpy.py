r"""The NumPy twin of :mod:`jacserve.kinematics._fastkernels`: the batched fast path without numba.

The same :class:`~jacserve.kinematics.fast.ChainPlan` algorithm (joints in their axis frames, see
:mod:`jacserve.kinematics.fast`), written as whole-array NumPy operations over a block of
configurations: every component of a pose is one ``(nb,)`` row, so each joint costs a few dozen
vectorised operations on ``nb`` values instead of a Python-level call per configuration. Blocks of
:data:`BLOCK` configurations keep the temporaries in the cache and the memory bounded.

This is what ``robot.jacobians(..., method="fast")`` runs where numba is not installed or
``JACSERVE_DISABLE_NUMBA=1`` is set. The independent reimplementation used for cross-checks stays
:func:`jacserve.native.jacobian` (``method="native"``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["BLOCK", "cross", "forward_kinematics", "jacobians", "poses"]

#: Configurations per block.
BLOCK = 4096


def _fk(Q: np.ndarray, geom: np.ndarray, ints: np.ndarray, tip: np.ndarray):
    """``R_0_n`` (3, 3, nb), ``p_0_n`` (3, nb) of a block and every moving joint's ``z``, ``o`` (3, nb)."""
    nb = Q.shape[0]
    R = np.broadcast_to(np.eye(3)[:, :, None], (3, 3, nb))
    p = np.zeros((3, nb))
    zs, os = [], []
    for g, (kind, col, _) in zip(geom, ints):
        C, p_c, mul, off = g[:9].reshape(3, 3), g[9:12], g[12], g[13]
        q = mul * Q[:, col] + off  # the joint's own position (a mimic joint follows its primary)
        # M = R_0_p' C, the axis frame at q = 0 in {0}: row i of M is (C^T R_0_p'[i]) as (3, nb) blocks.
        M = np.matmul(C.T, R)
        z = M[:, 2]  # z_i = M e_z
        o = p + np.matmul(p_c, R)  # o_i = p_0_p' + R_0_p' p_c (+ d z_i)
        if kind == 1:  # prismatic: slide d = q along z, no rotation
            o = o + q * z
            R = M
        else:  # R_0_i' = M Rz(q)
            s, c = np.sin(q), np.cos(q)
            R = np.empty((3, 3, nb))
            R[:, 0] = c * M[:, 0] + s * M[:, 1]
            R[:, 1] = c * M[:, 1] - s * M[:, 0]
            R[:, 2] = z
        p = o
        zs.append(z)
        os.append(o)
    # T_0_n = T_0_m' T_m'_n: the fixed joints after the last moving joint.
    R_t, p_t = tip[:9].reshape(3, 3), tip[9:]
    return np.matmul(R_t.T, R), p + np.matmul(p_t, R), zs, os


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` of (3, nb) rows."""
    return np.stack((a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]))


def jacobians(Q, chain, k_chain, variant: int, rows: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``out[i] = J(Q[i])[rows]`` (``variant`` as in :func:`jacserve.kinematics._fastkernels._columns`)."""
    full = rows.size == 6 and bool(np.all(rows == np.arange(6)))
    for i0 in range(0, Q.shape[0], BLOCK):
        Qb = Q[i0 : i0 + BLOCK]
        nb = Qb.shape[0]
        R_0_n, p, zs, os = _fk(Qb, chain.geom, chain.ints, chain.kernel_tip)
        # The block's Jacobians in out's own layout (nb, 6, n): written in place when all rows are kept.
        inplace = full and variant < 2
        J = out[i0 : i0 + nb] if inplace else np.empty((nb, 6, chain.n))
        if chain.sparse or not chain.ints[:, 2].all():
            J[...] = 0.0
        for (kind, col, first), mul, z, o in zip(chain.ints, chain.geom[:, 12], zs, os):
            if variant == 1:  # screw [w; v_o]: revolute [z; o x z], prismatic [0; z]
                top, bottom = (np.zeros_like(z), z) if kind == 1 else (z, _cross(o, z))
            else:  # conventional [v; w] in {0}: revolute [z x (p - o); z], prismatic [z; 0]
                top, bottom = (z, np.zeros_like(z)) if kind == 1 else (_cross(z, p - o), z)
            column = np.concatenate((top, bottom)).T  # (nb, 6)
            if mul != 1.0:
                column = mul * column  # a mimic joint adds multiplier x its column to its primary's
            if first and not chain.sparse:
                J[:, :, col] = column
            else:
                J[:, :, col] += column
        if variant in (2, 3):
            # Both blocks into the axes of {n} (body) or {k}: R_n_0 = R_0_n^T, R_k_0 = R_0_k^T.
            S = R_0_n if variant == 2 else _fk(Qb, k_chain.geom, k_chain.ints, k_chain.kernel_tip)[0]
            S_T = np.moveaxis(S, 2, 0)  # (nb, 3, 3): R_0_x per configuration
            v = np.matmul(np.swapaxes(S_T, 1, 2), J[:, :3])
            w = np.matmul(np.swapaxes(S_T, 1, 2), J[:, 3:])
            J = np.concatenate((w, v) if variant == 2 else (v, w), axis=1)  # body: angular first
        if not inplace:
            out[i0 : i0 + nb] = J if full else J[:, rows]
    return out


def poses(Q, chain, R_out: np.ndarray, p_out: np.ndarray) -> None:
    """``R_out[i], p_out[i] = T_0_frame(Q[i])``."""
    for i0 in range(0, Q.shape[0], BLOCK):
        R, p, _, _ = _fk(Q[i0 : i0 + BLOCK], chain.geom, chain.ints, chain.kernel_tip)
        R_out[i0 : i0 + BLOCK] = np.moveaxis(R, 2, 0)
        p_out[i0 : i0 + BLOCK] = p.T


#: The block stages the second-order NumPy twin (:mod:`jacserve.kinematics._dotnumpy`) shares.
forward_kinematics, cross = _fk, _cross
