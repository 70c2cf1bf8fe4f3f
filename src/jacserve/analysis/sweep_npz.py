"""Uncompressed ``.npz`` files laid out before they are filled: every member's data at a fixed offset.

``np.savez`` builds an archive member by member from arrays in memory, so an output larger than
memory would be written to disk twice (the arrays, then the zip). For arrays whose dtype and shape
are known beforehand the offset of every element is known, so here the layout comes first: a
:class:`PlacedNpz` reserves each member's place in one file, slices are written in place as they
are computed (``os.pwrite``, in any order, from any number of calls), and only the zip's local
headers, CRC-32s and central directory are written at the end. A CRC-32 is kept running while a
member is written (no second pass): a slice written ahead of the front keeps its own CRC-32 until
the front reaches it, and the two are then combined (:func:`crc32_combine`), so a member written in
any order (a Dask cluster's) is never read back for it; only a member reopened after an
interruption, or rewritten where it was written before, is read back once at the end.

The archive is what ``np.savez`` writes, stored (no compression): one ``NAME.npy`` member per
array with numpy's version 1.0 ``.npy`` header. Every member carries ZIP64 sizes and offsets (any
size, any position); ``np.load``, :mod:`zipfile` and ``unzip`` read it. :func:`npz_bytes` builds a
small archive in memory the same way (one write instead of ``np.savez``'s per-member calls).
"""

from __future__ import annotations

import functools
import io
import os
import struct
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Member", "PlacedNpz", "crc32_combine", "npy_header", "npz_bytes"]

_LOCAL = struct.Struct("<IHHHHHIIIHH")  # local file header
_CENTRAL = struct.Struct("<IHHHHHHIIIHHHHHII")  # central directory entry
_ZIP64_LOCAL = struct.Struct("<HHQQ")  # ZIP64 extra field: uncompressed, compressed size
_ZIP64_CENTRAL = struct.Struct("<HHQQQ")  # ... and the local header's offset
_EOCD64 = struct.Struct("<IQHHIIQQQQ")  # ZIP64 end of central directory record
_LOCATOR64 = struct.Struct("<IIQI")
_EOCD = struct.Struct("<IHHHHIIH")
_VERSION = 45  # ZIP64
_MADE_BY = (3 << 8) | _VERSION  # made on Unix (the permission bits below)
_PERMISSIONS = 0o600 << 16  # what np.savez's members get
_DOS_DATE = (0 << 9) | (1 << 5) | 1  # 1980-01-01 00:00: fixed, so the same sweep gives the same bytes
_U32 = 0xFFFFFFFF
_READ_BLOCK = 1 << 23  # bytes read at a time to compute a CRC-32 afterwards
_CRC_POLY = 0xEDB88320  # CRC-32 (zlib's), reflected


def _multmodp(a: int, b: int) -> int:
    """``a b`` modulo the CRC-32 polynomial (both reflected, as zlib holds them)."""
    m, p = 1 << 31, 0
    while True:
        if a & m:
            p ^= b
            if not a & (m - 1):
                return p
        m >>= 1
        b = (b >> 1) ^ _CRC_POLY if b & 1 else b >> 1


_X2N = [1 << 30]  # x^(2^k) modulo the polynomial, k = 0..31
for _ in range(31):
    _X2N.append(_multmodp(_X2N[-1], _X2N[-1]))


@functools.lru_cache(maxsize=64)
def _shift(nbytes: int) -> int:
    """``x^(8 nbytes)`` modulo the polynomial: what a CRC-32 is multiplied by across ``nbytes``."""
    p, k = 1 << 31, 3
    while nbytes:
        if nbytes & 1:
            p = _multmodp(_X2N[k & 31], p)
        nbytes >>= 1
        k += 1
    return p


@functools.lru_cache(maxsize=64)
def _shift_tables(nbytes: int) -> tuple[tuple[int, ...], ...]:
    """``_multmodp(_shift(nbytes), c)`` for each byte of ``c`` apart: four tables of 256 (linear in ``c``)."""
    p = _shift(nbytes)
    basis = [_multmodp(p, 1 << bit) for bit in range(32)]
    tables = []
    for k in range(4):
        t = [0] * 256
        for v in range(1, 256):
            low = v & -v  # v's lowest set bit: t[v] = t[v without it] ^ its image
            t[v] = t[v ^ low] ^ basis[8 * k + low.bit_length() - 1]
        tables.append(tuple(t))
    return tuple(tables)


def crc32_combine(crc_a: int, crc_b: int, len_b: int) -> int:
    """``zlib.crc32(a + b)`` from ``crc_a = zlib.crc32(a)``, ``crc_b = zlib.crc32(b)`` and ``len(b)``.

    zlib's ``crc32_combine`` (not in Python's :mod:`zlib`): the CRC of ``a`` carried across
    ``len(b)`` bytes of zeros, then ``b``'s added; a microsecond for a length seen before (its
    tables cached: the carrying is linear, one table lookup a byte of ``crc_a``).
    """
    t0, t1, t2, t3 = _shift_tables(len_b)
    a = crc_a & _U32
    return t0[a & 0xFF] ^ t1[(a >> 8) & 0xFF] ^ t2[(a >> 16) & 0xFF] ^ t3[a >> 24] ^ crc_b


