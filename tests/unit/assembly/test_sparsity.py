"""Sparsity helpers: the distinct positions of a Newton matrix's extra triplets."""

from __future__ import annotations

import numpy as np
import pytest

from emcontact.assembly.sparsity import unique_positions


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
