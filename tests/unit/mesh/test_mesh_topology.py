import numpy as np
import pytest

from emcontact.errors import MeshError
from emcontact.mesh.mesh import CellType, Mesh
from emcontact.mesh.topology import (
    boundary_facet_cells,
    boundary_facets,
    boundary_facets_in_node_set,
    cell_jacobian_determinants,
    check_cells,
    facet_normals,
    facets_in_node_set,
    gauss_points,
    invalid_cells,
    local_facet_nodes,
    match_facets,
    orient_cells,
)

UNIT_SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
UNIT_CUBE = np.array(
    [
        [0, 0, 0],
        [1, 0, 0],
        [1, 1, 0],
        [0, 1, 0],
        [0, 0, 1],
        [1, 0, 1],
        [1, 1, 1],
        [0, 1, 1],
    ],
    dtype=float,
)


def test_local_facets_of_unit_square_are_outward():
    facets = local_facet_nodes(CellType.QUAD4)
    normals = facet_normals(UNIT_SQUARE, facets)
    np.testing.assert_allclose(normals, [[0, -1], [1, 0], [0, 1], [-1, 0]], atol=1e-15)


def test_local_faces_of_unit_cube_are_outward_in_vtk_order():
    faces = local_facet_nodes(CellType.HEX8)
    expected = [[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1]]
    np.testing.assert_allclose(facet_normals(UNIT_CUBE, faces), expected, atol=1e-15)
    # the convention (x1 - x0) x (x3 - x0) agrees with the centre normal
    x = UNIT_CUBE[faces]
    corner = np.cross(x[:, 1] - x[:, 0], x[:, 3] - x[:, 0])
    np.testing.assert_allclose(corner, expected, atol=1e-15)


def test_boundary_of_two_quads_excludes_shared_edge():
    cells = np.array([[0, 1, 4, 3], [1, 2, 5, 4]])
    b = boundary_facets(cells, CellType.QUAD4)
    assert b.shape == (6, 2)
    keys = {tuple(sorted(f)) for f in b.tolist()}
    assert (1, 4) not in keys
    cell_ids, local = boundary_facet_cells(cells, CellType.QUAD4)
    np.testing.assert_array_equal(cell_ids, [0, 0, 0, 1, 1, 1])
    np.testing.assert_array_equal(local, [0, 2, 3, 0, 1, 2])
    table = local_facet_nodes(CellType.QUAD4)
    np.testing.assert_array_equal(b, cells[cell_ids[:, None], table[local]])


def test_boundary_of_single_hex_is_its_six_faces():
    cells = np.arange(8)[None, :]
    b = boundary_facets(cells, CellType.HEX8)
    np.testing.assert_array_equal(b, local_facet_nodes(CellType.HEX8))


def test_boundary_of_empty_cells():
    b = boundary_facets(np.zeros((0, 4), dtype=np.int64), CellType.QUAD4)
    assert b.shape == (0, 2)


def test_non_manifold_edge_is_rejected():
    cells = np.array([[0, 1, 2, 3], [1, 0, 4, 5], [0, 1, 6, 7]])
    with pytest.raises(MeshError, match="non-manifold"):
        boundary_facets(cells, CellType.QUAD4)


def test_wrong_cell_shape_is_rejected():
    with pytest.raises(MeshError, match="shape"):
        boundary_facets(np.zeros((2, 3), dtype=np.int64), CellType.QUAD4)


def test_facet_normals_2d_and_degenerate():
    nodes = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 3.0]])
    n = facet_normals(nodes, np.array([[0, 1], [1, 2]]))
    np.testing.assert_allclose(n, [[0, -1], [1, 0]])
    with pytest.raises(MeshError, match="degenerate facet"):
        facet_normals(nodes, np.array([[0, 0]]))


def test_facet_normal_of_warped_face_is_centre_normal():
    nodes = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0.2], [0, 1, 0]], dtype=float)
    n = facet_normals(nodes, np.array([[0, 1, 2, 3]]))
    xi_deriv = 0.25 * ((nodes[1] - nodes[0]) + (nodes[2] - nodes[3])) * 2
    eta_deriv = 0.25 * ((nodes[3] - nodes[0]) + (nodes[2] - nodes[1])) * 2
    expected = np.cross(xi_deriv, eta_deriv)
    np.testing.assert_allclose(n[0], expected / np.linalg.norm(expected))


