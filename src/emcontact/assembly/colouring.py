"""Tile colouring of the cells, for assembling in parallel without write conflicts.

The cells are cut into tiles of consecutive cells (consecutive cells of a mesh are mostly
neighbours, so a tile's cells share nodes and the matrix rows they add to stay in cache), and
the tiles are coloured so that two tiles of one colour share no node. The tiles of a colour can
then add their element vectors and matrices into the global arrays in any order and on any
number of threads. Processing the colours one after the other, each tile's cells in their
order, also fixes the order in which the contributions to each global entry are summed: the
result does not depend on the thread count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from emcontact._typing import IntArray

TILE_CELLS = 64
"""Default number of consecutive cells per tile."""


@dataclass(frozen=True)
class TileColouring:
    """Cells grouped into coloured tiles.

    Attributes:
        order: The cells, colour by colour, tile by tile, ascending within a tile.
            *Shape:* ``(n_cells,)``.
        tile_ptr: Tile ``t`` (in colour order) is ``order[tile_ptr[t]:tile_ptr[t + 1]]``.
            *Shape:* ``(n_tiles + 1,)``.
        colour_ptr: The tiles of colour ``k`` are ``colour_ptr[k] <= t < colour_ptr[k + 1]``.
            *Shape:* ``(n_colours + 1,)``.
    """

    order: IntArray
    tile_ptr: IntArray
    colour_ptr: IntArray


@njit(cache=True)
def _greedy_tile_colours(cells, tile, node_ptr, node_cells, colour):  # type: ignore[no-untyped-def]
    n_cells, nen = cells.shape
    n_tiles = colour.shape[0]
    seen = np.full(n_tiles + 1, -1, dtype=np.int64)  # seen[k] == t: colour k is next to t
    for t in range(n_tiles):
        for c in range(t * tile, min(n_cells, (t + 1) * tile)):
            for a in range(nen):
                n = cells[c, a]
                for j in range(node_ptr[n], node_ptr[n + 1]):
                    u = node_cells[j] // tile
                    if u < t:
                        seen[colour[u]] = t
        k = 0
        while seen[k] == t:
            k += 1
        colour[t] = k


def tile_colouring(cells: IntArray, n_nodes: int, tile: int = TILE_CELLS) -> TileColouring:
    """Greedy colouring of the tiles of ``tile`` consecutive cells (first colour not taken).

    Args:
        cells: Node ids per cell. *Shape:* ``(n_cells, n_en)``.
        n_nodes: Number of nodes (ids are below it).
        tile: Cells per tile, >= 1.
    """
    if tile < 1:
        raise ValueError(f"tile must be >= 1, got {tile}")
    cells = np.ascontiguousarray(cells, dtype=np.int64)
    n_cells = cells.shape[0]
    n_tiles = -(-n_cells // tile)
    flat = cells.ravel()
    node_cells = (np.argsort(flat, kind="stable") // max(1, cells.shape[1])).astype(np.int64)
    node_ptr = np.zeros(n_nodes + 1, dtype=np.int64)
    np.cumsum(np.bincount(flat, minlength=n_nodes), out=node_ptr[1:])
    colour = np.zeros(n_tiles, dtype=np.int64)
    _greedy_tile_colours(cells, tile, node_ptr, node_cells, colour)
    tiles = np.argsort(colour, kind="stable")
    sizes = np.minimum(tile, n_cells - tiles * tile)
    tile_ptr = np.zeros(n_tiles + 1, dtype=np.int64)
    np.cumsum(sizes, out=tile_ptr[1:])
    order = (
        np.concatenate(
            [np.arange(t * tile, t * tile + s) for t, s in zip(tiles, sizes, strict=True)]
        )
        if n_tiles
        else np.zeros(0)
    ).astype(np.int64)
    colour_ptr = np.zeros(int(colour.max(initial=-1)) + 2, dtype=np.int64)
    np.cumsum(np.bincount(colour), out=colour_ptr[1:])
    return TileColouring(order, tile_ptr, colour_ptr)


__all__ = ["TILE_CELLS", "TileColouring", "tile_colouring"]
