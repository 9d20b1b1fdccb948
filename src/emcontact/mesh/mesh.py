"""The immutable :class:`Mesh` value.

Conventions:

* ``quad4`` cells list their nodes counter-clockwise; reference corners
  (-1,-1), (1,-1), (1,1), (-1,1).
* ``hex8`` cells follow the VTK order: the face zeta = -1 counter-clockwise seen from
  zeta = +1, then the face zeta = +1 in the same order.
* Facets (boundary edges in 2D, boundary faces in 3D) are stored as node-index arrays that are
  oriented outward: in 2D the body lies to the left of the edge a -> b, so the outward normal
  is (t_y, -t_x); in 3D the face nodes run counter-clockwise seen from outside, so
  (x_1 - x_0) x (x_3 - x_0) points outward.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from types import MappingProxyType

import numpy as np

from emcontact._typing import FloatArray, IntArray
from emcontact.errors import MeshError


class CellType(StrEnum):
    """Supported cell types."""

    QUAD4 = "quad4"
    HEX8 = "hex8"

    @property
    def dim(self) -> int:
        """Spatial dimension of the cell."""
        return 2 if self is CellType.QUAD4 else 3

    @property
    def n_cell_nodes(self) -> int:
        """Nodes per cell."""
        return 4 if self is CellType.QUAD4 else 8

    @property
    def n_facet_nodes(self) -> int:
        """Nodes per facet (edge or face)."""
        return 2 if self is CellType.QUAD4 else 4


def _frozen_array(a: np.ndarray, dtype: type) -> np.ndarray:
    out: np.ndarray = np.array(a, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class Mesh:
    """An unstructured mesh of one cell type, with named node and facet sets.

    Attributes:
        nodes: Reference coordinates. *Shape:* ``(n_nodes, dim)``.
        cells: Connectivity. *Shape:* ``(n_cells, n_cell_nodes)``.
        cell_type: The cell type.
        node_sets: Name -> sorted unique node indices. *Shape:* ``(n_set_nodes,)`` each.
        facet_sets: Name -> outward-oriented facets. *Shape:* ``(n_facets, n_facet_nodes)`` each.
    """

    nodes: FloatArray
    cells: IntArray
    cell_type: CellType
    node_sets: Mapping[str, IntArray] = field(default_factory=dict)
    facet_sets: Mapping[str, IntArray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        nodes = _frozen_array(self.nodes, np.float64)
        cells = _frozen_array(self.cells, np.int64)
        ct = CellType(self.cell_type)
        if nodes.ndim != 2 or nodes.shape[1] != ct.dim:
            raise MeshError(f"nodes must have shape (n_nodes, {ct.dim}), got {nodes.shape}")
        if cells.ndim != 2 or cells.shape[1] != ct.n_cell_nodes:
            raise MeshError(
                f"cells of type {ct.value} must have shape (n_cells, {ct.n_cell_nodes}), "
                f"got {cells.shape}"
            )
        if cells.size and (cells.min() < 0 or cells.max() >= nodes.shape[0]):
            raise MeshError(
                f"cell connectivity refers to node {int(cells.max())}, "
                f"but the mesh has {nodes.shape[0]} nodes"
            )
        if not np.all(np.isfinite(nodes)):
            raise MeshError("node coordinates must be finite")
        node_sets = {}
        for name, ids in self.node_sets.items():
            arr = np.unique(np.asarray(ids, dtype=np.int64))
            if arr.size and (arr[0] < 0 or arr[-1] >= nodes.shape[0]):
                raise MeshError(f"node set {name!r} refers to nodes outside the mesh")
            node_sets[name] = _frozen_array(arr, np.int64)
        facet_sets = {}
        for name, fac in self.facet_sets.items():
            arr = np.asarray(fac, dtype=np.int64).reshape(-1, ct.n_facet_nodes)
            facet_sets[name] = _frozen_array(arr, np.int64)
        object.__setattr__(self, "nodes", nodes)
        object.__setattr__(self, "cells", cells)
        object.__setattr__(self, "cell_type", ct)
        object.__setattr__(self, "node_sets", MappingProxyType(node_sets))
        object.__setattr__(self, "facet_sets", MappingProxyType(facet_sets))

    @property
    def dim(self) -> int:
        """Spatial dimension."""
        return self.cell_type.dim

    @property
    def n_nodes(self) -> int:
        """Number of nodes."""
        return int(self.nodes.shape[0])

    @property
    def n_cells(self) -> int:
        """Number of cells."""
        return int(self.cells.shape[0])

    def with_nodes(self, nodes: FloatArray) -> Mesh:
        """Return a copy with other node coordinates (same topology)."""
        return dataclasses.replace(self, nodes=nodes)

    def with_node_set(self, name: str, ids: IntArray) -> Mesh:
        """Return a copy with one more (or a replaced) node set."""
        sets = dict(self.node_sets)
        sets[name] = ids
        return dataclasses.replace(self, node_sets=sets)

    def with_facet_set(self, name: str, facets: IntArray) -> Mesh:
        """Return a copy with one more (or a replaced) facet set; its nodes become a node set."""
        fsets = dict(self.facet_sets)
        fsets[name] = facets
        nsets = dict(self.node_sets)
        nsets.setdefault(name, np.unique(np.asarray(facets, dtype=np.int64)))
        return dataclasses.replace(self, facet_sets=fsets, node_sets=nsets)

    def translated(self, offset: FloatArray) -> Mesh:
        """Return a copy moved rigidly by ``offset`` (*shape* ``(dim,)``)."""
        return self.with_nodes(self.nodes + np.asarray(offset, dtype=np.float64)[None, :])


__all__ = ["CellType", "Mesh"]
