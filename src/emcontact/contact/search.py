r"""Broad phase: candidate (nonmortar, mortar) pairs from axis-aligned bounding boxes, 2D or 3D.

Each entity (a segment in 2D, a face in 3D, or any group of ``k`` points, e.g. ``k = 1`` for NTS
slave nodes) gets the axis-aligned bounding box of its points in :math:`\mathbb{R}^D`,
:math:`D \in \{2, 3\}`, over one or two configurations (the union of both boxes when a second
configuration such as :math:`q_{n+1}` is given). Boxes are stored as rows
``[lo_0, hi_0, lo_1, hi_1(, lo_2, hi_2)]``. A pair :math:`(i, j)` is a candidate when the
nonmortar box inflated by ``margin`` on every side and the mortar box intersect (closed
intervals) along every axis:

.. math:: \mathrm{lo}^s_d - \mathrm{margin} \le \mathrm{hi}^m_d \quad\text{and}\quad
    \mathrm{lo}^m_d \le \mathrm{hi}^s_d + \mathrm{margin}, \qquad d = x, y\ (D = 2)
    \text{ or } d = x, y, z\ (D = 3).

:func:`candidate_segment_pairs` first keeps only the boxes that meet the box around all boxes of
the other side (no other box can be in a pair; near contact this leaves a small fraction of two
large surfaces), sorts them by their lower bound along the sweep axis, the
axis of largest spread of their centres (ties go to the lowest axis), and sweeps, keeping the
boxes still open along that axis and testing every other axis pair by pair
(:math:`O((n_s + n_m)\log(n_s + n_m) + \text{active pairs})`);
:func:`candidate_segment_pairs_brute_force` tests all :math:`n_s n_m` pairs along all :math:`D`
axes with the same comparisons, so the two agree exactly. Both return the pairs sorted
lexicographically.
"""

from __future__ import annotations

import numba
import numpy as np

from emcontact._typing import FloatArray, IntArray


@numba.njit(cache=True)
def _overlap_1d(bs: FloatArray, bm: FloatArray, d: int) -> bool:
    hit: bool = bs[2 * d] <= bm[2 * d + 1] and bm[2 * d] <= bs[2 * d + 1]
    return hit


