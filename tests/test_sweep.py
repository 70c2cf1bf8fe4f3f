"""Joint-space sweeps: the seed arm's singular lines, Dask equality, bounded memory, resuming."""

from __future__ import annotations

import json
import tracemalloc

import numpy as np
import pytest

from jacserve import InputError
from jacserve.cli import main
from jacserve.kinematics import jacobian as batched
from jacserve.sweep import make_spec, parse_grid, run_sweep


def seed_spec(robot, grid="joint1=-pi:pi:13,joint2=-pi:pi:25", chunk=40):
    r = robot("planar-2r")
    return r, make_spec(
        r,
        rows="vx,vy",
        grid=parse_grid(r, grid),
        chunk=chunk,
        measures=("manipulability", "sigma_min", "rank", "det"),
    )


def test_seed_arm_grid_sweep_finds_exactly_theta2_zero_and_pi(robot, tmp_path):
    r, spec = seed_spec(robot)
    summary = run_sweep(spec, tmp_path / "s.npz", r)
    out = np.load(tmp_path / "s.npz")
    t2 = np.linspace(-np.pi, np.pi, 25)
    T2 = np.tile(t2, 13)  # flat index = i1 * 25 + i2, as the sweep unravels it
    deficient = out["rank"] < 2
    assert set(np.round(T2.ravel()[deficient], 12)) == {round(-np.pi, 12), 0.0, round(np.pi, 12)}
    assert deficient.sum() == 13 * 3
    # Independent: det J = l1 l2 sin θ2 at every grid point.
    assert np.allclose(out["det"], 0.5 * 0.3 * np.sin(T2.ravel()), atol=1e-15)
    assert all(c["kind"] == "boundary" for c in summary["closest_to_singular"])
    assert summary["measures"]["rank"]["min"] == 1 and summary["quantiles_exact"]


def test_grid_without_the_singular_values_reports_the_nearest_grid_points(robot, tmp_path):
    r, spec = seed_spec(robot, grid="joint1=0:1:3,joint2=-3:3:24")  # no grid point on θ2 = 0 or ±π
    summary = run_sweep(spec, tmp_path / "s.npz", r)
    t2_grid = np.linspace(-3, 3, 24)
    nearest = sorted(np.abs(t2_grid))[:2]  # the two grid values closest to θ2 = 0
    for c in summary["closest_to_singular"][:3]:
        assert abs(c["q"][1]) in nearest or abs(abs(c["q"][1]) - 3) < 1e-12
        assert c["kind"] == "boundary" and abs(np.sin(c["refined_q"][1])) < 1e-9


def test_dask_local_cluster_equals_the_local_run_bit_for_bit(robot, tmp_path):
    pytest.importorskip("distributed", reason="the dask extra is part of the test extra")
    r = robot("ur5")
    measures = ("manipulability", "sigma_min", "condition", "rank", "manipulability_translation")
    spec = make_spec(r, samples=6000, seed=3, chunk=1000, measures=measures)
    local = run_sweep(spec, tmp_path / "local.npz", r)
    dist = run_sweep(spec, tmp_path / "dask.npz", r, cluster="local:2")
    a, b = np.load(tmp_path / "local.npz"), np.load(tmp_path / "dask.npz")
    assert set(a.files) == set(b.files)
    for k in a.files:
        assert np.array_equal(a[k], b[k]), k
    assert local["measures"] == dist["measures"]


