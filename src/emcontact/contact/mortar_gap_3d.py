r"""Vectorised 3D mortar pair evaluations: weighted gaps, mortar integrals and their derivatives.

Pair coordinates are the nonmortar face nodes then the mortar face nodes,
:math:`[x_1, \dots, x_4, y_1, \dots, y_4]`, flattened node-major: *shape* ``(n_pairs, 24)``.
Each pair contributes to the weighted gaps of its four nonmortar nodes
(:mod:`emcontact.contact.mortar_segments_3d`).

First derivatives are exact: forward-mode differentiation of the segmentation
(:mod:`emcontact.contact.mortar_tangents_3d`), including the motion of the clip polygon, with
the segmentation topology of :math:`q`. The **complex step** of the whole kernel, on coordinates
:math:`q + i h e_j` (:math:`h =` :data:`COMPLEX_STEP`),
:math:`\partial \tilde g_A/\partial q_j = \operatorname{Im} \tilde g_A(q + i h e_j)/h`, is kept
as the independent reference they are tested against (all branch decisions of the kernel use
real parts, so it is exact to round-off as well, at 24 complex segmentations per pair). Second
derivatives (Newton matrices only) are differences of the exact gradients.
"""

from __future__ import annotations

import numba
import numpy as np

from emcontact._typing import FloatArray, IntArray
from emcontact.contact.mortar_segments_3d import (
    MAX_POLY,
    STATUS_OK,
    complex_perturbed,
    pair_frame,
    segment_pair,
)
from emcontact.contact.mortar_tangents_3d import segment_pair_gradient

COMPLEX_STEP = 1e-170
"""Imaginary step of the reference complex-step derivatives. Its square underflows to zero, so
the real parts of a complex evaluation equal the real evaluation bit for bit (no product of two
imaginary parts survives) and every branch of the segmentation is taken the same way, even at
exactly degenerate configurations such as coincident edges."""

HESSIAN_STEP = 1e-7
"""Step of the forward and backward differences of the second derivatives, relative to the
pair's face size."""


