r"""Node-to-segment contact in 3D (hex8 surfaces) as a unilateral constraint block.

One constraint per slave node A, the normal gap to its master face,

.. math:: \Phi_A(q) = g = (x_A - x(\xi^*, \eta^*))\cdot n(\xi^*, \eta^*),

with the closest-point projection :math:`(\xi^*, \eta^*)` of the node on the bilinear master
face (extended beyond its edges where the node leaves it) and its outward unit normal
(:mod:`emcontact.contact.nts_3d`). :math:`\Phi_A` is a distance (tolerances are
``relative * length_scale``) and the multiplier :math:`\lambda_A` is the nodal normal force.

**Face choice.** :meth:`NodeToSegmentContact3D.begin_step` chooses one master face per slave
node among the broad-phase candidates (the node's box over :math:`q_n` and the guess of
:math:`q_{n+1}`, inflated by the margin, against the master face boxes over both
configurations): at the guess, a face that the node projects into,
:math:`|\xi^*|, |\eta^*| \le 1 +` :data:`XI_HYSTERESIS`, whose outward normal at the projection
faces the node's own outward direction (the averaged outward normal of the slave faces around
the node, dot product < 0), with the smallest :math:`|g|`; ties go to the lowest face index. A
node keeps the previous step's face while it still projects within that band (and the face is
still a candidate), so that a node near a master edge does not switch back and forth. The face
stays fixed for the step: Φ is the same function at :math:`t_n` and :math:`t_{n+1}`.

**Forces.** Each :math:`\Phi_A` is invariant under rigid motions of its five nodes, so its
projected Gonzalez discrete gradient (:mod:`emcontact.contact.projected_gradient`) is
directional, :math:`\bar G\,\Delta q = \Phi(q_{n+1}) - \Phi(q_n)`, and free of net force and
torque about the midpoint. A node that changes face between steps evaluates its new constraint
at :math:`t_n` with the new face; at convex master edges this value is not its old one, the
known energy error of NTS.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from emcontact._typing import BoolArray, FloatArray, IntArray
from emcontact.assembly.internal_force import ForceMode
from emcontact.assembly.triplets import Triplets
from emcontact.contact.nts_3d import (
    ProjectionError,
    nts_evaluate_3d,
    nts_gap_3d,
    nts_gap_gradient_3d,
    nts_gap_hessian_3d,
)
from emcontact.contact.pair_assembly import rows_sum
from emcontact.contact.pairs import gather_pair_coordinates
from emcontact.contact.projected_gradient import force_rows
from emcontact.contact.rows import SurfaceRows
from emcontact.contact.search import candidate_segment_pairs
from emcontact.solvers.newton import StepFailedError

XI_HYSTERESIS = 0.1
r"""How far past a face edge, in the convective coordinates (the face is :math:`[-1, 1]^2`, so
0.1 is 5 % of its width), a node may project and still use the face: the widening of the face
choice, and how far a node slides before it changes face."""

_G = 1.0 / np.sqrt(3.0)
_GAUSS = np.array([[-_G, -_G], [_G, -_G], [_G, _G], [-_G, _G]])
_XI = np.array([-1.0, 1.0, 1.0, -1.0])
_ETA = np.array([-1.0, -1.0, 1.0, 1.0])


def nodal_face_areas(x: FloatArray, faces: IntArray) -> FloatArray:
    r"""Integrals :math:`\int_f N_A\, dA` of bilinear quad faces (2 x 2 Gauss rule).

    Exact for parallelograms (a quarter of the area per node).

    Args:
        x: Node positions. *Shape:* ``(n_nodes, 3)``.
        faces: Quad faces. *Shape:* ``(n_f, 4)``.

    Returns:
        *Shape:* ``(n_f, 4)``.
    """
    xf = np.asarray(x, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]  # (n_f, 4, 3)
    out = np.zeros(xf.shape[:2])
    for xi, eta in _GAUSS:
        n = 0.25 * (1.0 + _XI * xi) * (1.0 + _ETA * eta)
        dxi = 0.25 * _XI * (1.0 + _ETA * eta)
        deta = 0.25 * _ETA * (1.0 + _XI * xi)
        a = np.einsum("i,fik->fk", dxi, xf)
        b = np.einsum("i,fik->fk", deta, xf)
        jac = np.linalg.norm(np.cross(a, b), axis=1)
        out += jac[:, None] * n[None, :]
    return out


def _in_band(xi: FloatArray, ok: BoolArray) -> BoolArray:
    band: BoolArray = ok & np.all(np.abs(np.nan_to_num(xi, nan=np.inf)) <= 1.0 + XI_HYSTERESIS, 1)
    return band


class NodeToSegmentContact3D(SurfaceRows):
    """NTS constraints of the slave nodes of one hex8 surface against a master surface.

    Args:
        label: Name for messages.
        slave_faces: Slave facets, outward oriented (their nodes are the slave nodes).
            *Shape:* ``(n_s, 4)``.
        master_faces: Master facets, outward oriented. *Shape:* ``(n_m, 4)``.
        n_dofs: Size of the global dof vector.
        margin: Search distance: only master faces whose box meets the node's box inflated by
            the margin count (so that the far side of a closed master surface is never chosen).
        length_scale: Model length scale (for tolerances).
        reference: Reference coordinates (tributary areas for pressures). *Shape:* ``(n, 3)``.
    """

    def __init__(
        self,
        label: str,
        slave_faces: IntArray,
        master_faces: IntArray,
        n_dofs: int,
        margin: float,
        length_scale: float,
        reference: FloatArray,
    ) -> None:
        """Rows are the slave nodes; tributary areas from the reference slave faces."""
        super().__init__(label, slave_faces, n_dofs, dim=3)
        self._s = np.ascontiguousarray(slave_faces, dtype=np.int64)
        self._m = np.ascontiguousarray(master_faces, dtype=np.int64)
        if self._s.ndim != 2 or self._s.shape[1] != 4 or self._m.ndim != 2 or self._m.shape[1] != 4:
            raise ValueError("3D node-to-segment contact needs quad faces (n, 4) on both sides")
        self._margin = float(margin)
        self._L = float(length_scale)
        ref = np.asarray(reference, dtype=np.float64).reshape(-1, 3)
        self._tributary = rows_sum(
            nodal_face_areas(ref, self._s), self._row_of[self._s], self.n_rows
        )
        self._set_selection(np.full(self.n_rows, -1, dtype=np.int64))

    # -- step definition --------------------------------------------------------------------
    def _set_selection(self, face: IntArray) -> None:
        self._face = np.ascontiguousarray(face, dtype=np.int64)
        which = np.flatnonzero(self._face >= 0).astype(np.int64)
        nodes = np.concatenate([self._rows[which, None], self._m[self._face[which]]], axis=1)
        self._set_pair_nodes(np.ascontiguousarray(nodes), which[:, None])

    def step_memory(self) -> dict[str, IntArray]:
        """The master face of every slave node (the hysteresis carries it over steps)."""
        return {"face": self._face.copy()}

    def restore_step_memory(self, memory: Mapping[str, np.ndarray]) -> None:
        """Restore what :meth:`step_memory` returned."""
        self._check_memory(memory, ("face",))
        self._set_selection(np.asarray(memory["face"], dtype=np.int64))

    def _slave_normals(self, x: FloatArray) -> FloatArray:
        """Averaged outward normal of the slave faces around each row. *Shape:* ``(n_rows, 3)``."""
        fn = np.cross(x[self._s[:, 2]] - x[self._s[:, 0]], x[self._s[:, 3]] - x[self._s[:, 1]])
        acc = np.zeros((self.n_rows, 3))
        np.add.at(acc, self._row_of[self._s], np.repeat(fn[:, None, :], 4, axis=1))
        length = np.linalg.norm(acc, axis=1)
        out: FloatArray = acc / np.where(length > 0.0, length, 1.0)[:, None]
        return out

    def _candidates(self, q_a: FloatArray, q_b: FloatArray | None) -> IntArray:
        """Broad phase: (row, master face) pairs, over one or two configurations."""
        xa = q_a.reshape(-1, 3)
        xb = None if q_b is None else q_b.reshape(-1, 3)
        return candidate_segment_pairs(
            xa[self._rows], xa[self._m], self._margin,
            None if xb is None else xb[self._rows], None if xb is None else xb[self._m],
        )  # fmt: skip

    def _choose(self, q: FloatArray, pairs: IntArray) -> IntArray:
        """Best master face per row among candidate pairs, evaluated at q (-1: none)."""
        out = np.full(self.n_rows, -1, dtype=np.int64)
        own = np.any(self._m[pairs[:, 1]] == self._rows[pairs[:, 0], None], axis=1)
        pairs = pairs[~own]
        if pairs.shape[0] == 0:
            return out
        x = q.reshape(-1, 3)
        nodes = np.concatenate([self._rows[pairs[:, 0], None], self._m[pairs[:, 1]]], axis=1)
        g, xi, nrm, ok = nts_evaluate_3d(gather_pair_coordinates(x, nodes))
        facing = np.einsum("pk,pk->p", np.nan_to_num(nrm), self._slave_normals(x)[pairs[:, 0]])
        good = _in_band(xi, ok) & (facing < 0.0)
        score = np.where(good, np.abs(np.nan_to_num(g)), np.inf)
        order = np.lexsort((pairs[:, 1], score, pairs[:, 0]))
        rows, first = np.unique(pairs[order, 0], return_index=True)
        best = order[first]
        hit = np.isfinite(score[best])
        out[rows[hit]] = pairs[best[hit], 1]
        return out

    def _current_in_band(self, q: FloatArray) -> BoolArray:
        """Rows whose current face still holds the node's projection within the band at q."""
        out = np.zeros(self.n_rows, dtype=bool)
        if self.has_pairs:
            _, xi, _, ok = nts_evaluate_3d(self._local(q))
            out[self._pair_rows[:, 0]] = _in_band(xi, ok)
        return out

    def begin_step(self, q_n: FloatArray, q_guess: FloatArray) -> None:
        """Master face of every slave node, chosen at the guess of q_{n+1}.

        A node keeps its previous face while it projects within ``XI_HYSTERESIS`` of it at the
        guess (and the face is still a broad-phase candidate), so that a node in contact near a
        master edge does not switch faces back and forth.
        """
        pairs = self._candidates(q_n, q_guess)
        new = self._choose(q_guess, pairs)
        near = np.zeros(self.n_rows, dtype=bool)
        rows = np.flatnonzero(self._face >= 0)
        key = pairs[:, 0] * self._m.shape[0] + pairs[:, 1]
        near[rows] = np.isin(rows * self._m.shape[0] + self._face[rows], key)
        keep = near & self._current_in_band(q_guess)
        self._set_selection(np.where(keep, self._face, new))

    def covers(self, q_1: FloatArray) -> bool:
        """False if a node left its face (or has none) at q_1 and penetrates another face.

        A node counts as having left its face only when it projects beyond ``XI_HYSTERESIS``
        past an edge (or its projection fails). A node that is not on any face within the
        margin at q_1 is not a contact to describe; neither is one that is off its face but
        outside every other face it now projects on.
        """
        now = self._choose(q_1, self._candidates(q_1, None))
        left = ~self._current_in_band(q_1)
        changed = np.flatnonzero((now != self._face) & left & (now >= 0))
        if changed.size == 0:
            return True
        nodes = np.concatenate([self._rows[changed, None], self._m[now[changed]]], axis=1)
        g, _, _, _ = nts_evaluate_3d(gather_pair_coordinates(q_1.reshape(-1, 3), nodes))
        return bool(np.all(g >= 0.0))

    # -- pair evaluations -------------------------------------------------------------------
    def _guard(self, exc: ProjectionError) -> StepFailedError:
        row = int(self._pair_rows[exc.pairs[0], 0])
        return StepFailedError(
            f"contact {self._label}: slave node {int(self._rows[row])} could not be projected "
            f"onto master face {int(self._face[row])}"
        )

    def _pair_values(self, local: FloatArray) -> FloatArray:
        try:
            return nts_gap_3d(local)
        except ProjectionError as exc:
            raise self._guard(exc) from exc

    def _pair_gradients(self, local: FloatArray) -> FloatArray:
        try:
            return nts_gap_gradient_3d(local)
        except ProjectionError as exc:
            raise self._guard(exc) from exc

    # -- Constraint protocol ----------------------------------------------------------------
    def values(self, q: FloatArray, t: float = 0.0) -> FloatArray:
        """Phi_A = g_A per row (0 for nodes without a face, which are never active)."""
        if not self.has_pairs:
            return np.zeros(self.n_rows)
        return rows_sum(self._pair_values(self._local(q))[:, None], self._pair_rows, self.n_rows)

    def jacobian_rows(self, q: FloatArray, *, rows: BoolArray | None = None) -> Triplets:
        """G(q) = dPhi/dq. *Shape:* ``(n_rows, n_dofs)``."""
        if not self.has_pairs:
            return self._no_rows()
        return self._rows_triplets(self._pair_gradients(self._local(q))[:, None, :])

    def force_rows(
        self, q_n: FloatArray, q_1: FloatArray, mode: ForceMode, *, rows: BoolArray | None = None
    ) -> Triplets:
        """Discrete gradient (energy-momentum), G(q_{n+1/2}) (midpoint) or G(q_{n+1})."""
        if not self.has_pairs:
            return self._no_rows()
        g = force_rows(
            mode, self._local(q_n), self._local(q_1),
            lambda x: self._pair_values(x)[:, None], lambda x: self._pair_gradients(x)[:, None, :],
            3,
        )  # fmt: skip
        return self._rows_triplets(g)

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

        :math:`\tfrac12\sum_A\lambda_A\nabla^2 g_A(z)` for the discrete gradient and the
        midpoint forms (for the discrete gradient this leaves out the derivative of the
        Gonzalez correction, which vanishes as the step converges to a smooth motion), and
        :math:`\sum_A\lambda_A\nabla^2 g_A(q_{n+1})` for the endpoint form. Only rows with
        :math:`\lambda_A \ne 0` are evaluated; None if there are none.
        """
        if not self.has_pairs:
            return None
        lp_rows, loaded = self._loaded_pairs(lam)
        lp = lp_rows[:, 0]  # one row per pair
        if loaded.size == 0:
            return self._tangent_triplets(None, loaded, rows)
        nodes = self._nodes[loaded]
        l1 = gather_pair_coordinates(q_1.reshape(-1, 3), nodes)
        try:
            if mode is ForceMode.ENDPOINT:
                k = nts_gap_hessian_3d(l1, lp[loaded])
            else:
                ln = gather_pair_coordinates(q_n.reshape(-1, 3), nodes)
                k = 0.5 * nts_gap_hessian_3d(0.5 * (ln + l1), lp[loaded])
        except ProjectionError as exc:
            raise StepFailedError(
                f"contact {self._label}: a slave node could not be projected onto its face"
            ) from exc
        return self._tangent_triplets(k, loaded, rows)

    # -- UnilateralConstraint ---------------------------------------------------------------
    def evaluable(self, q: FloatArray) -> BoolArray:
        """Rows that have a master face this step."""
        out: BoolArray = self._face >= 0
        return out

    def tolerance(self, q: FloatArray, relative: float) -> FloatArray:
        """Tolerance relative * L per row (Phi is a distance)."""
        return np.full(self.n_rows, relative * self._L)

    def gaps(self, q: FloatArray) -> FloatArray:
        """Signed normal distance to the (extended) master face; NaN without a face."""
        out = np.full(self.n_rows, np.nan)
        if self.has_pairs:
            g, _, _, _ = nts_evaluate_3d(self._local(q))
            out[self._pair_rows[:, 0]] = g
        return out

    def pressures(self, q: FloatArray, lam: FloatArray) -> FloatArray:
        """Nodal force lambda_A spread over the node's reference tributary area."""
        out: FloatArray = np.asarray(lam, dtype=np.float64) / self._tributary
        return out

    # -- inspection -------------------------------------------------------------------------
    @property
    def master_face_of_rows(self) -> IntArray:
        """Master face (index into ``master_faces``) of each row this step, -1 for none."""
        return self._face.copy()

    @property
    def tributary_areas(self) -> FloatArray:
        """Reference tributary area of each row. *Shape:* ``(n_rows,)``."""
        return self._tributary.copy()

    def projections(self, q: FloatArray) -> FloatArray:
        """Convective coordinates of each row on its face at q (NaN without a face).

        *Shape:* ``(n_rows, 2)``.
        """
        out = np.full((self.n_rows, 2), np.nan)
        if self.has_pairs:
            _, xi, _, _ = nts_evaluate_3d(self._local(q))
            out[self._pair_rows[:, 0]] = xi
        return out


__all__ = ["XI_HYSTERESIS", "NodeToSegmentContact3D", "nodal_face_areas"]
