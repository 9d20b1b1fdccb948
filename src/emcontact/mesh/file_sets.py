"""Named node and facet sets of an imported mesh file, from meshio's groups.

* gmsh physical groups (``field_data`` with ``gmsh:physical`` cell data), meshio
  ``cell_sets`` (Abaqus ``*ELSET``) and cell data arrays named ``set:<name>`` become node sets;
  their ``line`` (2D) or ``quad`` (3D) cells also become outward-oriented facet sets, which
  must lie on the boundary of the mesh;
* ``point_sets`` (Abaqus ``*NSET``) and groups made only of ``vertex`` cells become node sets,
  and their boundary facets (those with all nodes in the set), if any, a facet set of the
  same name.
"""

from __future__ import annotations

import logging
from typing import Any

import meshio
import numpy as np

from emcontact._typing import IntArray
from emcontact.errors import MeshError
from emcontact.mesh.mesh import CellType
from emcontact.mesh.topology import boundary_facets, facets_in_node_set, match_facets

logger = logging.getLogger(__name__)

_FACET_TYPE = {CellType.QUAD4: "line", CellType.HEX8: "quad"}
#: Prefix of the cell data arrays that hold named sets (``set:<name>``, 1 on the set's cells).
SET_PREFIX = "set:"


def cell_dim(block: Any) -> int:
    """Topological dimension of a meshio cell block (-1 for unknown types)."""
    dim = getattr(block, "dim", None)
    if dim is None:
        dim = meshio.topological_dimension.get(block.type, -1)
    return int(dim)


def _collect_groups(
    raw: Any, file_name: str
) -> tuple[dict[str, list[tuple[int, IntArray]]], dict[str, IntArray]]:
    """Named groups as (block index, cell indices) lists, and point sets."""
    blocks = list(raw.cells)
    groups: dict[str, list[tuple[int, IntArray]]] = {}

    def add(name: str, k: int, idx: Any) -> None:
        try:
            arr = np.asarray(idx, dtype=np.int64).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise MeshError(f"cell set {name!r} in {file_name}: unreadable cell ids") from exc
        if arr.size and (arr.min() < 0 or arr.max() >= len(blocks[k].data)):
            raise MeshError(f"cell set {name!r} in {file_name} refers to cells outside the mesh")
        if arr.size:
            groups.setdefault(name, []).append((k, arr))

    cell_sets = getattr(raw, "cell_sets", None) or {}
    for name, members in cell_sets.items():
        if str(name).startswith("gmsh:"):
            continue
        groups.setdefault(str(name), [])
        for k, idx in enumerate(members):
            if idx is not None and k < len(blocks):
                add(str(name), k, idx)

    cell_data = getattr(raw, "cell_data", None) or {}
    field_data = getattr(raw, "field_data", None) or {}
    physical = cell_data.get("gmsh:physical")
    if physical is not None:
        for name, value in field_data.items():
            if str(name) in groups:
                continue
            info = np.asarray(value).reshape(-1)
            if info.size < 2:
                continue
            tag, dim = int(info[0]), int(info[1])
            groups.setdefault(str(name), [])
            for k, (block, data) in enumerate(zip(blocks, physical, strict=False)):
                if cell_dim(block) == dim:
                    add(str(name), k, np.flatnonzero(np.asarray(data) == tag))

    for key, data in cell_data.items():
        if not str(key).startswith(SET_PREFIX):
            continue
        name = str(key)[len(SET_PREFIX) :]
        if not name or name in groups:
            continue
        groups.setdefault(name, [])
        for k, values in enumerate(data):
            add(name, k, np.flatnonzero(np.asarray(values) != 0))

    point_sets: dict[str, IntArray] = {}
    for name, ids in (getattr(raw, "point_sets", None) or {}).items():
        arr = np.asarray(ids, dtype=np.int64).reshape(-1)
        if arr.size and (arr.min() < 0 or arr.max() >= len(raw.points)):
            raise MeshError(f"point set {name!r} in {file_name} refers to nodes outside the mesh")
        point_sets[str(name)] = arr
    return groups, point_sets


