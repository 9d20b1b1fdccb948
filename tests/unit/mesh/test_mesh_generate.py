import itertools
import math

import numpy as np
import pytest

from emcontact.errors import MeshError
from emcontact.mesh.generate import box, hollow_torus, rectangle, ring
from emcontact.mesh.mesh import CellType, Mesh
from emcontact.mesh.topology import (
    boundary_facet_cells,
    boundary_facets,
    cell_jacobian_determinants,
    check_cells,
    facet_normals,
    gauss_points,
)


def volume(mesh: Mesh) -> float:
    det = cell_jacobian_determinants(mesh.nodes, mesh.cells, mesh.cell_type)
    _, w = gauss_points(mesh.cell_type)
    return float((det * w).sum())


def flux_of_position(nodes: np.ndarray, facets: np.ndarray) -> float:
    """Exact sum over facets of the integral of x . n dA (linear edges, bilinear faces)."""
    x = nodes[facets]
    if nodes.shape[1] == 2:
        t = x[:, 1] - x[:, 0]
        n_ds = np.stack([t[:, 1], -t[:, 0]], axis=1)
        return float(np.sum(0.5 * (x[:, 0] + x[:, 1]) * n_ds))
    g = 1.0 / math.sqrt(3.0)
    total = 0.0
    for xi in (-g, g):
        for eta in (-g, g):
            n = 0.25 * np.array(
                [
                    (1 - xi) * (1 - eta),
                    (1 + xi) * (1 - eta),
                    (1 + xi) * (1 + eta),
                    (1 - xi) * (1 + eta),
                ]
            )
            dxi = 0.25 * np.array([-(1 - eta), 1 - eta, 1 + eta, -(1 + eta)])
            deta = 0.25 * np.array([-(1 - xi), -(1 + xi), 1 + xi, 1 - xi])
            pos = np.einsum("a,fad->fd", n, x)
            normal = np.cross(np.einsum("a,fad->fd", dxi, x), np.einsum("a,fad->fd", deta, x))
            total += float(np.sum(pos * normal))
    return total


def facet_keys(facets: np.ndarray) -> set[tuple[int, ...]]:
    return {tuple(f) for f in facets.tolist()}


def assert_sets_consistent(mesh: Mesh, names: set[str]) -> None:
    assert set(mesh.node_sets) == names
    assert set(mesh.facet_sets) == names
    for name in names:
        np.testing.assert_array_equal(mesh.node_sets[name], np.unique(mesh.facet_sets[name]))
    boundary = facet_keys(boundary_facets(mesh.cells, mesh.cell_type))
    for name in names:
        assert facet_keys(mesh.facet_sets[name]) <= boundary


def assert_outward_from_owner(mesh: Mesh) -> None:
    """Each boundary normal points from the owning cell's centroid towards the facet."""
    b = boundary_facets(mesh.cells, mesh.cell_type)
    owner, _ = boundary_facet_cells(mesh.cells, mesh.cell_type)
    centroid = mesh.nodes[mesh.cells[owner]].mean(axis=1)
    centre = mesh.nodes[b].mean(axis=1)
    dots = np.sum(facet_normals(mesh.nodes, b) * (centre - centroid), axis=1)
    assert np.all(dots > 0)


def assert_no_duplicate_nodes(mesh: Mesh) -> None:
    x = mesh.nodes
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=-1)
    d[np.diag_indices_from(d)] = np.inf
    assert d.min() > 1e-9


# --------------------------------------------------------------------------- rectangle


