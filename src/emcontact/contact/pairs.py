r"""Bookkeeping of contact pairs: local node lists, coordinate gathering, nodal sums.

The pair kernels work on *local* coordinates:

* mortar pair: nodes :math:`[x_1, x_2, y_1, y_2]` (nonmortar segment, then mortar segment),
  coordinates *shape* ``(8,)``;
* NTS pair: nodes :math:`[x_s, x_1, x_2]` (slave node, then master segment), *shape* ``(6,)``.

Segments are node-index pairs oriented outward (body on the left of ``a -> b``), as the facet
sets of :class:`emcontact.mesh.mesh.Mesh` are. Global node ``k`` owns the coordinates
``2 k`` and ``2 k + 1``.
"""

from __future__ import annotations

import numba
import numpy as np

from emcontact._typing import FloatArray, IntArray


def _segments(arr: IntArray, name: str) -> IntArray:
    out = np.ascontiguousarray(arr, dtype=np.int64)
    if out.ndim != 2 or out.shape[1] != 2:
        raise ValueError(f"{name} must have shape (n, 2), got {np.shape(arr)}")
    return out


def mortar_pair_nodes(
    nonmortar_segments: IntArray, mortar_segments: IntArray, pairs: IntArray
) -> IntArray:
    """Global nodes ``[x1, x2, y1, y2]`` of each (nonmortar segment, mortar segment) pair.

    Args:
        nonmortar_segments: Nonmortar segments as node pairs. *Shape:* ``(n_s, 2)``.
        mortar_segments: Mortar segments as node pairs. *Shape:* ``(n_m, 2)``.
        pairs: ``(nonmortar index, mortar index)`` rows. *Shape:* ``(n_pairs, 2)``.

    Returns:
        Node indices. *Shape:* ``(n_pairs, 4)``.
    """
    s = _segments(nonmortar_segments, "nonmortar_segments")
    m = _segments(mortar_segments, "mortar_segments")
    p = _segments(pairs, "pairs")
    return np.ascontiguousarray(np.concatenate([s[p[:, 0]], m[p[:, 1]]], axis=1))


def nts_pair_nodes(
    slave_nodes: IntArray, master_segments: IntArray, segment_of_slave: IntArray
) -> tuple[IntArray, IntArray]:
    """Global nodes ``[xs, x1, x2]`` of the slave nodes that have a master segment.

    Args:
        slave_nodes: Slave node indices. *Shape:* ``(n_slaves,)``.
        master_segments: Master segments as node pairs. *Shape:* ``(n_m, 2)``.
        segment_of_slave: Master segment per slave node, ``-1`` for none (as returned by
            :func:`emcontact.contact.nts_selection.closest_segments`). *Shape:* ``(n_slaves,)``.

    Returns:
        ``(nodes, slaves)``: node indices of the pairs (*shape* ``(n_pairs, 3)``) and the
        position of each pair's slave in ``slave_nodes`` (*shape* ``(n_pairs,)``).
    """
    sl = np.asarray(slave_nodes, dtype=np.int64).reshape(-1)
    seg = np.asarray(segment_of_slave, dtype=np.int64).reshape(-1)
    m = _segments(master_segments, "master_segments")
    if seg.shape != sl.shape:
        raise ValueError("segment_of_slave must have one entry per slave node")
    which = np.flatnonzero(seg >= 0).astype(np.int64)
    nodes = np.concatenate([sl[which, None], m[seg[which]]], axis=1)
    return np.ascontiguousarray(nodes), which


@numba.njit(cache=True)
def _gather(x, nodes, pairs):  # type: ignore[no-untyped-def]
    """out[p] = x[nodes[pairs[p]]].ravel() (all pairs in order where ``pairs`` is empty).

    Returns ``(out, bad)``: bad is 1 for a node id outside ``x``, 2 for a pair id outside
    ``nodes`` (the gather stops there), else 0.
    """
    every = pairs.shape[0] == 0
    n_p = nodes.shape[0] if every else pairs.shape[0]
    k = nodes.shape[1]
    dim = x.shape[1]
    out = np.empty((n_p, k * dim))
    for i in range(n_p):
        p = i if every else pairs[i]
        if p < 0 or p >= nodes.shape[0]:
            return out, 2
        for a in range(k):
            n = nodes[p, a]
            if n < 0 or n >= x.shape[0]:
                return out, 1
            for d in range(dim):
                out[i, a * dim + d] = x[n, d]
    return out, 0


def gather_pair_coordinates(
    x: FloatArray, pair_nodes: IntArray, pairs: IntArray | None = None
) -> FloatArray:
    """Local coordinates of each pair, node by node.

    Args:
        x: Node positions. *Shape:* ``(n_nodes, dim)``, dim = 2 or 3.
        pair_nodes: Nodes of each pair. *Shape:* ``(n_pairs, k)``.
        pairs: The pairs to gather, in this order (None: all). *Shape:* ``(m,)``.

    Returns:
        ``x[pair_nodes[pairs]]`` flattened per pair, one compiled pass.
        *Shape:* ``(m, dim k)``.
    """
    xx = np.ascontiguousarray(x, dtype=np.float64)
    nodes = np.ascontiguousarray(pair_nodes, dtype=np.int64)
    if xx.ndim != 2 or xx.shape[1] not in (2, 3) or nodes.ndim != 2:
        raise ValueError("x must have shape (n_nodes, 2 or 3) and pair_nodes shape (n_pairs, k)")
    if pairs is None:
        which = np.zeros(0, dtype=np.int64)
    else:
        which = np.ascontiguousarray(pairs, dtype=np.int64)
        if which.size == 0:
            return np.empty((0, xx.shape[1] * nodes.shape[1]))
    out, bad = _gather(xx, nodes, which)  # the indices checked as they are read
    if bad == 1:
        raise IndexError("pair_nodes outside the node range")
    if bad == 2:
        raise IndexError("pairs outside the pair range")
    result: FloatArray = out
    return result


def nodal_weighted_gaps_2d(
    pair_values: FloatArray, pair_nodes: IntArray, n_nodes: int
) -> FloatArray:
    r"""Nodal mortar constraints :math:`\Phi_A = \sum_{\text{pairs of }A} \tilde g_A`.

    Args:
        pair_values: Contributions of each pair to its two nonmortar nodes.
            *Shape:* ``(n_pairs, 2)``.
        pair_nodes: Nodes ``[x1, x2, y1, y2]`` of each pair. *Shape:* ``(n_pairs, 4)``.
        n_nodes: Number of global nodes.

    Returns:
        :math:`\Phi` per global node (zero off the nonmortar surface). *Shape:* ``(n_nodes,)``.
    """
    vals = np.asarray(pair_values, dtype=np.float64)
    nodes = np.asarray(pair_nodes, dtype=np.int64)
    if vals.ndim != 2 or vals.shape[1] != 2 or nodes.shape != (vals.shape[0], 4):
        raise ValueError("pair_values must have shape (n, 2) and pair_nodes shape (n, 4)")
    out = np.zeros(int(n_nodes))
    np.add.at(out, nodes[:, :2].reshape(-1), vals.reshape(-1))
    return out


__all__ = [
    "gather_pair_coordinates",
    "mortar_pair_nodes",
    "nodal_weighted_gaps_2d",
    "nts_pair_nodes",
]
