"""The batched singular values and determinants (kinematics/svd.py) against LAPACK and closed forms.

Every figure is checked against ``np.linalg.svd`` / ``np.linalg.det`` (LAPACK, another algorithm) and,
where the matrix is built from known singular values, against those. Tolerances are relative to
``σ_max`` (the accuracy any backward-stable SVD has), 1e-12.
"""

from __future__ import annotations

import numpy as np
import pytest

from jacserve.kinematics import fast, svd

pytestmark = pytest.mark.skipif(
    fast.backend() != "numba", reason="numba not installed: the kernels do not run"
)

TOL = 1e-12


def _orthogonal(rng, n):
    Q, R = np.linalg.qr(rng.standard_normal((n, n)))
    return Q * np.sign(np.diag(R))


def _built(rng, m, n, values):
    """``U diag(values) Vᵀ`` (m, n) with random orthogonal U, V: its singular values are ``values``."""
    S = np.zeros((m, n))
    S[np.arange(len(values)), np.arange(len(values))] = values
    return _orthogonal(rng, m) @ S @ _orthogonal(rng, n).T


def _assert_values(got, want):
    scale = np.max(want, axis=-1, keepdims=True)
    err = np.max(np.abs(got - want) / np.where(scale > 0, scale, 1.0))
    assert err <= TOL, err


@pytest.mark.parametrize("shape", [(6, 6), (6, 7), (7, 6), (3, 6), (6, 3), (2, 6), (2, 2), (1, 5), (6, 1)])
def test_random_matrices_equal_lapack(shape):
    rng = np.random.default_rng(sum(shape))
    A = rng.standard_normal((301, *shape)) * rng.uniform(0.01, 10.0, (301, 1, 1))
    got = svd.singular_values(A)
    assert got.shape == (301, min(shape))
    _assert_values(got, np.linalg.svd(A, compute_uv=False))


@pytest.mark.parametrize(
    "values",
    [
        (1.0, 0.5, 1e-3, 1e-8, 1e-12, 0.0),  # rank-deficient, with a spread of small values
        (1.0, 1.0, 1.0, 1.0 + 1e-10, 0.5, 0.5),  # clustered
        (2.0, 2.0, 2.0, 2.0, 2.0, 2.0),  # all equal
        (3.0, 1e-14, 1e-15, 0.0, 0.0, 0.0),  # nearly rank one
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),  # zero
    ],
)
def test_near_singular_matrices_equal_their_built_values_and_lapack(values):
    rng = np.random.default_rng(7)
    A = np.stack([_built(rng, 6, 6, values) for _ in range(40)])
    got = svd.singular_values(A)
    want = np.broadcast_to(np.sort(values)[::-1], got.shape)
    _assert_values(got, want)
    _assert_values(got, np.linalg.svd(A, compute_uv=False))


@pytest.mark.parametrize("width", [1e-12, 1e-10, 1e-8, 1e-6, 1e-4])
def test_clusters_of_every_width_equal_lapack(width):
    """Four singular values within ``width`` of each other (the Jacobi sweeps' slowest case, where
    the early stop after a sweep of rotations below 1e-8 is weakest): as accurate as LAPACK."""
    rng = np.random.default_rng(int(-np.log10(width)))
    values = (1.0, 0.7 + 3 * width, 0.7 + 2 * width, 0.7 + width, 0.7, 0.05)
    A = np.stack([_built(rng, 6, 6, values) for _ in range(200)])
    got = svd.singular_values(A)
    _assert_values(got, np.broadcast_to(np.sort(values)[::-1], got.shape))
    _assert_values(got, np.linalg.svd(A, compute_uv=False))


def test_wide_rank_deficient_and_row_subsets_with_scales():
    rng = np.random.default_rng(3)
    A = np.stack([_built(rng, 6, 7, (2.0, 1.0, 1e-9, 1e-9, 0.0, 0.0)) for _ in range(50)])
    rows, rs, cs = [5, 0, 2], np.array([0.5, 2.0, 1.0]), rng.uniform(0.5, 2.0, 7)
    got = svd.singular_values(A, rows=rows, row_scale=rs, col_scale=cs)
    want = np.linalg.svd(A[:, rows] * rs[:, None] * cs[None, :], compute_uv=False)
    _assert_values(got, want)


