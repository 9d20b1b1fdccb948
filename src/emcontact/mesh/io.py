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
from emcontact.mesh.abaqus import has_include, prepare_abaqus
from emcontact.mesh.file_sets import SET_PREFIX, cell_dim, named_sets
from emcontact.mesh.mesh import CellType, Mesh
from emcontact.mesh.topology import (
    orient_cells,
)

logger = logging.getLogger(__name__)

_BODY_TYPES: Mapping[str, CellType] = {"quad": CellType.QUAD4, "hexahedron": CellType.HEX8}
_FACET_TYPE: Mapping[CellType, str] = {CellType.QUAD4: "line", CellType.HEX8: "quad"}
_SUPPORTED = "emcontact supports quad (2D) and hexahedron (3D)"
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
        n_duplicate_cells: Body cells dropped because an earlier cell has the same nodes
            (gmsh MSH 2.2 stores an element once per physical group it belongs to).
    """

    n_reoriented: int
    n_unused_nodes: int
    dropped_z: bool
    ignored_cell_types: tuple[str, ...]
    n_duplicate_cells: int = 0


def _read_meshio(path: Path, file_format: str | None) -> Any:
    if not path.exists():
        raise MeshError(f"mesh file not found: {path}")
    if not path.is_file():
        raise MeshError(f"mesh path is not a file: {path}")
    source: Path | io.StringIO = path
    fmt = file_format
    if file_format == "abaqus" or (file_format is None and path.suffix.lower() == ".inp"):
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise MeshError(f"cannot read mesh file {path}: {type(exc).__name__}: {exc}") from exc
        if not has_include(text):  # meshio resolves *INCLUDE against the file's folder
            source, fmt = io.StringIO(prepare_abaqus(text, path.name)), "abaqus"
    noise = io.StringIO()  # meshio prints its own complaints; the MeshError below says it once
    try:
        with contextlib.redirect_stdout(noise), contextlib.redirect_stderr(noise):
            return meshio.read(source, file_format=fmt)
    except SystemExit as exc:  # meshio exits when no candidate format can read the file
        fmt = f" as {file_format}" if file_format else ""
        raise MeshError(f"cannot read mesh file {path}{fmt}: not a valid mesh file") from exc
    except KeyError as exc:
        if fmt != "abaqus":
            raise MeshError(f"cannot read mesh file {path}: KeyError: {exc}") from exc
        node = exc.args[0] if exc.args else "?"
        raise MeshError(
            f"cannot read mesh file {path}: node {node} is used but not defined under *NODE"
        ) from exc
    except Exception as exc:  # meshio raises many exception types on bad input
        raise MeshError(f"cannot read mesh file {path}: {type(exc).__name__}: {exc}") from exc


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
    body_dim = max(cell_dim(b) for b in blocks)
    if body_dim < 2:
        raise MeshError(f"no quad or hexahedron cells in {name}: {_SUPPORTED}")
    cell_type: CellType | None = None
    body_blocks: list[int] = []
    for k, block in enumerate(blocks):
        if cell_dim(block) != body_dim or len(block.data) == 0:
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
    not_finite = np.flatnonzero(~np.isfinite(nodes).all(axis=1))
    if not_finite.size:
        node = int(used[not_finite[0]])
        raise MeshError(
            f"{not_finite.size} node(s) in {name} have non-finite coordinates, "
            f"e.g. node {node} at {points[node].tolist()}"
        )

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

    try:
        cells, flipped = orient_cells(nodes, cells, cell_type)
    except MeshError as exc:
        kind = "quad" if cell_type is CellType.QUAD4 else "hexahedron"
        raise MeshError(
            f"{name}: {exc} (ids count the file's {kind} cells from 0, in file order)"
        ) from exc
    if flipped.size:
        logger.warning(
            "%s: re-oriented %d of %d negatively oriented cells", name, flipped.size, len(cells)
        )
    _, keep = np.unique(np.sort(cells, axis=1), axis=0, return_index=True)
    n_duplicates = int(cells.shape[0] - keep.size)
    if n_duplicates:
        cells = cells[np.sort(keep)]
        logger.info("%s: dropped %d cells that repeat an earlier cell", name, n_duplicates)
    n_unused = int(points.shape[0] - used.size)
    if n_unused:
        logger.info("%s: dropped %d nodes not used by any cell", name, n_unused)

    node_sets, facet_sets, ignored = named_sets(raw, new_id, cells, cell_type, name)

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
        ignored_cell_types=ignored,
        n_duplicate_cells=n_duplicates,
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
            cell_data[SET_PREFIX + o_name] = [
                np.full(len(c), 1 if o == o_name else 0, dtype=np.int64)
                for (_, c), o in zip(cells, owner, strict=True)
            ]
    out = meshio.Mesh(points, cells, cell_data=cell_data, field_data=field_data)
    try:
        meshio.write(p, out, file_format=fmt)
    except Exception as exc:  # meshio raises many exception types
        raise MeshError(f"cannot write mesh file {p}: {type(exc).__name__}: {exc}") from exc


__all__ = ["MeshImportReport", "read_mesh", "read_mesh_with_report", "write_mesh"]
