"""Global assembly of internal forces, tangents, stored energy and stresses for a Model."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numba import njit, prange

from emcontact._typing import FloatArray
from emcontact.assembly.colouring import TileColouring, tile_colouring
from emcontact.assembly.fused_kernel import assemble_cells
from emcontact.assembly.internal_force import (
    PARALLEL_MIN_CELLS,
    ForceMode,
    cell_strain_energies,
)
from emcontact.assembly.sparsity import build_pattern, node_block_offsets
from emcontact.model import Model


@njit(cache=True, parallel=True)
def _scaled_into(a, x, out):  # type: ignore[no-untyped-def]
    for i in prange(x.shape[0]):
        out[i] = a * x[i]


PARALLEL_MIN_VALUES = 200_000
"""Below this many values a NumPy pass is faster than starting the threads."""


@dataclass(frozen=True)
class MatrixCombination:
    """Ask :meth:`InternalForceAssembler.assemble` for ``w K + c B`` instead of the tangent K.

    The Newton matrix of a step without constraint rows, ``w K + c_M M``, is then written in the
    assembly pass itself (``out`` starts as ``c B``, the cells add ``w`` times their tangent),
    without a separate pass over the values.

    Attributes:
        w: Weight of the tangent.
        c: Weight of ``other``.
        other: CSR values of a matrix on the stiffness pattern (the mass). *Shape:* ``(nnz,)``.
        out: Where the values go; the returned matrix shares it. *Shape:* ``(nnz,)``.
    """

    w: float
    c: float
    other: FloatArray
    out: FloatArray


@dataclass(frozen=True)
class InvertedCell:
    """First cell of a body where det F <= 0 was met."""

    body: str
    cell: int


@dataclass(frozen=True)
class BodyLayout:
    """What the fused kernel needs of one body besides its geometry.

    Attributes:
        tiles: Tile colouring of the cells (:func:`emcontact.assembly.colouring.tile_colouring`).
        cell_dofs: Global dofs per cell, int64. *Shape:* ``(n_cells, n_en dim)``.
        offsets: Node-block offsets in the CSR rows
            (:func:`emcontact.assembly.sparsity.node_block_offsets`).
        parallel: Whether the body has enough cells for the parallel path.
    """

    tiles: TileColouring
    cell_dofs: np.ndarray
    offsets: np.ndarray
    parallel: bool


class InternalForceAssembler:
    """Assembles f_int and its tangent straight into a global vector and a fixed CSR pattern."""

    def __init__(self, model: Model) -> None:
        """Build the stiffness pattern, the cell colourings and the CSR offset tables."""
        self.model = model
        self.pattern = build_pattern([b.cell_dofs for b in model.bodies], model.n_dofs)
        self._matrix = self.pattern.empty_matrix()
        self._indptr = np.ascontiguousarray(self.pattern.indptr, dtype=np.int64)
        self._status = []
        self.layouts: list[BodyLayout] = []
        for k, b in enumerate(model.bodies):
            self._status.append(np.zeros(b.mesh.n_cells, dtype=np.int64))
            cell_dofs = np.ascontiguousarray(b.cell_dofs, dtype=np.int64)
            tiles = tile_colouring(b.cells, model.n_nodes)
            offsets = node_block_offsets(
                self.pattern, cell_dofs, self.pattern.positions[k], model.dim
            )
            self.layouts.append(
                BodyLayout(tiles, cell_dofs, offsets, b.mesh.n_cells >= PARALLEL_MIN_CELLS)
            )
        # the last force-only evaluation: (mode, u_a, u_b, f)
        self._last_force: tuple[ForceMode, FloatArray, FloatArray, FloatArray] | None = None

    def assemble(
        self,
        mode: ForceMode,
        u_a: FloatArray,
        u_b: FloatArray,
        want_tangent: bool,
        combine: MatrixCombination | None = None,
    ) -> tuple[FloatArray, sp.csr_matrix | None, InvertedCell | None]:
        """Internal force (and tangent w.r.t. u_b) for the scheme's ``mode``.

        Args:
            mode: Evaluation mode.
            u_a: Displacements at t_n. *Shape:* ``(n_dofs,)``.
            u_b: Displacements at t_{n+1} (the Newton unknown). *Shape:* ``(n_dofs,)``.
            want_tangent: Also assemble the tangent.
            combine: With the tangent, return ``w K + c B`` in ``combine.out`` instead of K.

        Returns:
            (f *shape* ``(n_dofs,)``, K (or ``w K + c B``) ``(n_dofs, n_dofs)`` CSR or None,
            first inverted cell or None). K is reused by the next call; with ``combine`` the
            matrix's values are ``combine.out``, which the assembler does not keep.

        A force-only call at the mode and displacements of the last force-only call returns
        (a copy of) its force without evaluating the cells again: a Newton solve of the
        active-set loop that stops where the set changes leaves the next solve its iterate.
        """
        last = self._last_force
        if (
            not want_tangent
            and last is not None
            and last[0] is mode
            and np.array_equal(last[2], u_b)
            and np.array_equal(last[1], u_a)
        ):
            return last[3].copy(), None, None
        dim = self.model.dim
        ua = u_a.reshape(-1, dim)
        ub = u_b.reshape(-1, dim)
        f = np.zeros(self.model.n_dofs)
        data = self._matrix.data
        scale = 1.0
        if want_tangent and combine is not None:
            data = combine.out
            scale = float(combine.w)
            if data.shape[0] < PARALLEL_MIN_VALUES:
                np.multiply(combine.other, combine.c, out=data)
            else:
                _scaled_into(float(combine.c), combine.other, data)
        elif want_tangent:
            data[:] = 0.0
        for k, b in enumerate(self.model.bodies):
            lay, st = self.layouts[k], self._status[k]
            assemble_cells(
                int(mode), b.material_model, b.lame_lambda, b.shear_modulus, b.cells,
                b.geometry.dNdX, b.geometry.wdV, ua, ub, want_tangent, lay.tiles,
                lay.cell_dofs, self._indptr, lay.offsets, f, data, st, lay.parallel,
                tangent_scale=scale,
            )  # fmt: skip
            bad = np.flatnonzero(st)
            if bad.size:
                return f, None, InvertedCell(b.name, int(bad[0]))
        if not want_tangent:
            self._last_force = (mode, u_a.copy(), u_b.copy(), f.copy())
            return f, None, None
        if combine is None:
            return f, self._matrix, None
        A = sp.csr_matrix(
            (data, self._matrix.indices, self._matrix.indptr), shape=self._matrix.shape
        )
        A.has_canonical_format = True  # the stiffness pattern: sorted and unique
        return f, A, None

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


__all__ = [
    "BodyLayout",
    "InternalForceAssembler",
    "InvertedCell",
    "MatrixCombination",
]
