import logging
from pathlib import Path

import meshio
import numpy as np
import pytest

from emcontact.errors import MeshError
from emcontact.mesh.generate import box, hollow_torus, rectangle, ring
from emcontact.mesh.io import read_mesh, read_mesh_with_report, write_mesh
from emcontact.mesh.mesh import CellType, Mesh
from emcontact.mesh.topology import cell_jacobian_determinants, check_cells, facet_normals

# A 2 x 1 quad mesh in gmsh 4.1 ASCII format: physical curve "left" (stored with the edge
# reversed, i.e. inward), physical curve "bottom", physical point "corner" and physical surface
# "body". Node 7 is an unused geometry point.
GMSH41 = """$MeshFormat
4.1 0 8
$EndMeshFormat
$PhysicalNames
4
0 4 "corner"
1 1 "left"
1 3 "bottom"
2 2 "body"
$EndPhysicalNames
$Entities
1 2 1 0
1 2.0 1.0 0 1 4
1 0 0 0 0 1 0 1 1 0
2 0 0 0 2 0 0 1 3 0
1 0 0 0 2 1 0 1 2 0
$EndEntities
$Nodes
2 7 1 7
0 1 0 1
7
5 5 0
2 1 0 6
1
2
3
4
5
6
0 0 0
1 0 0
2 0 0
0 1 0
1 1 0
2 1 0
$EndNodes
$Elements
4 6 1 6
0 1 15 1
6 6
1 1 1 1
1 1 4
1 2 1 2
2 1 2
3 2 3
2 1 3 2
4 1 2 5 4
5 2 3 6 5
$EndElements
"""


