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


# --------------------------------------------------------------------------------------------
# Abaqus input files written by hand: *NSET / *ELSET become node and facet sets
# --------------------------------------------------------------------------------------------

# Two plane-strain quads (CPE4, unknown to meshio's own table) with non-sequential node ids, an
# unused reference node 99, a line-element set "top" (the second line stored right to left,
# i.e. inward), node sets by id list and by GENERATE, and a comment inside a set's id list.
ABAQUS_QUADS = """*HEADING
two quads, written by hand
*NODE
10, 0.0, 0.0
11, 1.0, 0.0
12, 2.0, 0.0
20, 0.0, 1.0
21, 1.0, 1.0
22, 2.0, 1.0
99, 5.0, 5.0
*ELEMENT, TYPE=CPE4, ELSET=plate
1, 10, 11, 21, 20
2, 11, 12, 22, 21
*ELEMENT, TYPE=T2D2
101, 20, 21
102, 22, 21
*ELSET, ELSET=top
101, 102
*NSET, NSET=bottom, GENERATE
10, 12, 1
*NSET, NSET=left
10,
** a comment between the ids
20
*NSET, NSET=pin
22
"""

# Two hexes (lower-case c3d8r), a surface element set "zmax" of S4R quads (the first stored
# inward), an element set of one hex, and a node set whose boundary faces form "xmax".
ABAQUS_HEXES = """*NODE
1, 0, 0, 0
2, 1, 0, 0
3, 2, 0, 0
4, 0, 1, 0
5, 1, 1, 0
6, 2, 1, 0
7, 0, 0, 1
8, 1, 0, 1
9, 2, 0, 1
10, 0, 1, 1
11, 1, 1, 1
12, 2, 1, 1
*ELEMENT, TYPE=c3d8r
1, 1, 2, 5, 4, 7, 8, 11, 10
2, 2, 3, 6, 5, 8, 9, 12, 11
*ELEMENT, TYPE=S4R
11, 7, 10, 11, 8
12, 8, 9, 12, 11
*ELSET, ELSET=zmax
11, 12
*ELSET, ELSET=first
1
*NSET, NSET=xmax
3, 6, 9, 12
"""


def test_abaqus_quads_nset_elset(tmp_path: Path):
    path = tmp_path / "quads.inp"
    path.write_text(ABAQUS_QUADS)
    mesh, report = read_mesh_with_report(path)
    assert mesh.cell_type is CellType.QUAD4
    assert (mesh.n_cells, mesh.n_nodes) == (2, 6)
    assert report.n_unused_nodes == 1 and report.n_reoriented == 0
    np.testing.assert_array_equal(mesh.cells, [[0, 1, 4, 3], [1, 2, 5, 4]])
    assert set(mesh.node_sets) == {"plate", "top", "bottom", "left", "pin"}
    np.testing.assert_array_equal(mesh.node_sets["top"], [3, 4, 5])
    np.testing.assert_array_equal(mesh.node_sets["bottom"], [0, 1, 2])
    np.testing.assert_array_equal(mesh.node_sets["left"], [0, 3])  # both ids, despite the comment
    np.testing.assert_array_equal(mesh.node_sets["pin"], [5])
    np.testing.assert_array_equal(mesh.node_sets["plate"], np.arange(6))
    assert set(mesh.facet_sets) == {"top", "bottom", "left"}
    np.testing.assert_allclose(facet_normals(mesh.nodes, mesh.facet_sets["top"]), [[0, 1]] * 2)
    np.testing.assert_allclose(facet_normals(mesh.nodes, mesh.facet_sets["bottom"]), [[0, -1]] * 2)
    np.testing.assert_allclose(facet_normals(mesh.nodes, mesh.facet_sets["left"]), [[-1, 0]])


