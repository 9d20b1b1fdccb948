"""Sparse direct solvers on non-symmetric FE-like saddle-point matrices."""

from __future__ import annotations

import gc
import sys
from collections.abc import Iterator

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from emcontact.assembly.sparsity import is_symmetric
from emcontact.errors import SolverError
from emcontact.solvers import linear
from emcontact.solvers.linear import (
    SINGLE_PRECISION_BOUND,
    SINGULAR_HINT,
    SUPERLU_ORDERINGS,
    FactorPrecision,
    LinearSolverKind,
    PardisoSolver,
    SolverStats,
    SparseDirectSolver,
    SuperLUSolver,
    make_linear_solver,
    pardiso_available,
)

# --------------------------------------------------------------------------------------------
# test matrices
# --------------------------------------------------------------------------------------------


def _tri(n: int, lo: float, d: float, up: float, neumann: bool = False) -> sp.csr_matrix:
    T = sp.diags([np.full(n - 1, lo), np.full(n, d), np.full(n - 1, up)], [-1, 0, 1], format="lil")
    if neumann:  # natural boundary: rows sum to zero, constant vector in the kernel
        T[0, 0] = T[n - 1, n - 1] = -lo
    return T.tocsr()


def fe_block(
    nx: int, ny: int, nz: int, rng: np.random.Generator, asym: float = 0.2, neumann: bool = False
) -> sp.csr_matrix:
    """Q1 hexahedral 'stiffness' (27-point stencil), 3 dofs per node, plus a non-symmetric part.

    Shape (3 nx ny nz, 3 nx ny nz). Dirichlet-like (SPD symmetric part) unless ``neumann``.
    """
    S = [_tri(k, -1.0, 2.0, -1.0, neumann) for k in (nx, ny, nz)]
    M = [_tri(k, 1 / 6, 4 / 6, 1 / 6) for k in (nx, ny, nz)]
    C = [_tri(k, -0.5, 0.0, 0.5) for k in (nx, ny, nz)]
    L = (
        sp.kron(sp.kron(S[2], M[1]), M[0])
        + sp.kron(sp.kron(M[2], S[1]), M[0])
        + sp.kron(sp.kron(M[2], M[1]), S[0])
    )
    conv = sp.kron(sp.kron(M[2], M[1]), C[0]) + sp.kron(sp.kron(C[2], M[1]), M[0])
    B = np.array([[2.0, 0.5, 0.3], [0.5, 2.0, 0.4], [0.3, 0.4, 2.0]])
    E = rng.standard_normal((3, 3))
    return sp.csr_matrix(sp.kron(L, B) + asym * sp.kron(conv, E))


