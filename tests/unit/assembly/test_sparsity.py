"""Sparsity helpers: the distinct positions of a Newton matrix's extra triplets."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from emcontact.assembly.sparsity import mirror_slots, unique_positions


def _reference(rows: np.ndarray, cols: np.ndarray, n_cols: int) -> tuple[np.ndarray, ...]:
    keys = rows.astype(np.int64) * n_cols + cols
    u, inv = np.unique(keys, return_inverse=True)
    return u // n_cols, u % n_cols, inv.ravel()


@pytest.mark.parametrize("n", [0, 1, 7, 5000])
def test_unique_positions_equal_numpy_unique(n: int) -> None:
    rng = np.random.default_rng(n)
    n_rows, n_cols = max(n // 50, 1), max(n // 40, 1)  # many repeats
    rows = rng.integers(0, n_rows, n)
    cols = rng.integers(0, n_cols, n)
    u_rows, u_cols, inv = unique_positions(rows, cols, n_rows, n_cols)
    for got, want in zip((u_rows, u_cols, inv), _reference(rows, cols, n_cols), strict=True):
        np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(u_rows[inv], rows)  # each position finds itself
    np.testing.assert_array_equal(u_cols[inv], cols)


def test_unique_positions_of_dense_blocks() -> None:
    # the positions of square blocks over shared dofs, as the contact tangents give them
    rng = np.random.default_rng(3)
    size = 1000
    dofs = rng.integers(0, size, (40, 6))
    rows = np.repeat(dofs[:, :, None], 6, axis=2).ravel()
    cols = np.repeat(dofs[:, None, :], 6, axis=1).ravel()
    u_rows, u_cols, inv = unique_positions(rows, cols, size, size)
    keys = u_rows * size + u_cols
    assert np.all(np.diff(keys) > 0)
    np.testing.assert_array_equal(keys, np.unique(rows * size + cols))
    np.testing.assert_array_equal(u_rows[inv], rows)
    np.testing.assert_array_equal(u_cols[inv], cols)


@pytest.mark.parametrize(
    ("rows", "cols"), [([0, 3], [0, 0]), ([0, -1], [0, 0]), ([0, 0], [0, 4]), ([0], [0, 1])]
)
def test_unique_positions_rejects_positions_outside(rows: list[int], cols: list[int]) -> None:
    with pytest.raises(ValueError, match=r"outside|shape"):
        unique_positions(np.array(rows), np.array(cols), 3, 4)


def test_mirror_slots_give_the_transpose_on_the_pattern() -> None:
    rng = np.random.default_rng(9)
    n = 60
    dofs = rng.integers(0, n, (30, 5))  # symmetric blocks: a structurally symmetric pattern
    rows = np.repeat(dofs[:, :, None], 5, axis=2).ravel()
    cols = np.repeat(dofs[:, None, :], 5, axis=1).ravel()
    A = sp.csr_matrix((rng.standard_normal(rows.size), (rows, cols)), shape=(n, n))
    A.sum_duplicates()
    mirror = mirror_slots(A.indptr, A.indices)
    assert mirror is not None
    At = sp.csr_matrix(A.T)
    At.sum_duplicates()
    np.testing.assert_array_equal(A.data[mirror], At.data)  # the transpose, slot by slot
    S = sp.csr_matrix((0.5 * (A.data + A.data[mirror]), A.indices, A.indptr), shape=A.shape)
    assert (S != S.T).nnz == 0  # symmetric bit for bit
    stored = set(zip(*(np.repeat(np.arange(n), np.diff(A.indptr)), A.indices), strict=True))
    i, j = next((i, j) for i in range(n) for j in range(i + 1, n) if (i, j) not in stored)
    B = sp.csr_matrix(A + sp.csr_matrix(([1.0], ([i], [j])), shape=(n, n)))
    B.sum_duplicates()
    assert mirror_slots(B.indptr, B.indices) is None  # (i, j) without (j, i)