def _same_mesh(a: Mesh, b: Mesh) -> None:
    assert a.cell_type is b.cell_type
    np.testing.assert_allclose(a.nodes, b.nodes, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(a.cells, b.cells)
    assert set(a.node_sets) == set(b.node_sets)
    assert set(a.facet_sets) == set(b.facet_sets)
    for name in a.node_sets:
        np.testing.assert_array_equal(a.node_sets[name], b.node_sets[name])
    for name in a.facet_sets:
        key_a = sorted(map(tuple, a.facet_sets[name].tolist()))
        key_b = sorted(map(tuple, b.facet_sets[name].tolist()))
        assert key_a == key_b


@pytest.mark.parametrize("suffix", [".vtu", ".msh", ".vtk"])
@pytest.mark.parametrize(
    "make",
    [
        lambda: rectangle(size=(2.0, 1.0), cells=(3, 2)),
        lambda: ring(1.0, 1.5, 12, 2),
        lambda: box(size=(1.0, 2.0, 0.5), cells=(2, 2, 1)),
        lambda: hollow_torus(3.0, 1.0, 0.2, 6, 4, 1, axis=(0, 1, 1)),
    ],
)
def test_round_trip(tmp_path: Path, suffix, make):
    mesh = make()
    path = tmp_path / f"mesh{suffix}"
    write_mesh(path, mesh)
    back, report = read_mesh_with_report(path)
    _same_mesh(mesh, back)
    assert report.n_reoriented == 0
    assert report.n_unused_nodes == 0
    assert report.dropped_z == (mesh.dim == 2)


def test_round_trip_node_only_set(tmp_path: Path):
    mesh = rectangle(cells=(2, 2)).with_node_set("pin", np.array([4]))
    mesh = mesh.with_node_set("left", np.array([0, 3, 6, 4]))
    path = tmp_path / "m.vtu"
    write_mesh(path, mesh)
    back = read_mesh(path)
    np.testing.assert_array_equal(back.node_sets["pin"], [4])
    assert "pin" not in back.facet_sets
    np.testing.assert_array_equal(back.node_sets["left"], [0, 3, 4, 6])
    np.testing.assert_array_equal(back.facet_sets["left"], mesh.facet_sets["left"])


def test_read_gmsh41_physical_groups(tmp_path: Path, caplog):
    path = tmp_path / "two.msh"
    path.write_text(GMSH41)
    with caplog.at_level(logging.INFO, logger="emcontact.mesh.io"):
        mesh, report = read_mesh_with_report(path)
    assert mesh.cell_type is CellType.QUAD4
    assert mesh.nodes.shape == (6, 2)
    assert report.dropped_z
    assert report.n_unused_nodes == 1
    check_cells(mesh)
    assert set(mesh.node_sets) == {"corner", "left", "bottom", "body"}
    np.testing.assert_array_equal(mesh.node_sets["left"], [0, 3])
    np.testing.assert_array_equal(mesh.node_sets["bottom"], [0, 1, 2])
    np.testing.assert_array_equal(mesh.node_sets["corner"], [5])
    np.testing.assert_array_equal(mesh.node_sets["body"], np.arange(6))
    # the file stores left as 0 -> 3 (inward); it is re-oriented outward
    np.testing.assert_array_equal(mesh.facet_sets["left"], [[3, 0]])
    np.testing.assert_allclose(facet_normals(mesh.nodes, mesh.facet_sets["left"]), [[-1, 0]])
    np.testing.assert_allclose(
        facet_normals(mesh.nodes, mesh.facet_sets["bottom"]), [[0, -1], [0, -1]]
    )
    assert "corner" not in mesh.facet_sets
    assert "body" not in mesh.facet_sets


def test_point_sets_become_node_and_facet_sets(tmp_path: Path):
    mesh = rectangle(cells=(2, 1))
    raw = meshio.Mesh(
        np.column_stack([mesh.nodes, np.zeros(mesh.n_nodes)]),
        [("quad", mesh.cells)],
        point_sets={"bottom_nodes": np.array([0, 1, 2]), "one": np.array([5])},
    )
    path = tmp_path / "m.inp"
    meshio.write(path, raw)
    back = read_mesh(path)
    np.testing.assert_array_equal(back.node_sets["bottom_nodes"], [0, 1, 2])
    np.testing.assert_array_equal(back.facet_sets["bottom_nodes"], [[0, 1], [1, 2]])
    np.testing.assert_array_equal(back.node_sets["one"], [5])
    assert "one" not in back.facet_sets


def test_unsupported_cell_type(tmp_path: Path):
    raw = meshio.Mesh(
        np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
        [("triangle", np.array([[0, 1, 2]]))],
    )
    path = tmp_path / "tri.vtu"
    meshio.write(path, raw)
    with pytest.raises(MeshError) as info:
        read_mesh(path)
    assert str(info.value) == (
        "unsupported cell type 'triangle' in tri.vtu: "
        "emcontact supports quad (2D) and hexahedron (3D)"
    )


def test_unsupported_mixed_and_higher_order(tmp_path: Path):
    mesh = rectangle()
    pts = np.column_stack([mesh.nodes, np.zeros(4)])
    mixed = meshio.Mesh(pts, [("quad", mesh.cells), ("triangle", np.array([[0, 1, 2]]))])
    meshio.write(tmp_path / "mixed.vtu", mixed)
    with pytest.raises(MeshError, match=r"unsupported cell type 'triangle' in mixed\.vtu"):
        read_mesh(tmp_path / "mixed.vtu")
    pts9 = np.array([[x, y, 0.0] for y in (0, 0.5, 1) for x in (0, 0.5, 1)])
    q9 = meshio.Mesh(pts9, [("quad9", np.array([[0, 2, 8, 6, 1, 5, 7, 3, 4]]))])
    meshio.write(tmp_path / "q9.vtu", q9)
    with pytest.raises(MeshError, match="unsupported cell type 'quad9'"):
        read_mesh(tmp_path / "q9.vtu")
    tet = meshio.Mesh(
        np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]]),
        [("tetra", np.array([[0, 1, 2, 3]])), ("quad", np.array([[0, 1, 2, 3]]))],
    )
    meshio.write(tmp_path / "tet.vtu", tet)
    with pytest.raises(MeshError, match="unsupported cell type 'tetra'"):
        read_mesh(tmp_path / "tet.vtu")


def test_missing_file(tmp_path: Path):
    path = tmp_path / "nowhere" / "absent.msh"
    with pytest.raises(MeshError, match="mesh file not found") as info:
        read_mesh(path)
    assert str(path) in str(info.value)


def test_unreadable_file(tmp_path: Path):
    path = tmp_path / "garbage.vtu"
    path.write_text("this is not a mesh")
    with pytest.raises(MeshError, match="cannot read mesh file"):
        read_mesh(path)


