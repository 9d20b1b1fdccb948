"""Cell-averaged Cauchy stress for output.

sigma = F S F^T / J at each Gauss point, averaged over the cell with the weights w det J. In
plane strain the out-of-plane component is sigma_33 = S_33 / J (F_33 = 1), with S_33 given by
the material.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from emcontact._typing import FloatArray
from emcontact.assembly.internal_force import (
    PARALLEL_MIN_CELLS,
    _deformation_gradient,
    _det,
    _right_cauchy_green,
    parallel_chunks,
)
from emcontact.materials.base import out_of_plane_pk2, pk2_stress
from emcontact.model import BodyModel


@njit(cache=True)
def _cell_cauchy(c0, c1, model, lam, mu, cells, dNdX, wdV, u, out):  # type: ignore[no-untyped-def]
    n_qp, _, dim = dNdX.shape[1:]
    F = np.empty((dim, dim))
    C = np.empty((dim, dim))
    S = np.empty((dim, dim))
    acc = np.zeros((3, 3))
    for c in range(c0, c1):
        acc[:, :] = 0.0
        vol = 0.0
        for q in range(n_qp):
            _deformation_gradient(u, cells[c], dNdX[c, q], F)
            J = _det(F)
            w = wdV[c, q]
            if J <= 0.0:
                acc[:, :] = np.nan
                break
            _right_cauchy_green(F, C)
            pk2_stress(model, lam, mu, C, S)
            for i in range(dim):
                for j in range(dim):
                    s = 0.0
                    for I in range(dim):
                        for K in range(dim):
                            s += F[i, I] * S[I, K] * F[j, K]
                    acc[i, j] += w * s / J
            if dim == 2:
                acc[2, 2] += w * out_of_plane_pk2(model, lam, mu, C) / J
            vol += w
        for i in range(3):
            for j in range(3):
                out[c, i, j] = acc[i, j] / vol


@njit(cache=True, parallel=True)
def _cell_cauchy_parallel(model, lam, mu, cells, dNdX, wdV, u, out, n_chunks):  # type: ignore[no-untyped-def]
    n_cells = wdV.shape[0]
    for chunk in prange(n_chunks):
        _cell_cauchy(
            chunk * n_cells // n_chunks, (chunk + 1) * n_cells // n_chunks,
            model, lam, mu, cells, dNdX, wdV, u, out,
        )  # fmt: skip


def cell_cauchy_stress(body: BodyModel, u: FloatArray) -> FloatArray:
    """Cell-averaged Cauchy stress of one body.

    Args:
        body: The body.
        u: Displacements of all nodes of the model. *Shape:* ``(n_nodes, dim)``.

    Returns:
        *Shape:* ``(n_cells, 3, 3)`` (plane-strain sigma_33 filled in 2D).
    """
    n_cells = body.mesh.n_cells
    out = np.empty((n_cells, 3, 3))
    args = (
        body.material_model, body.lame_lambda, body.shear_modulus, body.cells,
        body.geometry.dNdX, body.geometry.wdV, u, out,
    )  # fmt: skip
    if n_cells < PARALLEL_MIN_CELLS:  # on the calling thread: starting threads costs more
        _cell_cauchy(0, n_cells, *args)
    else:
        _cell_cauchy_parallel(*args, parallel_chunks(n_cells))
    return out


__all__ = ["cell_cauchy_stress"]