def test_abaqus_hexes_nset_elset(tmp_path: Path):
    path = tmp_path / "hexes.inp"
    path.write_text(ABAQUS_HEXES)
    mesh = read_mesh(path)
    assert mesh.cell_type is CellType.HEX8
    assert (mesh.n_cells, mesh.n_nodes) == (2, 12)
    check_cells(mesh)
    assert set(mesh.node_sets) == {"zmax", "first", "xmax"}
    assert set(mesh.facet_sets) == {"zmax", "xmax"}
    np.testing.assert_array_equal(mesh.node_sets["zmax"], [6, 7, 8, 9, 10, 11])
    np.testing.assert_array_equal(mesh.node_sets["first"], [0, 1, 3, 4, 6, 7, 9, 10])
    np.testing.assert_allclose(facet_normals(mesh.nodes, mesh.facet_sets["zmax"]), [[0, 0, 1]] * 2)
    np.testing.assert_allclose(facet_normals(mesh.nodes, mesh.facet_sets["xmax"]), [[1, 0, 0]])


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            lambda s: s + "*ELSET, ELSET=all\nplate, top\n",
            r"\*ELSET 'all' in bad\.inp names other sets \('plate'\); list the element ids",
        ),
        (
            lambda s: s + "*NSET, NSET=both\nbottom\n",
            r"\*NSET 'both' in bad\.inp names other sets \('bottom'\); list the node ids",
        ),
        (
            lambda s: "*PART, NAME=a\n*END PART\n*PART, NAME=b\n*END PART\n" + s,
            r"bad\.inp holds several \*PART definitions",
        ),
        (
            lambda s: s + "*NSET, NSET=far\n10, 77\n",
            r"cannot read mesh file .*bad\.inp: node 77 is used but not defined under \*NODE",
        ),
        (
            lambda s: s.replace("TYPE=CPE4", "TYPE=CPE8"),
            r"cannot read mesh file .*bad\.inp.*CPE8",
        ),
    ],
    ids=["elset_by_name", "nset_by_name", "two_parts", "undefined_node", "unknown_type"],
)
def test_abaqus_unsupported_input_is_rejected(tmp_path: Path, edit, message):
    path = tmp_path / "bad.inp"
    path.write_text(edit(ABAQUS_QUADS))
    with pytest.raises(MeshError, match=message):
        read_mesh(path)


# --------------------------------------------------------------------------------------------
# Degenerate and unrepairable cells: MeshError with the file name, the count and the ids
# --------------------------------------------------------------------------------------------


def _quad_file(tmp_path: Path, nodes, cells, name: str = "bad.vtu") -> Path:
    pts = np.column_stack([np.asarray(nodes, float), np.zeros(len(nodes))])
    path = tmp_path / name
    meshio.write(path, meshio.Mesh(pts, [("quad", np.asarray(cells))]))
    return path


