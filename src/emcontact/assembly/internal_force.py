"""Element internal forces and tangents for the time-stepping schemes (numba kernels).

Total Lagrangian, isoparametric cells. With F = I + sum_a u_a (x) dN_a/dX, the element force
of node a reads

    f_ai = int_{Omega_0} (F_f S)_iJ dN_a/dX_J dV,

where the pair (F_f, S) depends on the scheme (``mode``), with q_a = q_n, q_b = q_{n+1}:

* ``ENDPOINT`` (0): F_f = F_b, S = S(C_b). Newmark, HHT-alpha, static.
* ``MIDPOINT`` (1): F_f = F_{n+1/2} = (F_a + F_b)/2, S = S(F_f^T F_f). Implicit midpoint rule.
* ``DISCRETE_GRADIENT`` (2): F_f = F_{n+1/2}, S = S_algo(C_a, C_b) (Simo-Tarnow or Gonzalez).
  Since C is quadratic in q, f . (q_b - q_a) = int (W(C_b) - W(C_a)) dV exactly, and F_f S F_f^T
  is symmetric, so the force is free of net force and torque about q_{n+1/2}.

The tangent with respect to q_b (non-symmetric in general) is

    K_aibk = int [ g delta_ik dN_aJ S_JL dN_bL + 2 c F_f,iI D_IJKL F_t,kK dN_aJ dN_bL ] dV,

with D = dS/dC_target and (g, c, F_t) = (1, 1, F_b), (1/2, 1/2, F_f), (1/2, 1, F_b) for the three
modes.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from numba import get_num_threads, njit, prange

from emcontact._typing import FloatArray, IntArray
from emcontact.materials.base import (
    algorithmic_stress,
    energy_density,
    material_tangent,
    pk2_stress,
)

PARALLEL_MIN_CELLS = 2000
"""Bodies with fewer cells are assembled serially (thread start-up would dominate)."""


def parallel_chunks(n_cells: int) -> int:
    """Chunks of consecutive cells for a parallel cell loop: 4 per numba thread, at least 1."""
    return max(1, min(n_cells, 4 * get_num_threads()))


class ForceMode(IntEnum):
    """Which configuration(s) the internal force is evaluated at."""

    ENDPOINT = 0
    MIDPOINT = 1
    DISCRETE_GRADIENT = 2


@njit(cache=True)
def _deformation_gradient(u, cell_nodes, dN, F):  # type: ignore[no-untyped-def]
    """F = I + sum_a (u_a - u_0) (x) dN_a/dX for one Gauss point.

    Subtracting the displacement u_0 of the cell's first node changes nothing in exact
    arithmetic (sum_a dN_a/dX = 0) but removes the rounding error eps |u| / h that a large rigid
    translation would otherwise put into F.
    """
    dim = F.shape[0]
    n0 = cell_nodes[0]
    for i in range(dim):
        for J in range(dim):
            F[i, J] = 1.0 if i == J else 0.0
    for a in range(1, cell_nodes.shape[0]):
        n = cell_nodes[a]
        for i in range(dim):
            ui = u[n, i] - u[n0, i]
            for J in range(dim):
                F[i, J] += ui * dN[a, J]


@njit(cache=True, inline="always")
def _right_cauchy_green(F, C):  # type: ignore[no-untyped-def]
    dim = F.shape[0]
    for I in range(dim):
        for J in range(dim):
            s = 0.0
            for k in range(dim):
                s += F[k, I] * F[k, J]
            C[I, J] = s


@njit(cache=True, inline="always")
def _det(F):  # type: ignore[no-untyped-def]
    if F.shape[0] == 2:
        return F[0, 0] * F[1, 1] - F[0, 1] * F[1, 0]
    return (
        F[0, 0] * (F[1, 1] * F[2, 2] - F[1, 2] * F[2, 1])
        - F[0, 1] * (F[1, 0] * F[2, 2] - F[1, 2] * F[2, 0])
        + F[0, 2] * (F[1, 0] * F[2, 1] - F[1, 1] * F[2, 0])
    )


@njit(cache=True, inline="always")
def _cells_range_impl(  # type: ignore[no-untyped-def]
    dim,
    nen,
    c0,
    c1,
    mode,
    model,
    lam,
    mu,
    cells,
    dNdX,
    wdV,
    ua,
    ub,
    want_tangent,
    fe,
    ke,
    status,
):
    n_qp = dNdX.shape[1]
    nv = 3 if dim == 2 else 6
    ne = nen * dim
    # Voigt pairs (I, J): 2D 00, 11, 01; 3D 00, 11, 22, 01, 12, 02
    VI = np.array([0, 1, 0]) if dim == 2 else np.array([0, 1, 2, 0, 1, 0])
    VJ = np.array([0, 1, 1]) if dim == 2 else np.array([0, 1, 2, 1, 2, 2])
    Fa = np.empty((dim, dim))
    Fb = np.empty((dim, dim))
    Ff = np.empty((dim, dim))
    Ca = np.empty((dim, dim))
    Cb = np.empty((dim, dim))
    Cf = np.empty((dim, dim))
    S = np.empty((dim, dim))
    P = np.empty((dim, dim))
    D = np.empty((dim, dim, dim, dim))
    Bf = np.empty((nv, ne))
    Bt = np.empty((nv, ne))
    Dv = np.empty((nv, nv))
    DB = np.empty((nv, ne))
    for c in range(c0, c1):
        cn = cells[c]
        st = 0
        for r in range(nen * dim):
            fe[c, r] = 0.0
        if want_tangent:
            for r in range(nen * dim):
                for s_ in range(nen * dim):
                    ke[c, r, s_] = 0.0
        for q in range(n_qp):
            dN = dNdX[c, q]
            w = wdV[c, q]
            _deformation_gradient(ub, cn, dN, Fb)
            if _det(Fb) <= 0.0:
                st = 1
                break
            if mode == 0:
                _right_cauchy_green(Fb, Cb)
                st = pk2_stress(model, lam, mu, Cb, S)
                if want_tangent and st == 0:
                    st = material_tangent(model, lam, mu, Cb, D)
                for i in range(dim):
                    for J in range(dim):
                        Ff[i, J] = Fb[i, J]
                geo = 1.0
                cfac = 1.0
            else:
                _deformation_gradient(ua, cn, dN, Fa)
                for i in range(dim):
                    for J in range(dim):
                        Ff[i, J] = 0.5 * (Fa[i, J] + Fb[i, J])
                geo = 0.5
                if mode == 1:
                    if _det(Ff) <= 0.0:
                        st = 1
                        break
                    _right_cauchy_green(Ff, Cf)
                    st = pk2_stress(model, lam, mu, Cf, S)
                    if want_tangent and st == 0:
                        st = material_tangent(model, lam, mu, Cf, D)
                    cfac = 0.5
                else:
                    _right_cauchy_green(Fa, Ca)
                    _right_cauchy_green(Fb, Cb)
                    st = algorithmic_stress(model, lam, mu, Ca, Cb, S, D)
                    cfac = 1.0
            if st != 0:
                break
            # force: P = F_f S
            for i in range(dim):
                for J in range(dim):
                    s = 0.0
                    for K in range(dim):
                        s += Ff[i, K] * S[K, J]
                    P[i, J] = s
            for a in range(nen):
                for i in range(dim):
                    s = 0.0
                    for J in range(dim):
                        s += P[i, J] * dN[a, J]
                    fe[c, a * dim + i] += w * s
            if not want_tangent:
                continue
            Ft = Ff if mode == 1 else Fb
            # Voigt form: K_mat = Bf^T Dv (c Bt), inner loops over the n_en*dim columns
            for v in range(nv):
                I, J = VI[v], VJ[v]
                for a in range(nen):
                    for i in range(dim):
                        r = a * dim + i
                        if I == J:
                            Bf[v, r] = Ff[i, I] * dN[a, I]
                            Bt[v, r] = 2.0 * cfac * Ft[i, I] * dN[a, I]
                        else:
                            Bf[v, r] = Ff[i, I] * dN[a, J] + Ff[i, J] * dN[a, I]
                            Bt[v, r] = 2.0 * cfac * (Ft[i, I] * dN[a, J] + Ft[i, J] * dN[a, I])
            for v in range(nv):
                for x in range(nv):
                    Dv[v, x] = D[VI[v], VJ[v], VI[x], VJ[x]]
            for v in range(nv):
                for s_ in range(ne):
                    acc = 0.0
                    for x in range(nv):
                        acc += Dv[v, x] * Bt[x, s_]
                    DB[v, s_] = w * acc
            for a in range(nen):
                for b in range(nen):
                    g = 0.0
                    for J in range(dim):
                        for L in range(dim):
                            g += dN[a, J] * S[J, L] * dN[b, L]
                    g *= geo * w
                    for i in range(dim):
                        ke[c, a * dim + i, b * dim + i] += g
            for r in range(ne):
                for v in range(nv):
                    bf = Bf[v, r]
                    for s_ in range(ne):
                        ke[c, r, s_] += bf * DB[v, s_]
        status[c] = st


@njit(cache=True)
def _cells_range(  # type: ignore[no-untyped-def]
    c0, c1, mode, model, lam, mu, cells, dNdX, wdV, ua, ub, want_tangent, fe, ke, status
):
    # dimension and node count become compile-time constants of two inlined copies
    if dNdX.shape[3] == 2:
        _cells_range_impl(
            2, 4, c0, c1, mode, model, lam, mu, cells, dNdX, wdV, ua, ub, want_tangent, fe,
            ke, status,
        )  # fmt: skip
    else:
        _cells_range_impl(
            3, 8, c0, c1, mode, model, lam, mu, cells, dNdX, wdV, ua, ub, want_tangent, fe,
            ke, status,
        )  # fmt: skip


@njit(cache=True, parallel=True)
def _element_forces_parallel(  # type: ignore[no-untyped-def]
    mode, model, lam, mu, cells, dNdX, wdV, ua, ub, want_tangent, fe, ke, status, n_chunks
):
    n_cells = wdV.shape[0]
    for chunk in prange(n_chunks):
        _cells_range(
            chunk * n_cells // n_chunks, (chunk + 1) * n_cells // n_chunks,
            mode, model, lam, mu, cells, dNdX, wdV, ua, ub, want_tangent, fe, ke, status,
        )  # fmt: skip


def element_forces(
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
    fe: FloatArray,
    ke: FloatArray,
    status: IntArray,
) -> None:
    """Per-cell forces ``fe`` (n_cells, n_en*dim) and tangents ``ke`` (n_cells, n_en*dim, n_en*dim).

    ``ua``, ``ub``: nodal displacements of the two configurations, *shape* ``(n_nodes, dim)``.
    ``status[c]`` is set to 1 when det F <= 0 (or the material rejects C) at a Gauss point.
    The cells are processed in ``4 * threads`` chunks in parallel.
    """
    if dNdX.shape[0] < PARALLEL_MIN_CELLS:
        _cells_range(
            0, dNdX.shape[0], mode, model, lam, mu, cells, dNdX, wdV, ua, ub, want_tangent,
            fe, ke, status,
        )  # fmt: skip
        return
    n_chunks = parallel_chunks(dNdX.shape[0])
    _element_forces_parallel(
        mode, model, lam, mu, cells, dNdX, wdV, ua, ub, want_tangent, fe, ke, status, n_chunks
    )


@njit(cache=True)
def _strain_energies_range(c0, c1, model, lam, mu, cells, dNdX, wdV, u, out):  # type: ignore[no-untyped-def]
    """Per-cell stored energy of the cells c0 .. c1 - 1 into ``out``."""
    n_qp, _, dim = dNdX.shape[1:]
    F = np.empty((dim, dim))
    C = np.empty((dim, dim))
    for c in range(c0, c1):
        e = 0.0
        for q in range(n_qp):
            _deformation_gradient(u, cells[c], dNdX[c, q], F)
            if _det(F) <= 0.0:
                e = np.nan
                break
            _right_cauchy_green(F, C)
            e += wdV[c, q] * energy_density(model, lam, mu, C)
        out[c] = e


@njit(cache=True, parallel=True)
def _strain_energies_parallel(model, lam, mu, cells, dNdX, wdV, u, out, n_chunks):  # type: ignore[no-untyped-def]
    n_cells = wdV.shape[0]
    for chunk in prange(n_chunks):
        _strain_energies_range(
            chunk * n_cells // n_chunks, (chunk + 1) * n_cells // n_chunks,
            model, lam, mu, cells, dNdX, wdV, u, out,
        )  # fmt: skip


def cell_strain_energies(
    model: int,
    lam: float,
    mu: float,
    cells: IntArray,
    dNdX: FloatArray,
    wdV: FloatArray,
    u: FloatArray,
    out: FloatArray,
) -> None:
    """Per-cell stored energy int W(C) dV into ``out`` (n_cells,); NaN where det F <= 0.

    ``u``: nodal displacements, *shape* ``(n_nodes, dim)``. Bodies with fewer than
    ``PARALLEL_MIN_CELLS`` cells are done on the calling thread (starting the threads would
    cost more than the work); the values are the same either way.
    """
    n_cells = dNdX.shape[0]
    if n_cells < PARALLEL_MIN_CELLS:
        _strain_energies_range(0, n_cells, model, lam, mu, cells, dNdX, wdV, u, out)
        return
    n_chunks = parallel_chunks(n_cells)
    _strain_energies_parallel(model, lam, mu, cells, dNdX, wdV, u, out, n_chunks)


@njit(cache=True)
def scatter_vector(cell_dofs, fe, out):  # type: ignore[no-untyped-def]
    """out[cell_dofs[c, r]] += fe[c, r]."""
    for c in range(cell_dofs.shape[0]):
        for r in range(cell_dofs.shape[1]):
            out[cell_dofs[c, r]] += fe[c, r]


@njit(cache=True)
def scatter_matrix(csr_map, ke, data):  # type: ignore[no-untyped-def]
    """data[csr_map[c, r, s]] += ke[c, r, s] (CSR values of the global matrix)."""
    for c in range(csr_map.shape[0]):
        for r in range(csr_map.shape[1]):
            for s in range(csr_map.shape[2]):
                data[csr_map[c, r, s]] += ke[c, r, s]


__all__ = [
    "ForceMode",
    "cell_strain_energies",
    "element_forces",
    "scatter_matrix",
    "scatter_vector",
]
