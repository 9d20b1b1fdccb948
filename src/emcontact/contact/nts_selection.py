r"""Choice of the master segment of each NTS slave node.

For a slave node :math:`x_s` the master segment is the one whose convective coordinate
:math:`\xi = (d\cdot a)/(a\cdot a)` lies in :math:`[0, 1]` (widened by ``xi_tolerance`` on both
sides) and whose gap :math:`|g| = |d\cdot n|` is smallest; ties go to the lowest segment index.
A node with no such segment (e.g. beyond the end of the master surface, or at a convex corner
with :math:`\xi` just outside both neighbours) gets ``-1``.

**Same function at t_n and t_{n+1}.** Call this *once per time step*, at one configuration
(e.g. :math:`q_n`, or the predictor), and keep the result fixed during the Newton iterations of
the step: the constraint :math:`\Phi_A` is then one function of :math:`q`, evaluated at
:math:`q_n` and at :math:`q_{n+1}` with the same master segment (its extended line where
:math:`\xi` leaves :math:`[0, 1]` during the step). This is what makes
:math:`\bar G\cdot\Delta q = \Phi(q_{n+1}) - \Phi(q_n)` hold; choosing again at :math:`q_{n+1}`
would compare two different functions.
"""

from __future__ import annotations

import numba
import numpy as np

from emcontact._typing import FloatArray, IntArray


@numba.njit(cache=True)
def _score(xs: FloatArray, seg: FloatArray, xi_tol: float) -> float:
    """|g| of the slave node against a segment if xi is within range, else inf."""
    ax = seg[1, 0] - seg[0, 0]
    ay = seg[1, 1] - seg[0, 1]
    aa = ax * ax + ay * ay
    if not (aa > 0.0):
        return np.inf
    dx = xs[0] - seg[0, 0]
    dy = xs[1] - seg[0, 1]
    xi = (dx * ax + dy * ay) / aa
    if xi < -xi_tol or xi > 1.0 + xi_tol:
        return np.inf
    g: float = abs(dx * ay - dy * ax) / np.sqrt(aa)
    return g


@numba.njit(cache=True)
def _closest_all(x_slaves: FloatArray, segs: FloatArray, xi_tol: float) -> IntArray:
    n_s = x_slaves.shape[0]
    out = np.full(n_s, -1, dtype=np.int64)
    for i in range(n_s):
        best = np.inf
        for m in range(segs.shape[0]):
            s = _score(x_slaves[i], segs[m], xi_tol)
            if s < best:
                best = s
                out[i] = m
    return out


@numba.njit(cache=True)
def _closest_candidates(
    x_slaves: FloatArray, segs: FloatArray, pairs: IntArray, xi_tol: float
) -> IntArray:
    n_s = x_slaves.shape[0]
    out = np.full(n_s, -1, dtype=np.int64)
    best = np.full(n_s, np.inf)
    for p in range(pairs.shape[0]):
        i = pairs[p, 0]
        m = pairs[p, 1]
        s = _score(x_slaves[i], segs[m], xi_tol)
        if s < best[i] or (s == best[i] and s < np.inf and m < out[i]):
            best[i] = s
            out[i] = m
    return out


def closest_segments(
    x_slaves: FloatArray,
    x_master_segments: FloatArray,
    candidate_pairs: IntArray | None = None,
    xi_tolerance: float = 0.0,
) -> IntArray:
    r"""Master segment of every slave node: :math:`\xi \in [0, 1]` and :math:`|g|` minimal.

    Args:
        x_slaves: Slave node positions. *Shape:* ``(n_slaves, 2)``.
        x_master_segments: Master segment end points, outward oriented (body on the left).
            *Shape:* ``(n_segments, 2, 2)``.
        candidate_pairs: Optional ``(slave index, segment index)`` rows restricting the search
            (e.g. from :func:`emcontact.contact.search.candidate_segment_pairs` with the slave
            nodes as one-point entities). *Shape:* ``(n_pairs, 2)``. ``None``: all segments.
        xi_tolerance: Accept :math:`\xi \in [-\mathrm{tol}, 1 + \mathrm{tol}]`.

    Returns:
        Segment index per slave node, ``-1`` where none qualifies. *Shape:* ``(n_slaves,)``.
    """
    xs = np.ascontiguousarray(x_slaves, dtype=np.float64)
    segs = np.ascontiguousarray(x_master_segments, dtype=np.float64)
    if xs.ndim != 2 or xs.shape[1] != 2:
        raise ValueError(f"x_slaves must have shape (n_slaves, 2), got {xs.shape}")
    if segs.ndim != 3 or segs.shape[1:] != (2, 2):
        raise ValueError(f"x_master_segments must have shape (n, 2, 2), got {segs.shape}")
    if candidate_pairs is None:
        out: IntArray = _closest_all(xs, segs, float(xi_tolerance))
        return out
    pairs = np.ascontiguousarray(candidate_pairs, dtype=np.int64).reshape(-1, 2)
    if pairs.size and (
        pairs[:, 0].min() < 0
        or pairs[:, 0].max() >= xs.shape[0]
        or pairs[:, 1].min() < 0
        or pairs[:, 1].max() >= segs.shape[0]
    ):
        raise ValueError("candidate_pairs refer to slaves or segments out of range")
    res: IntArray = _closest_candidates(xs, segs, pairs, float(xi_tolerance))
    return res


def closest_segment(
    xs: FloatArray, x_master_segments: FloatArray, xi_tolerance: float = 0.0
) -> int:
    r"""Master segment of one slave node (see :func:`closest_segments`).

    Args:
        xs: Slave node. *Shape:* ``(2,)``.
        x_master_segments: Master segment end points. *Shape:* ``(n_segments, 2, 2)``.
        xi_tolerance: Accept :math:`\xi \in [-\mathrm{tol}, 1 + \mathrm{tol}]`.

    Returns:
        The segment index, or ``-1`` if none has :math:`\xi` in range.
    """
    res = closest_segments(np.reshape(xs, (1, 2)), x_master_segments, None, xi_tolerance)
    return int(res[0])


__all__ = ["closest_segment", "closest_segments"]