def test_memory_stays_bounded_by_the_chunk(robot, tmp_path, monkeypatch):
    r = robot("planar-3r")
    spec = make_spec(r, samples=200_000, seed=1, chunk=2000, measures=("manipulability", "sigma_min"))
    seen = []
    original = batched.batch_jacobians

    def spy(model, Q, *args, **kwargs):
        seen.append(len(Q))
        return original(model, Q, *args, **kwargs)

    monkeypatch.setattr(batched, "batch_jacobians", spy)
    tracemalloc.start()
    run_sweep(spec, tmp_path / "big.npz", r)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    whole = 200_000 * 6 * 3 * 8  # the (N, 6, n) Jacobians at once: 28.8 MB
    assert max(seen) <= 2000 and sum(seen) >= 200_000
    assert peak < whole / 2, f"peak traced memory {peak / 1e6:.1f} MB"
    assert np.load(tmp_path / "big.npz", mmap_mode="r")["sigma_min"].shape == (200_000,)


def test_interrupted_sweep_resumes_to_the_same_result(robot, tmp_path):
    r, spec = seed_spec(robot, chunk=20)
    full = run_sweep(spec, tmp_path / "full.npz", r)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, tmp_path / "part.npz", r, stop_after=5)
    parts = tmp_path / "part.npz.parts"
    assert len(list(parts.glob("chunk-*.npz"))) == 5 and not (tmp_path / "part.npz").exists()
    with pytest.raises(InputError, match="--resume"):
        run_sweep(spec, tmp_path / "part.npz", r)
    calls = []
    resumed = run_sweep(spec, tmp_path / "part.npz", r, resume=True, progress=lambda d, t: calls.append(d))
    assert len(calls) == spec.n_chunks - 5  # only the missing chunks were computed
    a, b = np.load(tmp_path / "full.npz"), np.load(tmp_path / "part.npz")
    for k in a.files:
        assert np.array_equal(a[k], b[k]), k
    for key in ("measures", "closest_to_singular"):  # the summary of the chunks written before too
        assert json.dumps(resumed.to_dict()[key]) == json.dumps(full.to_dict()[key]), key
    other = make_spec(r, rows="vx,vy", grid=parse_grid(r, "joint1=0:1:2,joint2=0:1:2"), chunk=20)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(other, tmp_path / "x.npz", r, stop_after=0)
    with pytest.raises(InputError, match="different sweep"):
        run_sweep(spec, tmp_path / "x.npz", r, resume=True)


def test_parquet_output_and_cli(tmp_path, capsys):
    pytest.importorskip("pyarrow", reason="parquet output needs pyarrow (in the test extra)")
    import pyarrow.parquet as pq

    out = tmp_path / "s.parquet"
    code = main(
        [
            "sweep",
            "planar-2r",
            "--grid",
            "joint1=0:1:4,joint2=-pi:pi:9",
            "--chunk",
            "7",
            "--measure",
            "sigma_min,rank",
            "--out",
            str(out),
            "--json",
        ]
    )
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["configurations"] == 36 and summary["chunks"] == 6
    assert (summary["frame"], summary["rows"], summary["form"]) == ("tip", ["vx", "vy"], "conventional")
    table = pq.read_table(out)
    assert table.column_names == ["index", "joint1", "joint2", "sigma_min", "rank"]
    assert table.num_rows == 36 and sorted(table["index"].to_pylist()) == list(range(36))
    meta = json.loads(table.schema.metadata[b"jacserve.sweep"])
    assert meta["grid_joints"] == ["joint1", "joint2"]


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["--grid", "nojoint=0:1:3"], "joints: joint1, joint2"),
        (["--grid", "joint1=0:1"], "start:stop:count"),
        (["--samples", "10", "--measure", "bogus"], "unknown measure"),
        (["--samples", "10", "--grid", "joint1=0:1:2"], "or --samples N"),
    ],
)
def test_sweep_errors_are_one_line(tmp_path, capsys, argv, needle):
    assert main(["sweep", "planar-2r", *argv, "--out", str(tmp_path / "o.npz")]) == 1
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1