def test_jacobian_determinants_of_affine_cells():
    a = np.array([[2.0, 0.5], [0.0, 3.0]])
    det = cell_jacobian_determinants(UNIT_SQUARE @ a.T, np.arange(4)[None], CellType.QUAD4)
    np.testing.assert_allclose(det, np.full((1, 4), np.linalg.det(a) / 4))
    b = np.array([[1.0, 0.2, 0.0], [0.0, 2.0, 0.1], [0.3, 0.0, 1.5]])
    det3 = cell_jacobian_determinants(UNIT_CUBE @ b.T, np.arange(8)[None], CellType.HEX8)
    np.testing.assert_allclose(det3, np.full((1, 8), np.linalg.det(b) / 8))
    _, w = gauss_points(CellType.HEX8)
    assert w.shape == (8,)


def _strip(n: int) -> tuple[np.ndarray, np.ndarray]:
    x, y = np.meshgrid(np.arange(n + 1.0), [0.0, 1.0])
    nodes = np.stack([x.ravel(), y.ravel()], axis=1)
    cells = np.array([[i, i + 1, n + 2 + i, n + 1 + i] for i in range(n)])
    return nodes, cells


def test_check_cells_names_inverted_cells_and_count():
    nodes, cells = _strip(15)
    bad = [1, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 14]
    cells[bad] = cells[bad][:, ::-1]
    mesh = Mesh(nodes, cells, CellType.QUAD4)
    with pytest.raises(MeshError) as info:
        check_cells(mesh)
    msg = str(info.value)
    assert "12 of 15 cells" in msg
    assert "[1, 3, 4, 5, 6, 7, 8, 9, 10, 11, ...]" in msg
    np.testing.assert_array_equal(invalid_cells(nodes, cells, CellType.QUAD4), bad)


def test_check_cells_accepts_good_mesh():
    nodes, cells = _strip(3)
    check_cells(Mesh(nodes, cells, CellType.QUAD4))


def test_check_cells_rejects_degenerate_cell():
    nodes = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])
    mesh = Mesh(nodes, np.array([[0, 1, 2, 3]]), CellType.QUAD4)
    with pytest.raises(MeshError, match=r"cells \[0\]"):
        check_cells(mesh)


def test_orient_cells_flips_quads_and_hexes():
    nodes, cells = _strip(4)
    flipped_in = cells.copy()
    flipped_in[[0, 2]] = flipped_in[[0, 2]][:, ::-1]
    out, flipped = orient_cells(nodes, flipped_in, CellType.QUAD4)
    np.testing.assert_array_equal(flipped, [0, 2])
    assert np.all(cell_jacobian_determinants(nodes, out, CellType.QUAD4) > 0)
    assert invalid_cells(nodes, out, CellType.QUAD4).size == 0

    hexes = np.array([[4, 5, 6, 7, 0, 1, 2, 3]])
    out3, flipped3 = orient_cells(UNIT_CUBE, hexes, CellType.HEX8)
    np.testing.assert_array_equal(flipped3, [0])
    assert np.all(cell_jacobian_determinants(UNIT_CUBE, out3, CellType.HEX8) > 0)


def test_orient_cells_rejects_bow_tie():
    nodes = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    with pytest.raises(MeshError, match="degenerate"):
        orient_cells(nodes, np.array([[0, 1, 2, 3]]), CellType.QUAD4)


def test_match_facets_and_node_set_selection():
    ref = np.array([[0, 1], [1, 2], [2, 3]])
    np.testing.assert_array_equal(match_facets(ref, [[2, 1], [3, 0], [3, 2]]), [1, -1, 2])
    assert match_facets(ref, np.zeros((0, 2))).shape == (0,)
    sel = facets_in_node_set(ref, [1, 2, 3])
    np.testing.assert_array_equal(sel, [[1, 2], [2, 3]])
    _, cells = _strip(2)
    bottom = boundary_facets_in_node_set(cells, CellType.QUAD4, [0, 1, 2])
    np.testing.assert_array_equal(bottom, [[0, 1], [1, 2]])
