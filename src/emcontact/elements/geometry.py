"""Per-cell reference geometry: material shape gradients and integration weights.

For a total Lagrangian formulation everything that depends only on the reference
configuration is computed once: dN_a/dX at each Gauss point and the weights w_qp det J
(times the out-of-plane thickness in 2D).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from emcontact._typing import FloatArray
from emcontact.elements.reference import cell_rule
from emcontact.errors import MeshError
from emcontact.mesh.mesh import Mesh


@dataclass(frozen=True)
class CellGeometry:
    """Reference geometry of all cells of one mesh.

    Attributes:
        dNdX: Material gradients of the shape functions.
            *Shape:* ``(n_cells, n_qp, n_cell_nodes, dim)``.
        wdV: Integration weights w_qp * det J * thickness. *Shape:* ``(n_cells, n_qp)``.
        N: Shape function values at the Gauss points. *Shape:* ``(n_qp, n_cell_nodes)``.
    """

    dNdX: FloatArray
    wdV: FloatArray
    N: FloatArray


def cell_geometry(mesh: Mesh, thickness: float = 1.0) -> CellGeometry:
    """Compute :class:`CellGeometry` for a mesh.

    Raises:
        MeshError: If any cell has det J <= 0 at a Gauss point (inverted or degenerate cell);
            the message lists the first offending cell ids.
    """
    rule = cell_rule(mesh.cell_type)
    X = mesh.nodes[mesh.cells]  # (n_cells, n_nodes, dim)
    # J_ij = dX_i/dxi_j = sum_a X_ai dN_a/dxi_j
    J = np.einsum("cai,qaj->cqij", X, rule.gradients)
    det = np.linalg.det(J)
    bad = np.nonzero(np.any(det <= 0.0, axis=1))[0]
    if bad.size:
        shown = ", ".join(str(int(c)) for c in bad[:10])
        raise MeshError(
            f"{bad.size} cell(s) have det J <= 0 (inverted or degenerate), first: {shown}"
        )
    Jinv = np.linalg.inv(J)
    # dN/dX_k = dN/dxi_j dxi_j/dX_k
    dNdX = np.einsum("qaj,cqjk->cqak", rule.gradients, Jinv)
    wdV = det * rule.weights[None, :] * thickness
    return CellGeometry(
        np.ascontiguousarray(dNdX), np.ascontiguousarray(wdV), np.ascontiguousarray(rule.values)
    )


__all__ = ["CellGeometry", "cell_geometry"]