def test_small_singular_values_of_column_graded_matrices_keep_their_relative_accuracy():
    # A = G diag(d): G well conditioned, d graded over ten decades. One-sided Jacobi on A (not A^T A)
    # keeps each sigma to a few eps relative: sigma_i lies within the bounds cond(G)^(+-1) d_i, and the
    # product of all sigma is |det A| = |det G| prod(d), to the same relative accuracy.
    rng = np.random.default_rng(11)
    d = np.logspace(0, -10, 6)
    G = np.stack([_orthogonal(rng, 6) + 0.1 * rng.standard_normal((6, 6)) for _ in range(30)])
    A = G * d[None, None, :]
    got = svd.singular_values(A)
    want = np.abs(np.linalg.det(G)) * np.prod(d)
    assert np.max(np.abs(np.prod(got, axis=1) / want - 1.0)) < 1e-12
    kappa = np.linalg.cond(G)[:, None]
    assert np.all(got[:, -1:] >= d[-1] / kappa * (1 - 1e-12))


def test_a_matrix_gives_the_same_values_alone_and_anywhere_in_a_batch():
    rng = np.random.default_rng(5)
    A = rng.standard_normal((1000, 6, 6))
    A[::7] = _built(rng, 6, 6, (1.0, 0.3, 0.1, 1e-6, 1e-9, 0.0))  # slow-converging ones among them
    batch = svd.singular_values(A)
    for i in (0, 1, 7, 31, 32, 500, 999):
        assert np.array_equal(svd.singular_values(A[i : i + 1]), batch[i : i + 1])
    with fast.limited_threads(1):
        assert np.array_equal(svd.singular_values(A), batch)


def test_determinants_equal_lapack():
    rng = np.random.default_rng(2)
    for n in (1, 2, 6, 7):
        A = rng.standard_normal((200, n, n))
        A[::5, 0] = A[::5, -1] if n > 1 else 0.0  # exactly singular ones (zero for n = 1)
        got = svd.determinants(A)
        scale = np.maximum(np.max(np.linalg.svd(A, compute_uv=False), axis=1), 1e-300) ** n
        assert np.max(np.abs(got - np.linalg.det(A)) / scale) < TOL


def test_the_compiled_kernels_run_where_numba_does():
    assert svd.backend() == "numba"  # not a silent LAPACK stand-in (which these tests could not tell)


def test_native_path_is_lapack_and_empty_batches():
    rng = np.random.default_rng(4)
    A = rng.standard_normal((20, 6, 6))
    assert np.array_equal(svd.singular_values(A, native=True), np.linalg.svd(A, compute_uv=False))
    assert svd.singular_values(np.empty((0, 6, 6))).shape == (0, 6)
    assert svd.determinants(np.empty((0, 3, 3))).shape == (0,)


@pytest.mark.parametrize(
    "shape, rows", [((6, 6), [0, 1, 2]), ((6, 7), [3, 4, 5]), ((2, 2), None), ((6, 2), [0, 5, 1])]
)
def test_volumes_equal_the_product_of_lapack_singular_values(shape, rows):
    rng = np.random.default_rng(len(shape) + shape[1])
    A = rng.standard_normal((200, *shape))
    A[::9] = 0.0
    A[1::9, :, 0] = A[1::9, :, 1]  # rank-deficient ones
    cs = rng.uniform(0.5, 2.0, shape[1])
    got = svd.volumes(A, rows=rows, col_scale=cs)
    M = (A if rows is None else A[:, rows]) * cs
    S = np.linalg.svd(M, compute_uv=False)
    k = S.shape[1]
    scale = np.maximum(S[:, 0] ** k, 1e-300)
    assert np.max(np.abs(got - np.prod(S, axis=1)) / scale) < k * TOL


def _measures_reference(A, d_lo, d_hi, rtol):
    """The sweep measures of ``A`` from LAPACK and NumPy formulas written out here."""
    S = np.linalg.svd(A, compute_uv=False)
    ref_hi = np.maximum(1.0, S[:, :1] * d_hi)
    ref_lo = np.maximum(1.0, S[:, :1] * d_lo)
    above, below = S * d_lo > rtol * ref_hi, S * d_hi <= rtol * ref_lo
    return S, np.sum(above, axis=1), ~np.all(above | below, axis=1)


