"""The placed ``.npz`` of a sweep: written in any order, its CRC-32s are right without reading it back."""

from __future__ import annotations

import os
import zipfile
import zlib

import numpy as np
import pytest

from jacserve.analysis import sweep_npz
from jacserve.analysis.sweep_npz import Member, PlacedNpz, crc32_combine


@pytest.mark.parametrize("len_a, len_b", [(0, 0), (5, 0), (0, 7), (13, 1), (1000, 80_000), (3, 1 << 20)])
def test_crc32_combine_is_the_crc_of_the_concatenation(len_a, len_b):
    rng = np.random.default_rng(len_a + len_b)
    a, b = rng.bytes(len_a), rng.bytes(len_b)
    assert crc32_combine(zlib.crc32(a), zlib.crc32(b), len_b) == zlib.crc32(a + b)  # zlib: independent


def _write(path, order, chunk=700, rows=7000, overlap=False):
    values = np.random.default_rng(1).random((rows, 3))
    npz = PlacedNpz(path, [Member("q", np.float64, (rows, 3)), Member("i", np.int64, (rows,))])
    for c in order:
        npz.write("q", c * chunk, values[c * chunk : (c + 1) * chunk])
        npz.write("i", c * chunk, np.arange(c * chunk, min((c + 1) * chunk, rows)))
    if overlap:  # a slice ahead of the front written over by another: the same values, read back
        npz.write("q", 5 * chunk - 3, values[5 * chunk - 3 : 6 * chunk])
    return npz, values


@pytest.mark.parametrize("order", [range(10), [3, 1, 0, 2, 9, 5, 4, 6, 8, 7], [9, 8, 7, 6, 5, 4, 3, 2, 1, 0]])
def test_chunks_in_any_order_give_right_checksums_without_reading_back(tmp_path, monkeypatch, order):
    npz, values = _write(tmp_path / "o.npz", order)
    reads = []
    pread = os.pread
    monkeypatch.setattr(sweep_npz.os, "pread", lambda *a: reads.append(a) or pread(*a))
    npz.finish()
    assert not reads  # every CRC-32 kept running, none read back
    with zipfile.ZipFile(tmp_path / "o.npz") as z:
        assert z.testzip() is None  # zipfile checks each member's CRC-32 against its bytes
    with np.load(tmp_path / "o.npz") as d:
        assert np.array_equal(d["q"], values) and np.array_equal(d["i"], np.arange(7000))


def test_a_slice_written_over_is_read_back_for_its_checksum(tmp_path, monkeypatch):
    npz, values = _write(tmp_path / "o.npz", [0, 1, 2, 3, 6, 5, 4, 7, 8, 9], overlap=True)
    reads = []
    pread = os.pread
    monkeypatch.setattr(sweep_npz.os, "pread", lambda *a: reads.append(a) or pread(*a))
    npz.finish()
    assert reads
    with zipfile.ZipFile(tmp_path / "o.npz") as z:
        assert z.testzip() is None
    with np.load(tmp_path / "o.npz") as d:
        assert np.array_equal(d["q"], values)