def test_measure_all_is_every_measure_by_name(tmp_path):
    names = "manipulability,sigma_min,sigma_max,condition,inverse_condition,rank,det,"
    names += "manipulability_translation,manipulability_rotation"
    argv = ["sweep", "planar-2r", "--samples", "300", "--chunk", "100", "--seed", "5"]
    assert main([*argv, "--measure", "all", "--out", str(tmp_path / "all.npz")]) == 0
    assert main([*argv, "--measure", names, "--out", str(tmp_path / "named.npz")]) == 0
    with np.load(tmp_path / "all.npz") as a, np.load(tmp_path / "named.npz") as b:
        assert a.files == b.files and set(names.split(",")) <= set(a.files)
        assert all(a[k].dtype == b[k].dtype and a[k].tobytes() == b[k].tobytes() for k in a.files)


def test_sweep_refuses_a_missing_directory_and_a_huge_grid(robot, tmp_path):
    r = robot("planar-2r")
    spec = make_spec(r, rows="vx,vy", grid=parse_grid(r, "joint1=0:1:2,joint2=0:1:2"), chunk=2)
    with pytest.raises(InputError, match="does not exist"):
        run_sweep(spec, tmp_path / "missing" / "s.npz", r)
    assert not (tmp_path / "missing").exists()
    with pytest.raises(InputError, match="more than 1e12"):
        make_spec(r, grid=parse_grid(r, "joint1=0:1:10000000,joint2=0:1:10000000"))


def _reference_chunk(r, spec, c):
    """Every measure of chunk c from LAPACK (np.linalg.svd / det) on Pinocchio's Jacobians."""
    from jacserve.core import numerics
    from jacserve.core.conventions import select_rows

    _, Q = spec.configurations(c)
    labels = select_rows(spec.rows, "conventional")[1]
    J = batched.jacobians(r, Q, spec.frame, "conventional", None, spec.rows)  # one Pinocchio call each
    S = np.linalg.svd(J, compute_uv=False)
    S_s = np.linalg.svd(r.scaling(labels, spec.frame).matrix(J), compute_uv=False)
    out = {
        "manipulability": np.prod(S, axis=1),
        "sigma_min": S[:, -1],
        "sigma_max": S[:, 0],
        "condition": S[:, 0] / S[:, -1],
        "inverse_condition": S[:, -1] / S[:, 0],
        "rank": np.sum(S_s > numerics.RANK_RTOL * np.maximum(1.0, S_s[:, :1]), axis=1),
        "smallest": np.sort(S_s[:, -1])[:10],
    }
    if J.shape[1] == J.shape[2]:
        out["det"] = np.linalg.det(J)
    for name, want in (("translation", ("vx", "vy", "vz")), ("rotation", ("wx", "wy", "wz"))):
        sel = [i for i, lab in enumerate(labels) if lab in want]
        out[f"manipulability_{name}"] = np.prod(np.linalg.svd(J[:, sel], compute_uv=False), axis=1)
    return out, S[:, 0]


@pytest.mark.parametrize(
    "model, rows, grid",
    [
        ("ur5", None, None),
        ("panda", "vx,vy,vz,wz", None),
        ("planar-2r", "vx,vy,wz", "joint1=-pi:pi:9,joint2=-pi:pi:41"),  # through exact singularities
    ],
)
def test_chunk_measures_equal_lapack_on_pinocchio(robot, model, rows, grid):
    from jacserve.analysis.sweep import MEASURES

    r = robot(model)
    measures = [m for m in MEASURES if m != "det" or rows is None or len(rows.split(",")) == r.n]
    if grid is None:
        spec = make_spec(r, rows=rows, samples=3000, chunk=1500, measures=measures)
    else:
        spec = make_spec(r, rows=rows, grid=parse_grid(r, grid), chunk=200, measures=measures)
    _assert_chunks_equal_lapack(r, spec)


