"""Internal force and tangent assembled straight into the global vector and CSR values.

The same quantities as :func:`emcontact.assembly.internal_force.element_forces` followed by
``scatter_vector`` and ``scatter_matrix`` (the per-cell reference kernels, kept as their twin
for the tests), computed in one pass per cell with fixed-size loops and no allocation inside
the cell loop.

Tangent per Gauss point, for the node pair (a, b) (notation of
:mod:`emcontact.assembly.internal_force`):

    K_aibk = sum_JL dN_aJ H_iJkL dN_bL,
    H_iJkL = w (2 c sum_IK F_f,iI D_IJKL F_t,kK + g delta_ik S_JL),

formed as ``U_JibK = sum_L H_iJkL dN_bL`` and then ``K_aibk += sum_J dN_aJ U_Jibk``: about
2900 multiply-adds per hex8 Gauss point (H included), the largest part (1728) in loops over
the 72 contiguous entries (i, b, k) of node a's rows, which the compiler vectorises; the Voigt
B-matrix form needs about 4300, in short loops.

The cell loops are compiled with :data:`_FASTMATH` (contraction to fused multiply-adds and
reassociation of sums), which changes the values at the level of round-off only.

Cells are processed colour by colour in tiles (:mod:`emcontact.assembly.colouring`), the
tiles of one colour in parallel; every global entry receives its contributions in the same
order whatever the thread count, so the result is deterministic.
"""

from __future__ import annotations

import numpy as np
from numba import get_num_threads, njit, prange

from emcontact._typing import FloatArray, IntArray
from emcontact.assembly.colouring import TileColouring
from emcontact.assembly.internal_force import _det, _right_cauchy_green
from emcontact.materials.base import WORK_SLOTS, algorithmic_stress_work, stress_tangent_work

_FASTMATH = {"contract", "reassoc", "nsz", "arcp"}
"""LLVM flags of the cell loops: fused multiply-adds and reordered sums (about 8 % faster on
the tori). Infinities and NaN keep their IEEE meaning (no ``nnan``/``ninf``), so non-finite
values are still detected; ``det F`` (inlined) may round differently, so an exactly degenerate
cell (det F = 0) can come out at +-1 ulp of zero. numba passes these flags on to the functions
it compiles from inside the loops unless their own are set: the material kernels set
``fastmath=False`` (:func:`emcontact.materials.wrapper.jit`) and keep strict IEEE arithmetic
whatever is compiled first (the Gonzalez correction divides a difference of energies by
``|C_b - C_a|^2``), which bit-for-bit resumes rely on."""


@njit(cache=True, inline="always", fastmath=_FASTMATH)
def _gradient(dim, nen, ue, dNt, F):  # type: ignore[no-untyped-def]
    """F = I + sum_{a >= 1} ue[:, a] (x) dNt[:, a] (ue relative to the first node)."""
    for i in range(dim):
        for J in range(dim):
            s = 1.0 if i == J else 0.0
            for a in range(1, nen):
                s += ue[i, a] * dNt[J, a]
            F[i, J] = s


