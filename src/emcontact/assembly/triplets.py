"""Sparse matrices as plain COO triplets, for the assembly of the Newton matrix.

Building a scipy sparse matrix checks its index arrays on every construction; for the small
per-iteration contributions of contact blocks those checks cost more than computing the entries.
The step therefore passes such contributions around as :class:`Triplets` and turns them into
scipy matrices only where one is needed (:meth:`Triplets.tocoo`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from emcontact._typing import FloatArray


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
        """A^T x, summed entry by entry in order (as scipy's COO product of ``A.T``).

        *Shape:* ``(n_cols,)``.
        """
        out = np.bincount(self.col, weights=self.data * x[self.row], minlength=self.shape[1])
        return np.asarray(out, dtype=np.float64)


__all__ = ["Triplets"]