def _assert_chunks_equal_lapack(r, spec):
    """Every measure of every chunk of ``spec`` against :func:`_reference_chunk` (LAPACK)."""
    from jacserve.analysis.sweep import compute_chunk

    for c in range(spec.n_chunks):
        got = compute_chunk(spec, c)
        want, smax = _reference_chunk(r, spec, c)
        p = min(len(spec.rows.split(",")) if spec.rows else 6, r.n)  # singular values per configuration
        for m in spec.measures:
            w, g = want[m], got[m]
            if m == "rank":
                assert np.array_equal(g, w), m
            elif m in ("condition", "inverse_condition"):
                finite = want["sigma_min"] > 1e-6 * smax  # well defined: relative accuracy ~ eps cond
                assert np.allclose(g[finite], w[finite], rtol=1e-9, atol=0), m
            else:
                # Each sigma within 1e-12 sigma_max; a product of k of them within k 1e-12 sigma_max^k.
                k = {"manipulability": p, "det": p}.get(
                    m, min(3, p) if m.startswith("manipulability_") else 1
                )
                assert np.max(np.abs(g - w) / smax**k) < k * 1e-12, m
        atol = 1e-12 * np.max(smax)
        assert np.allclose(
            np.sort(got["smallest:sigma_min"]),
            want["smallest"][: len(got["smallest:sigma_min"])],
            rtol=0,
            atol=atol,
        )


@pytest.mark.parametrize(
    "kind, grid",
    [
        # elbow (elbow_joint = 0, ±pi) and wrist (wrist_2_joint = 0, ±pi) singular lines, both at
        # once, among regular configurations
        ("elbow and wrist", "shoulder_lift_joint=-pi:pi:7,elbow_joint=-pi:pi:9,wrist_2_joint=-pi:pi:5"),
        # at a shoulder singularity throughout: the base and last joints do not change it
        ("shoulder", "shoulder_pan_joint=-pi:pi:13,wrist_3_joint=-pi:pi:7"),
    ],
)
def test_ur5_measures_at_its_singularities_equal_lapack(robot, kind, grid):
    from jacserve.analysis.scan import refine
    from jacserve.analysis.sweep import MEASURES, compute_chunk

    r = robot("ur5")
    q = np.array([0.0, -1.2, 0.3, -1.0, 1.2, 0.0])
    if kind == "shoulder":  # moved onto the shoulder singularity along shoulder_lift_joint
        q, s, _ = refine(r, q, r.resolve_frame(None), None, None, [1], 1e-12)
        assert s <= 1e-12
    spec = make_spec(r, q=q, grid=parse_grid(r, grid), chunk=97, measures=MEASURES)
    _assert_chunks_equal_lapack(r, spec)
    rank = np.concatenate([compute_chunk(spec, c)["rank"] for c in range(spec.n_chunks)])
    assert set(rank.tolist()) == ({5, 6} if kind != "shoulder" else {5})  # the singular ones are there


def test_closest_configurations_are_those_of_a_stable_sort():
    from jacserve.analysis import sweep

    rng = np.random.default_rng(0)
    for finite in (0, 3, 10, 40):
        v = np.full(60, np.inf)
        v[rng.choice(60, finite, replace=False)] = rng.choice([0.5, 0.25, 1e-9], finite)  # with ties
        v[rng.choice(60, 5, replace=False)] = np.nan
        assert np.array_equal(sweep._smallest(v, 10), np.argsort(v, kind="stable")[:10])


_RSS_PROBE = """
import resource, sys
import jacserve
from jacserve.sweep import make_spec, run_sweep
r = jacserve.load("planar-3r")
measures = ("manipulability", "sigma_min", "rank")
warm = make_spec(r, samples=20_000, seed=2, chunk=5000, measures=measures)
run_sweep(warm, sys.argv[2] + ".warm" + sys.argv[3], r)  # imports, kernels, writers: not counted
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
spec = make_spec(r, samples=int(sys.argv[1]), seed=1, chunk=5000, measures=measures)
run_sweep(spec, sys.argv[2] + sys.argv[3], r)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before)
"""


