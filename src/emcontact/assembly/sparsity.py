"""Global DOF numbering and the CSR pattern of the stiffness, built once per topology.

Degrees of freedom are node-major: dof(node, i) = node * dim + i, with the nodes of all bodies
numbered consecutively.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numba import njit
from numpy.typing import NDArray

from emcontact._typing import FloatArray, IntArray


def cell_dof_table(cells: IntArray, dim: int) -> IntArray:
    """Global dofs of each cell, local order (a, i) -> a * dim + i.

    Args:
        cells: Global node ids per cell. *Shape:* ``(n_cells, n_en)``.
        dim: Spatial dimension.

    Returns:
        *Shape:* ``(n_cells, n_en * dim)``.
    """
    return (cells[:, :, None] * dim + np.arange(dim)[None, None, :]).reshape(cells.shape[0], -1)


@njit(cache=True, inline="always")
def _lower_bound(indices, lo, hi, value):  # type: ignore[no-untyped-def]
    """First slot in ``[lo, hi)`` of the sorted ``indices`` whose value is not below ``value``."""
    while lo < hi:
        mid = (lo + hi) // 2
        if indices[mid] < value:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True)
def _csr_positions(indptr, indices, cell_dofs, out):  # type: ignore[no-untyped-def]
    n_cells, n_e = cell_dofs.shape
    for c in range(n_cells):
        for r in range(n_e):
            row = cell_dofs[c, r]
            for s in range(n_e):
                out[c, r, s] = _lower_bound(indices, indptr[row], indptr[row + 1], cell_dofs[c, s])


@dataclass(frozen=True)
class MatrixPattern:
    """CSR pattern of a FE matrix with the position of every element-matrix entry.

    Attributes:
        indptr, indices: CSR structure, sorted column indices. *Shapes:* ``(n+1,)``, ``(nnz,)``.
        positions: Index into the CSR data of entry (r, s) of the matrix of cell c, per cell
            block. *Shape:* ``(n_cells, n_e, n_e)`` for each block in ``blocks``.
        n: Matrix size.
    """

    indptr: IntArray
    indices: IntArray
    positions: tuple[IntArray, ...]
    n: int

    def empty_matrix(self) -> sp.csr_matrix:
        """A CSR matrix with this pattern and zero values."""
        data = np.zeros(self.indices.shape[0])
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))


def build_pattern(
    cell_dof_tables: list[IntArray], n: int, extra_diagonal: bool = True
) -> MatrixPattern:
    """Union sparsity of several cell-dof tables (one per body), plus the diagonal.

    Args:
        cell_dof_tables: One ``(n_cells, n_e)`` table per body.
        n: Total number of dofs.
        extra_diagonal: Include the full diagonal (mass-only or isolated dofs).
    """
    rows = [np.repeat(t, t.shape[1], axis=1).ravel() for t in cell_dof_tables]
    cols = [np.tile(t, (1, t.shape[1])).ravel() for t in cell_dof_tables]
    if extra_diagonal:
        rows.append(np.arange(n))
        cols.append(np.arange(n))
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    m = sp.csr_matrix((np.ones(r.shape[0]), (r, c)), shape=(n, n))
    m.sum_duplicates()
    m.sort_indices()
    indptr = m.indptr.astype(np.int64)
    indices = m.indices.astype(np.int64)
    positions = []
    for t in cell_dof_tables:
        out = np.empty((t.shape[0], t.shape[1], t.shape[1]), dtype=np.int64)
        _csr_positions(indptr, indices, t.astype(np.int64), out)
        positions.append(out)
    return MatrixPattern(indptr, indices, tuple(positions), n)


def pattern_positions(pattern: MatrixPattern, rows: IntArray, cols: IntArray) -> IntArray:
    """Positions in the CSR data of ``pattern`` of the entries (rows[k], cols[k]).

    Raises:
        ValueError: If an entry is not in the pattern.
    """
    n = np.int64(pattern.n)
    row_of = np.repeat(np.arange(pattern.n, dtype=np.int64), np.diff(pattern.indptr))
    keys = row_of * n + pattern.indices  # sorted: rows ascending, sorted columns per row
    want = rows.astype(np.int64) * n + cols.astype(np.int64)
    pos = np.searchsorted(keys, want)
    pos_c = np.minimum(pos, keys.shape[0] - 1)
    bad = (pos >= keys.shape[0]) | (keys[pos_c] != want)
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        raise ValueError(f"entry ({int(rows[k])}, {int(cols[k])}) is not in the matrix pattern")
    return pos.astype(np.int64)


def node_block_offsets(
    pattern: MatrixPattern, cell_dofs: IntArray, positions: IntArray, dim: int
) -> IntArray:
    """Offsets of the node blocks of the cell matrices within their CSR rows.

    Entry ``(a i, b k)`` of the matrix of cell ``c`` lies at
    ``indptr[cell_dofs[c, a dim + i]] + offsets[c, a, b] + k`` of the CSR data: the rows of a
    node list the same columns, and the columns of a node are adjacent (node-major dofs).

    Args:
        pattern: The pattern ``positions`` belongs to.
        cell_dofs: Global dofs per cell. *Shape:* ``(n_cells, n_en dim)``.
        positions: ``pattern.positions`` of these cells. *Shape:* ``(n_cells, n_en dim, n_en dim)``.
        dim: Dofs per node.

    Returns:
        *Shape:* ``(n_cells, n_en, n_en)``.

    Raises:
        ValueError: If the pattern does not have that node-block layout.
    """
    n_cells, n_e = cell_dofs.shape
    nen = n_e // dim
    rows = pattern.indptr[cell_dofs]  # (n_cells, n_e)
    offsets = positions[:, ::dim, ::dim] - rows[:, ::dim, None]
    i = np.arange(dim)
    predicted = (
        rows.reshape(n_cells, nen, dim, 1, 1)
        + offsets[:, :, None, :, None]
        + i[None, None, None, None, :]
    )
    if not np.array_equal(predicted.reshape(n_cells, n_e, n_e), positions):
        raise ValueError("the matrix pattern does not consist of node blocks")
    return np.ascontiguousarray(offsets, dtype=np.int64)


@njit(cache=True)
def _merge_rows(size, k_indptr, k_indices, x_rows, x_cols):  # type: ignore[no-untyped-def]
    n_k_rows = k_indptr.shape[0] - 1
    n_k = k_indices.shape[0]
    n_x = x_rows.shape[0]
    indptr = np.zeros(size + 1, dtype=np.int32)
    indices = np.empty(n_k + n_x, dtype=np.int32)
    k_slot = np.empty(n_k, dtype=np.int64)
    x_slot = np.empty(n_x, dtype=np.int64)
    p = 0
    j = 0
    for r in range(size):
        i = k_indptr[r] if r < n_k_rows else 0
        i_end = k_indptr[r + 1] if r < n_k_rows else 0
        j_end = j
        while j_end < n_x and x_rows[j_end] == r:
            j_end += 1
        while i < i_end or j < j_end:
            if j >= j_end or (i < i_end and k_indices[i] < x_cols[j]):
                indices[p] = k_indices[i]
                k_slot[i] = p
                i += 1
            elif i >= i_end or x_cols[j] < k_indices[i]:
                indices[p] = x_cols[j]
                x_slot[j] = p
                j += 1
            else:  # the same position
                indices[p] = k_indices[i]
                k_slot[i] = p
                x_slot[j] = p
                i += 1
                j += 1
            p += 1
        indptr[r + 1] = p
    return indptr, indices[:p].copy(), k_slot, x_slot


@njit(cache=True)
def _unique_by_row(rows, cols, n_rows, n_cols):  # type: ignore[no-untyped-def]
    m = rows.shape[0]
    start = np.zeros(n_rows + 1, dtype=np.int64)
    for i in range(m):
        start[rows[i] + 1] += 1
    for r in range(n_rows):
        start[r + 1] += start[r]
    fill = start[:-1].copy()
    order = np.empty(m, dtype=np.int64)  # the positions bucketed by row, in their order
    for i in range(m):
        r = rows[i]
        order[fill[r]] = i
        fill[r] += 1
    seen = np.full(n_cols, -1, dtype=np.int64)  # column -> its distinct index (this row's if >= u0)
    u_rows = np.empty(m, dtype=np.int64)
    u_cols = np.empty(m, dtype=np.int64)
    inverse = np.empty(m, dtype=np.int64)
    u = 0
    for r in range(n_rows):
        u0 = u
        for t in range(start[r], start[r + 1]):
            i = order[t]
            c = cols[i]
            if seen[c] < u0:  # not yet in this row
                seen[c] = u
                u_cols[u] = c
                u += 1
            inverse[i] = seen[c]
        k = u - u0
        if k > 1:  # sort the row's distinct columns and renumber its positions
            o = np.argsort(u_cols[u0:u])
            rank = np.empty(k, dtype=np.int64)
            for a in range(k):
                rank[o[a]] = a
            sorted_cols = u_cols[u0:u][o]
            u_cols[u0:u] = sorted_cols
            for t in range(start[r], start[r + 1]):
                i = order[t]
                inverse[i] = u0 + rank[inverse[i] - u0]
        u_rows[u0:u] = r
    return u_rows[:u].copy(), u_cols[:u].copy(), inverse


def unique_positions(
    rows: IntArray, cols: IntArray, n_rows: int, n_cols: int
) -> tuple[IntArray, IntArray, IntArray]:
    """Distinct matrix positions sorted by (row, column), and the index of each among them.

    The same as ``np.unique(rows * n_cols + cols, return_inverse=True)`` split into rows and
    columns, in O(n) plus a sort of each row's distinct columns: the positions are bucketed by
    row and repeats found with a column marker. About ten times faster than a sort of the
    million keys of a contact Newton matrix.

    Args:
        rows: Row of each position, ``0 <= rows < n_rows``. *Shape:* ``(n,)``.
        cols: Column of each position, ``0 <= cols < n_cols``. *Shape:* ``(n,)``.
        n_rows: Number of rows.
        n_cols: Number of columns.

    Returns:
        ``(u_rows, u_cols, inverse)``: the distinct positions (*shapes* ``(n_unique,)``) and
        the index of each input position among them (*shape* ``(n,)``).

    Raises:
        ValueError: Positions outside the matrix, or arrays of different shapes.
    """
    r = np.ascontiguousarray(np.asarray(rows).ravel(), dtype=np.int64)
    c = np.ascontiguousarray(np.asarray(cols).ravel(), dtype=np.int64)
    if r.shape != c.shape:
        raise ValueError(f"rows {r.shape} and cols {c.shape} differ in shape")
    if r.size and (r.min() < 0 or r.max() >= n_rows or c.min() < 0 or c.max() >= n_cols):
        raise ValueError(f"positions outside a {n_rows} x {n_cols} matrix")
    u_rows, u_cols, inverse = _unique_by_row(r, c, int(n_rows), int(n_cols))
    return u_rows, u_cols, inverse


def merge_pattern(
    size: int, k_indptr: IntArray, k_indices: IntArray, x_rows: IntArray, x_cols: IntArray
) -> tuple[NDArray[np.int32], NDArray[np.int32], IntArray, IntArray]:
    """CSR pattern of the union of a canonical CSR pattern and sorted unique extra positions.

    One merge pass per row, O(nnz): the extra positions are not sorted in with the pattern's.

    Args:
        size: Number of rows and columns of the union (at least the pattern's).
        k_indptr: CSR row pointers of the pattern. *Shape:* ``(n + 1,)``, ``n <= size``.
        k_indices: Its column indices, sorted and unique in each row. *Shape:* ``(nnz,)``.
        x_rows: Rows of the extra positions, sorted by (row, col), no repeats, all
            ``< size``. *Shape:* ``(n_x,)``.
        x_cols: Their columns, ``< size``. *Shape:* ``(n_x,)``.

    Returns:
        ``(indptr, indices, k_slot, x_slot)``: the union's CSR arrays (int32, *shapes*
        ``(size + 1,)`` and ``(nnz_union,)``), and the union slot of each pattern entry
        (*shape* ``(nnz,)``) and of each extra position (*shape* ``(n_x,)``).
    """
    indptr, indices, k_slot, x_slot = _merge_rows(
        int(size),
        np.ascontiguousarray(k_indptr, dtype=np.int64),
        np.ascontiguousarray(k_indices, dtype=np.int64),
        np.ascontiguousarray(x_rows, dtype=np.int64),
        np.ascontiguousarray(x_cols, dtype=np.int64),
    )
    return indptr, indices, k_slot, x_slot


@njit(cache=True, inline="always")
def _mirror(indptr, indices, i, j):  # type: ignore[no-untyped-def]
    """Slot of the entry (j, i) in the sorted row j of a CSR pattern, or -1."""
    slot = _lower_bound(indices, indptr[j], indptr[j + 1], i)
    return slot if slot < indptr[j + 1] and indices[slot] == i else -1


@njit(cache=True)
def _mirror_slots(indptr, indices):  # type: ignore[no-untyped-def]
    n = indptr.shape[0] - 1
    out = np.empty(indices.shape[0], dtype=np.int64)
    for i in range(n):
        for p in range(indptr[i], indptr[i + 1]):
            out[p] = _mirror(indptr, indices, i, indices[p])
            if out[p] < 0:
                return out, False
    return out, True


@njit(cache=True)
def _symmetric(indptr, indices, data):  # type: ignore[no-untyped-def]
    n = indptr.shape[0] - 1
    for i in range(n):
        for p in range(indptr[i], indptr[i + 1]):
            q = _mirror(indptr, indices, i, indices[p])
            if q < 0 or data[q] != data[p]:
                return False
    return True


def is_symmetric(A: sp.csr_matrix) -> bool:
    """Whether a canonical CSR matrix equals its transpose, pattern and values bit for bit.

    Stops at the first entry without its mirror image (a non-symmetric matrix is usually
    seen in its first rows). *Shape of A:* ``(n, n)``.
    """
    result: bool = _symmetric(A.indptr, A.indices, A.data)
    return result


def mirror_slots(indptr: IntArray, indices: IntArray) -> IntArray | None:
    """For each stored entry (i, j) of a canonical CSR pattern, the slot of its mirror (j, i).

    ``data[mirror]`` is then the values of the transpose on the same pattern, and
    ``0.5 * (data + data[mirror])`` those of the symmetric part, symmetric bit for bit.
    None when the pattern is not structurally symmetric. *Shapes:* ``(n + 1,)`` and
    ``(nnz,)``; returns ``(nnz,)``.
    """
    out, ok = _mirror_slots(
        np.ascontiguousarray(indptr, dtype=np.int64), np.ascontiguousarray(indices, dtype=np.int64)
    )
    return out if ok else None


@njit(cache=True)
def _merged_values(n_slots, k_slot, a, kx, b, ky, x_slot, xv):  # type: ignore[no-untyped-def]
    data = np.zeros(n_slots)
    for i in range(k_slot.shape[0]):
        data[k_slot[i]] = a * kx[i] + b * ky[i]
    for j in range(x_slot.shape[0]):
        data[x_slot[j]] += xv[j]
    return data


def merged_values(
    n_slots: int, k_slot: IntArray, a: float, kx: FloatArray, b: float, ky: FloatArray,
    x_slot: IntArray, xv: FloatArray,
) -> FloatArray:  # fmt: skip
    """Values on a :func:`merge_pattern` union: ``a kx + b ky``, then the extra values.

    The extra values are added in their order (repeated slots summed, as ``np.add.at`` does).

    Args:
        n_slots: Stored entries of the union.
        k_slot: Union slot of each pattern entry. *Shape:* ``(nnz,)``.
        a: Coefficient of ``kx``.
        kx: Values on the pattern. *Shape:* ``(nnz,)``.
        b: Coefficient of ``ky``.
        ky: Values on the pattern. *Shape:* ``(nnz,)``.
        x_slot: Union slot of each extra value. *Shape:* ``(n_x,)``.
        xv: Extra values. *Shape:* ``(n_x,)``.

    Returns:
        The union's values, zero where nothing lands. *Shape:* ``(n_slots,)``.
    """
    out: FloatArray = _merged_values(int(n_slots), k_slot, float(a), kx, float(b), ky, x_slot, xv)
    return out


__all__ = [
    "MatrixPattern",
    "build_pattern",
    "cell_dof_table",
    "is_symmetric",
    "merge_pattern",
    "merged_values",
    "mirror_slots",
    "node_block_offsets",
    "pattern_positions",
    "unique_positions",
]