def named_sets(
    raw: Any, new_id: IntArray, cells: IntArray, cell_type: CellType, name: str
) -> tuple[dict[str, IntArray], dict[str, IntArray], tuple[str, ...]]:
    """Node and facet sets of a mesh read by meshio (see the module docstring).

    Args:
        raw: The ``meshio.Mesh``.
        new_id: Mesh node id of each file point, -1 for dropped points. *Shape:* ``(n_points,)``.
        cells: The mesh's positively oriented body cells. *Shape:* ``(n_cells, n_cell_nodes)``.
        cell_type: Their type.
        name: The file name, for the messages.

    Returns:
        ``(node_sets, facet_sets, ignored)``: ``ignored`` lists the lower-dimensional cell types
        of groups that gave node sets only.

    Raises:
        MeshError: For a group facet that is not on the boundary, or set ids out of range.
    """
    boundary = boundary_facets(cells, cell_type)
    blocks = list(raw.cells)
    body_dim = cell_type.dim
    facet_type = _FACET_TYPE[cell_type]
    groups, point_sets = _collect_groups(raw, name)
    ignored: set[str] = set()
    node_sets: dict[str, IntArray] = {}
    facet_sets: dict[str, IntArray] = {}

    def remap(ids: IntArray) -> IntArray:
        mapped = new_id[ids.reshape(-1)]
        return np.unique(mapped[mapped >= 0])

    for gname, members in groups.items():
        set_nodes: list[IntArray] = []
        set_facets: list[IntArray] = []
        only_vertices = bool(members)
        for k, idx in members:
            block = blocks[k]
            conn = np.asarray(block.data, dtype=np.int64)[idx]
            set_nodes.append(remap(conn))
            if block.type != "vertex":
                only_vertices = False
            if block.type == facet_type and cell_dim(block) == body_dim - 1:
                fac = new_id[conn]
                if np.any(fac < 0):
                    raise MeshError(
                        f"facet set {gname!r} in {name}: facet with nodes "
                        f"{tuple(int(i) for i in conn[np.any(fac < 0, axis=1)][0])} "
                        "is not on the boundary of the mesh"
                    )
                hit = match_facets(boundary, fac)
                if np.any(hit < 0):
                    bad = conn[np.flatnonzero(hit < 0)[0]]
                    raise MeshError(
                        f"facet set {gname!r} in {name}: {int(np.sum(hit < 0))} facet(s) are "
                        f"not on the boundary of the mesh, first with nodes "
                        f"{tuple(int(i) for i in bad)}"
                    )
                set_facets.append(np.unique(hit))
            elif cell_dim(block) < body_dim and block.type != "vertex":
                ignored.add(block.type)
        if gname in point_sets:
            set_nodes.append(remap(point_sets[gname]))
        ids = np.unique(np.concatenate(set_nodes)) if set_nodes else np.zeros(0, np.int64)
        node_sets[gname] = ids
        if set_facets:
            facet_sets[gname] = boundary[np.unique(np.concatenate(set_facets))]
        elif only_vertices or gname in point_sets:
            derived = facets_in_node_set(boundary, ids)
            if derived.shape[0]:
                facet_sets[gname] = derived
    for pname, pids in point_sets.items():
        if pname in groups:
            continue
        ids = remap(pids)
        node_sets[pname] = ids
        derived = facets_in_node_set(boundary, ids)
        if derived.shape[0]:
            facet_sets[pname] = derived
    if ignored:
        logger.info(
            "%s: cells of type %s in named groups give node sets only",
            name,
            ", ".join(sorted(ignored)),
        )
    return node_sets, facet_sets, tuple(sorted(ignored))


__all__ = ["SET_PREFIX", "cell_dim", "named_sets"]
