"""The CSR plan of the Newton matrix (stiffness storage plus extra triplets) against a plain
COO sum, the brute-force twin: same pattern, same values, duplicates summed in order; and the
transposed product of the contact blocks' triplets."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from emcontact.assembly.sparsity import merged_values
from emcontact.assembly.triplets import Triplets
from emcontact.integrators.stepper import _csr_plan, _norm


@pytest.mark.parametrize("seed", range(8))
def test_plan_matches_a_coo_sum(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n, size = 40, 55  # 40 dofs, 15 constraint rows
    K = sp.random(n, n, density=0.2, random_state=seed, format="csr")
    if seed % 2:  # with empty rows and columns
        K = sp.csr_matrix(K)
    else:
        K = K + sp.eye(n, format="csr")
    K = sp.csr_matrix(K)
    K.sum_duplicates()
    k_rows = np.repeat(np.arange(n), np.diff(K.indptr))
    m = 300 if seed < 6 else (0 if seed == 6 else 1)  # some inside K's pattern, some new, repeats
    rows = rng.integers(0, size, m)
    cols = rng.integers(0, size, m)
    if m == 300:
        rows[:50], cols[:50] = k_rows[:50], K.indices[:50]
        rows[50:80], cols[50:80] = rows[80:110], cols[80:110]
    vals = rng.standard_normal(m)

    _, _, _, k_slot, x_slot, indices, indptr = _csr_plan(size, K.indptr, K.indices, rows, cols)
    data = np.zeros(indices.shape[0])
    data[k_slot] = K.data
    np.add.at(data, x_slot, vals)
    A = sp.csr_matrix((data, indices, indptr), shape=(size, size))
    # the compiled fill: w K + c M on K's slots, the triplets added in order, bit for bit
    Mv = rng.standard_normal(K.nnz)
    fused = merged_values(indices.shape[0], k_slot, 0.3, K.data, 2.5, Mv, x_slot, vals)
    plain = np.zeros(indices.shape[0])
    plain[k_slot] = 0.3 * K.data + 2.5 * Mv
    np.add.at(plain, x_slot, vals)
    assert np.array_equal(fused, plain)

    ref = sp.coo_matrix(
        (np.concatenate([K.data, vals]),
         (np.concatenate([k_rows, rows]), np.concatenate([K.indices, cols]))),
        shape=(size, size),
    ).tocsr()  # fmt: skip
    ref.sum_duplicates()
    assert np.array_equal(A.indptr, ref.indptr) and np.array_equal(A.indices, ref.indices)
    assert np.allclose(A.data, ref.data, rtol=1e-15, atol=1e-15)
    assert np.all(
        np.diff(indices.astype(np.int64) + size * np.repeat(np.arange(size), np.diff(indptr))) > 0
    )


def _random_entries(
    rng: np.random.Generator, max_nnz: int, shape: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random COO rows, columns (32-bit, with repeats) and values."""
    nnz = int(rng.integers(0, max_nnz))
    r = rng.integers(0, shape[0], nnz).astype(np.int32)
    c = rng.integers(0, shape[1], nnz).astype(np.int32)
    return r, c, rng.standard_normal(nnz)


def test_triplets_transpose_times_is_the_sparse_product_bit_for_bit() -> None:
    # A^T x of COO triplets (duplicates, empty rows) without the transposed matrix: the same
    # sums in the same order as scipy's product; tocoo and toarray keep the entries
    rng = np.random.default_rng(11)
    for _ in range(100):
        r, c, v = _random_entries(rng, 300, (30, 200))
        t = Triplets(r, c, v, (30, 200))
        F = t.tocoo()
        lam = rng.standard_normal(30) * (rng.random(30) < 0.5)
        np.testing.assert_array_equal(t.transpose_times(lam), F.T @ lam)
        np.testing.assert_array_equal(t.toarray(), F.toarray())
    assert not Triplets.empty((3, 4)).toarray().any()


def test_triplets_rows_csr_against_scipy() -> None:
    # the selected rows as canonical CSR (duplicates summed, zeros left out), the brute-force
    # twin scipy's conversion; the values are those of the entries summed in their order
    rng = np.random.default_rng(12)
    for trial in range(60):
        r, c, v = _random_entries(rng, 400, (20, 50))
        v *= rng.random(v.size) < 0.7  # explicit zeros
        if trial % 3 == 0 and v.size > 1:
            v[1] = -v[0]  # a duplicate pair that sums to zero where it repeats
            r[1], c[1] = r[0], c[0]
        rows = rng.random(20) < 0.5
        t = Triplets(r, c, v, (20, 50))
        got = t.rows_csr(rows)
        keep = rows[r] & (v != 0.0)
        ref = sp.csr_matrix((v[keep], (r[keep], c[keep])), shape=(20, 50))
        ref.sum_duplicates()
        assert got.has_canonical_format
        assert np.array_equal(np.diff(got.indptr), np.diff(ref.indptr))
        assert np.array_equal(got.indices, ref.indices)
        np.testing.assert_allclose(got.data, ref.data, rtol=1e-14, atol=1e-15)
        assert not got[~rows].nnz
    with pytest.raises(ValueError, match="row mask"):
        Triplets.empty((3, 4)).rows_csr(np.ones(2, dtype=bool))


def test_norm_is_numpy_norm_bit_for_bit() -> None:
    rng = np.random.default_rng(5)
    for n in (0, 1, 7, 513, 37440):
        for _ in range(20):
            x = rng.standard_normal(n) * 10.0 ** rng.uniform(-12, 12)
            assert _norm(x) == float(np.linalg.norm(x))