def constraint_rows(
    nx: int, ny: int, nz: int, m: int, rng: np.random.Generator
) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Mortar-like multiplier rows G and a perturbed copy H on the top face z = nz - 1.

    Each row has a dominant distinct z-dof (full row rank) plus small couplings to the x/y dofs
    of the node and of its in-plane neighbours. Shapes (m, 3 nx ny nz).
    """
    n_nodes = nx * ny * nz
    top = np.arange(nx * ny) + (nz - 1) * nx * ny
    nodes = rng.choice(top, size=m, replace=False)
    rows, cols, vals = [], [], []
    for r, node in enumerate(nodes):
        neighbours = [node] + [node + d for d in (1, -1, nx, -nx) if 0 <= node + d < n_nodes]
        w = rng.uniform(0.1, 0.3, len(neighbours))
        w[0] = 1.0
        for k, nd in enumerate(neighbours):
            for c in range(3):
                rows.append(r)
                cols.append(3 * nd + c)
                vals.append(w[k] * (1.0 if c == 2 else 0.2))
    G = sp.csr_matrix((vals, (rows, cols)), shape=(m, 3 * n_nodes))
    H = G.copy()
    H.data = H.data * (1.0 + 0.05 * rng.standard_normal(H.nnz))
    return G, H


def saddle(
    nx: int, ny: int, nz: int, m: int, seed: int = 0, neumann: bool = False, asym: float = 0.2
) -> sp.csr_matrix:
    """[[K, -G^T], [H, 0]] in CSR, shape (3 nx ny nz + m, 3 nx ny nz + m)."""
    rng = np.random.default_rng(seed)
    K = fe_block(nx, ny, nz, rng, asym=asym, neumann=neumann)
    G, H = constraint_rows(nx, ny, nz, m, rng)
    return sp.csr_matrix(sp.bmat([[K, -G.T], [H, None]], format="csr"))


def rel_residual(A: sp.csr_matrix, x: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(A @ x - b) / np.linalg.norm(b))


def new_values(A: sp.csr_matrix, seed: int, scale: float = 0.1) -> sp.csr_matrix:
    """Same pattern, perturbed values."""
    B = A.copy()
    rng = np.random.default_rng(seed)
    B.data = B.data * (1.0 + scale * rng.standard_normal(B.nnz))
    return B


SIZES = {
    "n~530": (5, 5, 7, 5),  # 525 + 5
    "n~1250": (6, 7, 10, 10),  # 1260 + 10
    "n~3100": (10, 10, 10, 60),  # 3000 + 60
}


@pytest.fixture(scope="module", params=list(SIZES), ids=list(SIZES))
def system(request: pytest.FixtureRequest) -> tuple[sp.csr_matrix, np.ndarray]:
    A = saddle(*SIZES[request.param], seed=7)
    b = np.random.default_rng(3).standard_normal(A.shape[0])
    return A, b


def _pardiso() -> PardisoSolver:
    pytest.importorskip("pypardiso")
    return PardisoSolver()


BACKENDS = {
    "pardiso": _pardiso,
    "superlu": SuperLUSolver,
}


@pytest.fixture(params=list(BACKENDS))
def solver(request: pytest.FixtureRequest) -> Iterator[SparseDirectSolver]:
    s: SparseDirectSolver = BACKENDS[request.param]()
    yield s
    s.close()


# --------------------------------------------------------------------------------------------
# accuracy and agreement
# --------------------------------------------------------------------------------------------


def test_solution_has_small_residual(
    solver: SparseDirectSolver, system: tuple[sp.csr_matrix, np.ndarray]
) -> None:
    A, b = system
    solver.factor(A)
    x = solver.solve(b)
    assert x.shape == b.shape
    assert rel_residual(A, x, b) < 1e-10
    assert solver.stats.factor_nnz >= A.nnz


def test_backends_agree(system: tuple[sp.csr_matrix, np.ndarray]) -> None:
    pytest.importorskip("pypardiso")
    A, b = system
    xs = {}
    for name, make in BACKENDS.items():
        s = make()
        s.factor(A)
        xs[name] = s.solve(b)
        s.close()
    x_ref = sp.linalg.spsolve(A.tocsc(), b)
    for x in xs.values():
        assert np.linalg.norm(x - x_ref) <= 1e-9 * np.linalg.norm(x_ref)
    assert np.linalg.norm(xs["pardiso"] - xs["superlu"]) <= 1e-9 * np.linalg.norm(x_ref)


def test_multiple_right_hand_sides(solver: SparseDirectSolver) -> None:
    A = saddle(5, 5, 6, 8, seed=1)
    B = np.random.default_rng(0).standard_normal((A.shape[0], 3))
    solver.factor(A)
    X = solver.solve(B)
    assert X.shape == B.shape
    for k in range(3):
        assert rel_residual(A, X[:, k], B[:, k]) < 1e-10
        np.testing.assert_allclose(X[:, k], solver.solve(B[:, k]), rtol=1e-12, atol=1e-12)


def test_superlu_orderings_all_solve() -> None:
    A = saddle(5, 5, 6, 8, seed=2)
    b = np.random.default_rng(1).standard_normal(A.shape[0])
    for spec in SUPERLU_ORDERINGS:
        s = SuperLUSolver(permc_spec=spec.lower())
        s.factor(A)
        assert rel_residual(A, s.solve(b), b) < 1e-10
    with pytest.raises(ValueError, match="ordering"):
        SuperLUSolver(permc_spec="METIS")


def test_unsorted_and_duplicate_entries_are_accepted(solver: SparseDirectSolver) -> None:
    A = saddle(4, 4, 5, 6, seed=4)
    rng = np.random.default_rng(5)
    # every value split into two duplicate entries, shuffled within its row
    indices, data = [], []
    for i in range(A.shape[0]):
        lo, hi = A.indptr[i], A.indptr[i + 1]
        cols = np.concatenate([A.indices[lo:hi], A.indices[lo:hi]])
        vals = np.concatenate([0.25 * A.data[lo:hi], 0.75 * A.data[lo:hi]])
        order = rng.permutation(cols.size)
        indices.append(cols[order])
        data.append(vals[order])
    messy = sp.csr_matrix(
        (np.concatenate(data), np.concatenate(indices), 2 * A.indptr), shape=A.shape
    )
    assert not messy.has_canonical_format
    b = rng.standard_normal(A.shape[0])
    solver.factor(messy)
    assert rel_residual(A, solver.solve(b), b) < 1e-10
    assert not messy.has_canonical_format  # the caller's matrix is left alone


def test_factor_copies_the_matrix(solver: SparseDirectSolver) -> None:
    A = saddle(4, 4, 5, 6, seed=6)
    A0 = A.copy()
    b = np.random.default_rng(0).standard_normal(A.shape[0])
    solver.factor(A)
    A.data[:] = 0.0  # e.g. the caller starts assembling the next Newton matrix in place
    x = solver.solve(b)
    assert rel_residual(A0, x, b) < 1e-10


def test_factor_without_copy_keeps_the_callers_values(solver: SparseDirectSolver) -> None:
    A = saddle(4, 4, 5, 6, seed=6)
    A.sort_indices()
    b = np.random.default_rng(0).standard_normal(A.shape[0])
    solver.factor(A, copy=False)
    factored = solver.factored_matrix
    assert factored is not None and np.shares_memory(factored.data, A.data)
    assert rel_residual(A, solver.solve(b), b) < 1e-10
    A.data[:] = np.nan  # breaks the contract: the solution check sees it
    analysed = solver.analysed_matrix
    assert analysed is not None and np.all(np.isfinite(analysed.data))  # the analysis keeps its own
    with pytest.raises(SolverError):
        solver.solve(b)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_value_is_found_whatever_the_other_values(
    solver: SparseDirectSolver, bad: float
) -> None:
    A = saddle(4, 4, 5, 6, seed=6)
    A.sort_indices()
    A.data[7] = bad
    with pytest.raises(SolverError, match="non-finite"):
        solver.factor(A, copy=False)
    # finite values whose sum overflows are finite: the one-pass check falls back
    B = saddle(4, 4, 5, 6, seed=6)
    B.sort_indices()
    B.data[:2] = 1.5e308
    assert not np.isfinite(np.sum(B.data))
    try:
        solver.factor(B)
    except SolverError as exc:
        assert "non-finite" not in str(exc)


# --------------------------------------------------------------------------------------------
# analysis reuse
# --------------------------------------------------------------------------------------------


def test_refactor_same_pattern_reuses_analysis(solver: SparseDirectSolver) -> None:
    A = saddle(6, 6, 8, 20, seed=8)
    b = np.random.default_rng(0).standard_normal(A.shape[0])
    solver.factor(A)
    assert (solver.stats.n_analyse, solver.stats.n_factor) == (1, 1)
    for k in range(3):
        Ak = new_values(A, seed=10 + k)
        solver.factor(Ak)
        assert rel_residual(Ak, solver.solve(b), b) < 1e-10
    assert solver.stats.n_analyse == 1
    assert solver.stats.n_factor == 4
    assert solver.stats.n_solve == 3
    assert solver.stats.t_factor > 0.0 and solver.stats.t_solve > 0.0


def test_explicit_analyse_then_factor(solver: SparseDirectSolver) -> None:
    A = saddle(5, 5, 6, 8, seed=9)
    b = np.random.default_rng(0).standard_normal(A.shape[0])
    solver.analyse(A)
    assert solver.stats.n_analyse == 1 and solver.stats.n_factor == 0
    with pytest.raises(SolverError, match="before"):
        solver.solve(b)
    solver.factor(new_values(A, seed=1))
    solver.factor(A)
    assert solver.stats.n_analyse == 1 and solver.stats.n_factor == 2
    assert rel_residual(A, solver.solve(b), b) < 1e-10


def test_pattern_change_triggers_reanalysis(solver: SparseDirectSolver) -> None:
    A = saddle(6, 6, 8, 20, seed=11)
    rng = np.random.default_rng(0)
    solver.factor(A)
    # same size, one more non-zero (a new contact coupling)
    B = A.tolil()
    B[0, A.shape[0] - 1] = 0.3
    B = B.tocsr()
    b = rng.standard_normal(A.shape[0])
    solver.factor(B)
    assert solver.stats.n_analyse == 2
    assert rel_residual(B, solver.solve(b), b) < 1e-10
    # different size: more multipliers (the active set grew)
    C = saddle(6, 6, 8, 25, seed=11)
    c = rng.standard_normal(C.shape[0])
    solver.factor(C)
    assert solver.stats.n_analyse == 3
    assert rel_residual(C, solver.solve(c), c) < 1e-10
    with pytest.raises(ValueError, match="right-hand side"):
        solver.solve(b)
    # back to the first pattern
    solver.factor(A)
    assert solver.stats.n_analyse == 4 and solver.stats.n_factor == 4
    assert rel_residual(A, solver.solve(b), b) < 1e-10


def test_explicit_zeros_keep_the_pattern(solver: SparseDirectSolver) -> None:
    A = saddle(4, 4, 5, 6, seed=12)
    B = A.copy()
    B.data[np.abs(B.data) < 0.05] = 0.0  # stored zeros stay part of the pattern
    assert B.nnz == A.nnz
    b = np.random.default_rng(0).standard_normal(A.shape[0])
    solver.factor(A)
    solver.factor(B)
    assert solver.stats.n_analyse == 1
    assert rel_residual(B, solver.solve(b), b) < 1e-10


def test_pardiso_reanalyses_when_stale_matching_fails() -> None:
    """The matching of the analysis is value dependent; a bad refactorisation is repaired."""
    s = _pardiso()
    n = 400
    rng = np.random.default_rng(0)
    P = sp.csr_matrix((np.ones(n), (np.arange(n), rng.permutation(n))), shape=(n, n))
    eye = sp.identity(n, format="csr")
    pattern = (eye + P).tocsr()
    pattern.data[:] = 0.0

    def mat(d: float, o: float) -> sp.csr_matrix:
        return sp.csr_matrix(d * eye + o * P + pattern)

    b = rng.standard_normal(n)
    A1, A2 = mat(1.0, 1e-14), mat(1e-14, 1.0)  # large entries move off the diagonal
    s.factor(A1)
    assert rel_residual(A1, s.solve(b), b) < 1e-10
    s.factor(A2)
    assert s.stats.n_analyse == 1
    x = s.solve(b)
    assert rel_residual(A2, x, b) < 1e-10
    assert s.stats.n_analyse == 2 and s.stats.n_factor == 3
    s.close()


def test_is_symmetric_compares_pattern_and_values_bit_for_bit() -> None:
    rng = np.random.default_rng(4)
    A = fe_block(3, 3, 2, rng, asym=0.0)
    A.sort_indices()
    assert is_symmetric(A)
    B = A.copy()
    B.data[5] = np.nextafter(B.data[5], np.inf)  # one entry one ulp off its mirror
    assert not is_symmetric(B)
    C = sp.csr_matrix(A + sp.csr_matrix(([1.0], ([0], [A.shape[0] - 1])), shape=A.shape))
    C.sort_indices()
    assert not is_symmetric(C)  # an entry without a mirror in the pattern


def test_pardiso_factorises_symmetric_positive_definite_matrices_by_cholesky() -> None:
    """A symmetric matrix goes to the Cholesky factorisation (mtype 2); one that is not
    positive definite falls back to LU, and so do later matrices of its pattern; a matrix of
    the pattern that is not symmetric is analysed again for LU; each solution is exact."""
    s = _pardiso()
    rng = np.random.default_rng(5)
    spd = fe_block(4, 3, 3, rng, asym=0.0)
    b = rng.standard_normal(spd.shape[0])
    s.factor(spd)
    assert s.cholesky and s.stats.n_analyse == 1
    assert rel_residual(spd, s.solve(b), b) < 1e-12
    lam_max = float(spla.eigsh(spd, k=1, return_eigenvectors=False)[0])
    indefinite = sp.csr_matrix(spd - 0.5 * lam_max * sp.identity(spd.shape[0]))
    s.factor(indefinite)  # same pattern, not positive definite: LU
    assert not s.cholesky and s.stats.n_analyse == 2
    assert rel_residual(indefinite, s.solve(b), b) < 1e-10
    s.factor(spd)  # the pattern stays with LU
    assert not s.cholesky and s.stats.n_analyse == 2
    assert rel_residual(spd, s.solve(b), b) < 1e-10
    nonsym = new_values(spd, 6)
    s.factor(nonsym)
    assert not s.cholesky and s.stats.n_analyse == 2
    assert rel_residual(nonsym, s.solve(b), b) < 1e-10
    other = fe_block(3, 3, 3, rng, asym=0.0)  # a new pattern: Cholesky again
    s.factor(other)
    assert s.cholesky and s.stats.n_analyse == 3
    s.factor(new_values(other, 7))  # symmetric no more: LU, analysed again
    assert not s.cholesky and s.stats.n_analyse == 4
    s.close()


def test_pardiso_factorises_a_symmetric_saddle_point_matrix_by_lu() -> None:
    """A symmetric matrix with a zero block (held rows' [M G^T; G 0]) is not positive definite:
    the Cholesky analysis fails and the pattern goes to LU, with an exact solution."""
    s = _pardiso()
    rng = np.random.default_rng(8)
    M = fe_block(3, 3, 3, rng, asym=0.0)
    n, m = M.shape[0], 6
    G = sp.csr_matrix((np.ones(m), (np.arange(m), 3 * np.arange(m))), shape=(m, n))
    A = sp.csr_matrix(sp.bmat([[M, G.T], [G, None]]))
    A.sort_indices()
    assert is_symmetric(A)
    b = rng.standard_normal(n + m)
    s.factor(A)
    assert not s.cholesky
    assert rel_residual(A, s.solve(b), b) < 1e-10
    s.close()


# --------------------------------------------------------------------------------------------
# failures
# --------------------------------------------------------------------------------------------


def test_rigid_body_mode_is_singular(solver: SparseDirectSolver) -> None:
    # a free body: natural boundary everywhere (rigid translations in the kernel of K), the
    # multipliers fix only some z-dofs, so the x and y translations stay free
    A = saddle(5, 5, 6, 4, seed=13, neumann=True, asym=0.0)
    b = np.random.default_rng(0).standard_normal(A.shape[0])
    with pytest.raises(SolverError, match="singular") as info:
        solver.factor(A)
        solver.solve(b)
    assert SINGULAR_HINT in str(info.value)


def test_zero_row_is_singular(solver: SparseDirectSolver) -> None:
    A = saddle(4, 4, 5, 6, seed=14)
    A.data[A.indptr[7] : A.indptr[8]] = 0.0  # stored, but numerically zero
    b = np.random.default_rng(0).standard_normal(A.shape[0])
    with pytest.raises(SolverError, match="singular"):
        solver.factor(A)
        solver.solve(b)


def test_empty_row_or_column_is_singular(solver: SparseDirectSolver) -> None:
    A = saddle(4, 4, 5, 6, seed=15).tolil()
    A[:, 3] = 0.0
    A = sp.csr_matrix(A)
    A.eliminate_zeros()
    with pytest.raises(SolverError, match="empty column"):
        solver.factor(A)
    with pytest.raises(SolverError, match="empty row"):
        solver.analyse(sp.csr_matrix(A.T))


def test_non_finite_matrix_is_rejected(solver: SparseDirectSolver) -> None:
    A = saddle(4, 4, 5, 6, seed=16)
    A.data[3] = np.nan
    with pytest.raises(SolverError, match="non-finite"):
        solver.factor(A)
    with pytest.raises(SolverError, match="before"):
        solver.solve(np.ones(A.shape[0]))


def test_non_finite_right_hand_side_is_rejected(solver: SparseDirectSolver) -> None:
    A = saddle(4, 4, 5, 6, seed=17)
    solver.factor(A)
    b = np.ones(A.shape[0])
    b[0] = np.inf
    with pytest.raises(SolverError, match="right-hand side contains non-finite"):
        solver.solve(b)


def test_overflowing_solution_is_rejected(solver: SparseDirectSolver) -> None:
    A = sp.csr_matrix(sp.diags([1e-300, 1.0, 2.0]))  # numerically singular
    solver.factor(A)
    # SuperLU overflows to inf; PARDISO perturbs the tiny pivot and misses the residual
    expected = "solution contains non-finite" if solver.name == "superlu" else "singular"
    with pytest.raises(SolverError, match=expected):
        solver.solve(np.array([1e10, 1.0, 1.0]))


def test_bad_input_types() -> None:
    s = SuperLUSolver()
    with pytest.raises(TypeError):
        s.factor(np.eye(3))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="square"):
        s.factor(sp.csr_matrix(np.ones((2, 3))))
    with pytest.raises(ValueError, match="residual_tol"):
        SuperLUSolver(residual_tol=0.0)


# --------------------------------------------------------------------------------------------
# factory, availability, resources
# --------------------------------------------------------------------------------------------


def test_auto_returns_a_working_solver() -> None:
    s = make_linear_solver(LinearSolverKind.AUTO)
    assert isinstance(s, SparseDirectSolver)
    assert s.name == ("pardiso" if pardiso_available() else "superlu")
    A = saddle(5, 5, 6, 8, seed=18)
    b = np.random.default_rng(0).standard_normal(A.shape[0])
    s.factor(A)
    assert rel_residual(A, s.solve(b), b) < 1e-10
    s.close()


def test_auto_picks_pardiso_when_installed() -> None:
    pytest.importorskip("pypardiso")
    assert pardiso_available()
    assert make_linear_solver("auto").name == "pardiso"


def test_factory_by_name() -> None:
    assert isinstance(make_linear_solver("SuperLU"), SuperLUSolver)
    assert isinstance(make_linear_solver(LinearSolverKind.SUPERLU), SuperLUSolver)
    assert make_linear_solver("superlu", residual_tol=None).residual_tol is None  # type: ignore[attr-defined]
    with pytest.raises(SolverError, match="unknown linear solver"):
        make_linear_solver("mumps")


def test_factory_pardiso_explicit() -> None:
    pytest.importorskip("pypardiso")
    s = make_linear_solver("pardiso")
    assert isinstance(s, PardisoSolver)


def test_missing_pypardiso(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "pypardiso", None)
    monkeypatch.setitem(sys.modules, "pypardiso.pardiso_wrapper", None)
    pardiso_available.cache_clear()
    try:
        with pytest.raises(SolverError, match="pypardiso"):
            PardisoSolver()
        with pytest.raises(SolverError, match="pypardiso"):
            make_linear_solver("pardiso")
        assert not pardiso_available()
        assert make_linear_solver("auto").name == "superlu"
    finally:
        pardiso_available.cache_clear()


def test_pardiso_close_releases_memory() -> None:
    s = _pardiso()
    A = saddle(4, 4, 5, 6, seed=19)
    b = np.random.default_rng(0).standard_normal(A.shape[0])
    s.factor(A)
    assert np.any(s._ps.pt)  # MKL holds memory
    s.close()
    assert not np.any(s._ps.pt)
    s.close()  # idempotent
    with pytest.raises(SolverError, match="before"):
        s.solve(b)
    s.factor(A)  # usable again after close
    assert rel_residual(A, s.solve(b), b) < 1e-10
    with s:
        pass
    assert not np.any(s._ps.pt)


def test_pardiso_memory_released_on_garbage_collection() -> None:
    s = _pardiso()
    s.factor(saddle(4, 4, 5, 6, seed=20))
    ps, finalizer = s._ps, s._finalizer
    assert finalizer.alive
    del s
    gc.collect()
    assert not finalizer.alive
    assert not np.any(ps.pt)


def test_stats_reset() -> None:
    s = SuperLUSolver()
    A = saddle(4, 4, 5, 6, seed=21)
    s.factor(A)
    s.solve(np.ones(A.shape[0]))
    assert s.stats.n_solve == 1
    s.stats.reset()
    assert s.stats == SolverStats()


# --------------------------------------------------------------------------------------------
# single-precision factors
# --------------------------------------------------------------------------------------------

SINGLE_BACKENDS = {
    "pardiso": lambda **kw: (pytest.importorskip("pypardiso"), PardisoSolver(**kw))[1],
    "superlu": lambda **kw: SuperLUSolver(**kw),
}


@pytest.mark.parametrize("backend", list(SINGLE_BACKENDS))
def test_single_precision_factors_solve_to_single_precision(backend: str) -> None:
    """Single-precision factors: residual at the single rounding level (not the double one),
    for one and several right-hand sides, from the same pattern bookkeeping."""
    A = saddle(*SIZES["n~3100"], seed=7)
    rng = np.random.default_rng(3)
    b, B = rng.standard_normal(A.shape[0]), rng.standard_normal((A.shape[0], 4))
    s = SINGLE_BACKENDS[backend](precision="single", residual_tol=None)
    d = SINGLE_BACKENDS[backend](precision="double", residual_tol=None)
    for solver in (s, d):
        solver.factor(A)
    x, x_d, X = s.solve(b), d.solve(b), s.solve(B)
    r, r_d = rel_residual(A, x, b), rel_residual(A, x_d, b)
    print(f"\n{backend}: relative residual single {r:.1e}, double {r_d:.1e}")
    assert s.single_precision and not d.single_precision
    assert x.dtype == np.float64 and X.shape == B.shape
    assert 1e-12 < r < 1e-5 and r_d < 1e-13  # really single, and accurate to it
    assert max(rel_residual(A, X[:, k], B[:, k]) for k in range(4)) < 1e-5
    assert s.stats.n_precision_fallback == 0
    s.factor(new_values(A, 1))  # same pattern and precision: the analysis is kept
    assert s.stats.n_analyse == 1 and s.single_precision
    s.close()
    d.close()


def _ill_conditioned(n: int) -> sp.csr_matrix:
    """Blocks [[1, 1], [1, 1 + 1e-9]]: singular to single precision, regular in double."""
    blk = sp.csr_matrix(np.array([[1.0, 1.0], [1.0, 1.0 + 1e-9]]))
    return sp.csr_matrix(sp.block_diag([blk] * (n // 2), format="csr"))


@pytest.mark.parametrize("backend", list(SINGLE_BACKENDS))
def test_single_precision_falls_back_to_double_where_it_fails(backend: str) -> None:
    """A matrix singular to single precision is factorised again in double precision (at the
    factorisation or at its first solve), and the next factorisation tries single again."""
    A = _ill_conditioned(200)
    x_ref = np.random.default_rng(0).standard_normal(200)
    b = A @ x_ref
    s = SINGLE_BACKENDS[backend](precision="single", residual_tol=None)
    s.factor(A)
    x = s.solve(b)
    print(f"\n{backend}: fallbacks {s.stats.n_precision_fallback}, "
          f"residual {rel_residual(A, x, b):.1e} (bound {SINGLE_PRECISION_BOUND:.0e})")  # fmt: skip
    assert s.stats.n_precision_fallback == 1 and not s.single_precision
    assert rel_residual(A, x, b) < 1e-12
    assert np.linalg.norm(x - x_ref) <= 1e-5 * np.linalg.norm(x_ref)  # cond ~ 4e9
    analyses = s.stats.n_analyse
    G = saddle(5, 5, 7, 5, seed=7)  # a well-conditioned matrix: single precision again
    s.factor(G)
    g = np.ones(G.shape[0])
    assert rel_residual(G, s.solve(g), g) < 1e-5
    assert s.single_precision and s.stats.n_analyse == analyses + 1
    assert s.stats.n_precision_fallback == 1
    s.close()


@pytest.mark.parametrize("backend", list(SINGLE_BACKENDS))
def test_single_precision_residual_check_bounds_by_what_single_precision_reaches(
    backend: str,
) -> None:
    """The residual check of single-precision factors takes the larger of residual_tol and
    SINGLE_PRECISION_BOUND: a tight residual_tol does not fail sound single solves."""
    A = saddle(*SIZES["n~3100"], seed=7)
    b = np.random.default_rng(3).standard_normal(A.shape[0])
    s = SINGLE_BACKENDS[backend](precision="single", residual_tol=1e-12)
    s.factor(A)
    x = s.solve(b)
    assert s.single_precision and 1e-12 < rel_residual(A, x, b) < SINGLE_PRECISION_BOUND
    s.close()


def test_auto_precision_follows_the_size(monkeypatch: pytest.MonkeyPatch) -> None:
    A = saddle(5, 5, 7, 5, seed=7)  # 530 unknowns
    s = SuperLUSolver(precision="auto")
    s.factor(A)
    assert not s.single_precision  # below AUTO_SINGLE_FROM
    monkeypatch.setattr(linear, "AUTO_SINGLE_FROM", 500)
    s.factor(new_values(A, 2))  # the wanted precision changed: a new analysis
    assert s.single_precision and s.stats.n_analyse == 2
    assert make_linear_solver("superlu", precision="single").precision is FactorPrecision.SINGLE
    with pytest.raises(ValueError, match="unknown precision 'half'"):
        SuperLUSolver(precision="half")


@pytest.mark.parametrize("precision", ["double", "single"])
def test_pardiso_reproducible_mode_repeats_its_results_bit_for_bit(precision: str) -> None:
    """With ``reproducible``, PARDISO runs in its CNR mode with MKL's thread count, and
    repeated factorisations and solves of one matrix give the same bits."""
    pytest.importorskip("pypardiso")
    A = saddle(18, 18, 20, 200, seed=4)  # 19 640 unknowns: big enough for parallel fronts
    b = np.random.default_rng(6).standard_normal(A.shape[0])
    xs = []
    for _ in range(3):
        s = make_linear_solver("pardiso", precision=precision, reproducible=True)
        assert isinstance(s, PardisoSolver) and s._ps.iparm[33] >= 1
        s.factor(A)
        xs.append(s.solve(b))
        s.close()
    assert all(np.array_equal(xs[0], x) for x in xs[1:])
    default = make_linear_solver("pardiso")
    assert isinstance(default, PardisoSolver) and default._ps.iparm[33] == 0  # off by default
    default.close()
