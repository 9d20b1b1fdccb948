"""Mesh file import and export through meshio.

Reading accepts meshes whose highest-dimensional cells are ``quad`` (2D) or ``hexahedron``
(3D). Lower-dimensional cells are used only to build named sets:

* gmsh physical groups (``field_data`` with ``gmsh:physical`` cell data), meshio
  ``cell_sets`` and cell data arrays named ``set:<name>`` (written by :func:`write_mesh` for
  formats without named groups) become node sets; their ``line`` (2D) or ``quad`` (3D) cells
  also become outward-oriented facet sets;
* ``point_sets`` and groups made only of ``vertex`` cells become node sets, and their boundary
  facets (those with all nodes in the set), if any, a facet set of the same name.

Nodes not used by any body cell are dropped and the rest renumbered in file order.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import meshio
import numpy as np

from emcontact._typing import FloatArray, IntArray
from emcontact.errors import MeshError
from emcontact.mesh.mesh import CellType, Mesh
from emcontact.mesh.topology import (
    boundary_facets,
    facets_in_node_set,
    match_facets,
    orient_cells,
)

logger = logging.getLogger(__name__)

_BODY_TYPES: Mapping[str, CellType] = {"quad": CellType.QUAD4, "hexahedron": CellType.HEX8}
_FACET_TYPE: Mapping[CellType, str] = {CellType.QUAD4: "line", CellType.HEX8: "quad"}
_SUPPORTED = "emcontact supports quad (2D) and hexahedron (3D)"
_SET_PREFIX = "set:"
_GMSH_FORMATS = ("gmsh", "gmsh22")
#: z coordinates of a quad mesh below this fraction of its in-plane extent count as zero.
_PLANAR_RTOL = 1e-12


@dataclass(frozen=True)
class MeshImportReport:
    """What :func:`read_mesh_with_report` changed or ignored while importing a file.

    Attributes:
        n_reoriented: Cells whose node order was reversed to make det J positive.
        n_unused_nodes: Nodes of the file not used by any body cell (dropped).
        dropped_z: True if a 2D mesh stored with a zero z column had it removed.
        ignored_cell_types: Lower-dimensional cell types not used for facet sets.
    """

    n_reoriented: int
    n_unused_nodes: int
    dropped_z: bool
    ignored_cell_types: tuple[str, ...]


def _dim_of(block: Any) -> int:
    dim = getattr(block, "dim", None)
    if dim is None:
        dim = meshio.topological_dimension.get(block.type, -1)
    return int(dim)


def _read_meshio(path: Path, file_format: str | None) -> Any:
    if not path.exists():
        raise MeshError(f"mesh file not found: {path}")
    if not path.is_file():
        raise MeshError(f"mesh path is not a file: {path}")
    noise = io.StringIO()  # meshio prints its own complaints; the MeshError below says it once
    try:
        with contextlib.redirect_stdout(noise), contextlib.redirect_stderr(noise):
            return meshio.read(path, file_format=file_format)
    except SystemExit as exc:  # meshio exits when no candidate format can read the file
        fmt = f" as {file_format}" if file_format else ""
        raise MeshError(f"cannot read mesh file {path}{fmt}: not a valid mesh file") from exc
    except Exception as exc:  # meshio raises many exception types on bad input
        raise MeshError(f"cannot read mesh file {path}: {type(exc).__name__}: {exc}") from exc


def _collect_groups(
    raw: Any, file_name: str
) -> tuple[dict[str, list[tuple[int, IntArray]]], dict[str, IntArray]]:
    """Named groups as (block index, cell indices) lists, and point sets."""
    blocks = list(raw.cells)
    groups: dict[str, list[tuple[int, IntArray]]] = {}

    def add(name: str, k: int, idx: Any) -> None:
        arr = np.asarray(idx, dtype=np.int64).reshape(-1)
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
                if _dim_of(block) == dim:
                    add(str(name), k, np.flatnonzero(np.asarray(data) == tag))

    for key, data in cell_data.items():
        if not str(key).startswith(_SET_PREFIX):
            continue
        name = str(key)[len(_SET_PREFIX) :]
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


def read_mesh_with_report(
    path: str | os.PathLike[str], file_format: str | None = None
) -> tuple[Mesh, MeshImportReport]:
    """Read a mesh file and report what was repaired or ignored.

    Args:
        path: The file.
        file_format: meshio format name; deduced from the extension if omitted.

    Returns:
        ``(mesh, report)``.

    Raises:
        MeshError: If the file is missing or unreadable, holds unsupported body cells, no quad
            or hexahedron cells, degenerate cells, a quad mesh off the plane z = 0, or a group
            facet that is not on the boundary.
    """
    p = Path(path)
    name = p.name
    raw = _read_meshio(p, file_format)
    blocks = list(raw.cells)
    if not blocks:
        raise MeshError(f"no cells in {name}: {_SUPPORTED}")
    body_dim = max(_dim_of(b) for b in blocks)
    if body_dim < 2:
        raise MeshError(f"no quad or hexahedron cells in {name}: {_SUPPORTED}")
    cell_type: CellType | None = None
    body_blocks: list[int] = []
    for k, block in enumerate(blocks):
        if _dim_of(block) != body_dim or len(block.data) == 0:
            continue
        ct = _BODY_TYPES.get(block.type)
        if ct is None or ct.dim != body_dim:
            raise MeshError(f"unsupported cell type {block.type!r} in {name}: {_SUPPORTED}")
        cell_type = ct
        body_blocks.append(k)
    if cell_type is None:
        raise MeshError(f"no quad or hexahedron cells in {name}: {_SUPPORTED}")

    points = np.asarray(raw.points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] < cell_type.dim:
        raise MeshError(
            f"{cell_type.value} mesh in {name} needs {cell_type.dim} coordinates per node, "
            f"got points of shape {points.shape}"
        )
    raw_cells = np.concatenate(
        [np.asarray(blocks[k].data, dtype=np.int64) for k in body_blocks], axis=0
    )
    if raw_cells.min() < 0 or raw_cells.max() >= points.shape[0]:
        raise MeshError(f"cell connectivity in {name} refers to nodes outside the mesh")

    used = np.unique(raw_cells)
    new_id = np.full(points.shape[0], -1, dtype=np.int64)
    new_id[used] = np.arange(used.size, dtype=np.int64)
    cells = new_id[raw_cells]
    nodes = points[used]

    dropped_z = False
    if nodes.shape[1] > cell_type.dim:
        extra = nodes[:, cell_type.dim :]
        inplane = nodes[:, : cell_type.dim]
        extent = float(np.max(inplane.max(axis=0) - inplane.min(axis=0))) if nodes.size else 0.0
        if np.any(np.abs(extra) > _PLANAR_RTOL * extent):
            raise MeshError(
                f"{cell_type.value} mesh in {name} does not lie in the plane z = 0 "
                f"(max |z| = {float(np.max(np.abs(extra))):.6g}); emcontact reads 2D meshes only"
            )
        nodes = inplane
        dropped_z = True

    cells, flipped = orient_cells(nodes, cells, cell_type)
    if flipped.size:
        logger.warning(
            "%s: re-oriented %d of %d negatively oriented cells", name, flipped.size, len(cells)
        )
    n_unused = int(points.shape[0] - used.size)
    if n_unused:
        logger.info("%s: dropped %d nodes not used by any cell", name, n_unused)

    boundary = boundary_facets(cells, cell_type)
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
            if block.type == facet_type and _dim_of(block) == body_dim - 1:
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
            elif _dim_of(block) < body_dim and block.type != "vertex":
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

    mesh = Mesh(
        nodes=nodes,
        cells=cells,
        cell_type=cell_type,
        node_sets=node_sets,
        facet_sets=facet_sets,
    )
    report = MeshImportReport(
        n_reoriented=int(flipped.size),
        n_unused_nodes=n_unused,
        dropped_z=dropped_z,
        ignored_cell_types=tuple(sorted(ignored)),
    )
    return mesh, report


def read_mesh(path: str | os.PathLike[str], file_format: str | None = None) -> Mesh:
    """Read a quad (2D) or hexahedron (3D) mesh file through meshio.

    Negatively oriented cells are re-oriented (with a logged warning); see
    :func:`read_mesh_with_report` for the details and the errors raised.

    Args:
        path: The file.
        file_format: meshio format name; deduced from the extension if omitted.

    Returns:
        The mesh, with node and facet sets from the file's named groups.
    """
    mesh, _ = read_mesh_with_report(path, file_format)
    return mesh


def _format_for(path: Path, file_format: str | None) -> str | None:
    if file_format is not None:
        return file_format
    if path.suffix.lower() == ".msh":
        return "gmsh22"
    return None


def write_mesh(path: str | os.PathLike[str], mesh: Mesh, file_format: str | None = None) -> None:
    """Write a mesh and its named sets through meshio.

    Each facet set becomes a block of ``line`` (2D) or ``quad`` (3D) cells; a node set that
    is not just the nodes of the facet set of the same name becomes a block of ``vertex``
    cells. In gmsh files (``.msh``, written as MSH 2.2 unless ``file_format`` says otherwise)
    the sets are physical groups; in other formats each set is an integer cell data array
    ``set:<name>`` (1 on the set's cells). 2D meshes are written with a zero z column.

    Args:
        path: The file; its extension selects the format unless ``file_format`` is given.
        mesh: The mesh.
        file_format: meshio format name.

    Raises:
        MeshError: If meshio cannot write the file.
    """
    p = Path(path)
    fmt = _format_for(p, file_format)
    gmsh = fmt in _GMSH_FORMATS
    points: FloatArray = np.zeros((mesh.n_nodes, 3), dtype=np.float64)
    points[:, : mesh.dim] = mesh.nodes
    body_type = "quad" if mesh.cell_type is CellType.QUAD4 else "hexahedron"
    facet_type = _FACET_TYPE[mesh.cell_type]
    cells: list[tuple[str, IntArray]] = [(body_type, np.asarray(mesh.cells))]
    owner: list[str | None] = [None]
    names = list(dict.fromkeys([*mesh.facet_sets.keys(), *mesh.node_sets.keys()]))
    for set_name in names:
        facets = mesh.facet_sets.get(set_name)
        ids = mesh.node_sets.get(set_name)
        if facets is not None and facets.shape[0]:
            cells.append((facet_type, np.asarray(facets)))
            owner.append(set_name)
            if ids is not None and not np.array_equal(ids, np.unique(facets)):
                if gmsh:
                    logger.warning(
                        "%s: node set %r differs from the nodes of facet set %r; "
                        "gmsh physical groups keep the facet set only",
                        p.name,
                        set_name,
                        set_name,
                    )
                else:
                    cells.append(("vertex", np.asarray(ids).reshape(-1, 1)))
                    owner.append(set_name)
        elif ids is not None and ids.size:
            cells.append(("vertex", np.asarray(ids).reshape(-1, 1)))
            owner.append(set_name)

    cell_data: dict[str, list[IntArray]] = {}
    field_data: dict[str, IntArray] = {}
    if gmsh:
        tags = {n: i + 1 for i, n in enumerate(dict.fromkeys(o for o in owner if o))}
        dims = {"vertex": 0, "line": 1, "quad": 2, "hexahedron": 3}
        cell_data["gmsh:physical"] = [
            np.full(len(c), tags[o] if o else 0, dtype=np.int64)
            for (_, c), o in zip(cells, owner, strict=True)
        ]
        cell_data["gmsh:geometrical"] = [
            np.full(len(c), k + 1, dtype=np.int64) for k, (_, c) in enumerate(cells)
        ]
        for (ctype, _), o in zip(cells, owner, strict=True):
            if o:
                field_data[o] = np.array([tags[o], dims[ctype]], dtype=np.int64)
    else:
        for o_name in dict.fromkeys(o for o in owner if o):
            cell_data[_SET_PREFIX + o_name] = [
                np.full(len(c), 1 if o == o_name else 0, dtype=np.int64)
                for (_, c), o in zip(cells, owner, strict=True)
            ]
    out = meshio.Mesh(points, cells, cell_data=cell_data, field_data=field_data)
    try:
        meshio.write(p, out, file_format=fmt)
    except Exception as exc:  # meshio raises many exception types
        raise MeshError(f"cannot write mesh file {p}: {type(exc).__name__}: {exc}") from exc


__all__ = ["MeshImportReport", "read_mesh", "read_mesh_with_report", "write_mesh"]
