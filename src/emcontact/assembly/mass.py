"""Consistent and lumped mass matrices.

The node-level mass is M_ab = int_{Omega_0} rho N_a N_b dV (times the thickness in 2D); the dof
mass is M_ab I_dim in node-major dof order. Lumping uses row sums, which are positive for
bilinear and trilinear cells. The momenta p = M v and J = sum_ab M_ab x_a x v_b are computed
with the same matrix, so their conservation is exact for either choice.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from emcontact._typing import FloatArray, IntArray


def node_mass_matrix(
    cells: IntArray, N: FloatArray, wdV: FloatArray, density: float, n_nodes: int, lumped: bool
) -> sp.csr_matrix:
    """Node-level mass matrix of one body in global node numbering.

    Args:
        cells: Global node ids per cell. *Shape:* ``(n_cells, n_en)``.
        N: Shape function values at Gauss points. *Shape:* ``(n_qp, n_en)``.
        wdV: Integration weights. *Shape:* ``(n_cells, n_qp)``.
        density: Mass density rho.
        n_nodes: Total number of nodes (all bodies).
        lumped: Row-sum lumping.

    Returns:
        Sparse ``(n_nodes, n_nodes)`` matrix.
    """
    me = density * np.einsum("cq,qa,qb->cab", wdV, N, N)  # (n_cells, n_en, n_en)
    n_en = cells.shape[1]
    if lumped:
        d = np.zeros(n_nodes)
        np.add.at(d, cells.ravel(), me.sum(axis=2).ravel())
        return sp.diags(d, format="csr")
    rows = np.repeat(cells, n_en, axis=1).ravel()
    cols = np.tile(cells, (1, n_en)).ravel()
    m = sp.csr_matrix((me.ravel(), (rows, cols)), shape=(n_nodes, n_nodes))
    m.sum_duplicates()
    return m


def dof_mass_matrix(node_mass: sp.csr_matrix, dim: int) -> sp.csr_matrix:
    """Expand a node mass matrix to dofs: M_dof = M_node (x) I_dim (node-major order)."""
    return sp.kron(node_mass, sp.identity(dim), format="csr")


__all__ = ["dof_mass_matrix", "node_mass_matrix"]
