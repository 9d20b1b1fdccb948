"""Scatter of per-pair constraint rows and tangents into global sparse matrices.

A contact block has ``n_rows`` scalar constraints (one per nonmortar / slave node). Each pair
touches ``k`` nodes (``2 k`` dofs) and contributes to ``r`` rows (2 for a mortar pair, 1 for an
NTS pair).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from emcontact._typing import FloatArray, IntArray


def pair_dofs(pair_nodes: IntArray, dim: int = 2) -> IntArray:
    """Global dofs of each pair, node-major. *Shape:* ``(n_pairs, k * dim)``."""
    n_p, k = pair_nodes.shape
    return (pair_nodes[:, :, None] * dim + np.arange(dim)[None, None, :]).reshape(n_p, k * dim)


def rows_matrix(
    values: FloatArray, pair_rows: IntArray, dofs: IntArray, n_rows: int, n_dofs: int
) -> sp.coo_matrix:
    """Per-pair row blocks as a ``(n_rows, n_dofs)`` COO matrix (duplicates add up).

    Args:
        values: Row blocks. *Shape:* ``(n_pairs, r, 2 k)``.
        pair_rows: Constraint row of each block row. *Shape:* ``(n_pairs, r)``.
        dofs: Dofs of each pair. *Shape:* ``(n_pairs, 2 k)``.
        n_rows: Rows of the block.
        n_dofs: Columns.
    """
    _, r, c = values.shape
    rows = np.repeat(pair_rows[:, :, None], c, axis=2)
    cols = np.repeat(dofs[:, None, :], r, axis=1)
    return sp.coo_matrix((values.ravel(), (rows.ravel(), cols.ravel())), shape=(n_rows, n_dofs))


def square_matrix(blocks: FloatArray, dofs: IntArray, n_dofs: int) -> sp.coo_matrix:
    """Per-pair square blocks ``(n_pairs, 2k, 2k)`` as a ``(n_dofs, n_dofs)`` COO matrix."""
    c = blocks.shape[1]
    rows = np.repeat(dofs[:, :, None], c, axis=2)
    cols = np.repeat(dofs[:, None, :], c, axis=1)
    return sp.coo_matrix((blocks.ravel(), (rows.ravel(), cols.ravel())), shape=(n_dofs, n_dofs))


def rows_sum(values: FloatArray, pair_rows: IntArray, n_rows: int) -> FloatArray:
    """Sum per-pair contributions ``(n_pairs, r)`` into ``(n_rows,)``."""
    out = np.zeros(n_rows)
    np.add.at(out, pair_rows.ravel(), values.ravel())
    return out


__all__ = ["pair_dofs", "rows_matrix", "rows_sum", "square_matrix"]
