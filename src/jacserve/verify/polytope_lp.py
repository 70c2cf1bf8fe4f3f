r"""The force-capacity check's linear programs, solved exactly through their duals (no solver needed).

The cross-check of the force capacity (:mod:`jacserve.verify.derived`) asks, of the polytope
``P = {f : |A f| <= tau_max}`` (``A`` m×d: the rows of ``J_vᵀ``; ``tau_max`` [N·m | N]):

* its **support** along ``c``, ``h(c) = max cᵀ f`` over ``P`` (``f`` free);
* the **largest force along a unit direction** ``d``, ``max s`` with ``s d`` in ``P``, ``s >= 0``:
  the support of the one-dimensional polytope ``{s : |s (A d)| <= tau_max}`` along ``+1`` (it is
  symmetric, so ``s >= 0`` changes nothing).

Both are answered by LP duality, not by listing the vertices of ``P``, so that they check
:func:`jacserve.analysis.capacity.polytope_vertices` (which lists them) by another route. With the
rows divided by their norms (unit face normals ``â_i`` and distances ``t_i = tau_max_i / |a_i|``
[N], so that one joint's row dwarfing another's changes nothing; rows that resist nothing are left
out), the dual of ``max cᵀ f subject to |Â f| <= t`` is

    ``min Σ_i t_i |λ_i|  subject to  Âᵀ λ = c``,

whose every feasible ``λ`` bounds ``h(c)`` from above (weak duality: ``cᵀ f = λᵀ Â f <= Σ t_i |λ_i|``
for every ``f`` in ``P``) and whose minimum equals ``h(c)`` (strong duality). The minimum of this
convex piecewise-linear function over the affine set is reached at a basic solution: one that is
nonzero on at most ``r = rank(Â)`` linearly independent rows. So ``h(c)`` is the least
``Σ t_i |λ_i|`` over the subsets ``S`` of ``r`` independent rows with ``Â_Sᵀ λ_S = c`` solvable,
each a small linear system; when none is (``c`` outside the rows' span), ``P`` is unbounded along
``c`` and ``h(c) = inf``. No feasibility test is made, no vertex is formed: the answer shares nothing
with the vertex enumeration but the constraints themselves.
"""

from __future__ import annotations

import itertools

import numpy as np

__all__ = ["max_force_along", "support"]

#: |det| of d unit face normals below this: the subset is not a basis (as the vertex enumeration's rule).
_BASIS_TOL = 1e-12
#: Bases solved per batch (bounds the memory: ``_BATCH · d²`` numbers).
_BATCH = 20_000


def _unit_rows(A: np.ndarray, tau_max: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows that resist something, divided by their norms, and their distances ``tau_max / |a_i|``."""
    norms = np.linalg.norm(A, axis=1)
    keep = (norms > 0) & np.isfinite(tau_max)
    return A[keep] / norms[keep, None], tau_max[keep] / norms[keep]


def _full_rank_minimum(A_hat: np.ndarray, dist: np.ndarray, c: np.ndarray) -> float:
    """``min Σ t_i |λ_i|`` over the bases of d rows of ``A_hat`` (m×d of rank d), ``Â_Sᵀ λ = c``."""
    d = A_hat.shape[1]
    best = np.inf
    combos = itertools.combinations(range(A_hat.shape[0]), d)
    while True:
        chunk = np.array(list(itertools.islice(combos, _BATCH)), dtype=np.intp).reshape(-1, d)
        if not len(chunk):
            return best
        M = np.swapaxes(A_hat[chunk], 1, 2)  # (k, d, d): columns the subset's unit normals
        basis = np.abs(np.linalg.det(M)) >= _BASIS_TOL
        if np.any(basis):
            lam = np.linalg.solve(M[basis], np.broadcast_to(c, (int(basis.sum()), d))[..., None])[..., 0]
            best = min(best, float(np.min(np.sum(dist[chunk[basis]] * np.abs(lam), axis=1))))


def _deficient_minimum(A_hat: np.ndarray, dist: np.ndarray, c: np.ndarray, r: int) -> float:
    """As :func:`_full_rank_minimum` for rows of rank ``r`` below d: bases of r rows whose span holds c."""
    best = np.inf
    scale = float(np.linalg.norm(c))
    for subset in itertools.combinations(range(A_hat.shape[0]), r):
        M = A_hat[list(subset)].T  # (d, r)
        if np.linalg.matrix_rank(M) < r:
            continue
        lam = np.linalg.lstsq(M, c, rcond=None)[0]
        if np.linalg.norm(M @ lam - c) <= 1e-9 * scale:  # c in their span: a dual-feasible λ
            best = min(best, float(np.sum(dist[list(subset)] * np.abs(lam))))
    return best


def support(A, tau_max, c) -> float:
    """``max cᵀ f`` subject to ``|A f| <= tau_max`` (``f`` free), by the dual (module docstring).

    Args:
        A: ``(m, d)`` constraint rows (``J_vᵀ`` in the force components) [N·m/N | N/N].
        tau_max: ``(m,)`` limits [N·m | N]; an infinite one bounds nothing.
        c: ``(d,)`` the direction of the support.

    Returns:
        The optimum [N·|c|]; ``inf`` where the polytope is unbounded along ``c``.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    tau_max = np.asarray(tau_max, dtype=float).ravel()
    c = np.asarray(c, dtype=float).ravel()
    A_hat, dist = _unit_rows(A, tau_max)
    r = int(np.linalg.matrix_rank(A_hat)) if len(A_hat) else 0
    if r == 0:
        return 0.0 if not np.any(c) else float("inf")
    if r == c.size:
        return _full_rank_minimum(A_hat, dist, c)
    return _deficient_minimum(A_hat, dist, c, r)


def max_force_along(A, tau_max, d) -> float:
    """``max s`` subject to ``|s A d| <= tau_max``, ``s >= 0``: the support of ``{s : |s (A d)| <= tau_max}``.

    Returns:
        The optimum [N] for a unit ``d``; ``inf`` when no row resists ``d``.
    """
    a = np.asarray(A, dtype=float) @ np.asarray(d, dtype=float)
    return support(a.reshape(-1, 1), tau_max, np.ones(1))