@pytest.mark.parametrize("suffix", [".npz", ".parquet"])
def test_peak_memory_does_not_grow_with_the_number_of_configurations(tmp_path, suffix):
    import subprocess
    import sys

    if suffix == ".parquet":
        pytest.importorskip("pyarrow", reason="parquet output needs pyarrow (in the test extra)")
    growth = {}
    for n in (300_000, 1_500_000):  # 5 times the configurations, in chunks of 5000
        proc = subprocess.run(
            [sys.executable, "-c", _RSS_PROBE, str(n), str(tmp_path / f"s{n}"), suffix],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert proc.returncode == 0, proc.stderr
        growth[n] = int(proc.stdout.split()[-1]) * 1024  # ru_maxrss: KiB
    # Kept in memory, the 1.2 million more configurations' values (index, 3 joints, 3 measures)
    # would be 67 MB; chunked (and both sweeps longer than a Parquet row group), the peak stays
    # where the smaller sweep left it.
    extra = 1_200_000 * 8 * 7
    assert growth[1_500_000] - growth[300_000] < extra / 4, growth


def test_an_interrupted_parquet_sweep_resumes_to_the_same_file(robot, tmp_path):
    pytest.importorskip("pyarrow", reason="parquet output needs pyarrow (in the test extra)")
    import pyarrow.parquet as pq

    r = robot("ur5")
    spec = make_spec(r, samples=5000, seed=4, chunk=300, measures=("sigma_min", "rank", "det"))
    run_sweep(spec, tmp_path / "full.parquet", r)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, tmp_path / "part.parquet", r, stop_after=7)
    assert not (tmp_path / "part.parquet").exists()
    run_sweep(spec, tmp_path / "part.parquet", r, resume=True)  # 7 chunks read back, 10 computed
    a, b = pq.read_table(tmp_path / "full.parquet"), pq.read_table(tmp_path / "part.parquet")
    assert a.schema.equals(b.schema, check_metadata=True) and a.equals(b)
    with _npz_of(r, spec, tmp_path) as d:  # and the .npz values
        assert np.array_equal(b["index"].to_numpy(), d["index"])
        assert np.array_equal(np.column_stack([b[j].to_numpy() for j in r.joint_names]), d["q"])
        assert np.array_equal(b["det"].to_numpy(), d["det"]) and b["rank"].type == "int64"


def _npz_of(r, spec, tmp_path):
    run_sweep(spec, tmp_path / "same.npz", r)
    return np.load(tmp_path / "same.npz")


def test_a_partial_sweep_of_the_previous_layout_resumes(robot, tmp_path):
    """Parts of the layout before (a .npz of values per chunk, no columns file) are taken in, not redone."""
    from jacserve.analysis.sweep import compute_chunk

    r, spec = seed_spec(robot, chunk=20)
    full = run_sweep(spec, tmp_path / "full.npz", r)
    parts = tmp_path / "old.npz.parts"
    parts.mkdir()
    info = {"key": spec.key(), "model": spec.model, "total": spec.total, "chunk": spec.chunk}
    (parts / "manifest.json").write_text(json.dumps({**info, "n_chunks": spec.n_chunks}))
    for c in (0, 3, 4, 9):  # what the previous version wrote for each finished chunk
        np.savez(parts / f"chunk-{c:08d}.npz", **compute_chunk(spec, c))
    calls = []
    old = run_sweep(spec, tmp_path / "old.npz", r, resume=True, progress=lambda d, t: calls.append(d))
    assert len(calls) == spec.n_chunks - 4
    a, b = np.load(tmp_path / "full.npz"), np.load(tmp_path / "old.npz")
    for k in a.files:
        assert np.array_equal(a[k], b[k]), k
    assert json.dumps(old.to_dict()["measures"]) == json.dumps(full.to_dict()["measures"])


