"""One chunk of a sweep: its configurations' Jacobians, their measures, sample and closest to singular.

:func:`compute_chunk` is the unit of work of a sweep (:mod:`jacserve.analysis.sweep`), the same
wherever it runs (this process, a Dask worker): it takes the sweep's spec and a chunk index and
returns plain arrays. Each process builds the sweep's model once, from the canonical URDF text in
the spec.
"""

from __future__ import annotations

import hashlib

import numpy as np

from ..core import numerics
from ..core.conventions import Form, select_rows
from ..core.errors import InputError
from ..kinematics import jacobian, svd
from ..kinematics.model import KinematicModel
from ..model.urdf import canonicalize
from .sweep_summary import SAMPLE_CAP, SMALLEST

__all__ = ["compute_chunk", "compute_with_q", "smallest", "sweep_model"]

_MODELS: dict = {}  # per process: canonical-URDF hash -> KinematicModel, so each worker builds one


def sweep_model(spec) -> KinematicModel:
    """The spec's model, built once per process from its canonical URDF text."""
    key = hashlib.sha256(spec.urdf.encode()).hexdigest()
    if key not in _MODELS:
        _MODELS[key] = KinematicModel(
            canonicalize(spec.urdf, source=spec.model), name=spec.model, default_frame=spec.frame
        )
    return _MODELS[key]


def compute_chunk(spec, c: int) -> dict[str, np.ndarray]:
    """The measures of chunk ``c``, its quantile sample and its configurations closest to singular.

    Every measure comes from one pass of the compiled kernels over the chunk's Jacobians
    (:func:`jacserve.kinematics.svd.measures`: the singular values, their product, the rank bounds,
    ``det`` and the row-block volumes, each matrix while it is in cache); only the configurations
    whose scaled rank or closeness to singular the bounds leave open get their scaled SVD apart.
    """
    return compute_with_q(spec, c)[0]