def test_rectangle_counts_sets_and_normals():
    mesh = rectangle(origin=(1.0, -2.0), size=(3.0, 2.0), cells=(3, 4))
    assert mesh.cell_type is CellType.QUAD4
    assert (mesh.n_nodes, mesh.n_cells) == (20, 12)
    check_cells(mesh)
    assert volume(mesh) == pytest.approx(6.0)
    assert_sets_consistent(mesh, {"left", "right", "bottom", "top"})
    expected = {"left": (-1, 0), "right": (1, 0), "bottom": (0, -1), "top": (0, 1)}
    counts = {"left": 4, "right": 4, "bottom": 3, "top": 3}
    for name, normal in expected.items():
        fac = mesh.facet_sets[name]
        assert fac.shape == (counts[name], 2)
        np.testing.assert_allclose(facet_normals(mesh.nodes, fac), np.tile(normal, (len(fac), 1)))
    np.testing.assert_allclose(mesh.nodes.min(axis=0), [1.0, -2.0])
    np.testing.assert_allclose(mesh.nodes.max(axis=0), [4.0, 0.0])
    b = boundary_facets(mesh.cells, mesh.cell_type)
    assert len(b) == 14
    union = set().union(*(facet_keys(f) for f in mesh.facet_sets.values()))
    assert union == facet_keys(b)
    assert flux_of_position(mesh.nodes, b) == pytest.approx(2 * volume(mesh))


# --------------------------------------------------------------------------- ring


@pytest.mark.parametrize(("na", "nt"), [(3, 1), (8, 2), (33, 5)])
def test_ring_topology_orientation_and_area(na, nt):
    ri, ro = 0.7, 1.3
    mesh = ring(
        inner_radius=ri, outer_radius=ro, cells_around=na, cells_through=nt, center=(0.5, -0.25)
    )
    assert mesh.n_nodes == na * (nt + 1)
    assert mesh.n_cells == na * nt
    det = cell_jacobian_determinants(mesh.nodes, mesh.cells, mesh.cell_type)
    assert np.all(det > 0)
    assert_no_duplicate_nodes(mesh)
    polygon_area = 0.5 * na * math.sin(2 * math.pi / na) * (ro**2 - ri**2)
    assert volume(mesh) == pytest.approx(polygon_area, rel=1e-12)

    b = boundary_facets(mesh.cells, mesh.cell_type)
    assert len(b) == 2 * na
    assert_sets_consistent(mesh, {"outer", "inner"})
    outer, inner = mesh.facet_sets["outer"], mesh.facet_sets["inner"]
    assert len(outer) == len(inner) == na
    assert facet_keys(outer) | facet_keys(inner) == facet_keys(b)
    assert not facet_keys(outer) & facet_keys(inner)

    c = np.array([0.5, -0.25])
    r = np.linalg.norm(mesh.nodes[mesh.node_sets["outer"]] - c, axis=1)
    np.testing.assert_allclose(r, ro)
    r = np.linalg.norm(mesh.nodes[mesh.node_sets["inner"]] - c, axis=1)
    np.testing.assert_allclose(r, ri)
    for fac, sign in ((outer, 1.0), (inner, -1.0)):
        mid = mesh.nodes[fac].mean(axis=1) - c
        dots = np.sum(facet_normals(mesh.nodes, fac) * mid, axis=1)
        assert np.all(sign * dots > 0)
    assert flux_of_position(mesh.nodes, b) == pytest.approx(2 * volume(mesh), rel=1e-12)
    assert_outward_from_owner(mesh)


def test_ring_area_converges_to_annulus_at_second_order():
    ri, ro = 1.0, 2.0
    exact = math.pi * (ro**2 - ri**2)
    errors = [exact - volume(ring(ri, ro, n, 2)) for n in (16, 32, 64, 128)]
    assert all(e > 0 for e in errors)
    rates = [math.log2(a / b) for a, b in itertools.pairwise(errors)]
    assert all(abs(rate - 2.0) < 0.05 for rate in rates)
    assert errors[-1] / exact < 1e-3


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"inner_radius": 2.0}, r"inner_radius must be smaller than outer_radius.*2\.0"),
        ({"inner_radius": 0.0}, "inner_radius=0.0"),
        ({"outer_radius": float("nan")}, "outer_radius=nan"),
        ({"cells_around": 2}, "cells_around=2"),
        ({"cells_through": 0}, "cells_through=0"),
        ({"cells_through": 1.5}, "cells_through=1.5"),
        ({"cells_through": True}, "cells_through=True"),
        ({"center": (0.0, 0.0, 0.0)}, "center"),
    ],
)
def test_ring_argument_validation(kwargs, match):
    args = {"inner_radius": 1.0, "outer_radius": 2.0, "cells_around": 8, "cells_through": 1}
    args.update(kwargs)
    with pytest.raises(MeshError, match=match):
        ring(**args)