def _as_pairs(local: FloatArray) -> FloatArray:
    arr = np.ascontiguousarray(local, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 24:
        raise ValueError(f"pair coordinates must have shape (n_pairs, 24), got {np.shape(local)}")
    return arr


@numba.njit(cache=True, parallel=True)
def _evaluate(local):  # type: ignore[no-untyped-def]
    n_p = local.shape[0]
    g = np.zeros((n_p, 4))
    d = np.zeros((n_p, 4, 4))
    m = np.zeros((n_p, 4, 4))
    status = np.zeros(n_p, dtype=np.int64)
    for p in numba.prange(n_p):
        poly = np.empty((MAX_POLY, 2))
        st, _ = segment_pair(local[p].reshape(8, 3), g[p], d[p], m[p], poly)
        status[p] = st
    return g, d, m, status


@numba.njit(cache=True, parallel=True)
def _gradient(local):  # type: ignore[no-untyped-def]
    n_p = local.shape[0]
    out = np.zeros((n_p, 4, 24))
    status = np.zeros(n_p, dtype=np.int64)
    for p in numba.prange(n_p):
        g = np.empty(4)
        d = np.empty((4, 4))
        m = np.empty((4, 4))
        st, _ = segment_pair_gradient(local[p].reshape(8, 3), g, d, m, out[p])
        status[p] = st
    return out, status


@numba.njit(cache=True, parallel=True)
def _gradient_complex_step(local):  # type: ignore[no-untyped-def]
    n_p = local.shape[0]
    out = np.zeros((n_p, 4, 24))
    status = np.zeros(n_p, dtype=np.int64)
    for task in numba.prange(n_p * 24):
        p = task // 24
        j = task % 24
        xy = np.empty((8, 3), dtype=np.complex128)
        g = np.empty(4, dtype=np.complex128)
        d = np.empty((4, 4), dtype=np.complex128)
        m = np.empty((4, 4), dtype=np.complex128)
        poly = np.empty((MAX_POLY, 2), dtype=np.complex128)
        complex_perturbed(local[p].reshape(8, 3), j, COMPLEX_STEP, xy)
        st, _ = segment_pair(xy, g, d, m, poly)
        if st != STATUS_OK:
            status[p] = st
        for a in range(4):
            out[p, a, j] = g[a].imag / COMPLEX_STEP
    return out, status


@numba.njit(cache=True)
def _face_size(local):  # type: ignore[no-untyped-def]
    n_p = local.shape[0]
    out = np.empty(n_p)
    for p in range(n_p):
        s = 0.0
        for half in range(2):
            o = 12 * half
            dx = local[p, o + 6] - local[p, o]
            dy = local[p, o + 7] - local[p, o + 1]
            dz = local[p, o + 8] - local[p, o + 2]
            s = max(s, np.sqrt(dx * dx + dy * dy + dz * dz))
        out[p] = s if s > 0.0 else 1.0
    return out


def _check(status: IntArray) -> None:
    bad = np.flatnonzero(status != STATUS_OK)
    if bad.size:
        raise SegmentationError(bad, status[bad])


def _checked(kernel, local: FloatArray) -> FloatArray:  # type: ignore[no-untyped-def]
    """Run a per-pair gradient kernel and raise for the pairs it could not segment."""
    out, status = kernel(_as_pairs(local))
    _check(status)
    result: FloatArray = out
    return result


class SegmentationError(ValueError):
    """Pairs that could not be segmented (a badly warped face, or a failed back-projection)."""

    def __init__(self, pairs: IntArray, status: IntArray) -> None:
        self.pairs = pairs
        self.status = status
        super().__init__(f"{pairs.size} pair(s) could not be segmented (first: pair {pairs[0]})")


def mortar_pairs_3d(local: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    r"""Weighted gaps and mortar integrals of each pair.

    Args:
        local: Pair coordinates. *Shape:* ``(n_pairs, 24)``.

    Returns:
        ``(g, D, M)``: :math:`\tilde g_A` (*shape* ``(n_pairs, 4)``),
        :math:`D_{AB} = \omega\int N_A N_B` and :math:`M_{AC} = \omega\int N_A \hat N_C`
        (*shape* ``(n_pairs, 4, 4)`` each), all three times the pair's facing weight
        :math:`\omega` (:func:`~emcontact.contact.mortar_segments_3d.facing_weight`).

    Raises:
        SegmentationError: For pairs whose nonmortar face is too warped to segment.
    """
    g, d, m, status = _evaluate(_as_pairs(local))
    _check(status)
    return g, d, m


def mortar_weighted_gap_3d(local: FloatArray) -> FloatArray:
    """Weighted-gap contributions of each pair to its nonmortar nodes. *Shape:* ``(n_pairs, 4)``."""
    return mortar_pairs_3d(local)[0]


def mortar_weighted_gap_gradient_3d(local: FloatArray) -> FloatArray:
    r"""Exact gradients :math:`\partial \tilde g_A / \partial q` (forward mode).

    Args:
        local: Pair coordinates. *Shape:* ``(n_pairs, 24)``.

    Returns:
        *Shape:* ``(n_pairs, 4, 24)``.
    """
    return _checked(_gradient, local)


def mortar_weighted_gap_gradient_3d_complex_step(local: FloatArray) -> FloatArray:
    r"""The same gradients by the complex step of the whole segmentation (the reference).

    24 complex evaluations per pair, each with full complex back-projections: independent of the
    forward-mode derivatives, and about 40 times slower.

    Args:
        local: Pair coordinates. *Shape:* ``(n_pairs, 24)``.

    Returns:
        *Shape:* ``(n_pairs, 4, 24)``.
    """
    return _checked(_gradient_complex_step, local)


def mortar_weighted_gap_row_hessians_3d(local: FloatArray) -> FloatArray:
    r"""Second derivatives :math:`\nabla^2\tilde g_A` of each pair's four rows.

    From forward and backward differences of the exact gradients (step :data:`HESSIAN_STEP`
    times the pair's face size), combined entry by entry with the *minmod* rule: the one of
    smaller magnitude where both have the same sign, zero otherwise. Where the weighted gap is
    smooth both agree to O(h); where the step crosses a change of the clip polygon's topology
    (for instance coincident nonmortar and mortar edges, where the gradient has a jump) one of
    them is of the order jump / h and is discarded instead of spoiling the Newton matrix.
    The result is symmetrised. A pair whose gradient vanishes (its faces do not overlap) gets
    zero second derivatives without the differences: where they overlap on one side of the
    step only, one of the two differences is zero and the rule gives zero as well.

    Args:
        local: Pair coordinates. *Shape:* ``(n_pairs, 24)``.

    Returns:
        *Shape:* ``(n_pairs, 4, 24, 24)``.
    """
    x_all = _as_pairs(local)
    g_all = mortar_weighted_gap_gradient_3d(x_all)
    live = np.flatnonzero(np.any(g_all != 0.0, axis=(1, 2)))
    result: FloatArray = np.zeros((x_all.shape[0], 4, 24, 24))
    if live.size == 0:
        return result
    x, g0 = x_all[live], g_all[live]
    h = HESSIAN_STEP * _face_size(x)
    out = np.empty((x.shape[0], 4, 24, 24))
    for j in range(24):
        xp = x.copy()
        xp[:, j] += h
        fwd = (mortar_weighted_gap_gradient_3d(xp) - g0) / h[:, None, None]
        xp[:, j] -= 2.0 * h
        bwd = (g0 - mortar_weighted_gap_gradient_3d(xp)) / h[:, None, None]
        small = np.where(np.abs(fwd) <= np.abs(bwd), fwd, bwd)
        out[:, :, :, j] = np.where(fwd * bwd > 0.0, small, 0.0)
    result[live] = 0.5 * (out + out.transpose(0, 1, 3, 2))
    return result


def mortar_weighted_gap_hessian_3d(local: FloatArray, lam: FloatArray) -> FloatArray:
    r"""Second derivative of :math:`\sum_A \lambda_A \tilde g_A` per pair (Newton matrices).

    Args:
        local: Pair coordinates. *Shape:* ``(n_pairs, 24)``.
        lam: Multipliers of the pair's four rows. *Shape:* ``(n_pairs, 4)``.

    Returns:
        *Shape:* ``(n_pairs, 24, 24)``; entry (p, i, j) = d(sum_A lam_A dg_A/dq_i)/dq_j.
    """
    x = _as_pairs(local)
    lp = np.asarray(lam, dtype=np.float64).reshape(x.shape[0], 4)
    out: FloatArray = np.einsum("pa,paij->pij", lp, mortar_weighted_gap_row_hessians_3d(x))
    return out


@numba.njit(cache=True)
def _polygons(local):  # type: ignore[no-untyped-def]
    n_p = local.shape[0]
    pts = np.zeros((n_p, MAX_POLY, 3))
    counts = np.zeros(n_p, dtype=np.int64)
    g = np.empty(4)
    d = np.empty((4, 4))
    m = np.empty((4, 4))
    poly = np.empty((MAX_POLY, 2))
    for p in range(n_p):
        xy = local[p].reshape(8, 3)
        st, nv = segment_pair(xy, g, d, m, poly)
        if st != STATUS_OK or nv == 0:
            continue
        fr = pair_frame(xy[:4])
        counts[p] = nv
        for v in range(nv):
            for k in range(3):
                pts[p, v, k] = fr[0, k] + poly[v, 0] * fr[1, k] + poly[v, 1] * fr[2, k]
    return pts, counts


def segmentation_polygons_3d(local: FloatArray) -> tuple[FloatArray, IntArray]:
    """The clip polygons of each pair, on the nonmortar face's auxiliary plane, in 3D.

    Args:
        local: Pair coordinates. *Shape:* ``(n_pairs, 24)``.

    Returns:
        ``(points, counts)``: vertices (*shape* ``(n_pairs, MAX_POLY, 3)``, valid up to
        ``counts[p]``) and the vertex count of each pair (0: no polygon). *Shape:* ``(n_pairs,)``.
    """
    pts, counts = _polygons(_as_pairs(local))
    return pts, counts


__all__ = [
    "COMPLEX_STEP",
    "HESSIAN_STEP",
    "SegmentationError",
    "mortar_pairs_3d",
    "mortar_weighted_gap_3d",
    "mortar_weighted_gap_gradient_3d",
    "mortar_weighted_gap_gradient_3d_complex_step",
    "mortar_weighted_gap_hessian_3d",
    "mortar_weighted_gap_row_hessians_3d",
    "segmentation_polygons_3d",
]