def _strip_nodes(n: int, height: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """A row of n unit quads; nodes 0..n on y = 0, n+1..2n+1 on y = height."""
    x = np.arange(n + 1.0)
    nodes = np.vstack([np.column_stack([x, 0 * x]), np.column_stack([x, 0 * x + height])])
    cells = np.array([[i, i + 1, n + 2 + i, n + 1 + i] for i in range(n)])
    return nodes, cells


def test_repeated_node_ids_are_rejected(tmp_path: Path):
    nodes, cells = _strip_nodes(4)
    cells[[1, 3], 3] = cells[[1, 3], 2]  # quads collapsed to triangles: det J > 0 at the qps
    det = cell_jacobian_determinants(nodes, cells, CellType.QUAD4)
    assert np.all(det > 0)
    with pytest.raises(MeshError) as info:
        read_mesh(_quad_file(tmp_path, nodes, cells))
    assert str(info.value) == (
        "bad.vtu: 2 of 4 cells list a node more than once (collapsed cells): cells [1, 3] "
        "(ids count the file's quad cells from 0, in file order)"
    )


def test_near_zero_area_cells_are_rejected(tmp_path: Path):
    nodes, cells = _strip_nodes(3)
    nodes[4:, 1] = 1e-13  # the whole strip nearly flat, but still positively oriented
    with pytest.raises(
        MeshError, match=r"bad\.vtu: 3 of 3 cells are degenerate.*cells \[0, 1, 2\]"
    ):
        read_mesh(_quad_file(tmp_path, nodes, cells))


def test_bow_tie_and_non_convex_quads_are_rejected(tmp_path: Path):
    nodes, cells = _strip_nodes(14)
    bow = [2, 5, 6, 7, 8, 9, 10, 11, 12, 13]
    cells[bow] = cells[bow][:, [0, 1, 3, 2]]  # crossed: det J of both signs
    nodes[16] = [0.8, 0.2]  # pulled in past the diagonal: cell 0 is an arrow head ...
    det = cell_jacobian_determinants(nodes, cells[:1], CellType.QUAD4)
    assert np.all(det > 0)  # ... whose Gauss points are all fine
    cells[4] = cells[4][::-1]  # an inverted cell among them is repairable, not degenerate
    with pytest.raises(MeshError) as info:
        read_mesh(_quad_file(tmp_path, nodes, cells))
    assert str(info.value) == (
        "bad.vtu: 11 of 14 cells are degenerate (det J vanishes or changes sign inside the "
        "cell): cells [0, 2, 5, 6, 7, 8, 9, 10, 11, 12, ...] (ids count the file's quad cells "
        "from 0, in file order)"
    )


def test_twisted_and_collapsed_hexes_are_rejected(tmp_path: Path):
    mesh = box(cells=(3, 1, 1))
    cells = mesh.cells.copy()
    cells[1] = cells[1][[0, 1, 2, 3, 4, 5, 7, 6]]  # top face crossed
    meshio.write(tmp_path / "twist.vtu", meshio.Mesh(mesh.nodes, [("hexahedron", cells)]))
    hexes = r"cells \[1\] \(ids count the file's hexahedron cells"
    with pytest.raises(MeshError, match=r"twist\.vtu: 1 of 3 cells are degenerate.*" + hexes):
        read_mesh(tmp_path / "twist.vtu")
    cells = mesh.cells.copy()
    cells[2, 4:] = cells[2, :4]  # flattened onto its bottom face
    meshio.write(tmp_path / "flat.vtu", meshio.Mesh(mesh.nodes, [("hexahedron", cells)]))
    with pytest.raises(MeshError, match=r"flat\.vtu: 1 of 3 cells list a node more than once"):
        read_mesh(tmp_path / "flat.vtu")


def test_inverted_cells_are_repaired_and_counted(tmp_path: Path, caplog):
    nodes, cells = _strip_nodes(5)
    cells[[1, 4]] = cells[[1, 4]][:, ::-1]
    with caplog.at_level(logging.WARNING, logger="emcontact.mesh.io"):
        mesh, report = read_mesh_with_report(_quad_file(tmp_path, nodes, cells, "cw.vtu"))
    assert report.n_reoriented == 2
    assert "cw.vtu: re-oriented 2 of 5 negatively oriented cells" in caplog.text
    check_cells(mesh)


def test_duplicate_cells_of_msh22_groups_are_dropped(tmp_path: Path):
    # MSH 2.2 stores an element once per physical group: here every quad is in "body" and in
    # "plate", and one edge in "bottom" and "edge"
    mesh = rectangle(cells=(2, 1))
    pts = np.column_stack([mesh.nodes, np.zeros(mesh.n_nodes)])
    cells = [("quad", np.vstack([mesh.cells, mesh.cells])), ("line", np.array([[0, 1], [0, 1]]))]
    raw = meshio.Mesh(
        pts,
        cells,
        cell_data={
            "gmsh:physical": [np.array([1, 1, 2, 2]), np.array([3, 4])],
            "gmsh:geometrical": [np.ones(4, dtype=int), np.ones(2, dtype=int)],
        },
        field_data={
            "body": np.array([1, 2]),
            "plate": np.array([2, 2]),
            "bottom": np.array([3, 1]),
            "edge": np.array([4, 1]),
        },
    )
    path = tmp_path / "twice.msh"
    meshio.write(path, raw, file_format="gmsh22", binary=False)
    back, report = read_mesh_with_report(path)
    assert report.n_duplicate_cells == 2
    np.testing.assert_array_equal(back.cells, mesh.cells)
    np.testing.assert_array_equal(back.node_sets["plate"], np.arange(6))
    np.testing.assert_array_equal(back.facet_sets["bottom"], [[0, 1]])
    np.testing.assert_array_equal(back.facet_sets["edge"], [[0, 1]])
