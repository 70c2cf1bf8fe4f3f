"""A sweep's summary, kept up to date chunk by chunk: exact min/max, quantiles, the closest to singular.

Each computed chunk is reduced at once to a few numbers (:func:`chunk_summary`): per measure its
min and max (NaN, a measure undefined there, left out; ``inf`` kept: the condition number where J
is rank deficient), its share of the seeded quantile sample, and its configurations closest to
singular. That is what the chunk's marker ``OUT.parts/chunk-<c>.npz`` holds, and all a
:class:`Summary` needs: the summary of a sweep never reads the measures back.

The result does not depend on the order the chunks come in (a Dask cluster's): ties between equal
extremes (``0.0`` and ``-0.0``) go to the earliest chunk, the sample is kept at each chunk's place
in chunk order, and the closest configurations are ordered by (σ_min, index), as one pass over the
chunks in order would give them.
"""

from __future__ import annotations

import numpy as np

from ..core.conventions import Form, select_rows
from ..core.results import ClosestToSingular, SweepSummary

__all__ = ["QUANTILES", "SAMPLE_CAP", "SMALLEST", "Summary", "chunk_summary", "sample_size"]

SMALLEST = 10  # configurations closest to singular kept per chunk (and overall)
SAMPLE_CAP = 200_000  # values per measure kept for the quantiles
QUANTILES = (0.01, 0.05, 0.25, 0.5, 0.75, 0.95, 0.99)