@njit(cache=True, inline="always", fastmath=_FASTMATH)
def _cells_impl(  # type: ignore[no-untyped-def]
    dim, nen, lo, hi, order, mode, model, lam, mu, cells, dNdX, wdV, ua, ub, want_tangent,
    cell_dofs, indptr, offsets, f, data, status, scatter, wscale,
):  # fmt: skip
    n_qp = dNdX.shape[1]
    uea = np.zeros((dim, nen))
    ueb = np.empty((dim, nen))
    dNt = np.empty((dim, nen))
    Fa = np.empty((dim, dim))
    Fb = np.empty((dim, dim))
    Ff = np.empty((dim, dim))
    Ca = np.empty((dim, dim))
    Cb = np.empty((dim, dim))
    S = np.empty((dim, dim))
    P = np.empty((dim, dim))
    D = np.empty((dim, dim, dim, dim))
    X = np.empty((dim, dim, dim, dim))
    n_d3 = dim * dim * dim
    Dv = D.reshape((dim, n_d3))
    Xv = X.reshape((dim, n_d3))
    H = np.empty((dim, dim, dim, dim))
    n_row = dim * nen * dim
    U = np.empty((dim, n_row))
    work = np.empty((WORK_SLOTS, dim, dim))
    fe = np.empty((dim, nen))
    ke = np.empty((nen, n_row))  # ke[a, (i nen + b) dim + k] = K_(a i)(b k)
    for j in range(lo, hi):
        c = order[j]
        cn = cells[c]
        n0 = cn[0]
        for a in range(nen):
            n = cn[a]
            for i in range(dim):
                ueb[i, a] = ub[n, i] - ub[n0, i]
                fe[i, a] = 0.0
        if mode != 0:
            for a in range(nen):
                n = cn[a]
                for i in range(dim):
                    uea[i, a] = ua[n, i] - ua[n0, i]
        if want_tangent:
            ke[:] = 0.0
        st = 0
        for q in range(n_qp):
            w = wdV[c, q]
            for a in range(nen):
                for J in range(dim):
                    dNt[J, a] = dNdX[c, q, a, J]
            _gradient(dim, nen, ueb, dNt, Fb)
            if _det(Fb) <= 0.0:
                st = 1
                break
            if mode == 0:
                _right_cauchy_green(Fb, Cb)
                st = stress_tangent_work(dim, model, lam, mu, Cb, want_tangent, S, D, work)
                Ff[:] = Fb
                geo = 1.0
                cfac = 1.0
            else:
                _gradient(dim, nen, uea, dNt, Fa)
                for i in range(dim):
                    for J in range(dim):
                        Ff[i, J] = 0.5 * (Fa[i, J] + Fb[i, J])
                geo = 0.5
                if mode == 1:
                    if _det(Ff) <= 0.0:
                        st = 1
                        break
                    _right_cauchy_green(Ff, Cb)
                    st = stress_tangent_work(dim, model, lam, mu, Cb, want_tangent, S, D, work)
                    cfac = 0.5
                else:
                    _right_cauchy_green(Fa, Ca)
                    _right_cauchy_green(Fb, Cb)
                    st = algorithmic_stress_work(
                        dim, model, lam, mu, Ca, Cb, want_tangent, S, D, work
                    )
                    cfac = 1.0
            if st != 0:
                break
            for i in range(dim):
                for J in range(dim):
                    s = 0.0
                    for K in range(dim):
                        s += Ff[i, K] * S[K, J]
                    P[i, J] = s
            for i in range(dim):
                for a in range(nen):
                    s = 0.0
                    for J in range(dim):
                        s += P[i, J] * dNt[J, a]
                    fe[i, a] += w * s
            if not want_tangent:
                continue
            Ft = Ff if mode == 1 else Fb
            c2 = 2.0 * cfac * w
            g = geo * w
            # X_iJKL = sum_I Ff_iI D_IJKL; H_iJkL = c2 sum_K X_iJKL Ft_kK + g delta_ik S_JL
            for i in range(dim):  # rows of X: contiguous (J, K, L) blocks
                Xi = Xv[i]
                f0 = Ff[i, 0]
                f1 = Ff[i, 1]
                if dim == 3:
                    f2 = Ff[i, 2]
                    for m in range(n_d3):
                        Xi[m] = f0 * Dv[0, m] + f1 * Dv[1, m] + f2 * Dv[2, m]
                else:
                    for m in range(n_d3):
                        Xi[m] = f0 * Dv[0, m] + f1 * Dv[1, m]
            for k in range(dim):
                t0 = c2 * Ft[k, 0]
                t1 = c2 * Ft[k, 1]
                t2 = c2 * Ft[k, dim - 1]
                for i in range(dim):
                    for J in range(dim):
                        for L in range(dim):
                            if dim == 3:
                                s = t0 * X[i, J, 0, L] + t1 * X[i, J, 1, L] + t2 * X[i, J, 2, L]
                            else:
                                s = t0 * X[i, J, 0, L] + t1 * X[i, J, 1, L]
                            if i == k:
                                s += g * S[J, L]
                            H[i, J, k, L] = s
            # U_J(ibk) = sum_L H_iJkL dN_bL, then K_a(ibk) += sum_J dN_aJ U_J(ibk) in loops
            # over the nen*dim*dim contiguous entries of a node's rows (vectorised)
            for J in range(dim):
                for i in range(dim):
                    for b in range(nen):
                        for k in range(dim):
                            s = 0.0
                            for L in range(dim):
                                s += H[i, J, k, L] * dNt[L, b]
                            U[J, (i * nen + b) * dim + k] = s
            # one pass over node a's row entries per Gauss point (all J at once)
            U0 = U[0]
            U1 = U[1]
            U2 = U[dim - 1]
            for a in range(nen):
                ka = ke[a]
                g0 = dNt[0, a]
                g1 = dNt[1, a]
                if dim == 3:
                    g2 = dNt[2, a]
                    for m in range(n_row):
                        ka[m] += g0 * U0[m] + g1 * U1[m] + g2 * U2[m]
                else:
                    for m in range(n_row):
                        ka[m] += g0 * U0[m] + g1 * U1[m]
        status[c] = st
        if st != 0 or not scatter:
            continue
        for a in range(nen):
            for i in range(dim):
                row = cell_dofs[c, a * dim + i]
                f[row] += fe[i, a]
                if want_tangent:
                    p0 = indptr[row]
                    for b in range(nen):
                        p = p0 + offsets[c, a, b]
                        m = (i * nen + b) * dim
                        for k in range(dim):
                            data[p + k] += wscale * ke[a, m + k]


