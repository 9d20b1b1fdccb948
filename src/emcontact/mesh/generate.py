"""Structured mesh generators.

Every generator returns a :class:`~emcontact.mesh.mesh.Mesh` with positively oriented cells
and named boundary sets: each name is both a node set and an outward-oriented facet set.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from emcontact._typing import FloatArray, IntArray
from emcontact.errors import MeshError
from emcontact.mesh.mesh import CellType, Mesh
from emcontact.mesh.topology import boundary_facets, check_cells, facets_in_node_set

# --------------------------------------------------------------------------- validation


def _length(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise MeshError(f"{name} must be a number, got {name}={value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise MeshError(f"{name} must be positive and finite, got {name}={value!r}")
    return v


def _count(name: str, value: int, minimum: int = 1) -> int:
    if isinstance(value, bool):
        raise MeshError(f"{name} must be an integer >= {minimum}, got {name}={value!r}")
    try:
        v = operator.index(value)
    except TypeError:
        raise MeshError(f"{name} must be an integer >= {minimum}, got {name}={value!r}") from None
    if v < minimum:
        raise MeshError(f"{name} must be an integer >= {minimum}, got {name}={value!r}")
    return v


def _point(name: str, value: ArrayLike, dim: int) -> FloatArray:
    try:
        p = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise MeshError(f"{name} must be {dim} numbers, got {name}={value!r}") from None
    if p.shape != (dim,) or not np.all(np.isfinite(p)):
        raise MeshError(f"{name} must be {dim} finite numbers, got {name}={value!r}")
    return p


def _lengths(name: str, value: ArrayLike, dim: int) -> tuple[float, ...]:
    p = _point(name, value, dim)
    if np.any(p <= 0.0):
        raise MeshError(f"{name} must be positive, got {name}={value!r}")
    return tuple(float(v) for v in p)


def _counts(name: str, value: Sequence[int], dim: int) -> tuple[int, ...]:
    try:
        items = list(value)
    except TypeError:
        raise MeshError(f"{name} must be {dim} integers >= 1, got {name}={value!r}") from None
    if len(items) != dim:
        raise MeshError(f"{name} must be {dim} integers >= 1, got {name}={value!r}")
    out = []
    for i, item in enumerate(items):
        out.append(_count(f"{name}[{i}]", item))
    return tuple(out)


# --------------------------------------------------------------------------- assembly


def _finish(
    nodes: FloatArray, cells: IntArray, cell_type: CellType, node_sets: dict[str, IntArray]
) -> Mesh:
    """Build the mesh, attach facet sets derived from the node sets and check orientation."""
    boundary = boundary_facets(cells, cell_type)
    facet_sets = {name: facets_in_node_set(boundary, ids) for name, ids in node_sets.items()}
    mesh = Mesh(
        nodes=nodes,
        cells=cells,
        cell_type=cell_type,
        node_sets=node_sets,
        facet_sets=facet_sets,
    )
    check_cells(mesh)
    return mesh


# --------------------------------------------------------------------------- 2D


def rectangle(
    origin: ArrayLike = (0.0, 0.0),
    size: ArrayLike = (1.0, 1.0),
    cells: Sequence[int] = (1, 1),
) -> Mesh:
    """A structured quad4 mesh of an axis-aligned rectangle.

    Node ``(i, j)`` (``0 <= i <= nx``, ``0 <= j <= ny``) has index ``i + (nx + 1) * j``.

    Args:
        origin: Lower-left corner ``(x0, y0)``.
        size: Side lengths ``(lx, ly)``, positive.
        cells: Cell counts ``(nx, ny)``, each >= 1.

    Returns:
        The mesh with sets ``"left"``, ``"right"``, ``"bottom"``, ``"top"``.

    Raises:
        MeshError: On invalid arguments.
    """
    o = _point("origin", origin, 2)
    lx, ly = _lengths("size", size, 2)
    nx, ny = _counts("cells", cells, 2)
    xs = o[0] + lx * np.arange(nx + 1) / nx
    ys = o[1] + ly * np.arange(ny + 1) / ny
    gx, gy = np.meshgrid(xs, ys, indexing="xy")  # shape (ny + 1, nx + 1)
    nodes = np.stack([gx.ravel(), gy.ravel()], axis=1)
    ids = np.arange((nx + 1) * (ny + 1), dtype=np.int64).reshape(ny + 1, nx + 1)
    cells_arr = np.stack([ids[:-1, :-1], ids[:-1, 1:], ids[1:, 1:], ids[1:, :-1]], axis=-1).reshape(
        -1, 4
    )
    node_sets = {
        "left": ids[:, 0].copy(),
        "right": ids[:, -1].copy(),
        "bottom": ids[0, :].copy(),
        "top": ids[-1, :].copy(),
    }
    return _finish(nodes, cells_arr, CellType.QUAD4, node_sets)


def ring(
    inner_radius: float,
    outer_radius: float,
    cells_around: int,
    cells_through: int,
    center: ArrayLike = (0.0, 0.0),
) -> Mesh:
    """A structured quad4 mesh of an annulus, periodic around (no duplicate nodes).

    Node ``(j, i)`` at radius ``r_j = r_i + (r_o - r_i) j / cells_through`` and angle
    ``2 pi i / cells_around`` has index ``i + cells_around * j``. Nodes lie exactly on the
    circles; the edges between them are straight, so the meshed area is that of the polygonal
    annulus, ``cells_around / 2 * sin(2 pi / cells_around) * (r_o^2 - r_i^2)``.

    Args:
        inner_radius: Inner radius, > 0.
        outer_radius: Outer radius, > ``inner_radius``.
        cells_around: Cells in the circumferential direction, >= 3.
        cells_through: Cells through the thickness, >= 1.
        center: Centre ``(x, y)``.

    Returns:
        The mesh with sets ``"outer"`` and ``"inner"``.

    Raises:
        MeshError: On invalid arguments.
    """
    ri = _length("inner_radius", inner_radius)
    ro = _length("outer_radius", outer_radius)
    if ri >= ro:
        raise MeshError(
            f"inner_radius must be smaller than outer_radius, got inner_radius={inner_radius!r}, "
            f"outer_radius={outer_radius!r}"
        )
    na = _count("cells_around", cells_around, 3)
    nt = _count("cells_through", cells_through, 1)
    c = _point("center", center, 2)
    radii = ri + (ro - ri) * np.arange(nt + 1) / nt
    radii[-1] = ro
    theta = 2.0 * np.pi * np.arange(na) / na
    r, t = np.meshgrid(radii, theta, indexing="ij")  # shape (nt + 1, na)
    nodes = np.stack([c[0] + r * np.cos(t), c[1] + r * np.sin(t)], axis=-1).reshape(-1, 2)
    ids = np.arange((nt + 1) * na, dtype=np.int64).reshape(nt + 1, na)
    nxt = np.roll(ids, -1, axis=1)
    # reference xi runs outward, eta counter-clockwise: positive orientation
    cells_arr = np.stack([ids[:-1], ids[1:], nxt[1:], nxt[:-1]], axis=-1).reshape(-1, 4)
    node_sets = {"outer": ids[-1].copy(), "inner": ids[0].copy()}
    return _finish(nodes, cells_arr, CellType.QUAD4, node_sets)


# --------------------------------------------------------------------------- 3D


def box(
    origin: ArrayLike = (0.0, 0.0, 0.0),
    size: ArrayLike = (1.0, 1.0, 1.0),
    cells: Sequence[int] = (1, 1, 1),
) -> Mesh:
    """A structured hex8 mesh of an axis-aligned box.

    Node ``(i, j, k)`` has index ``i + (nx + 1) * (j + (ny + 1) * k)``.

    Args:
        origin: Minimum corner ``(x0, y0, z0)``.
        size: Side lengths ``(lx, ly, lz)``, positive.
        cells: Cell counts ``(nx, ny, nz)``, each >= 1.

    Returns:
        The mesh with sets ``"xmin"``, ``"xmax"``, ``"ymin"``, ``"ymax"``, ``"zmin"``,
        ``"zmax"``.

    Raises:
        MeshError: On invalid arguments.
    """
    o = _point("origin", origin, 3)
    lx, ly, lz = _lengths("size", size, 3)
    nx, ny, nz = _counts("cells", cells, 3)
    xs = o[0] + lx * np.arange(nx + 1) / nx
    ys = o[1] + ly * np.arange(ny + 1) / ny
    zs = o[2] + lz * np.arange(nz + 1) / nz
    gz, gy, gx = np.meshgrid(zs, ys, xs, indexing="ij")  # shape (nz + 1, ny + 1, nx + 1)
    nodes = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
    ids = np.arange((nx + 1) * (ny + 1) * (nz + 1), dtype=np.int64).reshape(nz + 1, ny + 1, nx + 1)
    lo, hi = ids[:-1], ids[1:]
    cells_arr = np.stack(
        [
            lo[:, :-1, :-1],
            lo[:, :-1, 1:],
            lo[:, 1:, 1:],
            lo[:, 1:, :-1],
            hi[:, :-1, :-1],
            hi[:, :-1, 1:],
            hi[:, 1:, 1:],
            hi[:, 1:, :-1],
        ],
        axis=-1,
    ).reshape(-1, 8)
    node_sets = {
        "xmin": ids[:, :, 0].ravel(),
        "xmax": ids[:, :, -1].ravel(),
        "ymin": ids[:, 0, :].ravel(),
        "ymax": ids[:, -1, :].ravel(),
        "zmin": ids[0, :, :].ravel(),
        "zmax": ids[-1, :, :].ravel(),
    }
    return _finish(nodes, cells_arr, CellType.HEX8, node_sets)


def _frame(axis: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A right-handed orthonormal frame ``(u, v, a)`` with ``a`` along ``axis``."""
    a = axis / np.linalg.norm(axis)
    helper = np.zeros(3)
    helper[int(np.argmin(np.abs(a)))] = 1.0
    u = np.cross(a, helper)
    u /= np.linalg.norm(u)
    v = np.cross(a, u)
    return u, v, a


