"""Where a running sweep's results go: its columns written in place, a marker per chunk, Parquet rows.

``OUT.parts/`` holds, while a sweep runs:

* ``manifest.json``: the sweep's key (a partial sweep resumes only into the same sweep) and its
  size;
* ``columns.npz``: ``index``, ``q`` and every measure of the whole sweep, laid out at fixed offsets
  of one uncompressed ``.npz`` (:class:`jacserve.analysis.sweep_npz.PlacedNpz`) and written in
  place as each chunk completes: one copy of the values, no per-chunk files to assemble. For a
  ``.npz`` output this file becomes the output (its zip directory written, then renamed); for a
  ``.parquet`` output it is what an interrupted sweep resumes from;
* ``chunk-<c>.npz``, written (atomically) after chunk ``c``'s values: its share of the summary
  (:func:`jacserve.analysis.sweep_summary.chunk_summary`). A chunk is done when its marker exists.

A ``.parquet`` output is written as the chunks arrive, in the sweep's order: consecutive chunks
make one row group of at least :data:`ROW_GROUP` rows (a chunk that arrives before the ones ahead
of it, on a Dask cluster or from an earlier run, is read back from ``columns.npz`` when its turn
comes). Columns are stored plain and uncompressed (random doubles do not compress; a dictionary
only makes them larger), with their statistics.

Memory is bounded: one chunk's values, a row group's worth of Parquet rows (and as many queued for
the writer thread while it encodes them), and the summary.
"""

from __future__ import annotations

import io
import json
import os
import queue
import threading
import zipfile
from pathlib import Path

import numpy as np

from ..core.errors import InputError
from .sweep_npz import Member, PlacedNpz, npz_bytes
from .sweep_summary import Summary, chunk_summary

__all__ = ["COLUMNS", "QUEUED", "ROW_GROUP", "SweepStore", "columns_bytes", "marker", "parts_dir", "written"]

COLUMNS = "columns.npz"
ROW_GROUP = 1 << 17  # Parquet rows per row group at least (the last one may be shorter)
QUEUED = 2  # computed chunks waiting for the writer thread at most (memory: a chunk's values each)
#   ... or, for a .parquet output, as many as make a row group: the computing thread goes on while
#   the writer encodes one (the queue then holds at most ROW_GROUP rows more)
_FORMAT = 2  # the parts' layout (1: one .npz of values per chunk, assembled at the end)


def parts_dir(out: Path) -> Path:
    """``OUT.parts``: the running sweep's directory beside its output."""
    return out.with_name(out.name + ".parts")


def marker(parts: Path, c: int) -> Path:
    """Chunk ``c``'s marker (its summary), which exists once its values are written."""
    return parts / f"chunk-{c:08d}.npz"


def _members(spec, names: list[str], meta: str) -> list[Member]:
    """The output's arrays: ``index``, ``q``, the measures (int64 index and rank) and ``spec``, by name."""
    buf = io.BytesIO()
    np.save(buf, np.array(meta))
    cols = [Member("index", np.int64, (spec.total,)), Member("q", np.float64, (spec.total, len(names)))]
    cols += [Member(m, np.int64 if m == "rank" else np.float64, (spec.total,)) for m in spec.measures]
    return sorted([*cols, Member("spec", content=buf.getvalue())], key=lambda m: m.name)  # as np.savez


def written(spec) -> list[str]:
    """The arrays of ``columns.npz`` a chunk fills, in a result's ``"crc"`` order: index, q, the measures."""
    return ["index", "q", *spec.measures]


def columns_bytes(spec) -> int:
    """Bytes of the values of ``columns.npz`` (index, q, measures) for ``spec``."""
    return 8 * (1 + len(spec.q) + len(spec.measures)) * spec.total


