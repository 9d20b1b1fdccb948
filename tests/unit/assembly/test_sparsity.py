"""Sparsity helpers: the distinct keys of a Newton matrix's extra triplets."""

from __future__ import annotations

import numpy as np
import pytest

from emcontact.assembly.sparsity import unique_keys


@pytest.mark.parametrize("n", [0, 1, 7, 5000])
def test_unique_keys_equal_numpy_unique(n: int) -> None:
    rng = np.random.default_rng(n)
    keys = rng.integers(0, max(n // 3, 1), n).astype(np.int64)  # many repeats
    u, inv = unique_keys(keys)
    u_ref, inv_ref = np.unique(keys, return_inverse=True)
    np.testing.assert_array_equal(u, u_ref)
    np.testing.assert_array_equal(inv, inv_ref.ravel())
    np.testing.assert_array_equal(u[inv], keys)  # each key finds itself


def test_unique_keys_of_dense_blocks() -> None:
    # the keys of square blocks over shared dofs, as the contact tangents give them
    rng = np.random.default_rng(3)
    size = 1000
    dofs = rng.integers(0, size, (40, 6))
    rows = np.repeat(dofs[:, :, None], 6, axis=2).ravel()
    cols = np.repeat(dofs[:, None, :], 6, axis=1).ravel()
    keys = rows.astype(np.int64) * size + cols
    u, inv = unique_keys(keys)
    assert np.all(np.diff(u) > 0)
    np.testing.assert_array_equal(u[inv], keys)
    np.testing.assert_array_equal(u, np.unique(keys))