def hollow_torus(
    major_radius: float,
    tube_outer_radius: float,
    wall_thickness: float,
    cells_major: int,
    cells_minor: int,
    cells_wall: int,
    center: ArrayLike = (0.0, 0.0, 0.0),
    axis: ArrayLike = (0.0, 0.0, 1.0),
) -> Mesh:
    """A structured hex8 mesh of a hollow torus (a tube with a wall), periodic in both angles.

    The tube's centre line is the circle of radius ``major_radius`` about ``axis`` through
    ``center``; its cross-section is the annulus between radii
    ``tube_outer_radius - wall_thickness`` and ``tube_outer_radius``. With a right-handed frame
    ``(u, v, a)``, ``a = axis / |axis|``, the node at wall radius ``rho``, major angle ``phi``
    and minor angle ``psi`` is
    ``center + (R + rho cos psi) (cos phi u + sin phi v) + rho sin psi a``; node
    ``(i_rho, i_phi, i_psi)`` has index ``i_rho + (cells_wall + 1) * (i_phi + cells_major *
    i_psi)``.

    Args:
        major_radius: Radius ``R`` of the centre line, > ``tube_outer_radius``.
        tube_outer_radius: Outer tube radius ``a``, > 0.
        wall_thickness: Wall thickness, ``0 < wall_thickness < tube_outer_radius``.
        cells_major: Cells along the centre line, >= 3.
        cells_minor: Cells around the tube, >= 3.
        cells_wall: Cells through the wall, >= 1.
        center: Centre of the torus.
        axis: Symmetry axis (any non-zero vector).

    Returns:
        The mesh with sets ``"outer"`` (outer tube surface) and ``"inner"`` (inner tube
        surface).

    Raises:
        MeshError: On invalid arguments.
    """
    big_r = _length("major_radius", major_radius)
    a_out = _length("tube_outer_radius", tube_outer_radius)
    t_wall = _length("wall_thickness", wall_thickness)
    if t_wall >= a_out:
        raise MeshError(
            "wall_thickness must be smaller than tube_outer_radius, got "
            f"wall_thickness={wall_thickness!r}, tube_outer_radius={tube_outer_radius!r}"
        )
    if a_out >= big_r:
        raise MeshError(
            "tube_outer_radius must be smaller than major_radius, got "
            f"tube_outer_radius={tube_outer_radius!r}, major_radius={major_radius!r}"
        )
    n_major = _count("cells_major", cells_major, 3)
    n_minor = _count("cells_minor", cells_minor, 3)
    n_wall = _count("cells_wall", cells_wall, 1)
    c = _point("center", center, 3)
    ax = _point("axis", axis, 3)
    if not np.linalg.norm(ax) > 0.0:
        raise MeshError(f"axis must be a non-zero vector, got axis={axis!r}")
    u, v, a = _frame(ax)

    a_in = a_out - t_wall
    rho = a_in + t_wall * np.arange(n_wall + 1) / n_wall
    rho[-1] = a_out
    phi = 2.0 * np.pi * np.arange(n_major) / n_major
    psi = 2.0 * np.pi * np.arange(n_minor) / n_minor
    g_psi, g_phi, g_rho = np.meshgrid(psi, phi, rho, indexing="ij")  # (n_minor, n_major, nw+1)
    radial = big_r + g_rho * np.cos(g_psi)
    e1 = np.cos(g_phi)[..., None] * u + np.sin(g_phi)[..., None] * v
    nodes = c + radial[..., None] * e1 + (g_rho * np.sin(g_psi))[..., None] * a
    nodes = nodes.reshape(-1, 3)

    ids = np.arange(n_minor * n_major * (n_wall + 1), dtype=np.int64).reshape(
        n_minor, n_major, n_wall + 1
    )
    # reference axes: xi = rho (outward through the wall), eta = phi, zeta = psi;
    # d x/d rho . (d x/d phi x d x/d psi) = rho (R + rho cos psi) > 0
    p0 = ids
    p1 = np.roll(ids, -1, axis=1)  # phi + 1
    lo0, lo1 = p0, p1
    hi0, hi1 = np.roll(p0, -1, axis=0), np.roll(p1, -1, axis=0)  # psi + 1
    cells_arr = np.stack(
        [
            lo0[:, :, :-1],
            lo0[:, :, 1:],
            lo1[:, :, 1:],
            lo1[:, :, :-1],
            hi0[:, :, :-1],
            hi0[:, :, 1:],
            hi1[:, :, 1:],
            hi1[:, :, :-1],
        ],
        axis=-1,
    ).reshape(-1, 8)
    node_sets = {"outer": ids[:, :, -1].ravel(), "inner": ids[:, :, 0].ravel()}
    return _finish(nodes, cells_arr, CellType.HEX8, node_sets)


__all__ = ["box", "hollow_torus", "rectangle", "ring"]