@njit(cache=True, fastmath=_FASTMATH)
def _cells(  # type: ignore[no-untyped-def]
    lo, hi, order, mode, model, lam, mu, cells, dNdX, wdV, ua, ub, want_tangent, cell_dofs,
    indptr, offsets, f, data, status, scatter, wscale,
):  # fmt: skip
    # dimension and node count become compile-time constants of two inlined copies
    if dNdX.shape[3] == 2:
        _cells_impl(
            2, 4, lo, hi, order, mode, model, lam, mu, cells, dNdX, wdV, ua, ub, want_tangent,
            cell_dofs, indptr, offsets, f, data, status, scatter, wscale,
        )  # fmt: skip
    else:
        _cells_impl(
            3, 8, lo, hi, order, mode, model, lam, mu, cells, dNdX, wdV, ua, ub, want_tangent,
            cell_dofs, indptr, offsets, f, data, status, scatter, wscale,
        )  # fmt: skip


@njit(cache=True, parallel=True)
def _coloured_parallel(  # type: ignore[no-untyped-def]
    colour_ptr, tile_ptr, order, mode, model, lam, mu, cells, dNdX, wdV, ua, ub, want_tangent,
    cell_dofs, indptr, offsets, f, data, status, scatter, wscale, n_chunks,
):  # fmt: skip
    for col in range(colour_ptr.shape[0] - 1):
        t0 = colour_ptr[col]
        n = colour_ptr[col + 1] - t0
        m = min(n_chunks, n)
        for chunk in prange(m):
            _cells(
                tile_ptr[t0 + chunk * n // m], tile_ptr[t0 + (chunk + 1) * n // m], order, mode,
                model, lam, mu, cells, dNdX, wdV, ua, ub, want_tangent, cell_dofs, indptr,
                offsets, f, data, status, scatter, wscale,
            )  # fmt: skip


def assemble_cells(
    mode: int,
    model: int,
    lam: float,
    mu: float,
    cells: IntArray,
    dNdX: FloatArray,
    wdV: FloatArray,
    ua: FloatArray,
    ub: FloatArray,
    want_tangent: bool,
    tiles: TileColouring,
    cell_dofs: IntArray,
    indptr: IntArray,
    offsets: IntArray,
    f: FloatArray,
    data: FloatArray,
    status: IntArray,
    parallel: bool,
    scatter: bool = True,
    tangent_scale: float = 1.0,
) -> None:
    """Add one body's internal force to ``f`` and, if ``want_tangent``, its tangent to ``data``.

    Args:
        mode: :class:`emcontact.assembly.internal_force.ForceMode` as an int.
        model: Material model id (:mod:`emcontact.materials.base`).
        lam: Lame's first parameter.
        mu: Shear modulus.
        cells: Global node ids per cell. *Shape:* ``(n_cells, n_en)``.
        dNdX: Material shape gradients. *Shape:* ``(n_cells, n_qp, n_en, dim)``.
        wdV: Integration weights. *Shape:* ``(n_cells, n_qp)``.
        ua: Nodal displacements at t_n. *Shape:* ``(n_nodes, dim)``.
        ub: Nodal displacements at t_{n+1}; the tangent is taken with respect to them.
            *Shape:* ``(n_nodes, dim)``.
        want_tangent: Also add the tangent.
        tiles: The cells' tile colouring; they are processed in ``tiles.order``.
        cell_dofs: Global dofs per cell. *Shape:* ``(n_cells, n_en dim)``.
        indptr: CSR row pointers of the global matrix. *Shape:* ``(n_dofs + 1,)``.
        offsets: :func:`emcontact.assembly.sparsity.node_block_offsets`.
            *Shape:* ``(n_cells, n_en, n_en)``.
        f: Global vector, added to. *Shape:* ``(n_dofs,)``.
        data: CSR values of the global matrix, added to. *Shape:* ``(nnz,)``.
        status: Per cell, set to 1 when det F <= 0 (or the material rejects C) at a Gauss
            point, else 0; such cells add nothing. *Shape:* ``(n_cells,)``.
        parallel: Process the tiles of each colour on all numba threads.
        scatter: False computes the cell values without adding them anywhere (timing only).
        tangent_scale: The tangent is added to ``data`` times this factor (the weight ``w``
            of the Newton matrix ``w K + c_M M``).
    """
    order = tiles.order
    if not parallel:
        _cells(
            0, order.shape[0], order, mode, model, lam, mu, cells, dNdX, wdV, ua, ub,
            want_tangent, cell_dofs, indptr, offsets, f, data, status, scatter,
            float(tangent_scale),
        )  # fmt: skip
        return
    _coloured_parallel(
        tiles.colour_ptr, tiles.tile_ptr, order, mode, model, lam, mu, cells, dNdX, wdV, ua, ub,
        want_tangent, cell_dofs, indptr, offsets, f, data, status, scatter, float(tangent_scale),
        4 * get_num_threads(),
    )  # fmt: skip


__all__ = ["assemble_cells"]
