"""Timings of the sparse direct solvers on a 3D FE-like saddle-point matrix.

The matrix is ``[[K, -G^T], [H, 0]]``: ``K`` is a trilinear-hexahedron 27-point stencil with
3 dofs per node on an ``nx x ny x nz`` grid (SPD part plus a non-symmetric convection-like
part), ``G`` and ``H`` (``H`` a perturbed copy of ``G``) are mortar-like multiplier rows on the
top face. Each backend runs an explicit analysis, a first factorisation, a refactorisation with
new values on the same pattern (the Newton case) and a few solves, with double- and with
single-precision factors.

Run with ``python benchmarks/linear_solvers.py [--grid NX NY NZ] [--multipliers M]
[--precisions double single]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
import scipy.sparse as sp

from emcontact.errors import SolverError
from emcontact.solvers.linear import (
    FactorPrecision,
    LinearSolverKind,
    SparseDirectSolver,
    make_linear_solver,
    pardiso_available,
)


def _tri(n: int, lo: float, d: float, up: float) -> sp.csr_matrix:
    return sp.diags([np.full(n - 1, lo), np.full(n, d), np.full(n - 1, up)], [-1, 0, 1])


def fe_saddle_matrix(nx: int, ny: int, nz: int, m: int, seed: int = 0) -> sp.csr_matrix:
    """The benchmark matrix, shape (3 nx ny nz + m, 3 nx ny nz + m), CSR."""
    rng = np.random.default_rng(seed)
    dims = (nx, ny, nz)
    S = [_tri(k, -1.0, 2.0, -1.0) for k in dims]
    M = [_tri(k, 1 / 6, 4 / 6, 1 / 6) for k in dims]
    C = [_tri(k, -0.5, 0.0, 0.5) for k in dims]
    L = (
        sp.kron(sp.kron(S[2], M[1]), M[0])
        + sp.kron(sp.kron(M[2], S[1]), M[0])
        + sp.kron(sp.kron(M[2], M[1]), S[0])
    )
    conv = sp.kron(sp.kron(M[2], M[1]), C[0]) + sp.kron(sp.kron(C[2], M[1]), M[0])
    B = np.array([[2.0, 0.5, 0.3], [0.5, 2.0, 0.4], [0.3, 0.4, 2.0]])
    K = sp.kron(L, B) + 0.2 * sp.kron(conv, rng.standard_normal((3, 3)))

    n_nodes = nx * ny * nz
    top = np.arange(nx * ny) + (nz - 1) * nx * ny
    nodes = rng.choice(top, size=m, replace=False)
    rows, cols, vals = [], [], []
    for r, node in enumerate(nodes):
        nbs = [node] + [node + d for d in (1, -1, nx, -nx) if 0 <= node + d < n_nodes]
        w = rng.uniform(0.1, 0.3, len(nbs))
        w[0] = 1.0
        for k, nd in enumerate(nbs):
            for c in range(3):
                rows.append(r)
                cols.append(3 * nd + c)
                vals.append(w[k] * (1.0 if c == 2 else 0.2))
    G = sp.csr_matrix((vals, (rows, cols)), shape=(m, 3 * n_nodes))
    H = G.copy()
    H.data = H.data * (1.0 + 0.05 * rng.standard_normal(H.nnz))
    A = sp.csr_matrix(sp.bmat([[K, -G.T], [H, None]], format="csr"))
    A.sort_indices()
    return A


def bench(solver: SparseDirectSolver, A: sp.csr_matrix, n_solves: int) -> dict[str, float]:
    rng = np.random.default_rng(1)
    A2 = A.copy()
    A2.data = A2.data * (1.0 + 0.05 * rng.standard_normal(A2.nnz))
    b = rng.standard_normal(A.shape[0])

    t = time.perf_counter()
    solver.analyse(A)
    t_analyse = time.perf_counter() - t
    t = time.perf_counter()
    solver.factor(A)
    t_factor = time.perf_counter() - t
    t = time.perf_counter()
    solver.factor(A2)
    t_refactor = time.perf_counter() - t
    times = []
    for _ in range(n_solves):
        t = time.perf_counter()
        x = solver.solve(b)
        times.append(time.perf_counter() - t)
    res = float(np.linalg.norm(A2 @ x - b) / np.linalg.norm(b))
    assert solver.stats.n_analyse == 1 and solver.stats.n_factor == 2, "unexpected analyses"
    return {
        "analyse": t_analyse,
        "factor": t_factor,
        "refactor": t_refactor,
        "solve": float(np.median(times)),
        "nnz_lu": float(solver.stats.factor_nnz),
        "residual": res,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, nargs=3, default=(18, 18, 26), metavar="N")
    parser.add_argument("--multipliers", type=int, default=300)
    parser.add_argument("--solves", type=int, default=9)
    parser.add_argument(
        "--backends", nargs="+", default=[LinearSolverKind.PARDISO, LinearSolverKind.SUPERLU]
    )
    parser.add_argument(
        "--precisions", nargs="+", default=[FactorPrecision.DOUBLE, FactorPrecision.SINGLE]
    )
    args = parser.parse_args()

    t = time.perf_counter()
    A = fe_saddle_matrix(*args.grid, args.multipliers)
    t_build = time.perf_counter() - t
    print(
        f"matrix: grid {'x'.join(map(str, args.grid))}, 3 dofs/node, "
        f"{args.multipliers} multipliers -> n = {A.shape[0]}, nnz = {A.nnz} "
        f"(built in {t_build:.1f} s)"
    )
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs; "
        f"PARDISO available: {pardiso_available()}"
    )
    header = (
        f"{'backend':<9} {'precision':<9} {'analyse s':>10} {'factor s':>10} {'refactor s':>11} "
        f"{'solve s':>9} {'nnz(L+U)':>12} {'rel. residual':>14}"
    )
    print(header)
    print("-" * len(header))
    for kind in args.backends:
        for precision in args.precisions:
            try:
                solver = make_linear_solver(kind, precision=precision)
            except SolverError as exc:
                print(f"{kind!s:<9} unavailable: {exc}")
                break
            r = bench(solver, A, args.solves)
            solver.close()
            print(
                f"{solver.name:<9} {precision!s:<9} {r['analyse']:>10.3f} {r['factor']:>10.3f} "
                f"{r['refactor']:>11.3f} {r['solve']:>9.4f} {int(r['nnz_lu']):>12d} "
                f"{r['residual']:>14.2e}"
            )
    print(
        "analyse: explicit analysis; factor: first factorisation; refactor: new values, "
        "same pattern; solve: median of the solves. SuperLU orders inside factor. Single: "
        "single-precision factors (the residual is then about 1e-7: Newton uses them as an "
        "approximate inverse, docs/theory/conservation.md section 6)."
    )


if __name__ == "__main__":
    main()
