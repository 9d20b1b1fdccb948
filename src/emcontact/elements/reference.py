"""Reference cells: shape functions, their reference gradients and Gauss rules.

Cells: ``quad4`` on [-1, 1]^2 (corners counter-clockwise from (-1, -1)) and ``hex8`` on
[-1, 1]^3 (VTK order). Facets: 2-node lines on [-1, 1] and 4-node quads on [-1, 1]^2.
Full Gauss integration: 2 points per direction, exact for the bilinear / trilinear mass
integrand per direction (degree 3).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from emcontact._typing import FloatArray
from emcontact.mesh.mesh import CellType

_G = 1.0 / np.sqrt(3.0)

QUAD4_CORNERS = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
HEX8_CORNERS = np.array(
    [
        [-1.0, -1.0, -1.0],
        [1.0, -1.0, -1.0],
        [1.0, 1.0, -1.0],
        [-1.0, 1.0, -1.0],
        [-1.0, -1.0, 1.0],
        [1.0, -1.0, 1.0],
        [1.0, 1.0, 1.0],
        [-1.0, 1.0, 1.0],
    ]
)
LINE2_CORNERS = np.array([[-1.0], [1.0]])


@dataclass(frozen=True)
class ReferenceRule:
    """Shape data of a reference cell at its Gauss points.

    Attributes:
        points: Gauss points. *Shape:* ``(n_qp, ref_dim)``.
        weights: Gauss weights. *Shape:* ``(n_qp,)``.
        values: N_a at the points. *Shape:* ``(n_qp, n_nodes)``.
        gradients: dN_a/dxi_j at the points. *Shape:* ``(n_qp, n_nodes, ref_dim)``.
    """

    points: FloatArray
    weights: FloatArray
    values: FloatArray
    gradients: FloatArray


def gauss_points(ref_dim: int, n: int = 2) -> tuple[FloatArray, FloatArray]:
    """Tensor-product Gauss-Legendre rule on [-1, 1]^ref_dim with ``n`` points per direction.

    Returns:
        (points of *shape* ``(n**ref_dim, ref_dim)``, weights of *shape* ``(n**ref_dim,)``).
    """
    x, w = np.polynomial.legendre.leggauss(n)
    pts = np.array(list(itertools.product(x, repeat=ref_dim)), dtype=np.float64)[:, ::-1]
    wts = np.array([np.prod(c) for c in itertools.product(w, repeat=ref_dim)], dtype=np.float64)
    return np.ascontiguousarray(pts), wts


def multilinear_shape(corners: FloatArray, points: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Multilinear Lagrange shape functions N_a(xi) = prod_j (1 + xi_j c_aj) / 2.

    Args:
        corners: Reference corners. *Shape:* ``(n_nodes, ref_dim)``.
        points: Evaluation points. *Shape:* ``(n_pts, ref_dim)``.

    Returns:
        Values *shape* ``(n_pts, n_nodes)`` and gradients *shape* ``(n_pts, n_nodes, ref_dim)``.
    """
    factors = 0.5 * (1.0 + points[:, None, :] * corners[None, :, :])  # (n_pts, n_nodes, d)
    values = np.prod(factors, axis=2)
    d = corners.shape[1]
    grads = np.empty((points.shape[0], corners.shape[0], d))
    for j in range(d):
        others = np.delete(factors, j, axis=2)
        grads[:, :, j] = 0.5 * corners[None, :, j] * np.prod(others, axis=2)
    return values, grads


def cell_rule(cell_type: CellType) -> ReferenceRule:
    """Full-integration Gauss rule and shape data of a reference cell."""
    corners = QUAD4_CORNERS if cell_type is CellType.QUAD4 else HEX8_CORNERS
    pts, wts = gauss_points(cell_type.dim)
    vals, grads = multilinear_shape(corners, pts)
    return ReferenceRule(pts, wts, vals, grads)


def facet_rule(cell_type: CellType) -> ReferenceRule:
    """Gauss rule and shape data of the facets (lines in 2D, quads in 3D) of a cell type."""
    corners = LINE2_CORNERS if cell_type is CellType.QUAD4 else QUAD4_CORNERS
    pts, wts = gauss_points(cell_type.dim - 1)
    vals, grads = multilinear_shape(corners, pts)
    return ReferenceRule(pts, wts, vals, grads)


__all__ = ["ReferenceRule", "cell_rule", "facet_rule", "gauss_points", "multilinear_shape"]
