"""Joint-space sweeps in chunks: locally, or on a Dask cluster, resumable, in bounded memory.

A sweep evaluates measures of the Jacobian (conventional form, chosen rows) over a grid of
joint values (the other joints held at ``q``) or over seeded random configurations:

* configurations are generated per chunk from the sweep's description, never all at once: a
  grid index is unravelled into joint values, a sample chunk ``c`` draws from
  ``np.random.default_rng([seed, c])``; the same chunking and seed give the same numbers,
  bit for bit, wherever the chunk runs;
* each chunk's measures are computed on the batched Jacobian path; only one chunk's ``(K, m, n)``
  Jacobians exist at a time. As it completes, its values are written in place into the whole
  sweep's columns and its share of the summary into a marker ``OUT.parts/chunk-<index>.npz``
  (atomically, after the values: chunks are idempotent and keyed by index, so an interrupted sweep
  resumes from what was written; :mod:`jacserve.analysis.sweep_store`);
* a ``.npz`` output is that columns file itself, laid out beforehand (no second copy,
  :mod:`jacserve.analysis.sweep_npz`); a ``.parquet`` one is written row group by row group as
  the chunks arrive, in order; then the parts are removed. The summary (exact min/max, quantiles,
  the configurations closest to singular, each refined and classified by
  :func:`jacserve.analysis.singularity.analyze`) is kept up to date chunk by chunk
  (:mod:`jacserve.analysis.sweep_summary`), never read back from the values.

Distributed (``cluster="local:W"`` or ``scheduler="tcp://host:port"``): chunks become Dask tasks;
each worker builds the model once from the canonical URDF text (not a path it may not have);
results stream back to the client, which writes them as they complete
(:mod:`jacserve.analysis.sweep_dask`). Dask is an optional dependency
(``pip install jacserve[dask]``), imported only on that path.

The output file holds, per configuration, in the sweep's flat order: ``index`` (0, 1, …), the
configuration q [rad or m] and the measures. In ``.npz``: ``index`` ``(N,)``, ``q`` ``(N, n)``
(columns in the model's joint order, ``joints`` in the metadata), one ``(N,)`` array per measure,
and ``spec`` (a JSON string: the metadata). In ``.parquet``: columns ``index``, one per joint
(named by the joint, model order), one per measure; the same JSON in the schema metadata under
``jacserve.sweep``. The metadata names ``joints``, ``columns``, ``grid_joints`` and
``grid_shape`` (the count per swept joint) and says the order: a grid sweep's flat index is the
row-major (C-order) ``numpy.ravel_multi_index`` of the per-joint grid indices, the last ``--grid``
joint varying fastest, so ``values.reshape(grid_shape)`` is the grid; a random sweep's index is
the draw order.

Before running, :func:`estimate` gives the sweep's size: configurations, the bytes the output and
the parts take, and (timed on one small chunk) the seconds it will take; the CLI asks for
confirmation (``--yes``) above :data:`CONFIRM_ABOVE`.

Measures: ``manipulability`` (product of singular values), ``sigma_min``, ``sigma_max``,
``condition`` (sigma_max / sigma_min, inf when singular: rank below min(m, n)), ``inverse_condition``
(0 there), ``rank``
(scaled singular values above ``1e-8 max(1, sigma_max)``, :mod:`jacserve.core.numerics`),
``det`` (square only),
``manipulability_translation`` and ``manipulability_rotation`` (the v and w rows apart).
"""

from __future__ import annotations

import functools
import hashlib
import json
import shutil
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from ..core.conventions import Form, select_rows
from ..core.errors import InputError
from ..core.parsing import parse_vector
from ..core.results import SweepSummary
from .sweep_chunk import compute_chunk
from .sweep_chunk import compute_with_q as _compute
from .sweep_chunk import smallest as _smallest  # noqa: F401 (its old name here)
from .sweep_chunk import sweep_model as _model
from .sweep_store import SweepStore, columns_bytes, marker
from .sweep_summary import QUANTILES, SAMPLE_CAP, SMALLEST, Summary, chunk_summary

__all__ = [
    "CONFIRM_ABOVE",
    "MEASURES",
    "SweepSpec",
    "compute_chunk",
    "estimate",
    "make_spec",
    "needs_confirmation",
    "parse_grid",
    "run_sweep",
    "summarize",
]

