r"""The manipulability gradient ``∂w/∂q``, analytic, from the kinematic Hessian of the conventional Jacobian.

Manipulability of the task rows: ``w = prod_i sigma_i = sqrt(det(J Jᵀ))`` (``sqrt(det(Jᵀ J))`` when
m > n), J the conventional Jacobian ``[v; w]`` of the frame (in {0} or {k}), task rows selected.

**The kinematic Hessian** ``H[k] = ∂J/∂q_k`` (docs/conventions.md, "Jacobian columns"). On the chain
from the base to {n}, joint a's column is ``J_a = [z_a × (p - o_a); z_a]`` (revolute) or ``[z_a; 0]``
(prismatic), with ``z_a``, ``o_a`` its axis and origin and ``p`` the origin of {n}, all in {0}.
A joint b moves ``z_a`` and ``o_a`` only when it comes before a on the chain, and moves ``p``
always (``∂p/∂q_b = J_v,b``); with ``∂z/∂q_b = z_b × z`` for a revolute b this gives

* b before a, b revolute: ``∂J_a/∂q_b = [z_b × J_v,a; z_b × J_w,a]`` (the column is turned about z_b);
* b before a, b prismatic: ``0`` (a translation moves ``p`` and ``o_a`` alike);
* b at or after a: ``∂J_a/∂q_b = [J_w,a × J_v,b; 0]`` (only ``p`` moves; zero for a prismatic a).

A mimic joint m of primary c (``q_m = mult · q_c + offset``) adds ``mult · J_m`` to column c, so the
Hessian over the physical joints is contracted with the same multipliers on both indices. In
another frame {k}: ``J_k = diag(R_k_0, R_k_0) J_0`` and ``∂R_k_0/∂q_b = -R_k_0 [ω_b^k]×``, with
``ω_b^k`` column b of {k}'s own angular Jacobian (in {0}), so
``∂J_k/∂q_b = diag(R_k_0, R_k_0) (∂J_0/∂q_b - [ω_b^k]× J_0)`` blockwise.

**The gradient.** From ``J = Σ sigma_i u_i v_iᵀ`` and ``∂sigma_i/∂q_b = u_iᵀ (∂J/∂q_b) v_i``,

    ``∂w/∂q_b = Σ_i (prod_{l≠i} sigma_l) u_iᵀ (∂J/∂q_b) v_i``,

which equals ``w · tr(J⁺ ∂J/∂q_b)`` wherever J has full rank, and is evaluated without dividing by
any sigma. **At a singularity** (rank of the scaled ``J_s`` below min(m, n), i.e. w = 0 to the rank
tolerance) w is not differentiable — it grows like the distance to the singular set, with a kink
there — so the gradient is reported as undefined: NaN in Python, ``null`` entries in JSON, with a note.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..core import numerics
from ..core.conventions import Form, select_rows
from ..core.spatial import skew
from ..kinematics.jacobian import jacobian_matrix

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.state import KinematicState

__all__ = ["SINGULAR_NOTE", "kinematic_hessian", "manipulability_gradient"]

#: The note a gradient at a singular configuration carries.
SINGULAR_NOTE = (
    "manipulability gradient undefined at a singularity: w = 0 is not differentiable there (null entries)"
)


def _physical_columns(state: KinematicState, frame: str):
    """The chain's moving URDF joints, base first: their columns in {0}, axes, types and public column."""
    model = state.model
    p = state.pose(frame).p
    columns, axes, revolute, public, mult = [], [], [], [], []
    for j in model.chain_joints(frame):
        if not j.moving:
            continue
        T = state.pose(j.child)  # the joint frame is its child link's frame
        z = T.R @ np.asarray(j.axis, dtype=float)
        rev = j.type != "prismatic"
        columns.append(np.r_[np.cross(z, p - T.p), z] if rev else np.r_[z, np.zeros(3)])
        axes.append(z)
        revolute.append(rev)
        primary = j.name if j.mimic is None else j.mimic.joint
        public.append(model.joint_names.index(primary))
        mult.append(1.0 if j.mimic is None else float(j.mimic.multiplier))
    return np.array(columns).reshape(-1, 6), np.array(axes).reshape(-1, 3), revolute, public, mult


