"""Sparse matrices as plain COO triplets, for the assembly of the Newton matrix.

Building a scipy sparse matrix checks its index arrays on every construction; for the small
per-iteration contributions of contact blocks those checks cost more than computing the entries.
The step therefore passes such contributions around as :class:`Triplets` and turns them into
scipy matrices only where one is needed (:meth:`Triplets.tocoo`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import scipy.sparse as sp

from emcontact._typing import FloatArray
from emcontact.assembly.sparsity import unique_positions


@numba.njit(cache=True)
def _transpose_times(row, col, data, x, n_cols):  # type: ignore[no-untyped-def]
    """out[col[e]] += data[e] x[row[e]] in entry order: ``np.bincount``'s sums, one pass."""
    out = np.zeros(n_cols)
    for e in range(data.shape[0]):
        out[col[e]] += data[e] * x[row[e]]
    return out


@dataclass(frozen=True, slots=True)
class Triplets:
    """A sparse matrix as COO triplets; duplicates add up.

    Attributes:
        row: Row of each entry. *Shape:* ``(nnz,)``.
        col: Column of each entry. *Shape:* ``(nnz,)``.
        data: Value of each entry. *Shape:* ``(nnz,)``.
        shape: ``(n_rows, n_cols)``.
    """

    row: np.ndarray
    col: np.ndarray
    data: FloatArray
    shape: tuple[int, int]

    @classmethod
    def empty(cls, shape: tuple[int, int]) -> Triplets:
        """No entries."""
        none = np.zeros(0, dtype=np.int32)
        return cls(none, none, np.zeros(0), shape)

    def tocoo(self) -> sp.coo_matrix:
        """The scipy COO matrix (entries in the same order)."""
        return sp.coo_matrix((self.data, (self.row, self.col)), shape=self.shape)

    def toarray(self) -> FloatArray:
        """Dense matrix (duplicates summed)."""
        out: FloatArray = self.tocoo().toarray()
        return out

    def transpose_times(self, x: FloatArray) -> FloatArray:
        """A^T x, summed entry by entry in order, in one compiled pass.

        Bit for bit scipy's COO product of ``A.T`` and ``np.bincount`` of the products.
        *Shape:* ``(n_cols,)``.
        """
        xv = np.ascontiguousarray(x, dtype=np.float64)
        if xv.shape != (self.shape[0],):
            raise ValueError(f"x of shape {np.shape(x)}, expected ({self.shape[0]},)")
        out: FloatArray = _transpose_times(
            self.row, self.col, np.ascontiguousarray(self.data, dtype=np.float64), xv,
            self.shape[1],
        )  # fmt: skip
        return out

    def rows_csr(self, rows: np.ndarray) -> sp.csr_matrix:
        """The rows ``rows`` (a mask) as a canonical CSR matrix, the other rows empty.

        Sorted columns, duplicates summed in entry order, exact zeros not stored (the same
        matrix as scipy's conversion with ``eliminate_zeros``, up to the order of the sums).
        *Shape:* ``self.shape``.
        """
        select = np.asarray(rows, dtype=np.bool_)
        if select.shape != (self.shape[0],):
            raise ValueError(f"row mask of shape {select.shape}, expected ({self.shape[0]},)")
        data = np.asarray(self.data, dtype=np.float64)
        keep = select[self.row] & (data != 0.0)
        n_rows, n_cols = self.shape
        u_rows, indices, inverse = unique_positions(self.row[keep], self.col[keep], n_rows, n_cols)
        # summed in entry order (bincount adds its weights in their order, from 0)
        values = np.bincount(inverse, weights=data[keep], minlength=u_rows.size)
        indptr = np.zeros(n_rows + 1, dtype=np.int64)
        np.cumsum(np.bincount(u_rows, minlength=n_rows), out=indptr[1:])
        out = sp.csr_matrix((values, indices, indptr), shape=self.shape)
        out.has_canonical_format = True  # sorted, unique by construction
        return out


__all__ = ["Triplets"]
