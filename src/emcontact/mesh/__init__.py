"""Meshes: the Mesh value, structured generators, topology and file import."""

from emcontact.mesh.generate import box, hollow_torus, rectangle, ring
from emcontact.mesh.io import MeshImportReport, read_mesh, read_mesh_with_report, write_mesh
from emcontact.mesh.mesh import CellType, Mesh
from emcontact.mesh.topology import (
    boundary_facet_cells,
    boundary_facets,
    boundary_facets_in_node_set,
    cell_jacobian_determinants,
    check_cells,
    facet_normals,
    facets_in_node_set,
    local_facet_nodes,
    match_facets,
    orient_cells,
)

__all__ = [
    "CellType",
    "Mesh",
    "MeshImportReport",
    "boundary_facet_cells",
    "boundary_facets",
    "boundary_facets_in_node_set",
    "box",
    "cell_jacobian_determinants",
    "check_cells",
    "facet_normals",
    "facets_in_node_set",
    "hollow_torus",
    "local_facet_nodes",
    "match_facets",
    "orient_cells",
    "read_mesh",
    "read_mesh_with_report",
    "rectangle",
    "ring",
    "write_mesh",
]
