"""Boundary topology, facet normals and cell-orientation checks.

All functions follow the conventions of :mod:`emcontact.mesh.mesh`: ``quad4`` cells are
counter-clockwise, ``hex8`` cells are in VTK order, and facets are returned outward oriented
(2D: the body lies to the left of the edge ``a -> b``; 3D: the face nodes run counter-clockwise
seen from outside, so ``(x_1 - x_0) x (x_3 - x_0)`` points outward).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from emcontact._typing import FloatArray, IntArray
from emcontact.errors import MeshError
from emcontact.mesh.mesh import CellType, Mesh

# Local facet tables. Each row lists the cell-local node indices of one facet in its outward
# orientation for a positively oriented cell.
_QUAD4_FACETS = np.array([[0, 1], [1, 2], [2, 3], [3, 0]], dtype=np.int64)
_HEX8_FACETS = np.array(
    [
        [0, 4, 7, 3],  # xi = -1
        [1, 2, 6, 5],  # xi = +1
        [0, 1, 5, 4],  # eta = -1
        [3, 7, 6, 2],  # eta = +1
        [0, 3, 2, 1],  # zeta = -1
        [4, 5, 6, 7],  # zeta = +1
    ],
    dtype=np.int64,
)
# Node permutation that reverses the orientation of a cell (mirror in the reference element).
_QUAD4_FLIP = np.array([0, 3, 2, 1], dtype=np.int64)
_HEX8_FLIP = np.array([4, 5, 6, 7, 0, 1, 2, 3], dtype=np.int64)

#: Cells whose |det J| is below this fraction of (cell extent)^dim count as degenerate.
DEGENERATE_RTOL = 1e-12


def local_facet_nodes(cell_type: CellType) -> IntArray:
    """Cell-local node indices of each facet, outward oriented.

    Args:
        cell_type: The cell type.

    Returns:
        *Shape:* ``(n_local_facets, n_facet_nodes)``: 4 x 2 for ``quad4``, 6 x 4 for ``hex8``
        (faces xi = -1, xi = +1, eta = -1, eta = +1, zeta = -1, zeta = +1).
    """
    table = _QUAD4_FACETS if CellType(cell_type) is CellType.QUAD4 else _HEX8_FACETS
    return table.copy()


def _as_cells(cells: ArrayLike, cell_type: CellType) -> IntArray:
    arr = np.asarray(cells, dtype=np.int64)
    nn = CellType(cell_type).n_cell_nodes
    if arr.ndim != 2 or arr.shape[1] != nn:
        raise MeshError(
            f"cells of type {CellType(cell_type).value} must have shape (n_cells, {nn}), "
            f"got {arr.shape}"
        )
    return arr


def _all_facets(cells: IntArray, cell_type: CellType) -> IntArray:
    """All cell facets, *shape* ``(n_cells, n_local_facets, n_facet_nodes)``."""
    table = local_facet_nodes(cell_type)
    return cells[:, table]


def boundary_facet_cells(cells: ArrayLike, cell_type: CellType) -> tuple[IntArray, IntArray]:
    """Owning cell and local facet index of every boundary facet.

    A boundary facet is a facet that belongs to exactly one cell. The result is ordered by
    cell id, then by local facet index.

    Args:
        cells: Connectivity. *Shape:* ``(n_cells, n_cell_nodes)``.
        cell_type: The cell type.

    Returns:
        ``(cell_ids, local_facets)``, each *shape* ``(n_boundary_facets,)``.

    Raises:
        MeshError: If a facet is shared by more than two cells (non-manifold mesh).
    """
    ct = CellType(cell_type)
    arr = _as_cells(cells, ct)
    n_local = local_facet_nodes(ct).shape[0]
    if arr.shape[0] == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty.copy()
    facets = _all_facets(arr, ct).reshape(-1, ct.n_facet_nodes)
    keys = np.sort(facets, axis=1)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    if np.any(counts > 2):
        bad = np.flatnonzero(counts[inverse] > 2)
        first = facets[bad[0]]
        raise MeshError(
            f"non-manifold mesh: the facet with nodes {tuple(int(i) for i in first)} "
            f"is shared by {int(counts[inverse[bad[0]]])} cells"
        )
    flat = np.flatnonzero(counts[inverse] == 1).astype(np.int64)
    return flat // n_local, flat % n_local


def boundary_facets(cells: ArrayLike, cell_type: CellType) -> IntArray:
    """Outward-oriented facets that belong to exactly one cell.

    Args:
        cells: Connectivity (positively oriented cells). *Shape:* ``(n_cells, n_cell_nodes)``.
        cell_type: The cell type.

    Returns:
        *Shape:* ``(n_boundary_facets, n_facet_nodes)``, ordered by owning cell, then local
        facet index.
    """
    ct = CellType(cell_type)
    arr = _as_cells(cells, ct)
    cell_ids, local = boundary_facet_cells(arr, ct)
    table = local_facet_nodes(ct)
    return arr[cell_ids[:, None], table[local]].astype(np.int64)


def match_facets(reference: ArrayLike, facets: ArrayLike) -> IntArray:
    """Index of each facet in ``reference``, irrespective of node order.

    Args:
        reference: Facets to search. *Shape:* ``(n_ref, n_facet_nodes)``; rows must be unique
            as node sets.
        facets: Facets to look up. *Shape:* ``(n, n_facet_nodes)``.

    Returns:
        *Shape:* ``(n,)``: the row of ``reference`` with the same nodes, or -1 if none.
    """
    ref = np.sort(np.asarray(reference, dtype=np.int64), axis=1)
    fac = np.sort(np.asarray(facets, dtype=np.int64), axis=1)
    if fac.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    if ref.shape[0] == 0:
        return np.full(fac.shape[0], -1, dtype=np.int64)
    if ref.shape[1] != fac.shape[1]:
        raise MeshError(
            f"facets with {fac.shape[1]} nodes cannot match facets with {ref.shape[1]} nodes"
        )
    both = np.vstack([ref, fac])
    _, inverse = np.unique(both, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    lookup = np.full(both.shape[0], -1, dtype=np.int64)
    lookup[inverse[: ref.shape[0]]] = np.arange(ref.shape[0], dtype=np.int64)
    return lookup[inverse[ref.shape[0] :]]


def facets_in_node_set(facets: ArrayLike, node_set: ArrayLike) -> IntArray:
    """Facets whose nodes all lie in a node set (orientation kept).

    Args:
        facets: Facets. *Shape:* ``(n_facets, n_facet_nodes)``.
        node_set: Node indices. *Shape:* ``(n_set_nodes,)``.

    Returns:
        The selected rows of ``facets``. *Shape:* ``(n_selected, n_facet_nodes)``.
    """
    fac = np.asarray(facets, dtype=np.int64)
    ids = np.asarray(node_set, dtype=np.int64).reshape(-1)
    if fac.ndim != 2:
        raise MeshError(f"facets must be a 2D array, got shape {fac.shape}")
    mask = np.isin(fac, ids).all(axis=1)
    return fac[mask]


def boundary_facets_in_node_set(
    cells: ArrayLike, cell_type: CellType, node_set: ArrayLike
) -> IntArray:
    """Outward-oriented boundary facets whose nodes all lie in ``node_set``."""
    return facets_in_node_set(boundary_facets(cells, cell_type), node_set)


def facet_normals(nodes: ArrayLike, facets: ArrayLike) -> FloatArray:
    """Unit outward normals of outward-oriented facets.

    In 2D the normal of the edge ``a -> b`` is ``(t_y, -t_x) / |t|`` with ``t = x_b - x_a``.
    In 3D it is the normal of the bilinear face at its centre,
    ``(x_2 - x_0) x (x_3 - x_1)`` normalised.

    Args:
        nodes: Coordinates. *Shape:* ``(n_nodes, dim)``.
        facets: Facets. *Shape:* ``(n_facets, 2)`` in 2D or ``(n_facets, 4)`` in 3D.

    Returns:
        *Shape:* ``(n_facets, dim)``.

    Raises:
        MeshError: On a zero-length edge or a zero-area face, or mismatching shapes.
    """
    x = np.asarray(nodes, dtype=np.float64)
    fac = np.asarray(facets, dtype=np.int64)
    if x.ndim != 2 or x.shape[1] not in (2, 3):
        raise MeshError(f"nodes must have shape (n_nodes, 2) or (n_nodes, 3), got {x.shape}")
    dim = x.shape[1]
    n_fn = 2 if dim == 2 else 4
    if fac.ndim != 2 or fac.shape[1] != n_fn:
        raise MeshError(f"facets of a {dim}D mesh must have shape (n, {n_fn}), got {fac.shape}")
    if fac.shape[0] == 0:
        return np.zeros((0, dim), dtype=np.float64)
    xf = x[fac]
    if dim == 2:
        t = xf[:, 1] - xf[:, 0]
        n = np.stack([t[:, 1], -t[:, 0]], axis=1)
    else:
        n = np.cross(xf[:, 2] - xf[:, 0], xf[:, 3] - xf[:, 1])
    length = np.linalg.norm(n, axis=1)
    bad = np.flatnonzero(~(length > 0.0))
    if bad.size:
        raise MeshError(
            f"{bad.size} degenerate facet(s) (zero length or area); first: facet {int(bad[0])} "
            f"with nodes {tuple(int(i) for i in fac[bad[0]])}"
        )
    out: FloatArray = n / length[:, None]
    return out


def gauss_points(cell_type: CellType) -> tuple[FloatArray, FloatArray]:
    """The 2x2 (quad4) or 2x2x2 (hex8) Gauss rule of :func:`emcontact.elements.reference.cell_rule`.

    Returns:
        ``(points, weights)`` with *shapes* ``(n_qp, dim)`` and ``(n_qp,)``.
    """
    from emcontact.elements.reference import cell_rule  # elements import the mesh package

    rule = cell_rule(CellType(cell_type))
    return rule.points, rule.weights


def cell_jacobian_determinants(
    nodes: ArrayLike, cells: ArrayLike, cell_type: CellType
) -> FloatArray:
    """Jacobian determinants of the reference-to-physical map at the 2x2 / 2x2x2 Gauss points.

    Args:
        nodes: Coordinates. *Shape:* ``(n_nodes, dim)``.
        cells: Connectivity. *Shape:* ``(n_cells, n_cell_nodes)``.
        cell_type: The cell type.

    Returns:
        *Shape:* ``(n_cells, n_qp)`` with ``n_qp`` = 4 (quad4) or 8 (hex8). The Gauss weights
        are 1, so ``det.sum(axis=1)`` is the cell area or volume.
    """
    ct = CellType(cell_type)
    x = np.asarray(nodes, dtype=np.float64)
    arr = _as_cells(cells, ct)
    if x.ndim != 2 or x.shape[1] != ct.dim:
        raise MeshError(f"nodes must have shape (n_nodes, {ct.dim}), got {x.shape}")
    from emcontact.elements.reference import cell_rule  # elements import the mesh package

    rule = cell_rule(ct)
    xc = x[arr]  # (n_cells, n_nodes, dim)
    jac = np.einsum("cad,qai->cqdi", xc, rule.gradients)
    n_qp = rule.points.shape[0]
    det: FloatArray = np.linalg.det(jac) if arr.shape[0] else np.zeros((0, n_qp))
    return det


def _cell_scale(nodes: FloatArray, cells: IntArray, dim: int) -> FloatArray:
    xc = nodes[cells]
    extent = np.max(xc.max(axis=1) - xc.min(axis=1), axis=1)
    scale: FloatArray = extent**dim
    return scale


def _format_ids(ids: IntArray, limit: int = 10) -> str:
    shown = ", ".join(str(int(i)) for i in ids[:limit])
    return f"[{shown}{', ...' if ids.size > limit else ''}]"


def invalid_cells(nodes: ArrayLike, cells: ArrayLike, cell_type: CellType) -> IntArray:
    """Ids of cells with det J <= 0 (inverted or degenerate) at some Gauss point.

    Determinants below ``DEGENERATE_RTOL * extent**dim`` (extent: the largest side of the
    cell's bounding box) count as zero.
    """
    ct = CellType(cell_type)
    x = np.asarray(nodes, dtype=np.float64)
    arr = _as_cells(cells, ct)
    det = cell_jacobian_determinants(x, arr, ct)
    if arr.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    tol = DEGENERATE_RTOL * _cell_scale(x, arr, ct.dim)
    bad = np.any(det <= tol[:, None], axis=1)
    return np.flatnonzero(bad).astype(np.int64)


def check_cells(mesh: Mesh) -> None:
    """Check that every cell of ``mesh`` is positively oriented and not degenerate.

    Raises:
        MeshError: Naming up to 10 bad cell ids and the count if det J <= 0 at a Gauss point.
    """
    bad = invalid_cells(mesh.nodes, mesh.cells, mesh.cell_type)
    if bad.size:
        raise MeshError(
            f"{bad.size} of {mesh.n_cells} cells have det J <= 0 (inverted or degenerate): "
            f"cells {_format_ids(bad)}"
        )


def repeated_node_cells(cells: ArrayLike) -> IntArray:
    """Ids of cells that list a node more than once (collapsed cells).

    Such a cell can have det J > 0 at every Gauss point (a quad collapsed to a triangle), so
    the determinant checks alone do not find it.

    Args:
        cells: Connectivity. *Shape:* ``(n_cells, n_cell_nodes)``.

    Returns:
        *Shape:* ``(n_bad,)``, ascending.
    """
    arr = np.asarray(cells, dtype=np.int64)
    if arr.ndim != 2 or arr.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    srt = np.sort(arr, axis=1)
    return np.flatnonzero(np.any(srt[:, 1:] == srt[:, :-1], axis=1)).astype(np.int64)


def _corner_determinants(nodes: FloatArray, cells: IntArray, ct: CellType) -> FloatArray:
    """Jacobian determinants at the reference corners, *shape* ``(n_cells, n_cell_nodes)``."""
    from emcontact.elements.reference import (  # elements import the mesh package
        HEX8_CORNERS,
        QUAD4_CORNERS,
        multilinear_shape,
    )

    corners = QUAD4_CORNERS if ct is CellType.QUAD4 else HEX8_CORNERS
    _, grads = multilinear_shape(corners, corners)
    jac = np.einsum("cad,qai->cqdi", nodes[cells], grads)
    det: FloatArray = np.linalg.det(jac)
    return det


def orient_cells(
    nodes: ArrayLike, cells: ArrayLike, cell_type: CellType
) -> tuple[IntArray, IntArray]:
    """Re-order the nodes of negatively oriented cells so that every det J is positive.

    det J is evaluated at the Gauss points and at the corners of each cell. A cell is
    negatively oriented when it is negative at all of them; reversing the node order then
    makes it positive everywhere. For a quad4 cell det J is linear in the reference
    coordinates, so the corners decide its sign everywhere; a non-convex (arrow-head) quad
    has a non-positive corner even where its Gauss points are fine.

    Args:
        nodes: Coordinates. *Shape:* ``(n_nodes, dim)``.
        cells: Connectivity. *Shape:* ``(n_cells, n_cell_nodes)``.
        cell_type: The cell type.

    Returns:
        ``(oriented_cells, flipped_ids)``: the repaired connectivity (a new array) and the ids
        of the cells that were reversed.

    Raises:
        MeshError: Naming up to 10 cell ids and the count, for cells that list a node twice,
            and for degenerate cells: det J below ``DEGENERATE_RTOL * extent**dim`` in
            magnitude, or of both signs, at the Gauss points and corners (zero or near-zero
            area or volume, bow-tie or twisted cells). Reversing the node order cannot repair
            these.
    """
    ct = CellType(cell_type)
    x = np.asarray(nodes, dtype=np.float64)
    arr = _as_cells(cells, ct).copy()
    if arr.shape[0] == 0:
        return arr, np.zeros(0, dtype=np.int64)
    repeated = repeated_node_cells(arr)
    if repeated.size:
        raise MeshError(
            f"{repeated.size} of {arr.shape[0]} cells list a node more than once (collapsed "
            f"cells): cells {_format_ids(repeated)}"
        )
    det = np.concatenate(
        [cell_jacobian_determinants(x, arr, ct), _corner_determinants(x, arr, ct)], axis=1
    )
    tol = DEGENERATE_RTOL * _cell_scale(x, arr, ct.dim)
    positive = np.all(det > tol[:, None], axis=1)
    negative = np.all(det < -tol[:, None], axis=1)
    degenerate = np.flatnonzero(~(positive | negative)).astype(np.int64)
    if degenerate.size:
        raise MeshError(
            f"{degenerate.size} of {arr.shape[0]} cells are degenerate (det J vanishes or "
            f"changes sign inside the cell): cells {_format_ids(degenerate)}"
        )
    flipped = np.flatnonzero(negative).astype(np.int64)
    if flipped.size:
        perm = _QUAD4_FLIP if ct is CellType.QUAD4 else _HEX8_FLIP
        arr[flipped] = arr[flipped][:, perm]
    return arr, flipped


__all__ = [
    "DEGENERATE_RTOL",
    "boundary_facet_cells",
    "boundary_facets",
    "boundary_facets_in_node_set",
    "cell_jacobian_determinants",
    "check_cells",
    "facet_normals",
    "facets_in_node_set",
    "gauss_points",
    "invalid_cells",
    "local_facet_nodes",
    "match_facets",
    "orient_cells",
    "repeated_node_cells",
]