def kinematic_hessian(state: KinematicState, frame: str, expressed_in: str | None = None) -> np.ndarray:
    """``H`` ``(n, 6, n)``: ``H[b] = ∂J/∂q_b`` of the conventional Jacobian ``[v; w]`` of ``frame``.

    Args:
        state: kinematics at q.
        frame: the end-effector frame {n}.
        expressed_in: the frame {k} whose axes the rows use (default the base).
    """
    model = state.model
    n = model.n
    cols, axes, revolute, public, mult = _physical_columns(state, frame)
    H = np.zeros((n, 6, n))
    for b in range(len(cols)):  # differentiate along physical joint b ...
        for a in range(len(cols)):  # ... physical column a
            if b < a:
                d = (
                    np.r_[np.cross(axes[b], cols[a][:3]), np.cross(axes[b], cols[a][3:])]
                    if revolute[b]
                    else 0
                )
            else:
                d = np.r_[np.cross(cols[a][3:], cols[b][:3]), np.zeros(3)]
            H[public[b], :, public[a]] += mult[b] * mult[a] * d
    if expressed_in is None or expressed_in == model.base_frame:
        return H
    J0 = jacobian_matrix(state, frame, Form.CONVENTIONAL)
    Wk = jacobian_matrix(state, expressed_in, Form.CONVENTIONAL)[3:]  # {k}'s angular velocity columns, {0}
    R_k_0 = state.pose(expressed_in).R.T
    out = np.empty_like(H)
    for b in range(n):
        W = skew(Wk[:, b])
        D = H[b] - np.r_[W @ J0[:3], W @ J0[3:]]  # ∂(R_k_0 x) = R_k_0 (∂x - ω_b^k × x)
        out[b] = np.r_[R_k_0 @ D[:3], R_k_0 @ D[3:]]
    return out


def manipulability_gradient(
    state: KinematicState, frame: str, rows=None, expressed_in: str | None = None, tol: float | None = None
) -> tuple[float, np.ndarray, bool]:
    """``(w, ∂w/∂q, singular)`` of the task rows' manipulability (see the module docstring).

    Args:
        state: kinematics at q.
        frame: the end-effector frame {n}.
        rows: task rows of the conventional form (default all six).
        expressed_in: the frame whose axes the rows use (default the base).
        tol: rank tolerance on the scaled singular values (default ``1e-8 max(1, sigma_max)``).

    Returns:
        ``w`` in J's own units, the gradient ``(n,)`` [w per rad or per m] (NaN when singular), and
        whether the configuration is singular.
    """
    model = state.model
    idx, labels = select_rows(rows, Form.CONVENTIONAL)
    J = jacobian_matrix(state, frame, Form.CONVENTIONAL, expressed_in)[list(idx)]
    H = kinematic_hessian(state, frame, expressed_in)[:, list(idx), :]
    k = min(J.shape)
    s_scaled = np.linalg.svd(model.scaling(labels, frame).matrix(J), compute_uv=False)[:k]
    singular = bool(np.sum(s_scaled > numerics.rank_tolerance(float(s_scaled[0]), tol)) < k)
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    w = float(np.prod(s[:k]))
    if singular:
        return w, np.full(model.n, np.nan), True
    others = np.array([np.prod(np.delete(s[:k], i)) for i in range(k)])  # prod_{l != i} sigma_l
    dsigma = np.einsum("mi,bmn,ni->bi", U[:, :k], H, Vt[:k].T)  # ∂sigma_i/∂q_b = u_iᵀ H[b] v_i
    return w, dsigma @ others, False
