"""Joint-space sweeps in chunks: locally, or on a Dask cluster, resumable, in bounded memory.

A sweep evaluates measures of the Jacobian (conventional form, chosen rows) over a grid of
joint values (the other joints held at ``q``) or over seeded random configurations:

* configurations are generated per chunk from the sweep's description, never all at once: a
  grid index is unravelled into joint values, a sample chunk ``c`` draws from
  ``np.random.default_rng([seed, c])``; the same chunking and seed give the same numbers,
  bit for bit, wherever the chunk runs;
* each chunk's measures are computed on the batched Jacobian path and written at once, atomically,
  to ``OUT.parts/chunk-<index>.npz`` (chunks are idempotent and keyed by index, so an interrupted
  sweep resumes from what was written); only one chunk's ``(K, m, n)`` Jacobians exist at a time;
* the output (``.npz`` or ``.parquet``) is assembled from the parts by streaming, then the parts
  are removed; the summary (exact min/max, quantiles, the configurations closest to singular, each
  refined and classified by :func:`jacserve.analysis.singularity.analyze`) is computed from the parts.

Distributed (``cluster="local:W"`` or ``scheduler="tcp://host:port"``): chunks become Dask tasks;
each worker builds the model once from the canonical URDF text (not a path it may not have);
results stream back chunk by chunk to the client, which writes them as they complete. Dask is an
optional dependency (``pip install jacserve[dask]``), imported only on that path.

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

import hashlib
import json
import os
import shutil
import tempfile
import zipfile
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from ..core import numerics
from ..core.conventions import Form, select_rows
from ..core.errors import InputError
from ..core.parsing import parse_vector
from ..core.results import ClosestToSingular, SweepSummary
from ..kinematics import jacobian, svd
from ..kinematics.model import KinematicModel
from ..model.urdf import canonicalize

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
_SMALLEST = 10  # configurations closest to singular kept per chunk
_MAX_CONFIGURATIONS = 10**12
_SAMPLE_CAP = 200_000  # values per measure kept for the quantiles
_QUANTILES = (0.01, 0.05, 0.25, 0.5, 0.75, 0.95, 0.99)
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
            lo, hi = np.asarray(self.lower), np.asarray(self.upper)
            Q = rng.random((stop - start, base.size))
            Q *= hi - lo  # lo + (hi - lo) r, in place: the same values, no temporaries
            Q += lo
            return idx, Q
        Q = np.tile(base, (stop - start, 1))
        counts = [g[3] for g in self.grid]
        for (joint, a, b, n), k in zip(self.grid, np.unravel_index(idx, counts)):
            Q[:, joint] = a + (b - a) * k / (n - 1) if n > 1 else a
        return idx, Q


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
    unknown = [m for m in measures if m not in MEASURES]
    if unknown or not measures:
        raise InputError(
            f"unknown measure {unknown[0] if unknown else ''!r}; measures: {', '.join(MEASURES)}"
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


# ------------------------------------------------------------------------------------ the chunk task
_MODELS: dict = {}  # per process: canonical-URDF hash -> KinematicModel, so each worker builds one


def _model(spec: SweepSpec) -> KinematicModel:
    key = hashlib.sha256(spec.urdf.encode()).hexdigest()
    if key not in _MODELS:
        _MODELS[key] = KinematicModel(
            canonicalize(spec.urdf, source=spec.model), name=spec.model, default_frame=spec.frame
        )
    return _MODELS[key]


def compute_chunk(spec: SweepSpec, c: int) -> dict[str, np.ndarray]:
    """The measures of chunk ``c``, its quantile sample and its configurations closest to singular.

    Every measure comes from one pass of the compiled kernels over the chunk's Jacobians
    (:func:`jacserve.kinematics.svd.measures`: the singular values, their product, the rank bounds,
    ``det`` and the row-block volumes, each matrix while it is in cache); only the configurations
    whose scaled rank or closeness to singular the bounds leave open get their scaled SVD apart.
    """
    model = _model(spec)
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
    rank, smin_s = _scaled_values(J, m, scaling, (d_lo, d_hi), _SMALLEST)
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
    take = min(len(idx), max(1, -(-_SAMPLE_CAP // spec.n_chunks)))
    pick = np.sort(np.random.default_rng([spec.seed, c, 1]).choice(len(idx), take, replace=False))
    for name in spec.measures:
        out[f"sample:{name}"] = out[name][pick]
    # Closeness to singular, judged on the dimensionless J_s like everywhere (inf: certainly not
    # among the closest, see _scaled_values).
    near = _smallest(smin_s, _SMALLEST)
    out["smallest:index"], out["smallest:sigma_min"], out["smallest:q"] = idx[near], smin_s[near], Q[near]
    return out


def _smallest(values: np.ndarray, k: int) -> np.ndarray:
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


# ------------------------------------------------------------------------------------ parts on disk
def _parts_dir(out: Path) -> Path:
    return out.with_name(out.name + ".parts")


def _part(parts: Path, c: int) -> Path:
    return parts / f"chunk-{c:08d}.npz"


def _write_part(parts: Path, c: int, data: dict[str, np.ndarray]) -> None:
    fd, tmp = tempfile.mkstemp(dir=parts, suffix=".tmp")
    os.close(fd)
    with open(tmp, "wb") as fh:
        np.savez(fh, **data)
    os.replace(tmp, _part(parts, c))  # atomic: a part is either whole or absent


def _prepare(spec: SweepSpec, out: Path, resume: bool) -> tuple[Path, list[int]]:
    parts = _parts_dir(out)
    manifest = parts / "manifest.json"
    if not out.parent.is_dir():
        raise InputError(f"the directory of --out does not exist: {out.parent}")
    if parts.exists():
        if not resume:
            raise InputError(f"a partial sweep exists at {parts}; pass --resume to continue it, or delete it")
        if not manifest.exists() or json.loads(manifest.read_text()).get("key") != spec.key():
            raise InputError(f"{parts} holds a different sweep; delete it or change --out")
    else:
        parts.mkdir()
        manifest.write_text(
            json.dumps(
                {
                    "key": spec.key(),
                    "model": spec.model,
                    "total": spec.total,
                    "chunk": spec.chunk,
                    "n_chunks": spec.n_chunks,
                }
            )
        )
    todo = [c for c in range(spec.n_chunks) if not _part(parts, c).exists()]
    return parts, todo


# ------------------------------------------------------------------------------------ running
def _run_local(spec, parts, todo, progress, stop_after):
    for k, c in enumerate(todo):
        if stop_after is not None and k >= stop_after:
            raise KeyboardInterrupt(f"stopped after {k} chunks")
        _write_part(parts, c, compute_chunk(spec, c))
        progress(spec.n_chunks - len(todo) + k + 1, spec.n_chunks)


def _run_dask(spec, parts, todo, progress, scheduler, cluster):
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise InputError("distributed sweeps need Dask: pip install 'jacserve[dask]'") from None
    local = None
    if scheduler:
        client = Client(scheduler, timeout="20s")
    else:
        _, _, workers = cluster.partition(":")
        n_workers = int(workers) if workers else (os.cpu_count() or 2)
        # One thread per worker process; keep the kernels in each worker to one thread too.
        env = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
        local = LocalCluster(
            n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=None, env=env
        )
        client = Client(local)
    try:
        remote_spec = client.scatter(spec, broadcast=True)
        window = 2 * max(1, len(client.scheduler_info().get("workers", {})) or 2)
        pending = list(reversed(todo))
        running = as_completed()
        done = spec.n_chunks - len(todo)
        for _ in range(min(window, len(pending))):
            c = pending.pop()
            running.add(
                client.submit(compute_chunk, remote_spec, c, key=f"jacserve-chunk-{spec.key()[:12]}-{c}")
            )
        for fut in running:
            result = fut.result()
            c = int(fut.key.rsplit("-", 1)[1])
            _write_part(parts, c, result)  # stream each chunk to disk as it arrives
            fut.release()
            done += 1
            progress(done, spec.n_chunks)
            if pending:
                c = pending.pop()
                running.add(
                    client.submit(compute_chunk, remote_spec, c, key=f"jacserve-chunk-{spec.key()[:12]}-{c}")
                )
    finally:
        client.close()
        if local is not None:
            local.close()


def _assemble(spec: SweepSpec, parts: Path, out: Path) -> None:
    """Stream the parts into the output file, one chunk in memory at a time."""
    if out.suffix == ".parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise InputError(
                "parquet output needs pyarrow: pip install 'jacserve[parquet]', or use .npz"
            ) from None
        writer = None
        tmp = out.with_name(out.name + ".tmp")
        meta = _meta(spec)
        names = json.loads(meta)["joints"]
        try:
            for c in range(spec.n_chunks):
                with np.load(_part(parts, c)) as d:
                    cols = {"index": d["index"]}
                    _, Q = spec.configurations(c)  # regenerated: the same numbers the chunk used
                    for k, name in enumerate(names):
                        cols[name] = Q[:, k]
                    cols.update({m: d[m] for m in spec.measures})
                    table = pa.table(cols)
                if writer is None:
                    table = table.replace_schema_metadata({"jacserve.sweep": meta})
                    writer = pq.ParquetWriter(tmp, table.schema)
                else:
                    table = table.replace_schema_metadata({"jacserve.sweep": meta})
                writer.write_table(table)
        finally:
            if writer is not None:
                writer.close()
        os.replace(tmp, out)
        return
    with tempfile.TemporaryDirectory(dir=parts) as work:
        arrays = {}
        for m in ("index", *spec.measures):
            dtype = np.int64 if m in ("index", "rank") else np.float64
            arrays[m] = np.lib.format.open_memmap(
                Path(work, f"{m}.npy"), mode="w+", dtype=dtype, shape=(spec.total,)
            )
        q = np.lib.format.open_memmap(
            Path(work, "q.npy"), mode="w+", dtype=np.float64, shape=(spec.total, len(spec.q))
        )
        for c in range(spec.n_chunks):
            with np.load(_part(parts, c)) as d:
                sl = slice(c * spec.chunk, c * spec.chunk + len(d["index"]))
                for m in arrays:
                    arrays[m][sl] = d[m]
            q[sl] = spec.configurations(c)[1]  # regenerated: the same numbers the chunk used
        q.flush()
        del q
        for a in arrays.values():
            a.flush()
        del arrays
        meta = Path(work, "spec.npy")
        np.save(meta, np.array(_meta(spec)))
        tmp = out.with_name(out.name + ".tmp")
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_STORED, allowZip64=True) as zf:
            for f in sorted(Path(work).iterdir()):
                zf.write(f, f.name)  # streamed from disk
        os.replace(tmp, out)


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


def estimate(spec: SweepSpec, timed: bool = True) -> dict:
    """The size of a sweep before it runs: configurations, bytes and (``timed``) seconds.

    ``output_bytes`` is the output file (8 bytes per value: index, q, measures); ``parts_bytes``
    the chunk files it is assembled from (both exist while it is assembled); ``seconds`` scales
    the time of one chunk of at most 2,000 configurations to the whole sweep (one process).
    """
    n = len(spec.q)
    per = 8 * (1 + n + len(spec.measures))
    parts = 8 * (1 + len(spec.measures)) * spec.total + 8 * 2 * _SAMPLE_CAP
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


def summarize(spec: SweepSpec, parts: Path, robot, top: int = 5) -> SweepSummary:
    """The sweep's summary, read back from its parts one chunk at a time.

    Exact min/max; quantiles, exact up to 200,000 configurations, else from a seeded sample; and
    the ``top`` configurations closest to singular, refined and classified.
    """
    from .scan import refine
    from .singularity import analyze

    lo = {m: np.inf for m in spec.measures}
    hi = {m: -np.inf for m in spec.measures}
    samples = {m: [] for m in spec.measures}
    near_i, near_s, near_q = [], [], []
    for c in range(spec.n_chunks):
        with np.load(_part(parts, c)) as d:
            for m in spec.measures:
                # NaN (a measure undefined there) is left out; inf (the condition number where J
                # is rank deficient) is a value: the max of a sweep through a singularity is inf.
                v = d[m][~np.isnan(d[m])] if d[m].dtype.kind == "f" else d[m]
                if v.size:
                    lo[m], hi[m] = min(lo[m], float(v.min())), max(hi[m], float(v.max()))
                samples[m].append(d[f"sample:{m}"])
            near_i.append(d["smallest:index"])
            near_s.append(d["smallest:sigma_min"])
            near_q.append(d["smallest:q"])
    stats = {}
    for m in spec.measures:
        s = np.concatenate(samples[m]).astype(float)
        s = np.sort(s[~np.isnan(s)])
        seen = bool(s.size) or lo[m] <= hi[m]
        stats[m] = {  # inf stays inf (null in JSON); None: no value at all
            "min": lo[m] if seen else None,
            "max": hi[m] if seen else None,
            "quantiles": {str(p): _quantile(s, p) for p in _QUANTILES} if s.size else {},
        }
    idx, sm, qs = np.concatenate(near_i), np.concatenate(near_s), np.concatenate(near_q)
    order = np.lexsort((idx, sm))[:top]
    free = [g[0] for g in spec.grid] if spec.grid else list(range(robot.n))
    closest = []
    for k in order:
        q_ref, s_ref, _ = refine(robot, qs[k], spec.frame, spec.rows, None, free, 1e-12)
        rep = analyze(robot, q_ref, spec.frame, spec.rows)
        lost = rep.lost_directions[0] if rep.lost_directions else None
        closest.append(
            ClosestToSingular(
                index=int(idx[k]),
                q=qs[k],
                sigma_min=float(sm[k]),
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
        measures=stats,
        quantiles_exact=spec.total <= _SAMPLE_CAP,
        closest_to_singular=tuple(closest),
    )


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
    parts, todo = _prepare(spec, out, resume)
    if scheduler or cluster:
        if stop_after is not None:
            todo = todo[:stop_after]
        _run_dask(spec, parts, todo, progress, scheduler, cluster)
        if stop_after is not None:
            raise KeyboardInterrupt("stopped")
    else:
        _run_local(spec, parts, todo, progress, stop_after)
    summary = summarize(spec, parts, robot)
    _assemble(spec, parts, out)
    if not keep_parts:
        shutil.rmtree(parts)
    return summary.with_(out=str(out))
