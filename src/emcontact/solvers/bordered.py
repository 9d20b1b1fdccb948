r"""A saddle-point system with other constraint rows than a held factorisation, solved with it.

The solver holds the factors of

.. math:: K_H = \begin{bmatrix} A & B_H \\ C_H & 0 \end{bmatrix}

(``n`` unknowns, then one multiplier per row of the set ``H``). Wanted is the system with the
rows ``N = (H \setminus R) \cup E``: the rows ``R`` of ``H`` dropped and the rows ``E`` added,

.. math:: \begin{bmatrix} A & B_N \\ C_N & 0 \end{bmatrix}
          \begin{bmatrix} x \\ \mu_N \end{bmatrix} = \begin{bmatrix} r \\ c_N \end{bmatrix}.

Each added row brings its force column :math:`B_E` and its row :math:`C_E`; each dropped row
keeps its place in :math:`K_H`, where a slack frees its equation and one more row fixes its
multiplier to zero. A *refreshed* row, held and wanted but with new values (its held column
and row are those of an earlier iterate), is both: dropped from ``H`` and added to ``E``. The
wanted system is then the bordered system

.. math:: \begin{bmatrix} K_H & U \\ V & 0 \end{bmatrix}
          \begin{bmatrix} y \\ z \end{bmatrix} = \begin{bmatrix} b \\ c \end{bmatrix},
   \quad U = \begin{bmatrix} B_E & 0 \\ 0 & -I_R \end{bmatrix},
   \quad V = \begin{bmatrix} C_E & 0 \\ 0 & I_R^T \end{bmatrix},

(:math:`I_R`: the columns of the identity at the dropped rows; ``z`` holds the multipliers of
``E`` and the slacks of ``R``), solved with the held factors and the dense Schur complement
:math:`S = V K_H^{-1} U` of size ``k = |E| + |R|``:

.. math:: y_0 = K_H^{-1} b,\quad z = S^{-1}(V y_0 - c),\quad y = y_0 - (K_H^{-1} U)\, z.

:math:`K_H^{-1} U` costs ``k`` solves, once per pair of sets (fewer where the caller passes
columns it solved for before with the same held factors: a column depends only on its row's
:math:`B_E` or on the dropped row); each system after that costs one solve and
:math:`O((n + h) k)`. The result is the exact solution of the wanted system with the
held values of ``A``, ``B_H`` and ``C_H`` (the Newton matrix of an earlier iterate).
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Sequence

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from emcontact._typing import FloatArray, IntArray
from emcontact.errors import SolverError

SCHUR_SINGULAR_BELOW = 1e-10
"""The Schur complement counts as singular when the smallest singular value of its scaled form
(entry ij divided by the norms of row i of V and column j of K_H^{-1} U, so that every entry is
a cosine and at most 1) is below this: the added rows are then (nearly) dependent on the held
ones, and the caller factorises afresh. A plain condition number would not see this: the
complement of one dependent row is a 1 x 1 matrix of rounding size."""


_NORMS: dict[int, tuple[weakref.ref[FloatArray], FloatArray]] = {}
"""Column norms of the blocks of solved columns, by block (the blocks are kept by reference
from border to border, and their norms enter every Schur complement's scaling)."""


def _column_norms(block: FloatArray) -> FloatArray:
    """Euclidean norms of the columns of ``block``, computed once per block while it lives.

    *Shapes:* block ``(n + h, c)``; returns ``(c,)``.
    """
    key = id(block)
    kept = _NORMS.get(key)
    if kept is not None and kept[0]() is block:
        return kept[1]
    norms: FloatArray = np.sqrt(np.einsum("ij,ij->j", block, block))

    def forget(_: object, k: int = key) -> None:
        _NORMS.pop(k, None)

    _NORMS[key] = (weakref.ref(block, forget), norms)
    return norms


class BorderedSystem:
    r"""The wanted system of the module docstring, solved with a held factorisation.

    Args:
        solve: Solves with the held factors, ``(n + h,)`` or ``(n + h, k)`` right-hand sides;
            returns new arrays (the columns it returns are kept, not copied).
        n: Number of unknowns before the multipliers.
        held: Row ids of the held set ``H``, increasing. *Shape:* ``(h,)``.
        rows: Row ids of the wanted set ``N``, increasing. *Shape:* ``(m,)``.
        added_columns: :math:`B_E`, the force columns of the rows ``N \ H`` and the refreshed
            ones, in increasing id. *Shape:* ``(n, e)``.
        added_rows: :math:`C_E`, the rows of those rows. *Shape:* ``(e, n)``.
        known: Columns of :math:`K_H^{-1} U` solved for before with the same held factors,
            by column of ``U`` (added rows in increasing id, then dropped rows in increasing
            id); None where unknown. Only the unknown columns are solved for. An entry is an
            array of shape ``(n + h,)`` or ``(block, c)``, column ``c`` of a block of shape
            ``(n + h, b)`` such as :meth:`column_ref` returns; both are kept by reference, not
            copied. *Length:* ``k``.
        refresh: Row ids of ``H`` that are also in ``N`` but enter with the given (new) values:
            they count as dropped and added, and their columns and rows are part of
            ``added_columns`` and ``added_rows``. None: every held row that is wanted keeps its
            held values.
        dropped_columns: The columns of :math:`K_H^{-1} U` of all dropped rows as one block,
            in increasing id, kept by reference (not copied); ``known`` then covers the added
            rows only. *Shape:* ``(n + h, |R|)``.

    Attributes:
        solved_columns: How many columns of :math:`K_H^{-1} U` the constructor solved for
            (the others were ``known``).

    Raises:
        SolverError: The Schur complement is singular or ill conditioned
            (:data:`SCHUR_SINGULAR_BELOW`), or not finite.
        ValueError: Inconsistent sizes, or row ids that are not increasing.
    """

    def __init__(
        self,
        solve: Callable[[FloatArray], FloatArray],
        n: int,
        held: IntArray,
        rows: IntArray,
        added_columns: sp.spmatrix,
        added_rows: sp.spmatrix,
        known: Sequence[FloatArray | tuple[FloatArray, int] | None] | None = None,
        refresh: IntArray | None = None,
        dropped_columns: FloatArray | None = None,
    ) -> None:
        """Solve for :math:`K_H^{-1} U` and factorise the Schur complement."""
        held = np.asarray(held, dtype=np.int64)
        rows = np.asarray(rows, dtype=np.int64)
        for name, ids in (("held", held), ("rows", rows)):
            if ids.ndim != 1 or np.any(np.diff(ids) <= 0):
                raise ValueError(f"{name} must be increasing row ids")
        kept_ids = held
        if refresh is not None:
            refresh = np.asarray(refresh, dtype=np.int64)
            if not (np.all(np.isin(refresh, held)) and np.all(np.isin(refresh, rows))):
                raise ValueError("refreshed rows must be held and wanted")
            kept_ids = held[~np.isin(held, refresh)]
        in_rows = np.isin(held, kept_ids) & np.isin(held, rows)
        added = rows[~np.isin(rows, kept_ids)]
        e = added.size
        if added_columns.shape != (n, e) or added_rows.shape != (e, n):
            raise ValueError(
                f"added columns {added_columns.shape} and rows {added_rows.shape} do not fit "
                f"n = {n} and {e} added rows"
            )
        h = held.size
        dropped_pos = np.flatnonzero(~in_rows)  # positions in H of the dropped rows
        self._n, self._h, self._e = n, h, e
        self._m = rows.size
        # where each part of the wanted multipliers sits: kept rows in H, added rows in z
        pos_in_rows = np.searchsorted(rows, held[in_rows])
        self._kept_held = np.flatnonzero(in_rows)  # positions in H
        self._kept_rows = pos_in_rows  # the same rows' positions in N
        self._added_rows_pos = np.searchsorted(rows, added)
        self._dropped = n + dropped_pos  # their multiplier positions in y
        self._C_E = sp.csr_matrix(added_rows)
        # C_E on the columns it has entries in (the contact dofs): V Y gathers those rows of Y
        C = self._C_E
        self._C_cols = np.unique(C.indices)
        self._C_compact = sp.csr_matrix(
            (C.data, np.searchsorted(self._C_cols, C.indices), C.indptr),
            shape=(C.shape[0], self._C_cols.size),
        )
        k = e + dropped_pos.size
        if dropped_columns is not None:
            if dropped_columns.shape != (n + h, dropped_pos.size):
                raise ValueError(
                    f"dropped columns of shape {dropped_columns.shape}, expected "
                    f"{(n + h, dropped_pos.size)}"
                )
            k = e  # the columns solved for or referenced here: the added rows' only
        if known is not None and len(known) != k:
            raise ValueError(f"{len(known)} known columns for a border of {k}")
        entries = list(known) if known is not None else [None] * k
        todo = np.array([j for j in range(k) if entries[j] is None], dtype=np.int64)
        # column-major: each column of U and W is contiguous (copied in and out whole)
        U = np.zeros((n + h, todo.size), order="F")
        new_added = todo[todo < e]
        if new_added.size:
            B = sp.csc_matrix(added_columns)[:, new_added]
            U[:n, : new_added.size] = B.toarray()
        new_dropped = todo[todo >= e] - e
        U[self._dropped[new_dropped], new_added.size + np.arange(new_dropped.size)] = -1.0
        W_new = np.asarray(solve(U), dtype=np.float64) if todo.size else np.zeros((n + h, 0))
        if W_new.shape != (n + h, todo.size):
            raise ValueError(f"solve returned shape {W_new.shape}, expected {(n + h, todo.size)}")
        # K_H^{-1} U by blocks (B, positions in the border, columns of B or None for all): the
        # solved columns as they come, then the known ones by reference (an array as a block
        # of one column), then the dropped rows' block
        blocks: list[tuple[FloatArray, IntArray, IntArray | None]] = []
        if todo.size:
            blocks.append((W_new, todo, None))
        referenced: dict[int, tuple[FloatArray, list[int], list[int]]] = {}
        for j in range(k):
            ref = entries[j]
            if ref is None:
                continue
            if isinstance(ref, np.ndarray):
                if ref.shape != (n + h,):
                    raise ValueError(f"known column {j} of shape {ref.shape}, expected ({n + h},)")
                ref = (np.asarray(ref, dtype=np.float64).reshape(-1, 1), 0)
            elif not isinstance(ref, tuple):
                raise ValueError(f"known column {j} is neither an array nor a (block, column)")
            block, c = ref
            if block.shape[0] != n + h or not 0 <= c < block.shape[1]:
                raise ValueError(f"known column {j}: no column {c} in a block {block.shape}")
            group = referenced.setdefault(id(block), (block, [], []))
            group[1].append(j)
            group[2].append(int(c))
        for ref_block, ref_pos, ref_cols in referenced.values():
            pos_a = np.asarray(ref_pos, dtype=np.int64)
            blocks.append((ref_block, pos_a, np.asarray(ref_cols, dtype=np.int64)))
        if dropped_columns is not None:
            blocks.append((dropped_columns, k + np.arange(dropped_pos.size), None))
        self._blocks = blocks
        self._k = k + (dropped_pos.size if dropped_columns is not None else 0)
        self.solved_columns = int(todo.size)
        S = np.empty((self._k, self._k))
        w_norm = np.empty(self._k)
        for block, pos, cols in blocks:
            S[:, pos] = self._apply_V(block, cols)
            norms = _column_norms(block)
            w_norm[pos] = norms if cols is None else norms[cols]
        if not np.all(np.isfinite(S)):
            raise SolverError("the bordered system's Schur complement is not finite")
        if S.shape[1]:
            v_norm = np.concatenate(
                [np.sqrt(np.asarray(self._C_E.multiply(self._C_E).sum(axis=1)).ravel()),
                 np.ones(dropped_pos.size)]
            )  # fmt: skip
            scaled = S / np.outer(np.maximum(v_norm, 1e-300), np.maximum(w_norm, 1e-300))
            if np.linalg.svd(scaled, compute_uv=False)[-1] < SCHUR_SINGULAR_BELOW:
                raise SolverError("the changed constraint rows make the bordered system singular")
        self._lu = sla.lu_factor(S, check_finite=False) if S.shape[1] else None
        self._solve = solve

    @property
    def size(self) -> int:
        """Unknowns of the wanted system, n + |N|."""
        return self._n + self._m

    def column_ref(self, j: int) -> tuple[FloatArray, int]:
        """Column ``j`` of :math:`K_H^{-1} U` as ``(block, column of block)``, not copied.

        For the ``known`` of a later border with the same held factors: the block is kept by
        reference there. *Shape of block:* ``(n + h, c)``.
        """
        if not 0 <= j < self._k:
            raise IndexError(f"column {j} of a border of {self._k}")
        for block, pos, cols in self._blocks:
            hit = np.flatnonzero(pos == j)
            if hit.size:
                c = int(hit[0]) if cols is None else int(cols[hit[0]])
                return block, c
        raise AssertionError("unreachable")

    def column(self, j: int) -> FloatArray:
        """Column ``j`` of :math:`K_H^{-1} U` (a copy, for the ``known`` of a later border).

        *Shape:* ``(n + h,)``.
        """
        block, c = self.column_ref(j)
        return block[:, c].copy()

    @property
    def border(self) -> int:
        """Size of the Schur complement, k = |E| + |R|."""
        return self._k

    def _apply_V(self, Y: FloatArray, cols: IntArray | None = None) -> FloatArray:
        """V Y for one vector ``(n + h,)`` or the columns ``cols`` of ``(n + h, c)``."""
        top = self._C_compact @ (Y[self._C_cols] if cols is None else Y[self._C_cols][:, cols])
        low = Y[self._dropped] if cols is None else Y[self._dropped][:, cols]
        return np.concatenate([np.asarray(top), low], axis=0)

    def solve(self, rhs: FloatArray) -> FloatArray:
        """Solution of the wanted system. *Shapes:* rhs and result ``(n + |N|,)``."""
        rhs = np.asarray(rhs, dtype=np.float64)
        if rhs.shape != (self.size,):
            raise ValueError(f"right-hand side of shape {rhs.shape}, expected ({self.size},)")
        n = self._n
        c_rows = rhs[n:]
        b = np.zeros(n + self._h)
        b[:n] = rhs[:n]
        b[n + self._kept_held] = c_rows[self._kept_rows]
        y = np.asarray(self._solve(b), dtype=np.float64)  # a new array: updated in place
        out = np.empty(self.size)
        if self._lu is not None:
            c = np.zeros(self.border)
            c[: self._e] = c_rows[self._added_rows_pos]
            z = sla.lu_solve(self._lu, self._apply_V(y) - c, check_finite=False)
            for block, pos, cols in self._blocks:
                if cols is None:
                    y -= block @ z[pos]
                else:  # the referenced columns of the block, the others times zero
                    zb = np.zeros(block.shape[1])
                    zb[cols] = z[pos]
                    y -= block @ zb
            out[n + self._added_rows_pos] = z[: self._e]
        out[:n] = y[:n]
        out[n + self._kept_rows] = y[n + self._kept_held]
        return out


__all__ = ["SCHUR_SINGULAR_BELOW", "BorderedSystem"]
