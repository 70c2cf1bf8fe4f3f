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

__all__ = ["BLOCK", "jacobians", "poses"]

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
        M = np.einsum("ikb,kj->ijb", R, C)  # M = R_0_p' C: the axis frame at q = 0, in {0}
        z = M[:, 2]  # z_i = M e_z
        o = p + np.einsum("ikb,k->ib", R, p_c)  # o_i = p_0_p' + R_0_p' p_c (+ d z_i)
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
    return np.einsum("ikb,kj->ijb", R, R_t), p + np.einsum("ikb,k->ib", R, p_t), zs, os


def jacobians(Q, chain, k_chain, variant: int, rows: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``out[i] = J(Q[i])[rows]`` (``variant`` as in :func:`jacserve.kinematics._fastkernels._columns`)."""
    for i0 in range(0, Q.shape[0], BLOCK):
        Qb = Q[i0 : i0 + BLOCK]
        R_0_n, p, zs, os = _fk(Qb, chain.geom, chain.ints, chain.kernel_tip)
        J = np.zeros((6, chain.n, Qb.shape[0]))
        for (kind, col, _), mul, z, o in zip(chain.ints, chain.geom[:, 12], zs, os):
            if variant == 1:  # screw [w; v_o]: revolute [z; o x z], prismatic [0; z]
                top, bottom = (0.0, z) if kind == 1 else (z, np.cross(o, z, axis=0))
            else:  # conventional [v; w] in {0}: revolute [z x (p - o); z], prismatic [z; 0]
                top, bottom = (z, 0.0) if kind == 1 else (np.cross(z, p - o, axis=0), z)
            J[:3, col] += mul * top  # a mimic joint adds multiplier x its column to its primary's
            J[3:, col] += mul * bottom
        if variant in (2, 3):
            # Both blocks into the axes of {n} (body) or {k}: R_n_0 = R_0_n^T, R_k_0 = R_0_k^T.
            S = R_0_n if variant == 2 else _fk(Qb, k_chain.geom, k_chain.ints, k_chain.kernel_tip)[0]
            v = np.einsum("kib,kcb->icb", S, J[:3])
            w = np.einsum("kib,kcb->icb", S, J[3:])
            J = np.concatenate((w, v) if variant == 2 else (v, w))  # body: angular first
        out[i0 : i0 + BLOCK] = np.moveaxis(J[rows], 2, 0)
    return out


def poses(Q, chain, R_out: np.ndarray, p_out: np.ndarray) -> None:
    """``R_out[i], p_out[i] = T_0_frame(Q[i])``."""
    for i0 in range(0, Q.shape[0], BLOCK):
        R, p, _, _ = _fk(Q[i0 : i0 + BLOCK], chain.geom, chain.ints, chain.kernel_tip)
        R_out[i0 : i0 + BLOCK] = np.moveaxis(R, 2, 0)
        p_out[i0 : i0 + BLOCK] = p.T