def npy_header(dtype, shape: Sequence[int]) -> bytes:
    """The ``.npy`` header (format 1.0, as ``np.save`` writes it) of a C-order array."""
    return _npy_header(np.dtype(dtype), tuple(int(x) for x in shape))


@functools.lru_cache(maxsize=256)
def _npy_header(dtype: np.dtype, shape: tuple[int, ...]) -> bytes:
    buf = io.BytesIO()
    descr = np.lib.format.dtype_to_descr(np.dtype(dtype))
    np.lib.format.write_array_header_1_0(buf, {"descr": descr, "fortran_order": False, "shape": tuple(shape)})
    return buf.getvalue()


@dataclass
class Member:
    """One member of a :class:`PlacedNpz`: an array of ``shape`` and ``dtype``, or fixed ``content``.

    Attributes:
        name: the array's name (the member is ``name + ".npy"``).
        dtype, shape: the array's.
        content: the whole ``.npy`` body of a member known in advance (then dtype/shape unused).
    """

    name: str
    dtype: object = np.float64
    shape: tuple[int, ...] = ()
    content: bytes | None = None

    def body_head(self) -> bytes:
        """What precedes the array's data in the member: its ``.npy`` header (or all of ``content``)."""
        return self.content if self.content is not None else npy_header(self.dtype, self.shape)

    @property
    def data_bytes(self) -> int:
        """Bytes of the array's data after the header (0 for a fixed ``content``)."""
        if self.content is not None:
            return 0
        return int(np.prod(self.shape, dtype=np.int64)) * np.dtype(self.dtype).itemsize


def _local_header(name: bytes, crc: int, size: int) -> bytes:
    extra = _ZIP64_LOCAL.pack(1, 16, size, size)
    fixed = _LOCAL.pack(0x04034B50, _VERSION, 0, 0, 0, _DOS_DATE, crc, _U32, _U32, len(name), len(extra))
    return fixed + name + extra


def _directory(entries: Sequence[tuple[bytes, int, int, int]], start: int) -> bytes:
    """Central directory and end records for ``(name, crc, size, local header offset)`` at ``start``."""
    out = bytearray()
    for name, crc, size, offset in entries:
        extra = _ZIP64_CENTRAL.pack(1, 24, size, size, offset)
        out += _CENTRAL.pack(
            0x02014B50, _MADE_BY, _VERSION, 0, 0, 0, _DOS_DATE, crc, _U32, _U32,
            len(name), len(extra), 0, 0, 0, _PERMISSIONS, _U32,
        )  # fmt: skip
        out += name + extra
    n, size_cd, end64 = len(entries), len(out), start + len(out)
    out += _EOCD64.pack(0x06064B50, 44, _MADE_BY, _VERSION, 0, 0, n, n, size_cd, start)
    out += _LOCATOR64.pack(0x07064B50, 0, end64, 1)
    out += _EOCD.pack(0x06054B50, 0, 0, min(n, 0xFFFF), min(n, 0xFFFF), min(size_cd, _U32), _U32, 0)
    return bytes(out)


def npz_bytes(arrays: Mapping[str, np.ndarray]) -> bytes:
    """The bytes of an uncompressed ``.npz`` of ``arrays`` (what ``np.savez`` writes, in one piece)."""
    out, entries = bytearray(), []
    for key, a in arrays.items():
        a = np.ascontiguousarray(a)
        name = f"{key}.npy".encode()
        body = npy_header(a.dtype, a.shape) + a.tobytes()
        crc = zlib.crc32(body)
        entries.append((name, crc, len(body), len(out)))
        out += _local_header(name, crc, len(body)) + body
    return bytes(out) + _directory(entries, len(out))


