"""Node-to-segment contact in 2D as a unilateral constraint block.

One constraint per slave node, Phi = cross(a, x_s - x_1) = |a| g with the master segment
x_1 -> x_2 chosen once per step (:meth:`NodeToSegmentContact2D.begin_step`) and kept for both
ends of the step (its extended line where the node leaves the segment). Phi is quadratic, so its
midpoint gradient is an exact discrete gradient, free of net force and torque about the midpoint.
A node that changes segment between steps evaluates its new constraint at t_n with the new
segment; at convex corners this value is not zero, which is the known energy error of NTS.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from emcontact._typing import BoolArray, FloatArray, IntArray
from emcontact.assembly.internal_force import ForceMode
from emcontact.assembly.triplets import Triplets
from emcontact.contact.nts import (
    _hessian,
    nts_constraints,
    nts_convective_coordinates,
    nts_discrete_gradients,
    nts_gaps,
    nts_gradients,
)
from emcontact.contact.nts_selection import closest_segments
from emcontact.contact.pair_assembly import rows_sum, square_triplets
from emcontact.contact.pairs import gather_pair_coordinates, nts_pair_nodes
from emcontact.contact.rows import SurfaceRows
from emcontact.contact.search import candidate_segment_pairs

XI_HYSTERESIS = 0.1
"""How far (a fraction of its length) a node may lie past a segment's end and still use it:
the widening of the segment choice, and how far a node slides before it changes segment."""


class NodeToSegmentContact2D(SurfaceRows):
    """NTS constraints of the slave nodes of one surface against a master surface.

    Args:
        label: Name for messages.
        slave_segments: Slave facets (their nodes are the slave nodes). *Shape:* ``(n_s, 2)``.
        master_segments: Master facets, outward oriented. *Shape:* ``(n_m, 2)``.
        n_dofs: Size of the global dof vector.
        margin: Search distance: only master segments whose inflated box holds the node count
            (so that the far side of a closed master surface is never chosen).
        length_scale: Model length scale (for tolerances).
        thickness: Out-of-plane thickness of the slave body.
        reference: Reference coordinates (tributary lengths for pressures). *Shape:* ``(n, 2)``.
    """

    def __init__(
        self,
        label: str,
        slave_segments: IntArray,
        master_segments: IntArray,
        n_dofs: int,
        margin: float,
        length_scale: float,
        thickness: float,
        reference: FloatArray,
    ) -> None:
        """Rows are the slave nodes; tributary lengths from the reference slave facets."""
        super().__init__(label, slave_segments, n_dofs)
        s = np.ascontiguousarray(slave_segments, dtype=np.int64)
        self._m = np.ascontiguousarray(master_segments, dtype=np.int64)
        self._margin = float(margin)
        self._L = float(length_scale)
        self._thickness = float(thickness)
        lengths = np.linalg.norm(reference[s[:, 1]] - reference[s[:, 0]], axis=1)
        trib = np.zeros(self._rows.size)
        np.add.at(trib, self._row_of[s].ravel(), np.repeat(0.5 * lengths, 2))
        self._tributary = trib
        self._set_selection(np.full(self._rows.size, -1, dtype=np.int64))

    def _set_selection(self, seg: IntArray) -> None:
        self._seg = seg
        nodes, which = nts_pair_nodes(self._rows, self._m, seg)
        self._set_pair_nodes(nodes, which[:, None])

    def step_memory(self) -> dict[str, IntArray]:
        """The master segment of every slave node (the hysteresis carries it over steps)."""
        return {"segment": self._seg.copy()}

    def restore_step_memory(self, memory: Mapping[str, np.ndarray]) -> None:
        """Restore what :meth:`step_memory` returned."""
        self._check_memory(memory, ("segment",))
        self._set_selection(np.asarray(memory["segment"], dtype=np.int64))

    def _select(self, q: FloatArray) -> IntArray:
        x = q.reshape(-1, 2)
        xs, segs = x[self._rows], x[self._m]
        near = candidate_segment_pairs(xs[:, None, :], segs, self._margin)
        # the widened range also catches nodes below a concave master vertex, which lie
        # outside the [0, 1] range of both neighbouring segments
        return closest_segments(xs, segs, near, xi_tolerance=XI_HYSTERESIS)

    def begin_step(self, q_n: FloatArray, q_guess: FloatArray) -> None:
        """Master segment of every slave node, chosen at the guess of q_{n+1}.

        A node keeps its previous segment while it stays within ``XI_HYSTERESIS`` of it, so
        that a node in contact near a vertex does not switch segments back and forth.
        """
        new = self._select(q_guess)
        old = self._seg
        if self.has_pairs:
            xi = np.full(self.n_rows, np.inf)
            xi[self._pair_rows[:, 0]] = nts_convective_coordinates(self._local(q_guess))
            keep = (old >= 0) & (xi >= -XI_HYSTERESIS) & (xi <= 1.0 + XI_HYSTERESIS)
            new = np.where(keep, old, new)
        self._set_selection(new)

    def covers(self, q_1: FloatArray) -> bool:
        """False if a node left its segment at q_1 and penetrates another one.

        A node counts as having left its segment only beyond ``XI_HYSTERESIS`` of the segment
        length past an end. At a concave master vertex no state puts a node on one segment
        without it penetrating the neighbour slightly; switching there at once would cycle.
        """
        now = self._select(q_1)
        xi = np.full(self.n_rows, 0.5)
        if self.has_pairs:
            xi[self._pair_rows[:, 0]] = nts_convective_coordinates(self._local(q_1))
        left = (xi < -XI_HYSTERESIS) | (xi > 1.0 + XI_HYSTERESIS) | (self._seg < 0)
        changed = np.flatnonzero((now != self._seg) & left)
        if changed.size == 0:
            return True
        nodes, _ = nts_pair_nodes(self._rows[changed], self._m, now[changed])
        if nodes.shape[0] == 0:
            return True
        g = nts_constraints(gather_pair_coordinates(q_1.reshape(-1, 2), nodes))
        return bool(np.all(g >= 0.0))

    def values(self, q: FloatArray, t: float = 0.0) -> FloatArray:
        """Phi = |a| g per row (0 for nodes without a segment, which are never active)."""
        if not self.has_pairs:
            return np.zeros(self.n_rows)
        return rows_sum(nts_constraints(self._local(q))[:, None], self._pair_rows, self.n_rows)

    def jacobian_rows(self, q: FloatArray, *, rows: BoolArray | None = None) -> Triplets:
        """G(q). *Shape:* ``(n_rows, n_dofs)``."""
        if not self.has_pairs:
            return self._no_rows()
        return self._rows_triplets(nts_gradients(self._local(q))[:, None, :])

    def force_rows(
        self, q_n: FloatArray, q_1: FloatArray, mode: ForceMode, *, rows: BoolArray | None = None
    ) -> Triplets:
        """Midpoint gradient (exact discrete gradient of the quadratic Phi) or G(q_{n+1})."""
        if not self.has_pairs:
            return self._no_rows()
        ln, l1 = self._local(q_n), self._local(q_1)
        if mode is ForceMode.ENDPOINT:
            return self._rows_triplets(nts_gradients(l1)[:, None, :])
        return self._rows_triplets(nts_discrete_gradients(ln, l1)[:, None, :])

    def tangent_rows(
        self,
        q_n: FloatArray,
        q_1: FloatArray,
        lam: FloatArray,
        mode: ForceMode,
        *,
        rows: BoolArray | None = None,
    ) -> Triplets | None:
        """Tangent lam H / 2 (midpoint forms) or lam H (endpoint); H is the constant Hessian.

        Every pair is included (zero blocks where lam vanishes); with ``rows`` that hold an
        enforced row the matrix is returned even while all multipliers are zero, so that the
        pattern depends on the enforced rows only.
        """
        if not self.has_pairs or not (np.any(lam) or (rows is not None and np.any(rows))):
            return None
        factor = 1.0 if mode is ForceMode.ENDPOINT else 0.5
        lp = lam[self._pair_rows[:, 0]]
        k = factor * lp[:, None, None] * _hessian()[None, :, :]
        return square_triplets(k, self._dofs, self._n_dofs)

    def evaluable(self, q: FloatArray) -> BoolArray:
        """Rows that have a master segment this step."""
        return self._seg >= 0

    def _segment_lengths(self, q: FloatArray) -> FloatArray:
        out = np.zeros(self.n_rows)
        if self.has_pairs:
            x = q.reshape(-1, 2)
            ln = np.linalg.norm(x[self._nodes[:, 2]] - x[self._nodes[:, 1]], axis=1)
            out[self._pair_rows[:, 0]] = ln
        return out

    def tolerance(self, q: FloatArray, relative: float) -> FloatArray:
        """Tolerance relative * L * |a| (Phi carries the factor |a|)."""
        return relative * self._L * self._segment_lengths(q)

    def gaps(self, q: FloatArray) -> FloatArray:
        """Signed normal distance to the (extended) master segment; NaN without a segment."""
        out = np.full(self.n_rows, np.nan)
        if self.has_pairs:
            out[self._pair_rows[:, 0]] = nts_gaps(self._local(q))
        return out

    def pressures(self, q: FloatArray, lam: FloatArray) -> FloatArray:
        """Nodal force lambda |a| spread over the tributary length, per thickness."""
        return lam * self._segment_lengths(q) / (self._tributary * self._thickness)


__all__ = ["NodeToSegmentContact2D"]