MEASURES = (
    "manipulability",
    "sigma_min",
    "sigma_max",
    "condition",
    "inverse_condition",
    "rank",
    "det",
    "manipulability_translation",
    "manipulability_rotation",
)
_SMALLEST = SMALLEST  # configurations closest to singular kept per chunk
_MAX_CONFIGURATIONS = 10**12
_SAMPLE_CAP = SAMPLE_CAP  # values per measure kept for the quantiles
_QUANTILES = QUANTILES
#: Above any of these a sweep is large: the CLI asks before running it (``--yes`` skips the question).
CONFIRM_ABOVE = {"configurations": 10**7, "bytes": 10**9, "seconds": 600.0}
_CALIBRATION = 2_000  # configurations timed to estimate a sweep's duration


@dataclass(frozen=True)
class SweepSpec:
    """Everything that defines a sweep's numbers (and nothing about where it runs).

    Attributes:
        model: model name (for reports).
        urdf: the canonical URDF text the workers build the model from.
        frame: the end-effector frame.
        rows: task rows (comma-separated) or ``None`` for all six.
        q: the configuration the non-swept joints are held at [rad or m].
        grid: ``((joint index, start, stop, count), ...)``; ``None`` for a random sweep.
        samples: number of random configurations (random sweep).
        seed: the random seed.
        measures: the measures to compute.
        chunk: configurations per chunk.
        lower, upper: joint limits used for random sampling.
    """

    model: str
    urdf: str
    frame: str
    rows: str | None
    q: tuple[float, ...]
    grid: tuple[tuple[int, float, float, int], ...] | None
    samples: int
    seed: int
    measures: tuple[str, ...]
    chunk: int
    lower: tuple[float, ...] = field(default=())
    upper: tuple[float, ...] = field(default=())

    @property
    def total(self) -> int:
        """Number of configurations."""
        if self.grid is None:
            return self.samples
        return int(np.prod([g[3] for g in self.grid]))

    @property
    def n_chunks(self) -> int:
        """Number of chunks."""
        return -(-self.total // self.chunk)

    def key(self) -> str:
        """Content hash of the spec: a partial sweep resumes only into the same sweep."""
        return hashlib.sha256(json.dumps(asdict(self), sort_keys=True).encode()).hexdigest()

    def configurations(self, c: int) -> tuple[np.ndarray, np.ndarray]:
        """Flat indices ``(K,)`` and configurations ``(K, n)`` of chunk ``c``."""
        start, stop = c * self.chunk, min((c + 1) * self.chunk, self.total)
        idx = np.arange(start, stop)
        base = np.asarray(self.q, dtype=float)
        if self.grid is None:
            rng = np.random.default_rng([self.seed, c])
            Q = rng.random((stop - start, base.size))
            span, lo = _tiled_range(self.lower, self.upper, stop - start)
            flat = Q.reshape(-1)  # lo + (hi - lo) r, in place, element by element: the same values
            flat *= span  # as broadcasting (hi - lo) over the rows, without its inner loop of n
            flat += lo
            return idx, Q
        Q = np.tile(base, (stop - start, 1))
        counts = [g[3] for g in self.grid]
        for (joint, a, b, n), k in zip(self.grid, np.unravel_index(idx, counts)):
            Q[:, joint] = a + (b - a) * k / (n - 1) if n > 1 else a
        return idx, Q


@functools.lru_cache(maxsize=8)
def _tiled_range(lower: tuple, upper: tuple, rows: int) -> tuple[np.ndarray, np.ndarray]:
    """``hi - lo`` and ``lo`` repeated for ``rows`` configurations, flat (read-only, kept for reuse)."""
    lo = np.asarray(lower, dtype=float)
    span, low = np.tile(np.asarray(upper, dtype=float) - lo, rows), np.tile(lo, rows)
    span.flags.writeable = low.flags.writeable = False
    return span, low


def parse_grid(robot, text: str, degrees: bool = False) -> tuple[tuple[int, float, float, int], ...]:
    """``"joint1=-3.14:3.14:121,joint2=0:1.5:31"`` -> ((index, start, stop, count), ...).

    With ``degrees`` the start and stop of revolute joints are in degrees (prismatic ones stay in
    metres); the result is always in radians.
    """
    out = []
    for item in (t for t in text.split(",") if t.strip()):
        name, sep, rng = item.partition("=")
        name = name.strip()
        if not sep or name not in robot.joint_names:
            raise InputError(
                f"--grid takes JOINT=start:stop:count items; joints: {', '.join(robot.joint_names)}"
            )
        parts = rng.split(":")
        if len(parts) != 3:
            raise InputError(f"--grid {name}: write start:stop:count, e.g. {name}=-3.14:3.14:61")
        a, b = (float(parse_vector(p, f"--grid {name}", 1)[0]) for p in parts[:2])
        if degrees and robot.joints[robot.joint_names.index(name)].type != "prismatic":
            a, b = float(np.deg2rad(a)), float(np.deg2rad(b))
        try:
            n = int(parts[2])
        except ValueError:
            raise InputError(f"--grid {name}: the count must be an integer, got {parts[2]!r}") from None
        if not 1 <= n <= 10_000_000:
            raise InputError(f"--grid {name}: the count must be between 1 and 10000000")
        out.append((robot.joint_names.index(name), a, b, n))
    if not out or len({g[0] for g in out}) != len(out):
        raise InputError("--grid names each swept joint once")
    return tuple(out)


def make_spec(
    robot,
    frame: str | None = None,
    rows: str | None = None,
    q=None,
    grid=None,
    samples: int | None = None,
    seed: int = 0,
    measures=("manipulability", "sigma_min", "condition", "rank"),
    chunk: int = 10_000,
) -> SweepSpec:
    """A :class:`SweepSpec` for ``robot``: a ``grid`` (see :func:`parse_grid`) or ``samples``."""
    if (grid is None) == (samples is None):
        raise InputError("a sweep takes --grid or --samples")
    if samples is not None and not 1 <= samples <= _MAX_CONFIGURATIONS:
        raise InputError("--samples must be between 1 and 1e12")
    if grid is not None and int(np.prod([float(g[3]) for g in grid])) > _MAX_CONFIGURATIONS:
        raise InputError("the --grid has more than 1e12 configurations; use fewer points per joint")
    measures = tuple(dict.fromkeys(m.strip() for m in measures if m.strip()))
    if measures == ("all",):  # every measure, in MEASURES' order
        measures = MEASURES
    unknown = [m for m in measures if m not in MEASURES]
    if unknown or not measures:
        raise InputError(
            f"unknown measure {unknown[0] if unknown else ''!r}; measures: {', '.join(MEASURES)}, or all"
        )
    frame = robot.resolve_frame(frame)
    select_rows(rows, Form.CONVENTIONAL)  # validate early
    q = robot.neutral() if q is None else robot.configuration(q)
    lo, hi = robot.sampling_range()
    return SweepSpec(
        model=robot.name,
        urdf=robot.urdf.xml,
        frame=frame,
        rows=rows,
        q=tuple(float(x) for x in q),
        grid=tuple(grid) if grid is not None else None,
        samples=int(samples or 0),
        seed=int(seed),
        measures=measures,
        chunk=int(chunk),
        lower=tuple(float(x) for x in lo),
        upper=tuple(float(x) for x in hi),
    )


# ------------------------------------------------------------------------------------ running
def _run_local(spec, store, progress, stop_after):
    """Compute the chunks still to do in this process, each handed to ``store`` as it completes."""
    for k, c in enumerate(store.todo):
        if stop_after is not None and k >= stop_after:
            raise KeyboardInterrupt(f"stopped after {k} chunks")
        store.add(c, *_compute(spec, c))
        progress(spec.n_chunks - len(store.todo) + k + 1, spec.n_chunks)


def _meta(spec: SweepSpec) -> str:
    """The output's metadata (module docstring): the spec, the joints, the columns and the order."""
    names = _model(spec).joint_names
    d = {k: v for k, v in asdict(spec).items() if k != "urdf"}
    d["grid_joints"] = [names[g[0]] for g in spec.grid] if spec.grid else []
    d["grid_shape"] = [g[3] for g in spec.grid] if spec.grid else None
    d["joints"] = list(names)
    d["columns"] = ["index", *names, *spec.measures]
    d["order"] = (
        "row-major (C) over grid_shape: the last grid joint varies fastest; values.reshape(grid_shape)"
        if spec.grid
        else "draw order of the seeded random configurations"
    )
    d["units"] = "q in rad (revolute, continuous) or m (prismatic); measures in the Jacobian's units"
    return json.dumps(d)


def estimate(spec: SweepSpec, timed: bool = True, out: str | Path | None = None) -> dict:
    """The size of a sweep before it runs: configurations, bytes and (``timed``) seconds.

    ``output_bytes`` is the output's values (8 bytes each: index, q, measures); ``parts_bytes``
    what ``OUT.parts`` holds beside it while the sweep runs: the chunks' markers, and for a
    ``.parquet`` ``out`` the values once more (``columns.npz``, what a resumed sweep reads back);
    ``seconds`` scales the time of one chunk of at most 2,000 configurations to the whole sweep
    (one process).
    """
    n = len(spec.q)
    per = 8 * (1 + n + len(spec.measures))
    per_marker = 8 * (2 * len(spec.measures) + _SMALLEST * (2 + n)) + 1000  # + the zip's headers
    parts = per_marker * spec.n_chunks + 8 * len(spec.measures) * min(spec.total, _SAMPLE_CAP + spec.n_chunks)
    if out is not None and Path(out).suffix == ".parquet":
        parts += columns_bytes(spec)
    out = {"configurations": spec.total, "output_bytes": per * spec.total, "parts_bytes": parts}
    if timed:
        import time

        small = replace(spec, chunk=min(spec.chunk, _CALIBRATION, spec.total))
        compute_chunk(small, 0)  # builds the model and warms the kernels: not timed
        start = time.perf_counter()
        compute_chunk(small, 0)
        per_configuration = (time.perf_counter() - start) / small.chunk
        out["seconds"] = per_configuration * spec.total
    return out


def needs_confirmation(size: dict) -> bool:
    """Whether an :func:`estimate` exceeds :data:`CONFIRM_ABOVE` (configurations, bytes or seconds)."""
    return (
        size["configurations"] > CONFIRM_ABOVE["configurations"]
        or size["output_bytes"] + size["parts_bytes"] > CONFIRM_ABOVE["bytes"]
        or size.get("seconds", 0.0) > CONFIRM_ABOVE["seconds"]
    )


def summarize(spec: SweepSpec, parts: Path, robot, top: int = 5) -> SweepSummary:
    """The summary of the sweep whose chunks' markers are in ``parts`` (``OUT.parts``), every chunk done.

    Exact min/max; quantiles, exact up to 200,000 configurations, else from a seeded sample; and
    the ``top`` configurations closest to singular, refined and classified
    (:class:`jacserve.analysis.sweep_summary.Summary`).
    """
    summary = Summary(spec)
    for c in range(spec.n_chunks):
        with np.load(marker(Path(parts), c)) as d:
            part = {k: d[k] for k in d.files}
        summary.add(c, chunk_summary(spec, part) if "index" in part else part)  # format 1: values
    return summary.finish(robot, top)


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    robot,
    resume: bool = False,
    scheduler: str | None = None,
    cluster: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    keep_parts: bool = False,
    stop_after: int | None = None,
) -> SweepSummary:
    """Run (or resume) a sweep, write ``out`` and return the summary.

    Args:
        spec: the sweep.
        out: the output file, ``.npz`` or ``.parquet``.
        robot: the loaded model (for the summary's classification).
        resume: continue a partial sweep found at ``out.parts``.
        scheduler: a Dask scheduler address (``tcp://host:port``).
        cluster: ``local`` or ``local:W`` for a Dask LocalCluster of W worker processes.
        progress: called with ``(chunks done, chunks total)``.
        keep_parts: keep ``out.parts`` after assembling the output.
        stop_after: stop (as if interrupted) after this many chunks: for tests of resuming.
    """
    out = Path(out)
    if out.suffix not in (".npz", ".parquet"):
        raise InputError("--out must end in .npz or .parquet")
    if spec.chunk < 1:
        raise InputError("--chunk must be at least 1")
    if scheduler and cluster:
        raise InputError("give --scheduler or --cluster, not both")
    if cluster is not None and not (cluster == "local" or cluster.startswith("local:")):
        raise InputError("--cluster takes local or local:WORKERS")
    progress = progress or (lambda _d, _t: None)
    store = SweepStore(spec, out, list(_model(spec).joint_names), _meta(spec), resume)
    try:
        if scheduler or cluster:
            from .sweep_dask import run_dask

            if stop_after is not None:
                store.todo = store.todo[:stop_after]
            run_dask(spec, store, progress, scheduler, cluster)
            if stop_after is not None:
                raise KeyboardInterrupt("stopped")
        else:
            _run_local(spec, store, progress, stop_after)
        summary = store.finish()
    finally:
        store.close()
    result = summary.finish(robot)
    if not keep_parts:
        shutil.rmtree(store.parts)
    return result.with_(out=str(out))