@numba.njit(cache=True)
def _overlap_except(bs: FloatArray, bm: FloatArray, skip: int) -> bool:
    """Closed-interval overlap along every axis but ``skip`` (``skip = -1``: all axes)."""
    for d in range(bs.shape[0] // 2):
        if d != skip and not _overlap_1d(bs, bm, d):
            return False
    return True


@numba.njit(cache=True)
def _sorted_pairs(pi: IntArray, pj: IntArray, n: int, n_m: int) -> IntArray:
    key = pi[:n] * n_m + pj[:n]
    order = np.argsort(key)
    out = np.empty((n, 2), dtype=np.int64)
    for r in range(n):
        out[r, 0] = pi[order[r]]
        out[r, 1] = pj[order[r]]
    return out


@numba.njit(cache=True)
def _brute_force(bs: FloatArray, bm: FloatArray) -> IntArray:
    n_s = bs.shape[0]
    n_m = bm.shape[0]
    count = 0
    for i in range(n_s):
        for j in range(n_m):
            if _overlap_except(bs[i], bm[j], -1):
                count += 1
    out = np.empty((count, 2), dtype=np.int64)
    r = 0
    for i in range(n_s):
        for j in range(n_m):
            if _overlap_except(bs[i], bm[j], -1):
                out[r, 0] = i
                out[r, 1] = j
                r += 1
    return out


@numba.njit(cache=True)
def _append(pi: IntArray, pj: IntArray, n: int, i: int, j: int) -> tuple[IntArray, IntArray]:
    if n == pi.shape[0]:
        new_i = np.empty(2 * pi.shape[0], dtype=np.int64)
        new_j = np.empty(2 * pi.shape[0], dtype=np.int64)
        new_i[:n] = pi[:n]
        new_j[:n] = pj[:n]
        pi = new_i
        pj = new_j
    pi[n] = i
    pj[n] = j
    return pi, pj


@numba.njit(cache=True)
def _sweep(bs: FloatArray, bm: FloatArray, d: int) -> IntArray:
    """Sort-and-sweep along axis d; every other axis is tested pair by pair."""
    n_s = bs.shape[0]
    n_m = bm.shape[0]
    lo = np.empty(n_s + n_m)
    lo[:n_s] = bs[:, 2 * d]
    lo[n_s:] = bm[:, 2 * d]
    order = np.argsort(lo, kind="mergesort")
    act_s = np.empty(n_s, dtype=np.int64)
    act_m = np.empty(n_m, dtype=np.int64)
    n_as = 0
    n_am = 0
    pi = np.empty(16, dtype=np.int64)
    pj = np.empty(16, dtype=np.int64)
    n = 0
    for idx in order:
        if idx < n_s:
            i = idx
            keep = 0
            for r in range(n_am):
                j = act_m[r]
                if bm[j, 2 * d + 1] >= bs[i, 2 * d]:
                    act_m[keep] = j
                    keep += 1
                    if _overlap_except(bs[i], bm[j], d):
                        pi, pj = _append(pi, pj, n, i, j)
                        n += 1
            n_am = keep
            act_s[n_as] = i
            n_as += 1
        else:
            j = idx - n_s
            keep = 0
            for r in range(n_as):
                i = act_s[r]
                if bs[i, 2 * d + 1] >= bm[j, 2 * d]:
                    act_s[keep] = i
                    keep += 1
                    if _overlap_except(bs[i], bm[j], d):
                        pi, pj = _append(pi, pj, n, i, j)
                        n += 1
            n_as = keep
            act_m[n_am] = j
            n_am += 1
    return _sorted_pairs(pi, pj, n, max(n_m, 1))


def _points(x: FloatArray, name: str) -> FloatArray:
    """Points as ``(n, k, D)``, ``D`` in {2, 3}; ``(n, D)`` means ``k = 1``."""
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim == 2 and arr.shape[1] in (2, 3):
        arr = arr[:, None, :]
    if arr.ndim != 3 or arr.shape[2] not in (2, 3) or arr.shape[1] < 1:
        raise ValueError(f"{name} must have shape (n, k, D) with D = 2 or 3, got {np.shape(x)}")
    return arr


def _boxes(x: FloatArray, x_other: FloatArray | None, margin: float, name: str) -> FloatArray:
    """Boxes (n, 2D) = [lo_0, hi_0, lo_1, hi_1(, lo_2, hi_2)], union of both configs, inflated."""
    pts = _points(x, name)
    if x_other is not None:
        other = _points(x_other, name + "_2")
        if other.shape != pts.shape:
            raise ValueError(f"the second configuration of {name} must have shape {pts.shape}")
        pts = np.concatenate([pts, other], axis=1)
    dim = pts.shape[2]
    boxes = np.empty((pts.shape[0], 2 * dim))
    boxes[:, 0::2] = pts.min(axis=1) - margin
    boxes[:, 1::2] = pts.max(axis=1) + margin
    return np.ascontiguousarray(boxes)


def _prepare(
    x_nonmortar_segments: FloatArray,
    x_mortar_segments: FloatArray,
    margin: float,
    x_nonmortar_segments_2: FloatArray | None,
    x_mortar_segments_2: FloatArray | None,
) -> tuple[FloatArray, FloatArray]:
    if not margin >= 0.0:
        raise ValueError(f"margin must be >= 0, got {margin}")
    bs = _boxes(x_nonmortar_segments, x_nonmortar_segments_2, float(margin), "x_nonmortar")
    bm = _boxes(x_mortar_segments, x_mortar_segments_2, 0.0, "x_mortar")
    if bs.shape[1] != bm.shape[1]:
        raise ValueError(
            "x_nonmortar and x_mortar must have the same spatial dimension D, got shapes "
            f"{np.shape(x_nonmortar_segments)} and {np.shape(x_mortar_segments)}"
        )
    return bs, bm


def candidate_segment_pairs(
    x_nonmortar_segments: FloatArray,
    x_mortar_segments: FloatArray,
    margin: float,
    x_nonmortar_segments_2: FloatArray | None = None,
    x_mortar_segments_2: FloatArray | None = None,
) -> IntArray:
    r"""Candidate pairs of intersecting (inflated) bounding boxes, by sort-and-sweep.

    Args:
        x_nonmortar_segments: Points of each nonmortar entity (segment end points in 2D, face
            corners in 3D; ``k = 1`` for single nodes), ``D = 2`` or ``3``.
            *Shape:* ``(n_s, k, D)`` (or ``(n_s, D)`` for nodes).
        x_mortar_segments: Points of each mortar entity, same ``D``.
            *Shape:* ``(n_m, k', D)`` (or ``(n_m, D)``).
        margin: Inflation of the nonmortar boxes on every side (a distance, ``>= 0``).
        x_nonmortar_segments_2: Optional second configuration of the nonmortar entities (same
            shape); the box covers both.
        x_mortar_segments_2: Optional second configuration of the mortar entities.

    Returns:
        Rows ``(nonmortar index, mortar index)``, sorted lexicographically.
        *Shape:* ``(n_pairs, 2)``, ``int64``.

    Raises:
        ValueError: On bad shapes (including nonmortar and mortar points of different ``D``)
            or a negative margin.
    """
    bs, bm = _prepare(
        x_nonmortar_segments,
        x_mortar_segments,
        margin,
        x_nonmortar_segments_2,
        x_mortar_segments_2,
    )
    out: IntArray = _box_pairs(bs, bm)
    return out


@numba.njit(cache=True)
def _facet_boxes(
    x: FloatArray, x_2: FloatArray, facets: IntArray, margin: float, two: bool
) -> FloatArray:
    """Boxes (n, 2D) of the facets' nodes over x (and x_2 if ``two``), inflated by margin."""
    n, k = facets.shape
    dim = x.shape[1]
    boxes = np.empty((n, 2 * dim))
    for f in range(n):
        for d in range(dim):
            lo = x[facets[f, 0], d]
            hi = lo
            for a in range(k):
                v = x[facets[f, a], d]
                lo = min(lo, v)
                hi = max(hi, v)
                if two:
                    w = x_2[facets[f, a], d]
                    lo = min(lo, w)
                    hi = max(hi, w)
            boxes[f, 2 * d] = lo - margin
            boxes[f, 2 * d + 1] = hi + margin
    return boxes


@numba.njit(cache=True)
def _meeting(boxes: FloatArray, other: FloatArray) -> IntArray:
    """Indices of the boxes that meet the box around all ``other`` boxes (closed intervals)."""
    dim = boxes.shape[1] // 2
    hull = np.empty(2 * dim)
    for d in range(dim):
        hull[2 * d] = other[:, 2 * d].min()
        hull[2 * d + 1] = other[:, 2 * d + 1].max()
    keep = np.empty(boxes.shape[0], dtype=np.int64)
    n = 0
    for i in range(boxes.shape[0]):
        if _overlap_except(boxes[i], hull, -1):
            keep[n] = i
            n += 1
    return keep[:n]


@numba.njit(cache=True)
def _sweep_axis(bs: FloatArray, bm: FloatArray) -> int:
    """Axis of largest spread of the box centres (ties go to the lowest axis)."""
    axis = 0
    best = -1.0
    for d in range(bs.shape[1] // 2):
        c_lo = np.inf
        c_hi = -np.inf
        for boxes in (bs, bm):
            for i in range(boxes.shape[0]):
                c = (boxes[i, 2 * d] + boxes[i, 2 * d + 1]) / 2.0
                c_lo = min(c_lo, c)
                c_hi = max(c_hi, c)
        if c_hi - c_lo > best:
            best = c_hi - c_lo
            axis = d
    return axis


@numba.njit(cache=True)
def _box_pairs(bs: FloatArray, bm: FloatArray) -> IntArray:
    """Sorted candidate pairs of two box sets: hull filter, then sort-and-sweep."""
    if bs.shape[0] == 0 or bm.shape[0] == 0:
        return np.empty((0, 2), dtype=np.int64)
    # only boxes that meet the other surface's overall box can be in a pair: sweep those
    keep_s = _meeting(bs, bm)
    keep_m = _meeting(bm, bs)
    if keep_s.size == 0 or keep_m.size == 0:
        return np.empty((0, 2), dtype=np.int64)
    sub_s = bs[keep_s]
    sub_m = bm[keep_m]
    local = _sweep(sub_s, sub_m, _sweep_axis(sub_s, sub_m))
    out = np.empty((local.shape[0], 2), dtype=np.int64)
    for r in range(local.shape[0]):  # still sorted: keep_s and keep_m are increasing
        out[r, 0] = keep_s[local[r, 0]]
        out[r, 1] = keep_m[local[r, 1]]
    return out


@numba.njit(cache=True)
def _facet_pairs(
    x: FloatArray, x_2: FloatArray, s: IntArray, m: IntArray, margin: float, two: bool
) -> IntArray:
    return _box_pairs(_facet_boxes(x, x_2, s, margin, two), _facet_boxes(x, x_2, m, 0.0, two))


def candidate_facet_pairs(
    x: FloatArray,
    nonmortar_facets: IntArray,
    mortar_facets: IntArray,
    margin: float,
    x_2: FloatArray | None = None,
) -> IntArray:
    r""":func:`candidate_segment_pairs` of facets given by node ids, in one compiled pass.

    The same pairs, in the same order, as
    ``candidate_segment_pairs(x[s], x[m], margin, x_2[s], x_2[m])``, without forming the facet
    point arrays (the broad phase runs once per step, where the array set-up of that function
    costs more than the search on small surfaces).

    Args:
        x: Node coordinates. *Shape:* ``(n_nodes, D)``, ``D`` in {2, 3}.
        nonmortar_facets: Nodes of each nonmortar entity. *Shape:* ``(n_s, k)``.
        mortar_facets: Nodes of each mortar entity. *Shape:* ``(n_m, k')``.
        margin: Inflation of the nonmortar boxes on every side (``>= 0``).
        x_2: Optional second configuration of the nodes (same shape as ``x``).

    Returns:
        Rows ``(nonmortar index, mortar index)``, sorted lexicographically.
        *Shape:* ``(n_pairs, 2)``, ``int64``.

    Raises:
        ValueError: On bad shapes or a negative margin.
    """
    if not margin >= 0.0:
        raise ValueError(f"margin must be >= 0, got {margin}")
    xa = np.ascontiguousarray(x, dtype=np.float64)
    if xa.ndim != 2 or xa.shape[1] not in (2, 3):
        raise ValueError(f"x must have shape (n_nodes, D) with D = 2 or 3, got {np.shape(x)}")
    xb = xa if x_2 is None else np.ascontiguousarray(x_2, dtype=np.float64)
    if xb.shape != xa.shape:
        raise ValueError(f"x_2 must have the shape of x {xa.shape}, got {xb.shape}")
    s = np.ascontiguousarray(nonmortar_facets, dtype=np.int64)
    m = np.ascontiguousarray(mortar_facets, dtype=np.int64)
    if s.ndim == 1:
        s = s[:, None]
    if m.ndim == 1:
        m = m[:, None]
    n = xa.shape[0]
    for name, f in (("nonmortar_facets", s), ("mortar_facets", m)):
        if f.ndim != 2 or f.shape[1] < 1 or (f.size and (f.min() < 0 or f.max() >= n)):
            raise ValueError(f"{name} must have shape (n, k) with node ids in [0, {n})")
    out: IntArray = _facet_pairs(xa, xb, s, m, float(margin), x_2 is not None)
    return out


def candidate_segment_pairs_brute_force(
    x_nonmortar_segments: FloatArray,
    x_mortar_segments: FloatArray,
    margin: float,
    x_nonmortar_segments_2: FloatArray | None = None,
    x_mortar_segments_2: FloatArray | None = None,
) -> IntArray:
    r"""Reference twin of :func:`candidate_segment_pairs`, testing all :math:`n_s n_m` pairs.

    Args:
        x_nonmortar_segments: Points of each nonmortar entity, ``D = 2`` or ``3``.
            *Shape:* ``(n_s, k, D)`` (or ``(n_s, D)`` for nodes).
        x_mortar_segments: Points of each mortar entity, same ``D``.
            *Shape:* ``(n_m, k', D)`` (or ``(n_m, D)``).
        margin: Inflation of the nonmortar boxes on every side (``>= 0``).
        x_nonmortar_segments_2: Optional second configuration of the nonmortar entities.
        x_mortar_segments_2: Optional second configuration of the mortar entities.

    Returns:
        Rows ``(nonmortar index, mortar index)``, sorted lexicographically.
        *Shape:* ``(n_pairs, 2)``, ``int64``.

    Raises:
        ValueError: As :func:`candidate_segment_pairs`.
    """
    bs, bm = _prepare(
        x_nonmortar_segments,
        x_mortar_segments,
        margin,
        x_nonmortar_segments_2,
        x_mortar_segments_2,
    )
    out: IntArray = _brute_force(bs, bm)
    return out


__all__ = [
    "candidate_facet_pairs",
    "candidate_segment_pairs",
    "candidate_segment_pairs_brute_force",
]
