"""Scatter of per-pair constraint rows and tangents into global sparse matrices.

The blocks hand their rows and tangents to the step as :class:`Triplets`, plain COO arrays:
building a scipy matrix checks its indices on every construction, which costs more than the
pair kernels themselves on small contact zones. :meth:`Triplets.tocoo` gives the scipy matrix
for everything else.

A contact block has ``n_rows`` scalar constraints (one per nonmortar / slave node). Each pair
touches ``k`` nodes (``2 k`` dofs) and contributes to ``r`` rows (2 for a mortar pair, 1 for an
NTS pair).
"""

from __future__ import annotations

import numpy as np

from emcontact._typing import FloatArray, IntArray
from emcontact.assembly.triplets import Triplets


def _index_dtype(*sizes: int) -> type[np.signedinteger]:
    """int32 where every index fits (what scipy would choose), else int64."""
    return np.int32 if max(sizes, default=0) < np.iinfo(np.int32).max else np.int64


def pair_dofs(pair_nodes: IntArray, dim: int = 2) -> IntArray:
    """Global dofs of each pair, node-major. *Shape:* ``(n_pairs, k * dim)``."""
    n_p, k = pair_nodes.shape
    return (pair_nodes[:, :, None] * dim + np.arange(dim)[None, None, :]).reshape(n_p, k * dim)


def rows_triplets(
    values: FloatArray, pair_rows: IntArray, dofs: IntArray, n_rows: int, n_dofs: int
) -> Triplets:
    """Per-pair row blocks as ``(n_rows, n_dofs)`` triplets (duplicates add up).

    Args:
        values: Row blocks. *Shape:* ``(n_pairs, r, 2 k)``.
        pair_rows: Constraint row of each block row. *Shape:* ``(n_pairs, r)``.
        dofs: Dofs of each pair. *Shape:* ``(n_pairs, 2 k)``.
        n_rows: Rows of the block.
        n_dofs: Columns.
    """
    _, r, c = values.shape
    dtype = _index_dtype(n_rows, n_dofs)
    rows = np.repeat(pair_rows[:, :, None], c, axis=2).ravel().astype(dtype)
    cols = np.repeat(dofs[:, None, :], r, axis=1).ravel().astype(dtype)
    return Triplets(rows, cols, values.ravel(), (n_rows, n_dofs))


def square_triplets(blocks: FloatArray, dofs: IntArray, n_dofs: int) -> Triplets:
    """Per-pair square blocks ``(n_pairs, 2k, 2k)`` as ``(n_dofs, n_dofs)`` triplets."""
    c = blocks.shape[1]
    dtype = _index_dtype(n_dofs)
    rows = np.repeat(dofs[:, :, None], c, axis=2).ravel().astype(dtype)
    cols = np.repeat(dofs[:, None, :], c, axis=1).ravel().astype(dtype)
    return Triplets(rows, cols, blocks.ravel(), (n_dofs, n_dofs))


def rows_sum(values: FloatArray, pair_rows: IntArray, n_rows: int) -> FloatArray:
    """Sum per-pair contributions ``(n_pairs, r)`` into ``(n_rows,)``.

    ``pair_rows`` (*shape* ``(n_pairs, r)``) holds row indices in ``[0, n_rows)``. The sums are
    taken in the order of the pairs (as an unbuffered ``np.add.at`` would), by ``np.bincount``.
    """
    idx = np.asarray(pair_rows).ravel()
    if idx.size == 0:
        return np.zeros(n_rows)
    if idx.min() < 0 or idx.max() >= n_rows:
        raise IndexError(f"row indices must lie in [0, {n_rows}), got {idx.min()} .. {idx.max()}")
    out = np.bincount(idx, weights=np.asarray(values, dtype=np.float64).ravel(), minlength=n_rows)
    return np.asarray(out, dtype=np.float64)


__all__ = [
    "Triplets",
    "pair_dofs",
    "rows_sum",
    "rows_triplets",
    "square_triplets",
]
