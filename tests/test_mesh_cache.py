"""The disk cache of the simplified link meshes (issue 25, item 4: the report's start-up).

A hit must give the placed vertices that reading the files gives (``arm_meshes(cache=False)``, and
Pinocchio's own placement of the STL's vertices, as in test_meshes.py); a changed file, a corrupt
entry and an unwritable folder must each fall back to reading the files. The cache folder is the
temporary one that conftest.py sets for every test (``JACSERVE_CACHE_DIR``).
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import jacserve
import test_meshes
from jacserve.present import mesh_cache, meshes
from test_meshes import STL, _nearest, _pinocchio_geometry, _stl_vertices

meshed = test_meshes.meshed  # the fixture: a package with an STL, and the URDF that draws it

SRC = Path(jacserve.__file__).resolve().parents[1]
Q = np.array([0.7, -0.4])


def _placed(arm, robot) -> dict[str, np.ndarray]:
    return {p.link: p.vertices for p in arm.placed(robot.state(Q))}


def _count_reads(monkeypatch) -> list[Path]:
    """Record each mesh file that ``arm_meshes`` reads (through trimesh)."""
    reads: list[Path] = []
    real = meshes._read_mesh

    def counting(visual):
        reads.append(visual.path)
        return real(visual)

    monkeypatch.setattr(meshes, "_read_mesh", counting)
    return reads


def _entries() -> list[Path]:
    folder = mesh_cache.cache_dir()
    return sorted(folder.glob("*.npz")) if folder.is_dir() else []


def test_a_hit_places_the_vertices_that_reading_the_files_gives(meshed, monkeypatch):
    root, urdf, _ = meshed
    robot = jacserve.load(urdf, package_paths=[root / "pkgs"])
    uncached = meshes.arm_meshes(robot, cache=False)
    assert _entries() == []  # cache=False writes nothing
    reads = _count_reads(monkeypatch)
    first = meshes.arm_meshes(robot)  # a miss: reads both files, writes the entry
    assert len(reads) == 2 and len(_entries()) == 1
    hit = meshes.arm_meshes(robot)
    assert len(reads) == 2  # no file read again
    expected = _placed(uncached, robot)
    for arm in (first, hit):
        got = _placed(arm, robot)
        assert got.keys() == expected.keys()
        for link in expected:
            assert np.array_equal(got[link], expected[link]), link
            assert np.array_equal(
                next(p.faces for p in arm.parts if p.link == link),
                next(p.faces for p in uncached.parts if p.link == link),
            )
    # and independently of jacserve's reading: Pinocchio's placement of the STL's own vertices
    for link, oMg, scale in _pinocchio_geometry(urdf, root / "pkgs", Q):
        if link != "base":
            want = (_stl_vertices(STL) * scale) @ oMg.rotation.T + oMg.translation
            assert np.max(_nearest(_placed(hit, robot)[link].astype(float), want)) < 1e-6, link


def test_a_changed_mesh_file_is_read_again(meshed, monkeypatch):
    root, urdf, _ = meshed
    robot = jacserve.load(urdf, package_paths=[root / "pkgs"])
    stl = root / "pkgs" / "meshpkg" / "meshes" / "part.stl"
    before = _placed(meshes.arm_meshes(robot), robot)
    reads = _count_reads(monkeypatch)
    st = stl.stat()
    os.utime(stl, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))  # touched: same bytes
    meshes.arm_meshes(robot)
    assert len(reads) == 2
    stl.write_text(STL.replace("vertex 0.1 0.2 0.05", "vertex 0.1 0.2 0.25"))  # one vertex moved 0.2 m
    os.utime(stl, ns=(st.st_atime_ns, st.st_mtime_ns + 2_000_000_000))
    after = _placed(meshes.arm_meshes(robot), robot)
    assert len(reads) == 4
    assert np.array_equal(after["base"], before["base"])  # the box is unchanged
    moved = np.max(np.linalg.norm(np.sort(after["l1"], axis=0) - np.sort(before["l1"], axis=0), axis=1))
    assert moved > 0.1  # l1's scale along z is 1.5: the vertex moved 0.3 m in the link's frame


@pytest.mark.parametrize("damage", [b"", b"not a zip file", "truncated"])
def test_a_corrupt_entry_is_ignored_and_rebuilt(meshed, monkeypatch, damage):
    root, urdf, _ = meshed
    robot = jacserve.load(urdf, package_paths=[root / "pkgs"])
    expected = _placed(meshes.arm_meshes(robot, cache=False), robot)
    meshes.arm_meshes(robot)
    (entry,) = _entries()
    good = entry.read_bytes()
    entry.write_bytes(good[: len(good) // 2] if damage == "truncated" else damage)
    reads = _count_reads(monkeypatch)
    got = _placed(meshes.arm_meshes(robot), robot)
    assert len(reads) == 2  # rebuilt from the files
    assert all(np.array_equal(got[k], expected[k]) for k in expected) and got.keys() == expected.keys()
    assert mesh_cache.load(entry.stem) is not None  # rewritten, readable again
    meshes.arm_meshes(robot)
    assert len(reads) == 2


def test_an_unwritable_cache_folder_still_draws_the_meshes(meshed, monkeypatch, tmp_path, caplog, capsys):
    root, urdf, _ = meshed
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("JACSERVE_CACHE_DIR", str(blocker))  # its meshes/ cannot be made, even by root
    robot = jacserve.load(urdf, package_paths=[root / "pkgs"])
    expected = _placed(meshes.arm_meshes(robot, cache=False), robot)
    with caplog.at_level(logging.DEBUG, logger="jacserve"):
        for _ in range(2):
            arm = meshes.arm_meshes(robot)
            assert not arm.missing
            got = _placed(arm, robot)
            assert all(np.array_equal(got[k], expected[k]) for k in expected)
    assert [r.levelno for r in caplog.records] in ([], [logging.DEBUG])  # at most one debug line
    assert capsys.readouterr().err == ""
    assert blocker.read_text() == "not a folder"


_ANALYZE = """\
import sys
from jacserve.cli.main import main
urdf, pkgs, out = sys.argv[1:]
code = main(["analyze", urdf, "--package-path", pkgs, "--q", "0.7,-0.4", "--report", out])
print(code, "trimesh" in sys.modules)
"""


def test_a_warm_cache_never_imports_trimesh(meshed, tmp_path):
    root, urdf, _ = meshed
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")])}
    argv = [sys.executable, "-c", _ANALYZE, str(urdf), str(root / "pkgs"), str(tmp_path / "r.html")]
    runs = [subprocess.run(argv, env=env, capture_output=True, text=True, timeout=120) for _ in range(2)]
    assert [r.stdout.split()[-2:] for r in runs] == [["0", "True"], ["0", "False"]], [r.stderr for r in runs]
    assert '"legendgroup":"meshes"' in (tmp_path / "r.html").read_text()
