"""Field output as a VTK time series: one ``.vtu`` file per output time plus a ``.pvd`` index.

ParaView opens the ``.pvd`` collection and shows the series with its times. The collection
is rewritten atomically after every ``.vtu``, so a run that is killed leaves a valid ``.pvd``
listing every finished file.

VTK data are always three-dimensional: 2D points get ``z = 0``, 2D vectors (two components)
get a zero third component (so that "Warp By Vector" works), and ``(3, 3)`` tensors are
flattened row by row to nine components, the layout VTK expects.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from emcontact._typing import FloatArray

#: meshio cell type name -> nodes per cell, for the types this writer accepts.
CELL_NODES: Mapping[str, int] = {
    "line": 2,
    "triangle": 3,
    "quad": 4,
    "tetra": 4,
    "hexahedron": 8,
}


def von_mises(sigma: ArrayLike) -> FloatArray:
    """Von Mises equivalent stress of 3x3 stress tensors.

    ``sqrt(3/2 s:s)`` with ``s`` the deviator of the symmetric part of ``sigma``.

    Args:
        sigma: Stress tensors. *Shape:* ``(..., 3, 3)``.

    Returns:
        The equivalent stress. *Shape:* ``(...)``.
    """
    s = np.asarray(sigma, dtype=np.float64)
    if s.shape[-2:] != (3, 3):
        raise ValueError(f"von_mises expects tensors of shape (..., 3, 3), got {s.shape}")
    sym = 0.5 * (s + np.swapaxes(s, -1, -2))
    trace = np.trace(sym, axis1=-2, axis2=-1)
    dev = sym - (trace / 3.0)[..., None, None] * np.eye(3)
    result: FloatArray = np.sqrt(1.5 * np.einsum("...ij,...ij->...", dev, dev))
    return result


def pad_tensor_3d(sigma_2d: ArrayLike, sigma_33: ArrayLike) -> FloatArray:
    """Embed in-plane (plane-strain) stress tensors into 3x3 tensors.

    The in-plane block goes to ``[:2, :2]``, ``sigma_33`` to ``[2, 2]``; the out-of-plane shear
    components are zero. In plane strain ``sigma_33`` is in general not zero, so the caller
    supplies it (from the constitutive law with ``F_33 = 1``).

    Args:
        sigma_2d: In-plane stress. *Shape:* ``(..., 2, 2)``.
        sigma_33: Out-of-plane normal stress, broadcast against ``sigma_2d[..., 0, 0]``.
            *Shape:* ``(...)`` or scalar.

    Returns:
        The 3x3 tensors. *Shape:* ``(..., 3, 3)``.
    """
    s2 = np.asarray(sigma_2d, dtype=np.float64)
    if s2.shape[-2:] != (2, 2):
        raise ValueError(f"pad_tensor_3d expects tensors of shape (..., 2, 2), got {s2.shape}")
    out = np.zeros((*s2.shape[:-2], 3, 3), dtype=np.float64)
    out[..., :2, :2] = s2
    out[..., 2, 2] = np.broadcast_to(np.asarray(sigma_33, dtype=np.float64), s2.shape[:-2])
    return out


def _vtk_array(name: str, values: ArrayLike, n_rows: int, dim: int, where: str) -> NDArray[Any]:
    """Check the row count and bring one data array into VTK layout."""
    a = np.asarray(values)
    if a.ndim == 0 or a.shape[0] != n_rows:
        raise ValueError(
            f"{where} {name!r}: expected {n_rows} rows, got an array of shape {a.shape}"
        )
    if a.dtype == np.bool_:
        a = a.astype(np.uint8)
    if a.ndim == 3:
        if a.shape[1:] == (2, 2):
            raise ValueError(
                f"{where} {name!r}: 2x2 tensors must be made 3x3 first (pad_tensor_3d)"
            )
        if a.shape[1:] != (3, 3):
            raise ValueError(f"{where} {name!r}: unsupported tensor shape {a.shape[1:]}")
        a = a.reshape(n_rows, 9)
    elif a.ndim == 2 and dim == 2 and a.shape[1] == 2:
        a = np.concatenate([a, np.zeros((n_rows, 1), dtype=a.dtype)], axis=1)
    elif a.ndim > 3:
        raise ValueError(f"{where} {name!r}: unsupported array shape {a.shape}")
    return np.ascontiguousarray(a)


class VtkSeriesWriter:
    """Writes ``<basename>_<k:05d>.vtu`` files and keeps ``<basename>.pvd`` up to date.

    Numbering starts at 0 for each writer. Files of an earlier run in the same directory are
    not removed, but the ``.pvd`` lists only the files written by this writer.
    """

    def __init__(self, directory: str | os.PathLike[str], basename: str = "fields") -> None:
        """Prepare the output directory (created when missing).

        Args:
            directory: Where the ``.vtu`` and ``.pvd`` files go.
            basename: File name stem; must not contain a path separator.
        """
        if not basename or os.sep in basename or (os.altsep and os.altsep in basename):
            raise ValueError(f"invalid basename {basename!r}")
        self.directory = Path(directory)
        self.basename = basename
        self.directory.mkdir(parents=True, exist_ok=True)
        self._entries: list[tuple[float, str]] = []

    def restore(self, entries: Sequence[tuple[float, str]]) -> None:
        """Continue a series: take ``entries`` (time, file name) as written, rewrite the .pvd.

        Numbering goes on after them; files numbered beyond them are overwritten as the series
        goes on.
        """
        for _, name in entries:
            if Path(name).name != name or not (self.directory / name).is_file():
                raise ValueError(f"field file {name!r} is missing from {self.directory}")
        self._entries = [(float(t), str(name)) for t, name in entries]
        self._write_pvd()

    @property
    def file_entries(self) -> tuple[tuple[float, str], ...]:
        """``(time, file name)`` of every file written so far."""
        return tuple(self._entries)

    @property
    def pvd_path(self) -> Path:
        """Path of the ``.pvd`` collection file."""
        return self.directory / f"{self.basename}.pvd"

    @property
    def entries(self) -> list[tuple[float, Path]]:
        """``(time, vtu path)`` of every file written so far, in order."""
        return [(t, self.directory / name) for t, name in self._entries]

    def write(
        self,
        time: float,
        points: ArrayLike,
        cells_by_type: Sequence[tuple[str, ArrayLike]],
        point_data: Mapping[str, ArrayLike] | None = None,
        cell_data: Mapping[str, Sequence[ArrayLike]] | None = None,
    ) -> Path:
        """Write one output time and update the collection.

        Args:
            time: Simulation time of this output (finite).
            points: Node coordinates (reference configuration; displacement is written as
                point data for ParaView to warp). *Shape:* ``(n_nodes, dim)``, ``dim`` 2 or 3.
            cells_by_type: Blocks of ``(meshio cell type, connectivity)``, e.g.
                ``[("quad", cells)]``; connectivity *shape* ``(n_cells, nodes_per_cell)``.
            point_data: Name -> values per node. *Shape:* ``(n_nodes,)``, ``(n_nodes, c)``
                or ``(n_nodes, 3, 3)``.
            cell_data: Name -> one array per block of ``cells_by_type``, each with the shapes
                allowed for point data but ``n_cells`` of that block rows.

        Returns:
            Path of the ``.vtu`` file written.

        Raises:
            ValueError: Inconsistent shapes, unknown cell type, or a non-finite time.
        """
        import meshio  # deferred: keeps "import emcontact.io" light

        t = float(time)
        if not np.isfinite(t):
            raise ValueError(f"output time must be finite, got {time!r}")
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] not in (2, 3):
            raise ValueError(f"points must have shape (n_nodes, 2 or 3), got {pts.shape}")
        n_nodes, dim = pts.shape
        if dim == 2:
            pts = np.concatenate([pts, np.zeros((n_nodes, 1))], axis=1)

        blocks: list[tuple[str, NDArray[np.int64]]] = []
        for cell_type, conn in cells_by_type:
            if cell_type not in CELL_NODES:
                raise ValueError(
                    f"unsupported cell type {cell_type!r}; expected one of {', '.join(CELL_NODES)}"
                )
            c = np.asarray(conn, dtype=np.int64)
            if c.ndim != 2 or c.shape[1] != CELL_NODES[cell_type]:
                raise ValueError(
                    f"{cell_type} connectivity must have shape (n_cells, "
                    f"{CELL_NODES[cell_type]}), got {c.shape}"
                )
            if c.size and (c.min() < 0 or c.max() >= n_nodes):
                raise ValueError(
                    f"{cell_type} connectivity refers to nodes outside 0..{n_nodes - 1}"
                )
            blocks.append((cell_type, np.ascontiguousarray(c)))

        pdata = {
            name: _vtk_array(name, v, n_nodes, dim, "point data")
            for name, v in (point_data or {}).items()
        }
        cdata: dict[str, list[NDArray[Any]]] = {}
        for name, per_block in (cell_data or {}).items():
            arrays = list(per_block)
            if len(arrays) != len(blocks):
                raise ValueError(
                    f"cell data {name!r}: expected one array per cell block ({len(blocks)}), "
                    f"got {len(arrays)}"
                )
            cdata[name] = [
                _vtk_array(name, v, c.shape[0], dim, "cell data")
                for v, (_, c) in zip(arrays, blocks, strict=True)
            ]

        k = len(self._entries)
        name = f"{self.basename}_{k:05d}.vtu"
        target = self.directory / name
        mesh = meshio.Mesh(pts, blocks, point_data=pdata, cell_data=cdata)
        tmp = self.directory / f".{name}.tmp"
        try:
            meshio.write(tmp, mesh, file_format="vtu")
            os.replace(tmp, target)
        finally:
            tmp.unlink(missing_ok=True)
        self._entries.append((t, name))
        self._write_pvd()
        return target

    def _write_pvd(self) -> None:
        root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
        collection = ET.SubElement(root, "Collection")
        for t, name in self._entries:
            ET.SubElement(collection, "DataSet", timestep=repr(t), group="", part="0", file=name)
        ET.indent(root)
        data = ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"
        tmp = self.directory / f".{self.basename}.pvd.{os.getpid()}.tmp"
        try:
            with open(tmp, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, self.pvd_path)
        finally:
            tmp.unlink(missing_ok=True)


__all__ = ["CELL_NODES", "VtkSeriesWriter", "pad_tensor_3d", "von_mises"]