class SweepStore:
    """The files of one sweep run (or resumed) into ``out``: see the module docstring.

    ``SweepStore(spec, out, names, meta, resume)`` prepares ``OUT.parts`` (or reopens it with
    ``resume``); :attr:`todo` lists the chunks still to compute; :meth:`add` takes each computed
    chunk; :meth:`finish` writes the output and returns the running :class:`Summary`.
    """

    def __init__(self, spec, out: Path, names: list[str], meta: str, resume: bool):
        self.spec, self.out, self.names, self.meta = spec, out, names, meta
        self.parts = parts_dir(out)
        self.summary = Summary(spec)
        self._rows = None  # the Parquet writer, for a .parquet output
        self._columns = None
        depth = QUEUED if out.suffix != ".parquet" else max(QUEUED, -(-ROW_GROUP // max(1, spec.chunk)))
        self._queue: queue.Queue = queue.Queue(maxsize=depth)
        self._thread: threading.Thread | None = None
        self._failure: BaseException | None = None
        try:
            done = self._prepare(resume)
            self.todo = [c for c in range(spec.n_chunks) if c not in done]
            if out.suffix == ".parquet":
                self._rows = _ParquetRows(self, done)
        except BaseException:
            self.close()
            raise

    # -------------------------------------------------------------------------------- opening
    def _prepare(self, resume: bool) -> set[int]:
        spec, parts = self.spec, self.parts
        manifest = parts / "manifest.json"
        if not self.out.parent.is_dir():
            raise InputError(f"the directory of --out does not exist: {self.out.parent}")
        members = _members(spec, self.names, self.meta)
        if not parts.exists():
            parts.mkdir()
            info = {"key": spec.key(), "model": spec.model, "total": spec.total, "chunk": spec.chunk}
            info |= {"n_chunks": spec.n_chunks, "format": _FORMAT}
            manifest.write_text(json.dumps(info))
            self._columns = PlacedNpz(parts / COLUMNS, members, checksums=self.out.suffix == ".npz")
            return set()
        if not resume:
            raise InputError(f"a partial sweep exists at {parts}; pass --resume to continue it, or delete it")
        if not manifest.exists() or json.loads(manifest.read_text()).get("key") != spec.key():
            raise InputError(f"{parts} holds a different sweep; delete it or change --out")
        path = parts / COLUMNS
        lost = False
        try:
            self._columns = PlacedNpz(path, members, reopen=True)
        except (OSError, ValueError):  # never created, or cut short: nothing of it can be trusted
            self._columns, lost = PlacedNpz(path, members, checksums=self.out.suffix == ".npz"), True
        done = set()
        for f in sorted(parts.glob("chunk-*.npz")):
            c = int(f.stem.split("-")[1])
            part = _read_marker(f) if 0 <= c < spec.n_chunks else None
            if part is None:
                continue
            if "index" in part:  # format 1: the chunk's values themselves; put them in place
                self._write_values(c, part, spec.configurations(c)[1])
                part = chunk_summary(spec, part)
                f.write_bytes(npz_bytes(part))
            elif lost:  # the marker of values that are gone
                f.unlink()
                continue
            self.summary.add(c, part)
            done.add(c)
        return done

    # -------------------------------------------------------------------------------- writing
    def _write_values(self, c: int, result: dict, Q: np.ndarray) -> None:
        """Chunk ``c``'s values in place; ``result["crc"]``, where given, their CRC-32s (see :meth:`add`)."""
        row, crcs = c * self.spec.chunk, result.get("crc")
        for j, name in enumerate(written(self.spec)):
            values = Q if name == "q" else result[name]
            self._columns.write(name, row, values, None if crcs is None else int(crcs[j]))

    def add(self, c: int, result: dict[str, np.ndarray], Q: np.ndarray | None = None) -> None:
        """Take chunk ``c``: ``result`` of ``compute_chunk``, ``Q`` its configurations (None: regenerated).

        ``result["crc"]`` (optional): the CRC-32s of the bytes the chunk writes, in :func:`written`'s
        order, computed where the values were (a Dask worker's): the ``.npz``'s checksums take them
        as they are (:meth:`jacserve.analysis.sweep_npz.PlacedNpz.write`); ``result["summary"]``
        (optional): its :func:`jacserve.analysis.sweep_summary.chunk_summary`, made there too.

        The chunk is written by the store's writer thread while the caller computes the next one
        (at most :data:`QUEUED` chunks wait, or a row group's for a ``.parquet`` output); an error
        there is raised here or by :meth:`finish`.
        """
        self._raise_failure()
        if self._thread is None:
            self._thread = threading.Thread(target=self._write_loop, name="jacserve-sweep", daemon=True)
            self._thread.start()
        self._queue.put((c, result, Q))

    def _write_loop(self) -> None:
        while (item := self._queue.get()) is not None:
            if self._failure is None:
                try:
                    self._add(*item)
                except BaseException as exc:  # handed to the caller's thread; keep draining
                    self._failure = exc

    def _raise_failure(self) -> None:
        if self._failure is not None:
            raise self._failure

    def _stop(self) -> None:
        """Let the writer thread write what is queued, then end it."""
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join()
            self._thread = None

    def _add(self, c: int, result: dict[str, np.ndarray], Q: np.ndarray | None) -> None:
        if Q is None:
            Q = self.spec.configurations(c)[1]
        self._write_values(c, result, Q)
        part = result["summary"] if "summary" in result else chunk_summary(self.spec, result)
        # Written after the values: a marker means a whole chunk. Not renamed into place (a rename
        # costs more than the chunk's values here): a marker cut short by a crash has no zip
        # directory or fails its CRC-32, and counts as not written (see _prepare).
        fd = os.open(marker(self.parts, c), os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            os.write(fd, npz_bytes(part))
        finally:
            os.close(fd)
        self.summary.add(c, part)
        if self._rows is not None:
            self._rows.add(c, result, Q)

    def read(self, c: int) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """Chunk ``c``'s values back from ``columns.npz``: ``({"index", measures...}, Q)``."""
        row, k = c * self.spec.chunk, self._length(c)
        result = {m: self._columns.read(m, row, k) for m in ("index", *self.spec.measures)}
        return result, self._columns.read("q", row, k)

    def _length(self, c: int) -> int:
        return min(self.spec.chunk, self.spec.total - c * self.spec.chunk)

    def finish(self) -> Summary:
        """Write the output (every chunk done) and return the summary; ``OUT.parts`` stays."""
        self._stop()
        self._raise_failure()
        if self.summary.chunks != self.spec.n_chunks:
            raise RuntimeError(f"{self.spec.n_chunks - self.summary.chunks} chunks are missing")
        if self._rows is not None:
            self._rows.finish()
            self._rows = None
            self._columns.close()
        else:
            self._columns.finish()
            os.replace(self.parts / COLUMNS, self.out)
        return self.summary

    def close(self) -> None:
        """Close the files, leaving ``OUT.parts`` as it is (an interrupted run: resumable).

        The chunks already handed to :meth:`add` are written first.
        """
        self._stop()
        if self._rows is not None:
            self._rows.close()
            self._rows = None
        if self._columns is not None:
            self._columns.close()


def _read_marker(path: Path) -> dict[str, np.ndarray] | None:
    """A chunk's marker, or ``None`` where it was cut short (no zip directory, a CRC-32 that fails)."""
    try:
        with np.load(path) as d:
            return {k: d[k] for k in d.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile):
        path.unlink(missing_ok=True)
        return None


class _ParquetRows:
    """The ``.parquet`` output written row group by row group in the sweep's order."""

    def __init__(self, store: SweepStore, done: set[int]):
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise InputError(
                "parquet output needs pyarrow: pip install 'jacserve[parquet]', or use .npz"
            ) from None
        self._pa, self.store = pa, store
        spec = store.spec
        fields = [("index", pa.int64())] + [(n, pa.float64()) for n in store.names]
        fields += [(m, pa.int64() if m == "rank" else pa.float64()) for m in spec.measures]
        self.schema = pa.schema(fields, metadata={"jacserve.sweep": store.meta})
        self.tmp = store.out.with_name(store.out.name + ".tmp")
        self._writer = pq.ParquetWriter(
            self.tmp, self.schema, compression="none", use_dictionary=False, write_statistics=True
        )
        self._next = 0  # the first chunk not yet in a row group
        self._ahead = set(done)  # chunks written to columns.npz but not yet to the Parquet file
        self._pending: list[list[np.ndarray]] = [[] for _ in fields]
        self._rows = 0
        self._advance()

    def add(self, c: int, result: dict, Q: np.ndarray) -> None:
        if c == self._next:
            self._take(result, Q)
            self._next += 1
        else:
            self._ahead.add(c)
        self._advance()

    def _advance(self) -> None:
        while self._next in self._ahead:  # its turn has come: read it back
            self._ahead.discard(self._next)
            self._take(*self.store.read(self._next))
            self._next += 1

    def _take(self, result: dict, Q: np.ndarray) -> None:
        cols = [result["index"], *np.ascontiguousarray(Q.T)]  # one transpose: the joints' columns
        cols += [result[m] for m in self.store.spec.measures]
        for pending, col in zip(self._pending, cols):
            pending.append(col)
        self._rows += len(result["index"])
        if self._rows >= ROW_GROUP:
            self._flush()

    def _flush(self) -> None:
        if not self._rows:
            return
        pa = self._pa
        arrays = [
            pa.chunked_array([pa.array(x, type=f.type) for x in pending], type=f.type)
            for pending, f in zip(self._pending, self.schema)
        ]
        self._writer.write_table(pa.Table.from_arrays(arrays, schema=self.schema), row_group_size=self._rows)
        self._pending = [[] for _ in self.schema]
        self._rows = 0

    def finish(self) -> None:
        self._flush()
        self._writer.close()
        self._writer = None
        os.replace(self.tmp, self.store.out)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None
            self.tmp.unlink(missing_ok=True)