class PlacedNpz:
    """An ``.npz`` file whose members' places are fixed first and whose arrays are written in place.

    ``PlacedNpz(path, members)`` creates the file (sparse: the unwritten parts hold no disk);
    ``PlacedNpz(path, members, reopen=True)`` opens one created with the same members before (an
    interrupted run: what it wrote stays). :meth:`write` puts rows of an array at their place;
    :meth:`read` gets them back; :meth:`finish` writes the headers and the directory and closes
    the file, which is then an ordinary ``.npz``. ``checksums=False`` keeps no running CRC-32s
    (for a file only read back; :meth:`finish` would then read every member once for them).
    """

    def __init__(
        self, path: str | os.PathLike, members: Sequence[Member], reopen: bool = False, checksums: bool = True
    ):
        self.path = os.fspath(path)
        self._members = {m.name: m for m in members}
        self._place: dict[str, tuple[int, int, int]] = {}  # name -> (local header, data, body size)
        self._running: dict[str, tuple[int, int] | None] = {}  # name -> (next data byte, CRC so far)
        self._ahead: dict[str, dict[int, tuple[int, int]]] = {}  # name -> {start: (bytes, CRC)} past it
        self._row: dict[str, int] = {}  # name -> bytes per row
        self._dtype = {m.name: np.dtype(m.dtype) for m in members}
        self._data_bytes = {m.name: m.data_bytes for m in members}  # (computed once: 11 us each)
        offset = 0
        for m in members:
            name = f"{m.name}.npy".encode()
            head = m.body_head()
            local = len(_local_header(name, 0, 0))
            self._place[m.name] = (offset, offset + local + len(head), len(head) + m.data_bytes)
            self._row[m.name] = int(np.prod(m.shape[1:], dtype=np.int64)) * np.dtype(m.dtype).itemsize
            self._running[m.name] = (0, zlib.crc32(head)) if checksums and not reopen else None
            self._ahead[m.name] = {}
            offset += local + len(head) + m.data_bytes
        self._end = offset
        flags = os.O_RDWR | (0 if reopen else os.O_CREAT | os.O_TRUNC)
        self._fd = os.open(self.path, flags, 0o644)
        if reopen and os.fstat(self._fd).st_size < self._end:
            os.close(self._fd)
            raise ValueError(f"{self.path} is shorter than its layout")
        if not reopen:
            os.ftruncate(self._fd, self._end)
            for m in members:  # the headers (final CRCs come at the end) and the fixed contents
                os.pwrite(self._fd, m.body_head(), self._place[m.name][1] - len(m.body_head()))

    def write(self, name: str, row: int, values: np.ndarray, crc: int | None = None) -> None:
        """Write ``values`` (rows of array ``name``, its dtype) starting at row ``row``.

        ``crc``: the CRC-32 of ``values``' bytes where the caller has it (computed where they were
        made, a Dask worker): taken into the member's CRC as it is, not computed again here. Bytes
        that differ from the ones it was computed on then make the member fail its CRC-32 check
        (``np.load``, :mod:`zipfile`, ``unzip -t``): corrupted on the way, they are not certified.
        """
        dtype = self._dtype[name]
        if not (isinstance(values, np.ndarray) and values.dtype == dtype and values.flags.c_contiguous):
            if crc is not None and np.asarray(values).dtype != dtype:
                crc = None  # converted here: not the bytes it was computed on
            values = np.ascontiguousarray(values, dtype=dtype)
        data = self._place[name][1]
        start = row * self._row[name]
        if start < 0 or start + values.nbytes > self._data_bytes[name]:
            shape = self._members[name].shape
            raise IndexError(f"rows {row}..{row + len(values)} are outside {name} {shape}")
        view = memoryview(values).cast("B")
        written = 0
        while written < len(view):  # pwrite may write less than asked (large writes)
            written += os.pwrite(self._fd, view[written:], data + start + written)
        self._checksum(name, start, view, crc)

    def _checksum(self, name: str, start: int, view: memoryview, crc_view: int | None = None) -> None:
        """Take the bytes ``view`` written at ``start`` (CRC-32 ``crc_view`` if known) into the member's."""
        running, ahead = self._running[name], self._ahead[name]
        if running is None:
            return
        front, crc = running
        if start == front:
            if crc_view is None:
                crc = zlib.crc32(view, crc)
            else:
                crc = crc32_combine(crc, crc_view, len(view))
            front += len(view)
            while front in ahead:  # the slices written ahead that the front now reaches
                size, piece = ahead.pop(front)
                front, crc = front + size, crc32_combine(crc, piece, size)
            self._running[name] = (front, crc)
        elif start > front and start not in ahead:
            ahead[start] = (len(view), zlib.crc32(view) if crc_view is None else crc_view)
        else:  # written before, here or over: read back at the end
            self._running[name], self._ahead[name] = None, {}

    def read(self, name: str, row: int, count: int) -> np.ndarray:
        """``count`` rows of array ``name`` from row ``row`` (what :meth:`write` put there)."""
        m = self._members[name]
        size = count * self._row[name]
        buf = os.pread(self._fd, size, self._place[name][1] + row * self._row[name])
        if len(buf) != size:
            raise ValueError(f"{self.path}: {name} ends early")
        return np.frombuffer(buf, dtype=m.dtype).reshape((count, *m.shape[1:])).copy()

    def _crc(self, name: str) -> int:
        m = self._members[name]
        _, data, size = self._place[name]
        running = self._running[name]
        if running is not None and running[0] == m.data_bytes and not self._ahead[name]:
            return running[1]
        start, crc = data - len(m.body_head()), 0  # read back: reopened, or written over (a slice left ahead)
        for at in range(start, start + size, _READ_BLOCK):
            crc = zlib.crc32(os.pread(self._fd, min(_READ_BLOCK, start + size - at), at), crc)
        return crc

    def finish(self) -> None:
        """Write the local headers with their CRC-32s and the central directory; close the file."""
        entries = []
        for name in self._members:
            head, _, size = self._place[name]
            crc, zname = self._crc(name), f"{name}.npy".encode()
            os.pwrite(self._fd, _local_header(zname, crc, size), head)
            entries.append((zname, crc, size, head))
        directory = _directory(entries, self._end)
        os.ftruncate(self._fd, self._end)
        os.pwrite(self._fd, directory, self._end)
        self.close()

    def close(self) -> None:
        """Close the file (what was written stays; :meth:`finish` was not necessarily called)."""
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1