def compute_with_q(spec, c: int) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """:func:`compute_chunk` and the chunk's configurations ``Q`` ``(K, n)`` it computed them at."""
    model = sweep_model(spec)
    idx, Q = spec.configurations(c)
    labels = select_rows(spec.rows, Form.CONVENTIONAL)[1]
    J = jacobian.batch_jacobians(model, Q, spec.frame, Form.CONVENTIONAL, None, spec.rows, None, "auto")
    if "det" in spec.measures and J.shape[1] != J.shape[2]:
        raise InputError(f"det needs a square Jacobian; these rows give {J.shape[1]}×{J.shape[2]}")
    blocks = {}  # manipulability_translation / _rotation: the rows of that block, if any
    for name, want in (("translation", ("vx", "vy", "vz")), ("rotation", ("wx", "wy", "wz"))):
        if f"manipulability_{name}" in spec.measures:
            blocks[f"{name}_rows"] = [i for i, lab in enumerate(labels) if lab in want]
    scaling = model.scaling(labels, spec.frame)
    # The rank counts the singular values of the dimensionless J_s (core.numerics), like everywhere:
    # σ_i(J) d_lo <= σ_i(J_s) <= σ_i(J) d_hi, d_lo and d_hi the products of the extreme scales.
    d_lo = float(np.min(scaling.rows) * np.min(scaling.cols))
    d_hi = float(np.max(scaling.rows) * np.max(scaling.cols))
    m = svd.measures(J, (d_lo, d_hi), numerics.RANK_RTOL, det="det" in spec.measures, **blocks)
    rank, smin_s = _scaled_values(J, m, scaling, (d_lo, d_hi), SMALLEST)
    smax, smin = m["sigma_max"], m["sigma_min"]
    out: dict[str, np.ndarray] = {"index": idx}
    regular = (smin > 0) & (rank == min(J.shape[1:]))  # rank deficient: sigma_min is round-off, condition inf
    with np.errstate(divide="ignore", invalid="ignore"):
        values = {
            "manipulability": lambda: m["manipulability"],
            "sigma_min": lambda: smin,
            "sigma_max": lambda: smax,
            "condition": lambda: np.where(regular, smax / np.where(regular, smin, 1.0), np.inf),
            "inverse_condition": lambda: np.where(
                regular & (smax > 0), smin / np.where(smax > 0, smax, 1.0), 0.0
            ),
            "rank": lambda: rank,
            "det": lambda: m["det"],
        }
        for name in spec.measures:
            if name in values:
                out[name] = values[name]()
            else:  # manipulability_translation / _rotation: Π σ of those rows (thin QR, no SVD)
                key = name.removeprefix("manipulability_")
                out[name] = m[key] if blocks[f"{key}_rows"] else np.full(len(idx), np.nan)
    take = min(len(idx), max(1, -(-SAMPLE_CAP // spec.n_chunks)))
    pick = np.sort(np.random.default_rng([spec.seed, c, 1]).choice(len(idx), take, replace=False))
    for name in spec.measures:
        out[f"sample:{name}"] = out[name][pick]
    # Closeness to singular, judged on the dimensionless J_s like everywhere (inf: certainly not
    # among the closest, see _scaled_values).
    near = smallest(smin_s, SMALLEST)
    out["smallest:index"], out["smallest:sigma_min"], out["smallest:q"] = idx[near], smin_s[near], Q[near]
    return out, Q


def smallest(values: np.ndarray, k: int) -> np.ndarray:
    """``np.argsort(values, kind="stable")[:k]`` without sorting the ruled-out (inf) values.

    The finite values are sorted (stable: ties by index); inf, then NaN, follow in index order, as
    a stable sort places them.
    """
    finite = np.flatnonzero(values < np.inf)
    order = finite[np.argsort(values[finite], kind="stable")][:k]
    if order.size < k:
        inf, nan = np.flatnonzero(values == np.inf), np.flatnonzero(np.isnan(values))
        order = np.concatenate([order, inf, nan])[:k]
    return order


def _scaled_values(J: np.ndarray, m: dict, scaling, bounds, keep: int) -> tuple[np.ndarray, np.ndarray]:
    """The rank of each ``J_s = S_r J S_c`` and its ``σ_min`` where it can be among the ``keep`` smallest.

    The rank counts the singular values of ``J_s`` above ``RANK_RTOL max(1, σ_max(J_s))``
    (:mod:`jacserve.core.numerics`). Since ``σ_i(J) d_lo <= σ_i(J_s) <= σ_i(J) d_hi``, with ``d_lo``,
    ``d_hi`` (``bounds``) the products of the smallest and the largest row and column scales, the
    singular values of ``J`` already decide the rank of most configurations (``m["counted"]``, where
    not ``m["unsure"]``: :func:`jacserve.kinematics.svd.measures`) and rule most out of the ``keep``
    smallest ``σ_min(J_s)``; ``J_s``'s own singular values are computed for the rest only. The
    results are those of computing them everywhere: the ruled-out ``σ_min(J_s)`` are returned as inf.
    """
    d_lo, d_hi = bounds
    lo, hi = m["sigma_min"] * d_lo, m["sigma_min"] * d_hi
    k = min(keep, len(J))
    bound = np.partition(hi, k - 1)[k - 1] if k else -np.inf
    near = lo <= bound  # σ_min(J_s) can be among the keep smallest
    exact = np.flatnonzero(m["unsure"] | near)
    rank = m["counted"]
    smin_s = np.full(len(J), np.inf)
    if exact.size:
        S_s = svd.singular_values(J[exact], row_scale=scaling.rows, col_scale=scaling.cols)
        rank[exact] = np.sum(S_s > numerics.RANK_RTOL * np.maximum(1.0, S_s[:, :1]), axis=1)
        smin_s[exact] = S_s[:, -1]
    return rank, smin_s