@pytest.mark.parametrize(
    "values",
    [
        (1.0, 0.5, 1e-3, 1e-8, 1e-12, 0.0),  # rank deficient; 1e-8 left undecided by the bounds
        (1.0, 1.0, 1.0, 1.0 + 1e-10, 0.5, 0.5),  # clustered
        (3.0, 1e-14, 1e-15, 0.0, 0.0, 0.0),  # nearly rank one
        (2.0, 2.0, 2.0, 2.0, 2.0, 2.0),
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    ],
)
def test_measures_of_one_pass_equal_lapack_and_the_separate_kernels(values):
    rng = np.random.default_rng(13)
    A = np.stack([_built(rng, 6, 6, values) for _ in range(150)])
    A[::3] = rng.standard_normal((50, 6, 6))  # random ones among them, in the same chunks
    d_lo, d_hi, rtol = 0.5, 2.0, 1e-8
    got = svd.measures(A, (d_lo, d_hi), rtol, det=True, translation_rows=[0, 1, 2], rotation_rows=[3, 4, 5])
    S, counted, unsure = _measures_reference(A, d_lo, d_hi, rtol)
    scale = np.where(S[:, 0] > 0, S[:, 0], 1.0)
    assert np.max(np.abs(got["sigma_max"] - S[:, 0]) / scale) <= TOL
    assert np.max(np.abs(got["sigma_min"] - S[:, -1]) / scale) <= TOL
    assert np.max(np.abs(got["manipulability"] - np.prod(S, axis=1)) / scale**6) <= 6 * TOL
    assert np.max(np.abs(got["det"] - np.linalg.det(A)) / scale**6) <= 6 * TOL
    for key, rows in (("translation", [0, 1, 2]), ("rotation", [3, 4, 5])):
        S3 = np.linalg.svd(A[:, rows], compute_uv=False)
        assert np.max(np.abs(got[key] - np.prod(S3, axis=1)) / scale**3) <= 3 * TOL, key
    assert np.array_equal(got["counted"], counted)
    assert np.array_equal(got["unsure"], unsure)
    # One pass gives the separate kernels' numbers bit for bit.
    alone = svd.singular_values(A)
    assert np.array_equal(got["sigma_max"], alone[:, 0]) and np.array_equal(got["sigma_min"], alone[:, -1])
    assert np.array_equal(got["manipulability"], np.prod(alone, axis=1))
    assert np.array_equal(got["det"], svd.determinants(A))
    assert np.array_equal(got["translation"], svd.volumes(A, rows=[0, 1, 2]))
    assert np.array_equal(got["rotation"], svd.volumes(A, rows=[3, 4, 5]))


@pytest.mark.parametrize("shape", [(6, 7), (4, 7), (3, 6), (6, 2)])
def test_measures_of_other_shapes_equal_lapack(shape):
    rng = np.random.default_rng(shape[0] * 10 + shape[1])
    A = rng.standard_normal((257, *shape))
    A[1::4, :, 0] = A[1::4, :, 1]  # rank deficient ones
    rows = [i for i in (0, 1, 2) if i < shape[0]]
    got = svd.measures(A, (1.0, 1.0), 1e-8, translation_rows=rows)
    S, counted, unsure = _measures_reference(A, 1.0, 1.0, 1e-8)
    assert "det" not in got and "rotation" not in got
    assert np.max(np.abs(got["sigma_min"] - S[:, -1]) / S[:, 0]) <= TOL
    assert np.array_equal(got["counted"], counted) and np.array_equal(got["unsure"], unsure)
    S3 = np.linalg.svd(A[:, rows], compute_uv=False)
    k = S3.shape[1]
    assert np.max(np.abs(got["translation"] - np.prod(S3, axis=1)) / S[:, 0] ** k) <= k * TOL


def test_measures_without_the_kernels_are_the_lapack_path():
    rng = np.random.default_rng(8)
    A = rng.standard_normal((40, 6, 6))
    got = svd.measures(A, (0.5, 2.0), 1e-8, det=True, rotation_rows=[3, 4, 5], native=True)
    S, counted, _ = _measures_reference(A, 0.5, 2.0, 1e-8)
    assert np.array_equal(got["sigma_min"], S[:, -1]) and np.array_equal(got["counted"], counted)
    assert np.array_equal(got["det"], np.linalg.det(A)) and "translation" not in got
    assert svd.measures(np.empty((0, 6, 6)), (1.0, 1.0), 1e-8)["sigma_max"].shape == (0,)
