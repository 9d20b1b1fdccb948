"""What the contact blocks share: one constraint row per node of a surface (2D or 3D).

The rows are evaluated on per-pair local coordinates that the block fixes for each step.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping

import numpy as np
import scipy.sparse as sp

from emcontact._typing import BoolArray, FloatArray, IntArray
from emcontact.assembly.internal_force import ForceMode
from emcontact.assembly.triplets import Triplets
from emcontact.contact.pair_assembly import pair_dofs, rows_triplets, square_triplets
from emcontact.contact.pairs import gather_pair_coordinates
from emcontact.contact.search import candidate_facet_pairs


class SurfaceRows:
    """Rows of a contact block and the pairs of the current step.

    Args:
        label: Name for messages.
        surface_segments: Facets whose nodes are the rows. *Shape:* ``(n_s, nodes per facet)``.
        n_dofs: Size of the global dof vector.
        dim: Space dimension (2 or 3).

    Subclasses set the step's pairs with :meth:`_set_pair_nodes`: ``_nodes`` (global nodes of
    each pair, *shape* ``(n_pairs, k)``), ``_pair_rows`` (row of each of its constraint
    entries, *shape* ``(n_pairs, r)``) and ``_dofs``.
    """

    def __init__(self, label: str, surface_segments: IntArray, n_dofs: int, dim: int = 2) -> None:
        """Rows are the unique nodes of the surface, in increasing order."""
        self._label = label
        self._n_dofs = n_dofs
        self._dim = int(dim)
        self._rows = np.unique(np.asarray(surface_segments, dtype=np.int64))
        row_of = np.full(n_dofs // self._dim, -1, dtype=np.int64)
        row_of[self._rows] = np.arange(self._rows.size)
        self._row_of = row_of
        self._nodes = np.empty((0, 2), dtype=np.int64)
        self._pair_rows = np.empty((0, 1), dtype=np.int64)
        self._dofs = np.empty((0, 4), dtype=np.int64)
        self._row_index: tuple[np.ndarray, np.ndarray] | None = None
        # (pairs, row, col) of the last subset's triplets: a solve asks for the same rows'
        # pairs in every iteration
        self._subset_index: tuple[IntArray, np.ndarray, np.ndarray] | None = None

    def step_memory(self) -> dict[str, IntArray]:
        """Arrays that carry over from one step to the next (saved in checkpoints): none."""
        return {}

    def restore_step_memory(self, memory: Mapping[str, np.ndarray]) -> None:
        """Restore what :meth:`step_memory` returned."""
        self._check_memory(memory, ())

    def _check_memory(self, memory: Mapping[str, np.ndarray], names: tuple[str, ...]) -> None:
        if set(memory) != set(names):
            raise ValueError(
                f"contact {self._label!r}: step memory has {sorted(memory)}, expected "
                f"{sorted(names)}"
            )
        for name in names:
            if memory[name].shape != (self.n_rows,):
                raise ValueError(
                    f"contact {self._label!r}: step memory {name!r} has shape "
                    f"{memory[name].shape}, expected ({self.n_rows},)"
                )

    def _set_pair_nodes(self, nodes: IntArray, pair_rows: IntArray) -> None:
        self._nodes = nodes
        self._pair_rows = pair_rows
        self._dofs = pair_dofs(nodes, self._dim)
        self._row_index = None
        self._subset_index = None

    @property
    def label(self) -> str:
        """Name of the pair."""
        return self._label

    @property
    def n_rows(self) -> int:
        """One row per surface node."""
        return int(self._rows.size)

    @property
    def row_nodes(self) -> IntArray:
        """Global node of each row. *Shape:* ``(n_rows,)``."""
        return self._rows

    @property
    def is_time_dependent(self) -> bool:
        """Contact does not depend on time explicitly."""
        return False

    @property
    def has_pairs(self) -> bool:
        """Whether the step has any pair."""
        return bool(self._nodes.shape[0])

    def values(self, q: FloatArray, t: float = 0.0) -> FloatArray:
        """Phi_A per row. *Shape:* ``(n_rows,)``."""
        raise NotImplementedError

    def tolerance(self, q: FloatArray, relative: float) -> FloatArray:
        """Admissibility tolerance per row. *Shape:* ``(n_rows,)``."""
        raise NotImplementedError

    def values_and_tolerances(
        self, q: FloatArray, relative: float, *, rows: BoolArray | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """:meth:`values` and :meth:`tolerance`, exact on the rows ``rows`` (None: all).

        The other rows may be incomplete: a block whose values cost per pair evaluates only the
        pairs of ``rows`` (the Newton iterations need the enforced rows alone). Here: both in
        full. *Shapes:* ``(n_rows,)`` each.
        """
        return self.values(q), self.tolerance(q, relative)

    def _local(self, q: FloatArray) -> FloatArray:
        """Pair coordinates. *Shape:* ``(n_pairs, dim k)``."""
        return gather_pair_coordinates(q.reshape(-1, self._dim), self._nodes)

    def _rows_triplets(self, g: FloatArray) -> Triplets:
        """Per-pair gradient rows ``(n_pairs, r, dim k)`` as ``(n_rows, n_dofs)`` triplets.

        The same entries as :func:`emcontact.contact.pair_assembly.rows_triplets`; the row and
        column indices depend on the step's pairs only, so they are formed once per pair set.
        """
        index = self._row_index
        if index is None or index[0].size != g.size:
            t = rows_triplets(g, self._pair_rows, self._dofs, self.n_rows, self._n_dofs)
            self._row_index = (t.row, t.col)
            return t
        return Triplets(index[0], index[1], g.ravel(), (self.n_rows, self._n_dofs))

    def _subset(self, rows: BoolArray | None) -> IntArray | None:
        """Pairs with a row in ``rows`` (None: all pairs)."""
        if rows is None:
            return None
        return np.flatnonzero(np.any(rows[self._pair_rows], axis=1))

    def _local_of(self, q: FloatArray, pairs: IntArray | None) -> FloatArray:
        """Coordinates of the pairs ``pairs`` (None: all). *Shape:* ``(n, dim k)``."""
        if pairs is None:
            return self._local(q)
        return gather_pair_coordinates(q.reshape(-1, self._dim), self._nodes, pairs)

    def _triplets(self, g: FloatArray, pairs: IntArray | None) -> Triplets:
        """Row blocks ``g`` of the pairs ``pairs`` (None: all) as ``(n_rows, n_dofs)`` triplets."""
        if pairs is None:
            return self._rows_triplets(g)
        kept = self._subset_index
        if kept is not None and kept[1].size == g.size and np.array_equal(kept[0], pairs):
            return Triplets(kept[1], kept[2], g.ravel(), (self.n_rows, self._n_dofs))
        t = rows_triplets(g, self._pair_rows[pairs], self._dofs[pairs], self.n_rows, self._n_dofs)
        self._subset_index = (pairs.copy(), t.row, t.col)
        return t

    def _loaded_pairs(self, lam: FloatArray) -> tuple[FloatArray, IntArray]:
        """Multipliers of each pair's rows and the pairs where any of them is non-zero.

        *Shapes:* ``(n_pairs, r)`` and ``(n_loaded,)``.
        """
        lp = np.asarray(lam, dtype=np.float64)[self._pair_rows]
        return lp, np.flatnonzero(np.any(lp != 0.0, axis=1))

    def _tangent_triplets(
        self, k: FloatArray | None, loaded: IntArray, rows: BoolArray | None
    ) -> Triplets | None:
        """Square per-pair blocks ``k`` of the pairs ``loaded`` as ``(n_dofs, n_dofs)`` triplets.

        With ``rows``, the other pairs of those rows get explicit zero blocks (their rows carry
        no multiplier, and the tangent is linear in the multipliers), so that the sparsity
        pattern of the Newton matrix follows the enforced rows, not the current multiplier
        values, and the linear solver's analysis is reused while the rows stay the same.
        None when there is no block at all.
        """
        if rows is not None:
            sub = self._subset(rows)
            assert sub is not None
            extra = np.setdiff1d(sub, loaded)
            if extra.size:
                c = self._dofs.shape[1]
                zero = np.zeros((extra.size, c, c))
                k = zero if k is None else np.concatenate([k, zero])
                loaded = np.concatenate([loaded, extra])
        if k is None or loaded.size == 0:
            return None
        return square_triplets(k, self._dofs[loaded], self._n_dofs)

    def _no_rows(self) -> Triplets:
        return Triplets.empty((self.n_rows, self._n_dofs))

    # -- the rows as triplets (the step's path) and as scipy matrices -----------------------
    def jacobian_rows(self, q: FloatArray, *, rows: BoolArray | None = None) -> Triplets:
        """G(q) = dPhi/dq as triplets; with ``rows`` only those rows need to be complete."""
        raise NotImplementedError

    def force_rows(
        self, q_n: FloatArray, q_1: FloatArray, mode: ForceMode, *, rows: BoolArray | None = None
    ) -> Triplets:
        """Force direction matrix as triplets; ``rows`` restricts it as in :meth:`jacobian_rows`."""
        raise NotImplementedError

    def tangent_rows(
        self,
        q_n: FloatArray,
        q_1: FloatArray,
        lam: FloatArray,
        mode: ForceMode,
        *,
        rows: BoolArray | None = None,
    ) -> Triplets | None:
        """d(F^T lam)/dq_{n+1} as triplets (None where there is none).

        ``rows`` as in :meth:`force_tangent`.
        """
        raise NotImplementedError

    def jacobian(
        self, q: FloatArray, t: float = 0.0, *, rows: BoolArray | None = None
    ) -> sp.spmatrix:
        """G(q) = dPhi/dq (:meth:`jacobian_rows`). *Shape:* ``(n_rows, n_dofs)``."""
        return self.jacobian_rows(q, rows=rows).tocoo()

    def force_matrix(
        self, q_n: FloatArray, q_1: FloatArray, mode: ForceMode, *, rows: BoolArray | None = None
    ) -> sp.spmatrix:
        """Force direction matrix (:meth:`force_rows`). *Shape:* ``(n_rows, n_dofs)``."""
        return self.force_rows(q_n, q_1, mode, rows=rows).tocoo()

    def force_tangent(
        self,
        q_n: FloatArray,
        q_1: FloatArray,
        lam: FloatArray,
        mode: ForceMode,
        *,
        rows: BoolArray | None = None,
    ) -> sp.spmatrix | None:
        """d(F^T lam)/dq_{n+1} (:meth:`tangent_rows`), *shape* ``(n_dofs, n_dofs)``.

        With ``rows``, the blocks of those rows' pairs are present (zero where the multipliers
        vanish), so that the pattern depends on ``rows`` only.
        """
        T = self.tangent_rows(q_n, q_1, lam, mode, rows=rows)
        return None if T is None else T.tocoo()


class WeightedGapRows(SurfaceRows):
    """Rows whose constraint is a weighted gap Phi_A = int N_A g (the mortar blocks).

    Subclasses provide :meth:`weights` (D_A = sum_B D_AB, the overlap weight of each row) and
    :meth:`values`, and set ``_tributary`` (int N_A over the row's own facets) and ``_L``.
    """

    SLIVER = 1e-6
    """Rows whose overlap weight D_A is below this fraction of int N_A are not evaluated."""

    _tributary: FloatArray
    _L: float
    _s: IntArray  # nonmortar facets
    _m: IntArray  # mortar facets
    _pairs: IntArray  # the step's (nonmortar facet, mortar facet) pairs
    _margin: float  # inflation of the nonmortar boxes in the step's candidate search
    _guess: FloatArray | None = None  # the second configuration of that search

    def _define_step(self, q_n: FloatArray, q_guess: FloatArray) -> IntArray:
        """The step's candidate pairs over q_n and q_guess (kept for :meth:`covers`)."""
        self._guess = np.array(q_guess, dtype=np.float64)
        return self._candidates(q_n, q_guess, self._margin)

    @functools.cached_property
    def _surface_nodes(self) -> IntArray:
        """Nodes of both surfaces (the facets are fixed, so this is computed once)."""
        return np.unique(np.concatenate([self._s.ravel(), self._m.ravel()]))

    def _candidates(self, q_a: FloatArray, q_b: FloatArray | None, margin: float) -> IntArray:
        """Broad-phase pairs of the facet boxes over one or two configurations."""
        xb = None if q_b is None else q_b.reshape(-1, self._dim)
        return candidate_facet_pairs(q_a.reshape(-1, self._dim), self._s, self._m, margin, xb)

    def covers(self, q_1: FloatArray) -> bool:
        """True if every pair whose boxes touch at q_1 is among the step's candidates.

        Without a search when no surface node has moved by half the margin from the guess the
        candidates were found at: then every box at q_1 lies within its box there inflated by
        less than margin / 2, so two boxes that touch at q_1 were candidates already.
        """
        if self._guess is not None:
            nodes = self._surface_nodes
            moved = q_1.reshape(-1, self._dim)[nodes] - self._guess.reshape(-1, self._dim)[nodes]
            if 2.0 * float(np.abs(moved).max(initial=0.0)) < self._margin:
                return True
        now = self._candidates(q_1, None, 0.0)
        if now.shape[0] == 0:
            return True
        key = self._pairs[:, 0] * self._m.shape[0] + self._pairs[:, 1]
        key_now = now[:, 0] * self._m.shape[0] + now[:, 1]
        return bool(np.all(np.isin(key_now, key)))

    def weights(self, q: FloatArray) -> FloatArray:
        """D_A per row. *Shape:* ``(n_rows,)``."""
        raise NotImplementedError

    def evaluable(self, q: FloatArray) -> BoolArray:
        """Rows whose overlap is more than a sliver: D_A > SLIVER int N_A.

        A sliver row would carry a near-zero Jacobian row (a near-singular Newton matrix).
        """
        return self.weights(q) > self.SLIVER * self._tributary

    def tolerance(self, q: FloatArray, relative: float) -> FloatArray:
        """Tolerance relative * L * D_A: a gap of relative * L, weighted like Phi_A."""
        return relative * self._L * self.weights(q)

    def gaps(self, q: FloatArray) -> FloatArray:
        """Averaged gap Phi_A / D_A of the evaluable rows (NaN for the others).

        A sliver row (:meth:`evaluable`) is never enforced, and its average is one of rounding
        noise: on the coarse ``tori`` (26 x 10 cells) at t = 3.33 a row with D_A = 3e-17 of
        its tributary area had Phi_A = -2e-14, an average of -1.96, while the smallest average
        of the evaluable rows was -2e-16.
        """
        d = self.weights(q)
        out = np.full(self.n_rows, np.nan)
        ok = self.evaluable(q)
        out[ok] = self.values(q)[ok] / d[ok]
        return out


__all__ = ["SurfaceRows", "WeightedGapRows"]
