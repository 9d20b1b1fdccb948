"""Mortar segment-to-segment contact in 2D as a unilateral constraint block.

One constraint per nonmortar node A, the weighted gap

    Phi_A(q) = sum over (nonmortar segment, mortar segment) pairs of g~_A(q_pair),

with segment normals and standard multipliers (see :mod:`emcontact.contact.mortar_gap_2d`).
Each contribution is a function of SE(2) invariants of its four nodes, so Phi_A is invariant
under rigid motions for any segmentation, and the pair discrete gradients are directional and
free of net force and torque about the midpoint configuration. The candidate pairs are fixed
for a step (:meth:`MortarContact2D.begin_step`), so that Phi is the same function at t_n and
t_{n+1}; pairs that do not overlap contribute exactly zero.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from emcontact._typing import BoolArray, FloatArray, IntArray
from emcontact.assembly.internal_force import ForceMode
from emcontact.assembly.triplets import Triplets
from emcontact.contact.mortar_discrete_gradient_2d import (
    mortar_pair_tangent_2d,
    mortar_weighted_gap_discrete_gradient_2d,
)
from emcontact.contact.mortar_gap_2d import mortar_weighted_gap_2d, mortar_weighted_gap_gradient_2d
from emcontact.contact.mortar_segments_2d import mortar_integrals_2d
from emcontact.contact.pair_assembly import rows_sum
from emcontact.contact.pairs import gather_pair_coordinates, mortar_pair_nodes
from emcontact.contact.rows import WeightedGapRows

SLIVER = WeightedGapRows.SLIVER


def fd_pair_tangent(
    grad: Callable[[FloatArray], FloatArray], local: FloatArray, lam_pairs: FloatArray
) -> FloatArray:
    """Central-difference d(sum_A lam_A grad_A)/dq of per-pair gradients.

    Args:
        grad: Maps pair coordinates ``(n_pairs, c)`` to gradients ``(n_pairs, r, c)``.
        local: Mortar pair coordinates [x1, x2, y1, y2]. *Shape:* ``(n_pairs, 8)``.
        lam_pairs: Multipliers of each pair's rows. *Shape:* ``(n_pairs, r)``.

    Returns:
        *Shape:* ``(n_pairs, c, c)``; entry (p, i, j) = d(sum_A lam_A G_Ai)/dq_j.
    """
    n_p, c = local.shape
    # step relative to the pair's own size (its segment lengths), not to its distance from the
    # origin: pair coordinates are [x1, x2, y1, y2]
    x = local.reshape(n_p, -1, 2)
    size = np.maximum(
        np.linalg.norm(x[:, 1] - x[:, 0], axis=1), np.linalg.norm(x[:, -1] - x[:, -2], axis=1)
    )
    h = 1e-6 * np.where(size > 0.0, size, 1.0)[:, None]
    out = np.empty((n_p, c, c))
    for j in range(c):
        e = np.zeros_like(local)
        e[:, j] = h[:, 0]
        gp = grad(local + e)
        gm = grad(local - e)
        out[:, :, j] = np.einsum("pa,pai->pi", lam_pairs, gp - gm) / (2.0 * h)
    return out


class MortarContact2D(WeightedGapRows):
    """Weighted-gap mortar constraints between two 2D surfaces.

    Args:
        label: Name for messages (``nonmortar -> mortar``).
        nonmortar_segments: Nonmortar facets as global node pairs, outward oriented.
            *Shape:* ``(n_s, 2)``.
        mortar_segments: Mortar facets, outward oriented. *Shape:* ``(n_m, 2)``.
        n_dofs: Size of the global dof vector.
        margin: Broad-phase margin (a distance).
        length_scale: Model length scale (for tolerances).
        thickness: Out-of-plane thickness of the nonmortar body (pressure = lambda / thickness).
    """

    def __init__(
        self,
        label: str,
        nonmortar_segments: IntArray,
        mortar_segments: IntArray,
        n_dofs: int,
        margin: float,
        length_scale: float,
        thickness: float = 1.0,
    ) -> None:
        """Set up the rows (one per nonmortar node); no pairs until :meth:`begin_step`."""
        super().__init__(label, nonmortar_segments, n_dofs)
        self._s = np.ascontiguousarray(nonmortar_segments, dtype=np.int64)
        self._m = np.ascontiguousarray(mortar_segments, dtype=np.int64)
        self._margin = float(margin)
        self._L = float(length_scale)
        self._thickness = float(thickness)
        # int N_A over the nonmortar facets of each row (set from q_n in begin_step)
        self._tributary = np.zeros(self.n_rows)
        self._set_pairs(np.empty((0, 2), dtype=np.int64))

    # -- step definition --------------------------------------------------------------------
    def _set_pairs(self, pairs: IntArray) -> None:
        self._weights_cache: tuple[FloatArray, FloatArray] | None = None
        self._values_cache: tuple[FloatArray, FloatArray] | None = None
        self._pairs = pairs
        nodes = mortar_pair_nodes(self._s, self._m, pairs)
        self._set_pair_nodes(nodes, self._row_of[nodes[:, :2]])

    def begin_step(self, q_n: FloatArray, q_guess: FloatArray) -> None:
        """Candidate pairs from the boxes of both configurations, inflated by the margin."""
        self._set_pairs(self._define_step(q_n, q_guess))
        x = q_n.reshape(-1, 2)
        half = 0.5 * np.linalg.norm(x[self._s[:, 1]] - x[self._s[:, 0]], axis=1)
        self._tributary = rows_sum(
            np.repeat(half[:, None], 2, axis=1), self._row_of[self._s], self.n_rows
        )

    # -- Constraint protocol ----------------------------------------------------------------
    def values(self, q: FloatArray, t: float = 0.0) -> FloatArray:
        """Weighted gaps Phi_A(q). *Shape:* ``(n_rows,)``.

        The last result is kept with a copy of ``q`` and returned (as a new array) while the
        configuration is equal to it; a new pair set forgets it.
        """
        if not self.has_pairs:
            return np.zeros(self.n_rows)
        cached = self._values_cache
        if cached is not None and np.array_equal(cached[0], q):
            return cached[1].copy()
        phi = rows_sum(mortar_weighted_gap_2d(self._local(q)), self._pair_rows, self.n_rows)
        self._values_cache = (np.array(q, dtype=np.float64), phi)
        return phi.copy()

    def jacobian_rows(self, q: FloatArray, *, rows: BoolArray | None = None) -> Triplets:
        """G(q) = dPhi/dq. *Shape:* ``(n_rows, n_dofs)``.

        With ``rows``, only the pairs of those rows are evaluated (the other rows may be
        incomplete): the step needs the active rows only.
        """
        if not self.has_pairs:
            return self._no_rows()
        sub = self._subset(rows)
        if sub is not None and sub.size == 0:
            return self._no_rows()
        return self._triplets(mortar_weighted_gap_gradient_2d(self._local_of(q, sub)), sub)

    def force_rows(
        self, q_n: FloatArray, q_1: FloatArray, mode: ForceMode, *, rows: BoolArray | None = None
    ) -> Triplets:
        """Discrete gradient (energy-momentum), G(q_{n+1/2}) (midpoint) or G(q_{n+1}).

        ``rows`` restricts the evaluation to the pairs of those rows, as in :meth:`jacobian`.
        """
        if not self.has_pairs:
            return self._no_rows()
        sub = self._subset(rows)
        if sub is not None and sub.size == 0:
            return self._no_rows()
        ln, l1 = self._local_of(q_n, sub), self._local_of(q_1, sub)
        if mode is ForceMode.DISCRETE_GRADIENT:
            g = mortar_weighted_gap_discrete_gradient_2d(ln, l1)
        elif mode is ForceMode.MIDPOINT:
            g = mortar_weighted_gap_gradient_2d(0.5 * (ln + l1))
        else:
            g = mortar_weighted_gap_gradient_2d(l1)
        return self._triplets(g, sub)

    def tangent_rows(
        self,
        q_n: FloatArray,
        q_1: FloatArray,
        lam: FloatArray,
        mode: ForceMode,
        *,
        rows: BoolArray | None = None,
    ) -> Triplets | None:
        """d(F^T lam)/dq_{n+1} of the pairs whose rows carry a multiplier (Newton matrix only).

        With ``rows``, the other pairs of those rows are included as zero blocks (the pattern
        then depends on ``rows`` only).
        """
        if not self.has_pairs:
            return None
        lp, loaded = self._loaded_pairs(lam)  # pairs of rows that carry force
        if loaded.size == 0:
            return self._tangent_triplets(None, loaded, rows)
        lp = lp[loaded]
        nodes = self._nodes[loaded]
        x_n, x_1 = q_n.reshape(-1, 2), q_1.reshape(-1, 2)
        ln, l1 = gather_pair_coordinates(x_n, nodes), gather_pair_coordinates(x_1, nodes)
        if mode is ForceMode.DISCRETE_GRADIENT:
            k = mortar_pair_tangent_2d(ln, l1, lp)
        elif mode is ForceMode.MIDPOINT:
            k = 0.5 * fd_pair_tangent(mortar_weighted_gap_gradient_2d, 0.5 * (ln + l1), lp)
        else:
            k = fd_pair_tangent(mortar_weighted_gap_gradient_2d, l1, lp)
        return self._tangent_triplets(k, loaded, rows)

    # -- UnilateralConstraint ---------------------------------------------------------------
    def weights(self, q: FloatArray) -> FloatArray:
        """D_A = sum_B n_AB: the overlap-weighted length of each row. *Shape:* ``(n_rows,)``.

        The last result is kept with a copy of ``q`` and returned for an equal ``q``
        (tolerance, evaluability and gaps of one configuration all need it); a new pair set
        forgets it.
        """
        kept = self._weights_cache
        if kept is not None and kept[0].shape == q.shape and np.array_equal(kept[0], q):
            return kept[1]
        if not self.has_pairs:
            w = np.zeros(self.n_rows)
        else:
            n_ab, _ = mortar_integrals_2d(self._local(q))
            w = rows_sum(n_ab.sum(axis=2), self._pair_rows, self.n_rows)
        self._weights_cache = (np.array(q, dtype=np.float64), w)
        return w

    def pressures(self, q: FloatArray, lam: FloatArray) -> FloatArray:
        """Nodal pressure lambda_A / thickness (standard multipliers interpolate pressure)."""
        return lam / self._thickness


__all__ = ["MortarContact2D", "fd_pair_tangent"]
