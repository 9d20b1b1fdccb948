from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import meshio
import numpy as np
import pytest

from emcontact.io import VtkSeriesWriter, pad_tensor_3d, von_mises


def _quad_grid(nx: int, ny: int) -> tuple[np.ndarray, np.ndarray]:
    xs, ys = np.meshgrid(np.linspace(0.0, 2.0, nx + 1), np.linspace(0.0, 1.0, ny + 1))
    points = np.column_stack([xs.ravel(), ys.ravel()])
    cells = []
    for j in range(ny):
        for i in range(nx):
            a = j * (nx + 1) + i
            cells.append([a, a + 1, a + nx + 2, a + nx + 1])
    return points, np.array(cells, dtype=np.int64)


def _unit_hex() -> tuple[np.ndarray, np.ndarray]:
    points = np.array(
        [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
        dtype=float,
    )
    return points, np.arange(8, dtype=np.int64)[None, :]


def _pvd_entries(path: Path) -> list[tuple[float, str]]:
    root = ET.parse(path).getroot()
    assert root.tag == "VTKFile"
    assert root.get("type") == "Collection"
    return [(float(ds.attrib["timestep"]), ds.attrib["file"]) for ds in root.iter("DataSet")]


def test_von_mises_known_values() -> None:
    uniaxial = np.diag([3.0, 0.0, 0.0])
    assert von_mises(uniaxial) == pytest.approx(3.0)
    hydro = -7.0 * np.eye(3)
    assert von_mises(hydro) == pytest.approx(0.0, abs=1e-14)
    shear = np.zeros((3, 3))
    shear[0, 1] = shear[1, 0] = 2.0
    assert von_mises(shear) == pytest.approx(2.0 * np.sqrt(3.0))
    batch = np.stack([uniaxial, hydro, shear]).reshape(3, 1, 3, 3)
    assert von_mises(batch).shape == (3, 1)
    with pytest.raises(ValueError):
        von_mises(np.zeros((4, 2, 2)))


def test_pad_tensor_3d() -> None:
    s2 = np.array([[[1.0, 2.0], [2.0, 3.0]], [[4.0, 0.5], [0.5, 5.0]]])
    s33 = np.array([0.25, -1.0])
    s3 = pad_tensor_3d(s2, s33)
    assert s3.shape == (2, 3, 3)
    np.testing.assert_array_equal(s3[:, :2, :2], s2)
    np.testing.assert_array_equal(s3[:, 2, 2], s33)
    np.testing.assert_array_equal(s3[:, 2, :2], 0.0)
    np.testing.assert_array_equal(s3[:, :2, 2], 0.0)
    np.testing.assert_array_equal(pad_tensor_3d(s2, 0.0)[:, 2, 2], 0.0)
    with pytest.raises(ValueError):
        pad_tensor_3d(np.zeros((2, 3, 3)), 0.0)


def test_2d_series_round_trip(tmp_path: Path) -> None:
    points, cells = _quad_grid(3, 2)
    n_nodes, n_cells = points.shape[0], cells.shape[0]
    rng = np.random.default_rng(3)
    out_dir = tmp_path / "vtk"
    writer = VtkSeriesWriter(out_dir)
    times = [0.0, 0.1 + 0.2, 1.5e-3 * 7]
    written = []
    for t in times:
        u = rng.standard_normal((n_nodes, 2))
        v = rng.standard_normal((n_nodes, 2))
        s2 = rng.standard_normal((n_cells, 2, 2))
        s2 = 0.5 * (s2 + np.swapaxes(s2, 1, 2))
        sigma = pad_tensor_3d(s2, rng.standard_normal(n_cells))
        body = np.array([0, 0, 0, 1, 1, 1], dtype=np.int64)
        path = writer.write(
            t,
            points,
            [("quad", cells)],
            point_data={"displacement": u, "velocity": v},
            cell_data={
                "cauchy_stress": [sigma],
                "von_mises": [von_mises(sigma)],
                "body": [body],
            },
        )
        written.append(path)
        back = meshio.read(path)
        assert back.points.shape == (n_nodes, 3)
        np.testing.assert_array_equal(back.points[:, :2], points)
        np.testing.assert_array_equal(back.points[:, 2], 0.0)
        assert [c.type for c in back.cells] == ["quad"]
        np.testing.assert_array_equal(back.cells[0].data, cells)
        for name, arr in (("displacement", u), ("velocity", v)):
            got = back.point_data[name]
            assert got.shape == (n_nodes, 3)
            np.testing.assert_array_equal(got[:, :2], arr)
            np.testing.assert_array_equal(got[:, 2], 0.0)
        stress = back.cell_data["cauchy_stress"][0]
        assert stress.shape == (n_cells, 9)
        np.testing.assert_array_equal(stress, sigma.reshape(n_cells, 9))
        np.testing.assert_array_equal(back.cell_data["von_mises"][0].ravel(), von_mises(sigma))
        np.testing.assert_array_equal(back.cell_data["body"][0].ravel(), body)

        # the collection is valid after every write and lists every finished file
        entries = _pvd_entries(writer.pvd_path)
        assert [e[1] for e in entries] == [p.name for p in written]
        assert [e[0] for e in entries] == times[: len(written)]

    assert [p.name for p in written] == ["fields_00000.vtu", "fields_00001.vtu", "fields_00002.vtu"]
    assert all((out_dir / name).is_file() for _, name in _pvd_entries(writer.pvd_path))
    assert [t for t, _ in writer.entries] == times
    # no temporary files left behind
    assert sorted(p.name for p in out_dir.iterdir()) == sorted(
        [p.name for p in written] + ["fields.pvd"]
    )


def test_3d_two_blocks(tmp_path: Path) -> None:
    p1, c1 = _unit_hex()
    p2 = p1 + np.array([0.0, 0.0, 1.5])
    points = np.vstack([p1, p2])
    blocks = [("hexahedron", c1), ("hexahedron", c1 + 8)]
    rng = np.random.default_rng(5)
    u = rng.standard_normal((16, 3))
    sig = [rng.standard_normal((1, 3, 3)), rng.standard_normal((1, 3, 3))]
    writer = VtkSeriesWriter(tmp_path, basename="bodies")
    path = writer.write(
        2.0,
        points,
        blocks,
        point_data={"displacement": u},
        cell_data={"cauchy_stress": sig, "body": [np.array([0]), np.array([1])]},
    )
    assert path.name == "bodies_00000.vtu"
    back = meshio.read(path)
    np.testing.assert_array_equal(back.points, points)
    np.testing.assert_array_equal(back.point_data["displacement"], u)
    # VTU has a single cell list; meshio merges consecutive blocks of one type on reading
    conn = np.vstack([c.data for c in back.cells])
    np.testing.assert_array_equal(conn, np.vstack([c1, c1 + 8]))
    stress = np.vstack(back.cell_data["cauchy_stress"])
    np.testing.assert_array_equal(stress, np.vstack(sig).reshape(2, 9))
    assert np.concatenate(back.cell_data["body"]).ravel().tolist() == [0, 1]
    assert _pvd_entries(tmp_path / "bodies.pvd") == [(2.0, "bodies_00000.vtu")]


def test_bad_inputs(tmp_path: Path) -> None:
    points, cells = _quad_grid(1, 1)
    writer = VtkSeriesWriter(tmp_path)
    with pytest.raises(ValueError, match="pad_tensor_3d"):
        writer.write(0.0, points, [("quad", cells)], cell_data={"s": [np.zeros((1, 2, 2))]})
    with pytest.raises(ValueError, match="rows"):
        writer.write(0.0, points, [("quad", cells)], point_data={"u": np.zeros((3, 2))})
    with pytest.raises(ValueError, match="per cell block"):
        writer.write(0.0, points, [("quad", cells)], cell_data={"b": [np.zeros(1)] * 2})
    with pytest.raises(ValueError, match="cell type"):
        writer.write(0.0, points, [("polygon", cells)])
    with pytest.raises(ValueError, match="outside"):
        writer.write(0.0, points, [("quad", cells + 10)])
    with pytest.raises(ValueError, match="finite"):
        writer.write(float("nan"), points, [("quad", cells)])
    with pytest.raises(ValueError, match="basename"):
        VtkSeriesWriter(tmp_path, basename="a/b")
    # nothing was written by the failed calls
    assert not writer.pvd_path.exists()
    assert writer.entries == []