def sample_size(spec) -> int:
    """Values per measure a full chunk of ``spec`` gives the quantile sample (fewer if shorter)."""
    return max(1, -(-SAMPLE_CAP // spec.n_chunks))


def _extremes(x: np.ndarray) -> tuple[float, float]:
    """``(min, max)`` of ``x`` without its NaN; ``(nan, nan)`` if nothing is left."""
    lo, hi = x.min(), x.max()
    if x.dtype.kind == "f" and (np.isnan(lo) or np.isnan(hi)):
        v = x[~np.isnan(x)]
        if not v.size:
            return np.nan, np.nan
        lo, hi = v.min(), v.max()
    return float(lo), float(hi)


def chunk_summary(spec, result: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """What chunk ``result`` (:func:`jacserve.analysis.sweep.compute_chunk`) adds to the summary.

    Returns ``lo``, ``hi`` ``(M,)`` (the measures' extremes, NaN where there is none), ``sample``
    ``(M, k)`` (the chunk's quantile sample, float) and ``smallest_index``, ``smallest_sigma_min``,
    ``smallest_q``: its configurations closest to singular.
    """
    ext = np.array([_extremes(result[m]) for m in spec.measures], dtype=float).reshape(-1, 2)
    sample = np.array([result[f"sample:{m}"] for m in spec.measures], dtype=float)
    return {
        "lo": ext[:, 0],
        "hi": ext[:, 1],
        "sample": sample.reshape(len(spec.measures), -1),
        "smallest_index": np.asarray(result["smallest:index"]),
        "smallest_sigma_min": np.asarray(result["smallest:sigma_min"], dtype=float),
        "smallest_q": np.asarray(result["smallest:q"], dtype=float).reshape(-1, len(spec.q)),
    }


class Summary:
    """The running summary of a sweep: :meth:`add` each chunk's :func:`chunk_summary` once, any order."""

    def __init__(self, spec):
        self.spec = spec
        m = len(spec.measures)
        self._per = min(spec.chunk, sample_size(spec))  # sample values of every chunk but the last
        last = spec.total - (spec.n_chunks - 1) * spec.chunk
        self._sample = np.full((m, self._per * (spec.n_chunks - 1) + min(last, sample_size(spec))), np.nan)
        self._lo = [(np.inf, -1)] * m  # (value, chunk) of each measure's min so far
        self._hi = [(-np.inf, -1)] * m
        self._near_i = np.zeros(0, dtype=np.int64)
        self._near_s = np.zeros(0)
        self._near_q = np.zeros((0, len(spec.q)))
        self.chunks = 0

    def add(self, c: int, part: dict[str, np.ndarray]) -> None:
        """Take in chunk ``c``'s :func:`chunk_summary`."""
        for k, (lo, hi) in enumerate(zip(part["lo"], part["hi"])):
            if np.isnan(lo):
                continue
            v, at = self._lo[k]
            if lo < v or (lo == v and c < at):  # ties to the earliest chunk, as a pass in order
                self._lo[k] = (float(lo), c)
            v, at = self._hi[k]
            if hi > v or (hi == v and c < at):
                self._hi[k] = (float(hi), c)
        sample = part["sample"]
        self._sample[:, c * self._per : c * self._per + sample.shape[1]] = sample
        idx = np.concatenate([self._near_i, part["smallest_index"].astype(np.int64)])
        sm = np.concatenate([self._near_s, part["smallest_sigma_min"]])
        qs = np.concatenate([self._near_q, part["smallest_q"]])
        keep = np.lexsort((idx, sm))[:SMALLEST]
        self._near_i, self._near_s, self._near_q = idx[keep], sm[keep], qs[keep]
        self.chunks += 1

    def measures(self) -> dict:
        """Each measure's ``{"min", "max", "quantiles"}`` (``None``: no value at all)."""
        stats = {}
        for k, m in enumerate(self.spec.measures):
            s = self._sample[k]
            s = np.sort(s[~np.isnan(s)])
            lo, hi = self._lo[k][0], self._hi[k][0]
            seen = bool(s.size) or lo <= hi
            stats[m] = {  # inf stays inf (null in JSON)
                "min": lo if seen else None,
                "max": hi if seen else None,
                "quantiles": {str(p): _quantile(s, p) for p in QUANTILES} if s.size else {},
            }
        return stats

    def finish(self, robot, top: int = 5) -> SweepSummary:
        """The sweep's summary: the measures, and the ``top`` closest configurations refined, classified."""
        from .scan import refine
        from .singularity import analyze

        spec = self.spec
        free = [g[0] for g in spec.grid] if spec.grid else list(range(robot.n))
        closest = []
        for k in range(min(top, len(self._near_i))):
            q = self._near_q[k]
            q_ref, s_ref, _ = refine(robot, q, spec.frame, spec.rows, None, free, 1e-12)
            rep = analyze(robot, q_ref, spec.frame, spec.rows)
            lost = rep.lost_directions[0] if rep.lost_directions else None
            closest.append(
                ClosestToSingular(
                    index=int(self._near_i[k]),
                    q=q,
                    sigma_min=float(self._near_s[k]),
                    refined_q=q_ref,
                    refined_sigma_min=s_ref,
                    kind=rep.kind,
                    lost_direction=lost.text if lost else "",
                    lost_direction_vector=lost.components if lost else None,
                    location=rep.location,
                )
            )
        return SweepSummary(
            model=spec.model,
            frame=spec.frame,
            form=Form.CONVENTIONAL.value,  # the measures are of the conventional Jacobian [v; w] in {0}
            expressed_in=robot.base_frame,
            rows=select_rows(spec.rows, Form.CONVENTIONAL)[1],
            configurations=spec.total,
            chunks=spec.n_chunks,
            chunk=spec.chunk,
            measures=self.measures(),
            quantiles_exact=spec.total <= SAMPLE_CAP,
            closest_to_singular=tuple(closest),
        )


def _quantile(ordered: np.ndarray, p: float) -> float:
    """The ``p`` quantile of sorted values that may hold ``inf``: numpy's default (linear) rule.

    Written out because numpy interpolates ``a + (b - a) t`` even at ``t = 0``, which is
    ``nan`` next to an infinite neighbour; here a value next to ``inf`` stays itself.
    """
    pos = p * (ordered.size - 1)
    i, t = int(np.floor(pos)), pos - np.floor(pos)
    a = float(ordered[i])
    if t == 0.0 or i + 1 >= ordered.size:
        return a
    b = float(ordered[i + 1])
    return b if np.isinf(b) else a + (b - a) * t
