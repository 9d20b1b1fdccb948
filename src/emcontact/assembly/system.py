"""Global assembly of internal forces, tangents, stored energy and stresses for a Model."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from emcontact._typing import FloatArray
from emcontact.assembly.internal_force import (
    ForceMode,
    cell_strain_energies,
    element_forces,
    scatter_matrix,
    scatter_vector,
)
from emcontact.assembly.sparsity import build_pattern
from emcontact.model import Model


@dataclass(frozen=True)
class InvertedCell:
    """First cell of a body where det F <= 0 was met."""

    body: str
    cell: int


class InternalForceAssembler:
    """Assembles f_int and its tangent with preallocated per-cell buffers and a fixed pattern."""

    def __init__(self, model: Model) -> None:
        """Allocate buffers and the stiffness pattern for ``model``."""
        self.model = model
        self.pattern = build_pattern([b.cell_dofs for b in model.bodies], model.n_dofs)
        self._matrix = self.pattern.empty_matrix()
        self._fe = []
        self._ke = []
        self._status = []
        for b in model.bodies:
            n_e = b.cell_dofs.shape[1]
            self._fe.append(np.zeros((b.mesh.n_cells, n_e)))
            self._ke.append(np.zeros((b.mesh.n_cells, n_e, n_e)))
            self._status.append(np.zeros(b.mesh.n_cells, dtype=np.int64))

    def assemble(
        self, mode: ForceMode, u_a: FloatArray, u_b: FloatArray, want_tangent: bool
    ) -> tuple[FloatArray, sp.csr_matrix | None, InvertedCell | None]:
        """Internal force (and tangent w.r.t. u_b) for the scheme's ``mode``.

        Args:
            mode: Evaluation mode.
            u_a: Displacements at t_n. *Shape:* ``(n_dofs,)``.
            u_b: Displacements at t_{n+1} (the Newton unknown). *Shape:* ``(n_dofs,)``.
            want_tangent: Also assemble the tangent.

        Returns:
            (f *shape* ``(n_dofs,)``, K ``(n_dofs, n_dofs)`` CSR or None, first inverted cell
            or None). The returned matrix is reused by the next call.
        """
        dim = self.model.dim
        ua = u_a.reshape(-1, dim)
        ub = u_b.reshape(-1, dim)
        f = np.zeros(self.model.n_dofs)
        data = self._matrix.data
        if want_tangent:
            data[:] = 0.0
        for k, b in enumerate(self.model.bodies):
            fe, ke, st = self._fe[k], self._ke[k], self._status[k]
            element_forces(
                int(mode), b.material_model, b.lame_lambda, b.shear_modulus, b.cells,
                b.geometry.dNdX, b.geometry.wdV, ua, ub, want_tangent, fe, ke, st,
            )  # fmt: skip
            bad = np.flatnonzero(st)
            if bad.size:
                return f, None, InvertedCell(b.name, int(bad[0]))
            scatter_vector(b.cell_dofs, fe, f)
            if want_tangent:
                scatter_matrix(self.pattern.positions[k], ke, data)
        return f, (self._matrix if want_tangent else None), None

    def strain_energy(self, u: FloatArray) -> float:
        """Stored energy sum_e int W(C) dV; NaN if a cell is inverted."""
        dim = self.model.dim
        uu = u.reshape(-1, dim)
        total = 0.0
        for b in self.model.bodies:
            out = np.empty(b.mesh.n_cells)
            cell_strain_energies(
                b.material_model, b.lame_lambda, b.shear_modulus, b.cells,
                b.geometry.dNdX, b.geometry.wdV, uu, out,
            )  # fmt: skip
            total += float(out.sum())
        return total


__all__ = ["InternalForceAssembler", "InvertedCell"]
