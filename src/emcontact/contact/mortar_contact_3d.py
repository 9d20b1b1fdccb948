r"""Mortar segment-to-segment contact in 3D as a unilateral constraint block.

One constraint per nonmortar node A, the weighted gap

.. math:: \Phi_A(q) = \sum_{(s, m)\ni A} \int_{P(s, m)} N_A\, n_0\cdot(y - x)\, dA,

summed over the step's candidate (nonmortar face, mortar face) pairs, each segmented on the
auxiliary plane of its nonmortar face (:mod:`emcontact.contact.mortar_segments_3d`). Every pair
contribution is invariant under rigid motions of its eight nodes, so its projected Gonzalez
discrete gradient (:mod:`emcontact.contact.projected_gradient`) is directional and free of net
force and torque about the midpoint configuration; so is their sum. The candidate pairs are
fixed for a step (:meth:`MortarContact3D.begin_step`), so that Phi is the same function at t_n
and t_{n+1}; pairs that do not overlap contribute exactly zero.

Normals: the face normal of the nonmortar face at its centre, used both to project and to
measure the gap (one normal for both, as the method requires). It rotates with the face, and
keeps every pair a function of its own eight nodes (a compact stencil); the price is that the
projections of neighbouring nonmortar faces meet at their common edge only when the surface is
flat there, exactly as with the segment normals of the 2D block.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from emcontact._typing import BoolArray, FloatArray, IntArray
from emcontact.assembly.internal_force import ForceMode
from emcontact.assembly.triplets import Triplets
from emcontact.contact.mortar_gap_3d import (
    SegmentationError,
    mortar_pairs_3d,
    mortar_weighted_gap_3d,
    mortar_weighted_gap_gradient_3d,
    mortar_weighted_gap_row_hessians_3d,
    segmentation_polygons_3d,
)
from emcontact.contact.mortar_segments_3d import STATUS_NONCONVEX
from emcontact.contact.pair_assembly import rows_sum
from emcontact.contact.pairs import gather_pair_coordinates
from emcontact.contact.projected_gradient import force_rows
from emcontact.contact.rows import WeightedGapRows
from emcontact.solvers.newton import StepFailedError

SLIVER = WeightedGapRows.SLIVER

HESSIAN_REUSE_STEPS = 30
"""The second derivatives of a pair (for the Newton matrices only) are computed again after
this many steps; until then those of the step they were computed in are used. They cost 48
gradient evaluations per pair (differences of the exact gradients, about 1.4 ms per pair), and a
persistent contact keeps most pairs from one step to the next. Measured on 8 steps of the
``tori`` contact phase (t = 2.02, about 33 active rows), with the complex-step gradients of the
time (ten times slower): 5.3 s for them with 10 steps, 1.1 s with 30, the same 113 Newton
iterations."""

_CONTRACT_CHUNK = 128
"""Pairs per chunk of the multiplier contraction of the kept second derivatives (2.4 MB of them
per chunk, which stay in cache)."""


def face_areas(x: FloatArray, faces: IntArray) -> FloatArray:
    """Areas of bilinear quad faces, half the norm of the diagonal cross product.

    Exact for flat faces. *Shapes:* x ``(n_nodes, 3)``, faces ``(n_f, 4)``; returns ``(n_f,)``.
    """
    d1 = x[faces[:, 2]] - x[faces[:, 0]]
    d2 = x[faces[:, 3]] - x[faces[:, 1]]
    out: FloatArray = 0.5 * np.linalg.norm(np.cross(d1, d2), axis=1)
    return out


@dataclass(frozen=True)
class _ForceMemo:
    """The last per-pair force rows: configurations, mode, pairs (None: all) and rows."""

    q_n: FloatArray
    q_1: FloatArray
    mode: ForceMode
    pairs: IntArray | None
    rows: FloatArray


class MortarContact3D(WeightedGapRows):
    """Weighted-gap mortar constraints between two surfaces of hex8 bodies.

    Args:
        label: Name for messages (``nonmortar -> mortar``).
        nonmortar_faces: Nonmortar facets (quads, outward oriented). *Shape:* ``(n_s, 4)``.
        mortar_faces: Mortar facets, outward oriented. *Shape:* ``(n_m, 4)``.
        n_dofs: Size of the global dof vector.
        margin: Broad-phase margin (a distance).
        length_scale: Model length scale (for tolerances).
    """

    def __init__(
        self,
        label: str,
        nonmortar_faces: IntArray,
        mortar_faces: IntArray,
        n_dofs: int,
        margin: float,
        length_scale: float,
    ) -> None:
        """Set up the rows (one per nonmortar node); no pairs until :meth:`begin_step`."""
        super().__init__(label, nonmortar_faces, n_dofs, dim=3)
        self._s = np.ascontiguousarray(nonmortar_faces, dtype=np.int64)
        self._m = np.ascontiguousarray(mortar_faces, dtype=np.int64)
        if self._s.ndim != 2 or self._s.shape[1] != 4 or self._m.ndim != 2 or self._m.shape[1] != 4:
            raise ValueError("3D mortar contact needs quad faces (n, 4) on both sides")
        self._margin = float(margin)
        self._L = float(length_scale)
        self._tributary = np.zeros(self.n_rows)
        # second derivatives (4, 24, 24) per (nonmortar face, mortar face) key and the step
        # (count of begin_step calls with a new q_n) they were computed in: kept while the pair
        # stays a candidate, for HESSIAN_REUSE_STEPS steps (Newton matrices only)
        self._hessians: dict[int, FloatArray] = {}
        self._hessian_step: dict[int, int] = {}
        self._step_count = 0
        self._step_qn: FloatArray | None = None
        self._set_pairs(np.empty((0, 2), dtype=np.int64))

    # -- step definition --------------------------------------------------------------------
    def _set_pairs(self, pairs: IntArray) -> None:
        # (q, per-pair weighted gaps, row weights) of the last two configurations evaluated
        self._eval_cache: list[tuple[FloatArray, FloatArray, FloatArray]] = []
        # the evaluation at the step's q_n, kept apart: every iteration needs it again
        self._start_eval: tuple[FloatArray, FloatArray, FloatArray] | None = None
        self._force_memo: _ForceMemo | None = None
        # (q, pairs, their weighted gaps, row weights of those pairs) of the last subset
        self._subset_eval: (
            tuple[FloatArray, IntArray, FloatArray, FloatArray, FloatArray] | None
        ) = None  # ... and the pairs' contributions to the row weights
        self._pairs = pairs
        self._pair_keys = pairs[:, 0] * self._m.shape[0] + pairs[:, 1]
        nodes = np.concatenate([self._s[pairs[:, 0]], self._m[pairs[:, 1]]], axis=1)
        self._set_pair_nodes(np.ascontiguousarray(nodes), self._row_of[nodes[:, :4]])

    def begin_step(self, q_n: FloatArray, q_guess: FloatArray) -> None:
        """Candidate pairs from the boxes of both configurations, inflated by the margin."""
        new_step = q_n is not self._step_qn  # (not a redefinition of this step)
        if new_step:
            self._step_count += 1
            self._step_qn = q_n
        self._set_pairs(self._define_step(q_n, q_guess))
        if new_step:  # forget the second derivatives of old pairs and old ones
            keep = set(self._pair_keys.tolist())
            oldest = self._step_count - HESSIAN_REUSE_STEPS
            for key in [k for k, at in self._hessian_step.items() if k not in keep or at <= oldest]:
                del self._hessians[key]
                del self._hessian_step[key]
        quarter = 0.25 * face_areas(q_n.reshape(-1, 3), self._s)
        self._tributary = rows_sum(
            np.repeat(quarter[:, None], 4, axis=1), self._row_of[self._s], self.n_rows
        )

    def _guard(self, exc: SegmentationError, pairs: IntArray | None = None) -> StepFailedError:
        """The step failure for a pair that could not be segmented.

        ``pairs``: the step-pair indices of the evaluated subset (None: all pairs).
        """
        k = int(exc.pairs[0]) if pairs is None else int(pairs[exc.pairs[0]])
        face, mortar = int(self._pairs[k, 0]), int(self._pairs[k, 1])
        why = (
            "the nonmortar face is too warped"
            if int(exc.status[0]) == STATUS_NONCONVEX
            else "a Gauss point could not be mapped back onto the faces"
        )
        return StepFailedError(
            f"contact {self._label}: nonmortar face {face} against mortar face {mortar} "
            f"could not be segmented ({why})"
        )

    def _pair_values(self, local: FloatArray, pairs: IntArray | None = None) -> FloatArray:
        try:
            return mortar_weighted_gap_3d(local)
        except SegmentationError as exc:
            raise self._guard(exc, pairs) from exc

    def _pair_gradients(self, local: FloatArray, pairs: IntArray | None = None) -> FloatArray:
        try:
            return mortar_weighted_gap_gradient_3d(local)
        except SegmentationError as exc:
            raise self._guard(exc, pairs) from exc

    # -- memory ---------------------------------------------------------------------------
    def step_memory(self) -> dict[str, np.ndarray]:
        """The kept second derivatives (keys, step computed in, values) and the step count."""
        keys = np.array(sorted(self._hessians), dtype=np.int64)
        values = (
            np.stack([self._hessians[int(k)] for k in keys])
            if keys.size
            else np.zeros((0, 4, 24, 24))
        )
        return {
            "hessian_keys": keys,
            "hessian_steps": np.array([self._hessian_step[int(k)] for k in keys], dtype=np.int64),
            "hessian_values": values,
            "step_count": np.array([self._step_count], dtype=np.int64),
        }

    def restore_step_memory(self, memory: Mapping[str, np.ndarray]) -> None:
        """Restore what :meth:`step_memory` returned."""
        names = {"hessian_keys", "hessian_steps", "hessian_values", "step_count"}
        if set(memory) != names:
            raise ValueError(
                f"contact {self._label!r}: step memory has {sorted(memory)}, expected "
                f"{sorted(names)}"
            )
        keys = np.asarray(memory["hessian_keys"], dtype=np.int64)
        steps = np.asarray(memory["hessian_steps"], dtype=np.int64)
        values = np.asarray(memory["hessian_values"], dtype=np.float64)
        count = np.asarray(memory["step_count"], dtype=np.int64)
        k = keys.shape[0] if keys.ndim == 1 else -1
        if k < 0 or steps.shape != (k,) or values.shape != (k, 4, 24, 24) or count.shape != (1,):
            raise ValueError(f"contact {self._label!r}: step memory of inconsistent shapes")
        self._hessians = {int(key): values[i].copy() for i, key in enumerate(keys)}
        self._hessian_step = {int(key): int(steps[i]) for i, key in enumerate(keys)}
        self._step_count = int(count[0])

    # -- Constraint protocol ----------------------------------------------------------------
    def values(self, q: FloatArray, t: float = 0.0) -> FloatArray:
        """Weighted gaps Phi_A(q). *Shape:* ``(n_rows,)``."""
        if not self.has_pairs:
            return np.zeros(self.n_rows)
        return rows_sum(self._evaluated(q)[0], self._pair_rows, self.n_rows)

    def jacobian_rows(self, q: FloatArray, *, rows: BoolArray | None = None) -> Triplets:
        """G(q) = dPhi/dq. *Shape:* ``(n_rows, n_dofs)``.

        With ``rows``, only the pairs of those rows are evaluated (the other rows may be
        incomplete): the step needs the active rows only.
        """
        if not self.has_pairs:
            return self._no_rows()
        sub = self._subset(rows)
        return self._triplets(self._pair_gradients(self._local_of(q, sub), sub), sub)

    def force_rows(
        self, q_n: FloatArray, q_1: FloatArray, mode: ForceMode, *, rows: BoolArray | None = None
    ) -> Triplets:
        """Discrete gradient (energy-momentum), G(q_{n+1/2}) (midpoint) or G(q_{n+1}).

        ``rows`` restricts the evaluation as in :meth:`jacobian`.
        """
        if not self.has_pairs:
            return self._no_rows()
        sub = self._subset(rows)
        g = self._kept_force_rows(q_n, q_1, mode, sub)
        if g is None:
            g = self._pair_force_rows(q_n, q_1, mode, sub)
            self._force_memo = _ForceMemo(q_n.copy(), q_1.copy(), mode, sub, g)
        return self._triplets(g, sub)

    def _pair_force_rows(
        self, q_n: FloatArray, q_1: FloatArray, mode: ForceMode, sub: IntArray | None
    ) -> FloatArray:
        """The per-pair force rows of the pairs ``sub`` (None: all), evaluated.

        *Shape:* ``(len(sub), 4, 24)``.
        """
        ends = None
        if mode is ForceMode.DISCRETE_GRADIENT:  # those at q_n are kept for all pairs
            g_n, g_1 = self._evaluated(q_n)[0], self._evaluated_pairs(q_1, sub)[0]
            ends = (g_n, g_1) if sub is None else (g_n[sub], g_1)
        return force_rows(
            mode, self._local_of(q_n, sub), self._local_of(q_1, sub),
            lambda x: self._pair_values(x, sub), lambda x: self._pair_gradients(x, sub), 3,
            ends,
        )  # fmt: skip

    def _kept_force_rows(
        self, q_n: FloatArray, q_1: FloatArray, mode: ForceMode, sub: IntArray | None
    ) -> FloatArray | None:
        """The per-pair force rows of the pairs ``sub`` from the last evaluation, or None.

        They serve if that evaluation was at the same configurations and mode: a bordered
        system asks for the rows of the iterate whose residual has just evaluated them (for a
        subset of the rows), and a solve of the active-set loop starts at the iterate where the
        last one stopped, with rows added. Pairs not evaluated there yet are evaluated alone
        and the kept rows extended by them. Each pair is evaluated on its own, so the result
        equals a new evaluation of ``sub`` bit for bit. None where nothing is kept for these
        configurations. *Shape:* ``(len(sub), 4, 24)``.
        """
        memo = self._force_memo
        if memo is None or memo.mode is not mode:
            return None
        if not (np.array_equal(memo.q_1, q_1) and np.array_equal(memo.q_n, q_n)):
            return None
        if memo.pairs is None:
            return memo.rows if sub is None else memo.rows[sub]
        if sub is None:
            return None
        missing = np.setdiff1d(sub, memo.pairs, assume_unique=True)
        if missing.size == sub.size:
            return None
        if missing.size:
            pairs = np.concatenate([memo.pairs, missing])
            order = np.argsort(pairs, kind="stable")
            rows = np.concatenate([memo.rows, self._pair_force_rows(q_n, q_1, mode, missing)])
            memo = _ForceMemo(memo.q_n, memo.q_1, mode, pairs[order], rows[order])
            self._force_memo = memo
        assert memo.pairs is not None
        return memo.rows[np.searchsorted(memo.pairs, sub)]

    def tangent_rows(
        self,
        q_n: FloatArray,
        q_1: FloatArray,
        lam: FloatArray,
        mode: ForceMode,
        *,
        rows: BoolArray | None = None,
    ) -> Triplets | None:
        r"""d(F^T lam)/dq_{n+1} for the Newton matrix.

        :math:`\tfrac12\sum_A\lambda_A\nabla^2\tilde g_A(z)` for the discrete gradient and the
        midpoint forms (for the discrete gradient this leaves out the derivative of the
        Gonzalez correction, which vanishes as the step converges to a smooth motion), and
        :math:`\sum_A\lambda_A\nabla^2\tilde g_A(q_{n+1})` for the endpoint form. Only pairs
        whose rows carry a multiplier are evaluated, and each pair's four second derivatives
        are kept once computed (at the first iterate that loads the pair; not those of a pair
        whose faces do not overlap there, which are zero and computed again next time), for
        :data:`HESSIAN_REUSE_STEPS` steps while the pair stays a candidate: the Newton matrix
        is then exact up to the drift since that iterate, which changes the convergence rate
        of Newton only, never the converged step. With ``rows``, the
        other pairs of those rows are included as zero blocks (the pattern then depends on
        ``rows`` only); without, the pairs whose blocks are zero are left out.
        """
        if not self.has_pairs:
            return None
        lp, loaded = self._loaded_pairs(lam)
        if loaded.size == 0:
            return self._tangent_triplets(None, loaded, rows)
        keys = self._pair_keys
        new = np.array([p for p in loaded if int(keys[p]) not in self._hessians], dtype=np.int64)
        this_time: dict[int, FloatArray] = {}  # (zero) second derivatives not kept
        if new.size:
            nodes = self._nodes[new]
            x_n, x_1 = q_n.reshape(-1, 3), q_1.reshape(-1, 3)
            ln, l1 = gather_pair_coordinates(x_n, nodes), gather_pair_coordinates(x_1, nodes)
            at = l1 if mode is ForceMode.ENDPOINT else 0.5 * (ln + l1)
            try:
                h = mortar_weighted_gap_row_hessians_3d(at)
            except SegmentationError as exc:
                raise self._guard(exc, new) from exc
            zero = ~np.any(h != 0.0, axis=(1, 2, 3))  # no overlap: not kept (it may come)
            for k, p in enumerate(new):
                if zero[k]:
                    this_time[int(keys[p])] = h[k]
                    continue
                self._hessians[int(keys[p])] = h[k]
                self._hessian_step[int(keys[p])] = self._step_count

        def hessian(key: int) -> FloatArray:
            kept = self._hessians.get(key)
            return this_time[key] if kept is None else kept

        # sum_A lam_A H_A per pair, chunk by chunk: the stacked second derivatives of all
        # loaded pairs (4 x 24 x 24 each) would be copied through memory once more
        blocks = np.empty((loaded.size, 24, 24))
        lp_l = lp[loaded]
        for lo in range(0, loaded.size, _CONTRACT_CHUNK):
            chunk = loaded[lo : lo + _CONTRACT_CHUNK]
            hs = np.stack([hessian(int(keys[p])) for p in chunk])
            blocks[lo : lo + chunk.size] = np.einsum("pa,paij->pij", lp_l[lo : lo + chunk.size], hs)
        if mode is not ForceMode.ENDPOINT:
            blocks *= 0.5  # (exact: the same values as the factor inside the sum)
        if rows is None:  # the pattern may follow the values: no zero blocks
            live = np.flatnonzero(np.any(blocks != 0.0, axis=(1, 2)))
            blocks, loaded = blocks[live], loaded[live]
        return self._tangent_triplets(blocks, loaded, rows)

    # -- UnilateralConstraint ---------------------------------------------------------------
    def _evaluated(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Per-pair weighted gaps and the row weights D_A at q, from one segmentation pass.

        *Shapes:* ``(n_pairs, 4)`` and ``(n_rows,)``. The results for the step's q_n and for
        the last two other configurations are kept, with a copy of each (a step evaluates q_n
        and the current iterate in every iteration, and all rows at the iterates where it
        checks the active set), and returned for an equal ``q``; a new pair set forgets them.
        Each pair is evaluated on its own, so a subset of these values equals an evaluation of
        that subset bit for bit.
        """
        kept = self._kept_evaluation(q)
        if kept is not None:
            return kept
        g, w = self._completed(q)
        entry = (np.array(q, dtype=np.float64), g, w)
        q_n = self._step_qn  # the q_n of the step's begin_step
        if q_n is not None and q_n.shape == q.shape and np.array_equal(q_n, q):
            self._start_eval = entry
        else:
            self._eval_cache = [entry, *self._eval_cache[:1]]
        return g, w

    def _kept_evaluation(self, q: FloatArray) -> tuple[FloatArray, FloatArray] | None:
        """The kept evaluation of all pairs at ``q`` (see :meth:`_evaluated`), or None."""
        kept = [self._start_eval] if self._start_eval is not None else []
        for q_kept, g, w in kept + self._eval_cache:
            if q_kept.shape == q.shape and np.array_equal(q_kept, q):
                return g, w
        return None

    def _evaluated_pairs(
        self, q: FloatArray, sub: IntArray | None
    ) -> tuple[FloatArray, FloatArray]:
        """:meth:`_evaluated` for the pairs ``sub`` only (None: all pairs).

        Returns their weighted gaps (*shape* ``(len(sub), 4)``) and the row weights summed over
        them (*shape* ``(n_rows,)``, complete on the rows whose pairs are all in ``sub``). A
        kept evaluation of all pairs at ``q`` serves; otherwise the pairs are segmented and the
        last such subset is kept. Each pair is evaluated on its own and the row sums add in
        the order of the pairs, so the values equal those of a full evaluation bit for bit on
        those rows.
        """
        if sub is None:
            return self._evaluated(q)
        full = self._kept_evaluation(q)
        if full is not None:
            return full[0][sub], full[1]
        kept = self._subset_eval
        if kept is not None and np.array_equal(kept[1], sub) and np.array_equal(kept[0], q):
            return kept[2], kept[3]
        g, d = self._segmented_pairs(q, sub)
        w = rows_sum(d, self._pair_rows[sub], self.n_rows)
        self._subset_eval = (np.array(q, dtype=np.float64), sub, g, w, d)
        return g, w

    def _completed(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """All pairs at q: those of the kept subset evaluation at q taken, the others segmented.

        A set check evaluates every row at the iterate whose residual has just segmented the
        enforced rows' pairs (about half of the pairs, and most of the overlapping ones). The
        per-pair values are those of a full pass bit for bit, and the row weights are summed
        over all pairs in their order, as a full pass sums them. *Shapes:* ``(n_pairs, 4)``
        and ``(n_rows,)``.
        """
        kept = self._subset_eval
        n_p = self._nodes.shape[0]
        if kept is None or kept[1].size == 0 or not np.array_equal(kept[0], q):
            g, d = self._segmented_pairs(q, None)
        else:
            sub = kept[1]
            rest = np.ones(n_p, dtype=bool)
            rest[sub] = False
            others = np.flatnonzero(rest)
            g, d = np.empty((n_p, 4)), np.empty((n_p, 4))
            g[sub], d[sub] = kept[2], kept[4]
            if others.size:
                g[others], d[others] = self._segmented_pairs(q, others)
        return g, rows_sum(d, self._pair_rows, self.n_rows)

    def _segmented_pairs(
        self, q: FloatArray, sub: IntArray | None
    ) -> tuple[FloatArray, FloatArray]:
        """One segmentation pass over the pairs ``sub`` (None: all) at q, nothing kept.

        Their weighted gaps and their contributions to the row weights D_A (the mortar
        integrals summed over the mortar nodes), each *shape* ``(n_sub, 4)``.
        """
        local = self._local(q) if sub is None else self._local_of(q, sub)
        try:
            g, d, _ = mortar_pairs_3d(local)
        except SegmentationError as exc:
            raise self._guard(exc, sub) from exc
        return g, d.sum(axis=2)

    def values_and_tolerances(
        self, q: FloatArray, relative: float, *, rows: BoolArray | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Phi_A and the tolerances relative L D_A, from the pairs of ``rows`` only.

        Exact (bit for bit those of :meth:`values` and :meth:`tolerance`) on the rows
        ``rows``; the other rows may be incomplete. On the ``tori`` contact phase the pairs of
        the enforced rows are about 40 % of the step's candidates and 40 % of its overlapping
        pairs (3.6 ms against 8.9 ms per evaluation at t = 2.02). *Shapes:* ``(n_rows,)``.
        """
        if not self.has_pairs:
            return np.zeros(self.n_rows), np.zeros(self.n_rows)
        sub = self._subset(rows)
        g, w = self._evaluated_pairs(q, sub)
        pair_rows = self._pair_rows if sub is None else self._pair_rows[sub]
        return rows_sum(g, pair_rows, self.n_rows), relative * self._L * w

    def weights(self, q: FloatArray) -> FloatArray:
        """D_A = sum_B D_AB: the overlap-weighted area of each row. *Shape:* ``(n_rows,)``.

        Each pair's part carries its facing weight, so a row whose only overlap is with steep
        mortar faces has a small D_A and, below the sliver bound, is not enforced.

        Kept for the last two configurations (see :meth:`_evaluated`).
        """
        if not self.has_pairs:
            return np.zeros(self.n_rows)
        return self._evaluated(q)[1]

    def pressures(self, q: FloatArray, lam: FloatArray) -> FloatArray:
        """Nodal pressure lambda_A (standard multipliers interpolate the pressure)."""
        return np.asarray(lam, dtype=np.float64).copy()

    # -- output -----------------------------------------------------------------------------
    def segmentation(self, q: FloatArray) -> tuple[FloatArray, list[IntArray], IntArray]:
        """The clip polygons of the step's pairs at q (for output).

        Returns:
            ``(points, polygons, faces)``: polygon vertices (*shape* ``(n_points, 3)``), the
            vertex ids of each polygon, and the (nonmortar, mortar) face pair of each polygon
            (*shape* ``(n_polygons, 2)``).
        """
        if not self.has_pairs:
            return np.zeros((0, 3)), [], np.zeros((0, 2), dtype=np.int64)
        pts, counts = segmentation_polygons_3d(self._local(q))
        keep = np.flatnonzero(counts > 0)
        points = [pts[p, : counts[p]] for p in keep]
        polys: list[IntArray] = []
        start = 0
        for p in keep:
            polys.append(np.arange(start, start + counts[p], dtype=np.int64))
            start += int(counts[p])
        allpts = np.concatenate(points) if points else np.zeros((0, 3))
        return allpts, polys, self._pairs[keep]


__all__ = ["MortarContact3D", "face_areas"]