def test_orientation_repair(tmp_path: Path, caplog):
    mesh = box(cells=(3, 2, 2))
    cells = mesh.cells.copy()
    flip = [0, 4, 7]
    cells[flip] = cells[flip][:, [4, 5, 6, 7, 0, 1, 2, 3]]
    raw = meshio.Mesh(mesh.nodes, [("hexahedron", cells)])
    path = tmp_path / "flipped.vtu"
    meshio.write(path, raw)
    with caplog.at_level(logging.WARNING, logger="emcontact.mesh.io"):
        back, report = read_mesh_with_report(path)
    assert report.n_reoriented == 3
    assert "re-oriented 3 of 12" in caplog.text
    det = cell_jacobian_determinants(back.nodes, back.cells, back.cell_type)
    assert np.all(det > 0)
    np.testing.assert_allclose(det.sum(), 1.0)


def test_orientation_repair_2d(tmp_path: Path):
    mesh = ring(1.0, 2.0, 8, 2)
    cells = mesh.cells[:, ::-1].copy()  # all clockwise
    raw = meshio.Mesh(np.column_stack([mesh.nodes, np.zeros(mesh.n_nodes)]), [("quad", cells)])
    path = tmp_path / "cw.vtu"
    meshio.write(path, raw)
    back, report = read_mesh_with_report(path)
    assert report.n_reoriented == mesh.n_cells
    check_cells(back)


def test_degenerate_cell_is_rejected(tmp_path: Path):
    pts = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0.0]])
    meshio.write(tmp_path / "flat.vtu", meshio.Mesh(pts, [("quad", np.array([[0, 1, 2, 3]]))]))
    with pytest.raises(MeshError, match=r"degenerate.*cells \[0\]"):
        read_mesh(tmp_path / "flat.vtu")


def test_quad_mesh_off_plane_is_rejected(tmp_path: Path):
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0.5], [0, 1, 0.0]])
    meshio.write(tmp_path / "warp.vtu", meshio.Mesh(pts, [("quad", np.array([[0, 1, 2, 3]]))]))
    with pytest.raises(MeshError, match="z = 0"):
        read_mesh(tmp_path / "warp.vtu")


def test_facet_group_off_boundary_is_rejected(tmp_path: Path):
    mesh = rectangle(cells=(2, 1))
    raw = meshio.Mesh(
        np.column_stack([mesh.nodes, np.zeros(mesh.n_nodes)]),
        [("quad", mesh.cells), ("line", np.array([[1, 4]]))],
        cell_data={"set:middle": [np.zeros(2, dtype=int), np.ones(1, dtype=int)]},
    )
    meshio.write(tmp_path / "mid.vtu", raw)
    with pytest.raises(MeshError, match=r"facet set 'middle' in mid.vtu.*not on the boundary"):
        read_mesh(tmp_path / "mid.vtu")


def test_cell_sets_group(tmp_path: Path):
    # element sets of an Abaqus file arrive as meshio cell_sets
    mesh = box(cells=(1, 1, 1))
    raw = meshio.Mesh(
        mesh.nodes,
        [("hexahedron", mesh.cells), ("quad", np.array([[4, 6, 7, 5]]))],  # stored inward
        cell_sets={"top": [np.zeros(0, dtype=int), np.array([0])]},
    )
    path = tmp_path / "top.inp"
    meshio.write(path, raw)
    back = read_mesh(path)
    np.testing.assert_array_equal(back.node_sets["top"], [4, 5, 6, 7])
    np.testing.assert_array_equal(back.facet_sets["top"], [[4, 5, 7, 6]])
    np.testing.assert_allclose(facet_normals(back.nodes, back.facet_sets["top"]), [[0, 0, 1]])


def test_no_volume_cells(tmp_path: Path):
    raw = meshio.Mesh(np.array([[0.0, 0, 0], [1, 0, 0]]), [("line", np.array([[0, 1]]))])
    meshio.write(tmp_path / "line.vtu", raw)
    with pytest.raises(MeshError, match=r"no quad or hexahedron cells in line\.vtu"):
        read_mesh(tmp_path / "line.vtu")