def test_a_marker_cut_short_counts_as_not_written(robot, tmp_path):
    r, spec = seed_spec(robot, chunk=20)
    run_sweep(spec, tmp_path / "full.npz", r)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, tmp_path / "part.npz", r, stop_after=6)
    cut = tmp_path / "part.npz.parts" / "chunk-00000002.npz"
    cut.write_bytes(cut.read_bytes()[:-30])  # as a crash in the middle of writing it leaves it
    calls = []
    run_sweep(spec, tmp_path / "part.npz", r, resume=True, progress=lambda d, t: calls.append(d))
    assert len(calls) == spec.n_chunks - 5  # chunk 2 computed again
    a, b = np.load(tmp_path / "full.npz"), np.load(tmp_path / "part.npz")
    for k in a.files:
        assert np.array_equal(a[k], b[k]), k


_OPENMP_PROBE = """
import os, sys
seen = []  # OMP_WAIT_POLICY when pinocchio (which loads OpenMP, reading it once) is first imported


class Hook:
    def find_spec(self, name, path=None, target=None):
        if name == "pinocchio" and not seen:
            seen.append(os.environ.get("OMP_WAIT_POLICY"))


sys.meta_path.insert(0, Hook())
from jacserve.cli import main

assert main(["sweep", "planar-2r", "--samples", "100", "--out", sys.argv[1]]) == 0
print(seen)
"""


@pytest.mark.parametrize("given, expected", [(None, "PASSIVE"), ("ACTIVE", "ACTIVE")])
def test_the_sweep_command_lets_idle_kernel_threads_sleep_before_openmp_loads(tmp_path, given, expected):
    """Spinning OpenMP threads would hold the core the writer thread needs; the user's policy stands."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    src = str(Path(__file__).resolve().parents[1] / "src")
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    env["PYTHONPATH"] = os.pathsep.join(p for p in (src, env.get("PYTHONPATH", "")) if p)
    if given:
        env["OMP_WAIT_POLICY"] = given
    proc = subprocess.run(
        [sys.executable, "-c", _OPENMP_PROBE, str(tmp_path / "s.npz")],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split("\n")[-2] == repr([expected])


def test_a_parquet_writer_queue_holds_a_row_group_of_chunks(robot, tmp_path):
    """While the writer thread encodes a row group, the computing thread goes on (up to one more)."""
    pytest.importorskip("pyarrow", reason="parquet output needs pyarrow (in the test extra)")
    from jacserve.analysis import sweep_store

    r = robot("planar-2r")
    for chunk, suffix in ((5000, ".parquet"), (5000, ".npz"), (10**6, ".parquet")):
        spec = make_spec(r, samples=2 * 10**6, chunk=chunk, measures=("sigma_min",))
        store = sweep_store.SweepStore(spec, tmp_path / f"o{chunk}{suffix}", r.joint_names, "{}", False)
        try:
            depth = store._queue.maxsize
        finally:
            store.close()
        if suffix == ".parquet":
            assert depth * chunk >= sweep_store.ROW_GROUP and depth >= sweep_store.QUEUED
            assert (depth - 1) * chunk < max(sweep_store.ROW_GROUP, sweep_store.QUEUED * chunk)
        else:
            assert depth == sweep_store.QUEUED


def test_random_configurations_are_the_seeded_draws_scaled_to_the_limits(robot):
    """Chunk c's q is lo + (hi - lo) r, r drawn from default_rng([seed, c]), element by element."""
    r = robot("ur5")
    spec = make_spec(r, samples=2500, seed=11, chunk=1000)
    lo, hi = (np.array(x) for x in r.sampling_range())
    for c in range(spec.n_chunks):  # the last chunk shorter
        idx, Q = spec.configurations(c)
        draws = np.random.default_rng([11, c]).random((len(idx), r.n))
        assert np.array_equal(idx, np.arange(1000 * c, min(1000 * (c + 1), 2500)))
        assert Q.tobytes() == (draws * (hi - lo) + lo).tobytes()