# --------------------------------------------------------------------------- box


def test_box_counts_sets_normals_and_divergence():
    mesh = box(origin=(0.0, 1.0, -1.0), size=(2.0, 1.0, 3.0), cells=(2, 3, 4))
    assert mesh.cell_type is CellType.HEX8
    assert (mesh.n_nodes, mesh.n_cells) == (3 * 4 * 5, 24)
    assert np.all(cell_jacobian_determinants(mesh.nodes, mesh.cells, mesh.cell_type) > 0)
    assert volume(mesh) == pytest.approx(6.0)
    names = {"xmin", "xmax", "ymin", "ymax", "zmin", "zmax"}
    assert_sets_consistent(mesh, names)
    counts = {"xmin": 12, "xmax": 12, "ymin": 8, "ymax": 8, "zmin": 6, "zmax": 6}
    for i, axis in enumerate("xyz"):
        for side, sign in (("min", -1.0), ("max", 1.0)):
            name = axis + side
            fac = mesh.facet_sets[name]
            assert len(fac) == counts[name]
            e = np.zeros(3)
            e[i] = sign
            np.testing.assert_allclose(
                facet_normals(mesh.nodes, fac), np.tile(e, (len(fac), 1)), atol=1e-15
            )
            x = mesh.nodes[fac]
            corner = np.cross(x[:, 1] - x[:, 0], x[:, 3] - x[:, 0])
            assert np.all(corner @ e > 0)
    b = boundary_facets(mesh.cells, mesh.cell_type)
    assert len(b) == 2 * (12 + 8 + 6)
    union = set().union(*(facet_keys(f) for f in mesh.facet_sets.values()))
    assert union == facet_keys(b)
    assert flux_of_position(mesh.nodes, b) == pytest.approx(3 * volume(mesh))
    assert_outward_from_owner(mesh)


def test_box_and_rectangle_validation():
    with pytest.raises(MeshError, match=r"cells\[1\]=0"):
        box(cells=(1, 0, 1))
    with pytest.raises(MeshError, match=r"size must be positive.*-1"):
        box(size=(1.0, -1.0, 1.0))
    with pytest.raises(MeshError, match="origin"):
        box(origin=(0.0, 0.0))
    with pytest.raises(MeshError, match="cells"):
        rectangle(cells=(1, 2, 3))
    with pytest.raises(MeshError, match=r"size"):
        rectangle(size=(1.0, float("inf")))


# --------------------------------------------------------------------------- torus


def _torus_checks(mesh: Mesh, center, axis, big_r, a_out, t_wall):
    c = np.asarray(center, dtype=float)
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    det = cell_jacobian_determinants(mesh.nodes, mesh.cells, mesh.cell_type)
    assert np.all(det > 0)
    assert_sets_consistent(mesh, {"outer", "inner"})
    b = boundary_facets(mesh.cells, mesh.cell_type)
    outer, inner = mesh.facet_sets["outer"], mesh.facet_sets["inner"]
    assert facet_keys(outer) | facet_keys(inner) == facet_keys(b)
    assert len(outer) + len(inner) == len(b)

    def tube_radius_vectors(points: np.ndarray) -> np.ndarray:
        rel = points - c
        in_plane = rel - np.outer(rel @ a, a)
        q = big_r * in_plane / np.linalg.norm(in_plane, axis=1)[:, None]
        return rel - q

    for name, radius in (("outer", a_out), ("inner", a_out - t_wall)):
        d = np.linalg.norm(tube_radius_vectors(mesh.nodes[mesh.node_sets[name]]), axis=1)
        np.testing.assert_allclose(d, radius, rtol=1e-12)
    for fac, sign in ((outer, 1.0), (inner, -1.0)):
        centre = mesh.nodes[fac].mean(axis=1)
        dots = np.sum(facet_normals(mesh.nodes, fac) * tube_radius_vectors(centre), axis=1)
        assert np.all(sign * dots > 0)
    assert flux_of_position(mesh.nodes, b) == pytest.approx(3 * volume(mesh), rel=1e-10)
    assert_outward_from_owner(mesh)
    return b


def test_hollow_torus_counts_and_orientation():
    mesh = hollow_torus(
        major_radius=3.0,
        tube_outer_radius=1.0,
        wall_thickness=0.25,
        cells_major=12,
        cells_minor=8,
        cells_wall=2,
    )
    assert mesh.n_nodes == 12 * 8 * 3
    assert mesh.n_cells == 12 * 8 * 2
    b = _torus_checks(mesh, (0, 0, 0), (0, 0, 1), 3.0, 1.0, 0.25)
    assert len(b) == 2 * 12 * 8
    assert_no_duplicate_nodes(mesh)


@pytest.mark.parametrize(
    "axis", [(1.0, 2.0, -0.5), (0.0, 0.0, -1.0), (1.0, 0.0, 0.0), (0.0, -3.0, 0.0)]
)
def test_hollow_torus_with_tilted_axis(axis):
    center = (0.3, -1.0, 2.0)
    mesh = hollow_torus(2.0, 0.5, 0.1, 10, 6, 1, center=center, axis=axis)
    _torus_checks(mesh, center, axis, 2.0, 0.5, 0.1)
    # the centroid of the nodes is the torus centre (rotational symmetry)
    np.testing.assert_allclose(mesh.nodes.mean(axis=0), center, atol=1e-12)


def test_hollow_torus_minimal_resolution_is_valid():
    mesh = hollow_torus(3.0, 1.0, 0.5, 3, 3, 1, axis=(1, 1, 1))
    assert np.all(cell_jacobian_determinants(mesh.nodes, mesh.cells, mesh.cell_type) > 0)
    assert_sets_consistent(mesh, {"outer", "inner"})
    assert_outward_from_owner(mesh)
    b = boundary_facets(mesh.cells, mesh.cell_type)
    assert flux_of_position(mesh.nodes, b) == pytest.approx(3 * volume(mesh), rel=1e-10)


def test_hollow_torus_volume_converges():
    big_r, a, t = 3.0, 1.0, 0.3
    exact = 2 * math.pi * big_r * math.pi * (a**2 - (a - t) ** 2)
    errors = [abs(exact - volume(hollow_torus(big_r, a, t, 2 * n, n, 1))) for n in (8, 16, 32)]
    assert errors[0] > errors[1] > errors[2]
    assert errors[1] / errors[2] > 3.5
    assert errors[-1] / exact < 1e-2


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"wall_thickness": 1.0}, r"wall_thickness must be smaller.*wall_thickness=1\.0"),
        ({"wall_thickness": -0.1}, "wall_thickness=-0.1"),
        ({"tube_outer_radius": 3.5}, "tube_outer_radius=3.5"),
        (
            {"axis": (0.0, 0.0, 0.0)},
            r"axis must be a non-zero vector, got axis=\(0\.0, 0\.0, 0\.0\)",
        ),
        ({"cells_minor": 2}, "cells_minor=2"),
        ({"cells_major": 0}, "cells_major=0"),
        ({"cells_wall": 0}, "cells_wall=0"),
        ({"major_radius": "x"}, "major_radius"),
    ],
)
def test_hollow_torus_argument_validation(kwargs, match):
    args = {
        "major_radius": 3.0,
        "tube_outer_radius": 1.0,
        "wall_thickness": 0.2,
        "cells_major": 8,
        "cells_minor": 6,
        "cells_wall": 1,
    }
    args.update(kwargs)
    with pytest.raises(MeshError, match=match):
        hollow_torus(**args)
