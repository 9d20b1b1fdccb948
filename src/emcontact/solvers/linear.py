"""Sparse direct solvers for the Newton systems.

The Newton matrix of a contact step is a real, non-symmetric sparse saddle-point matrix

.. code-block:: text

    [ K   -G^T ] [du ]   [ r_u ]
    [ H    0   ] [dλ ] = [ r_λ ]

(finite-element tangent ``K`` plus Lagrange multiplier rows). Within one Newton loop the sparsity
pattern usually stays fixed while the values change, so the solvers split the work into

* :meth:`SparseDirectSolver.analyse` -- symbolic analysis (fill-reducing ordering) of a pattern,
* :meth:`SparseDirectSolver.factor` -- numeric factorisation; it re-analyses by itself when the
  pattern (``indptr``/``indices``) differs from the analysed one,
* :meth:`SparseDirectSolver.solve` -- forward/backward substitution for one or more right-hand
  sides.

Two backends exist: Intel MKL PARDISO through the ``pypardiso`` package (fast, multi-threaded,
real analysis reuse) and SciPy's SuperLU (always available). :func:`make_linear_solver` picks one.

Every solution is checked: a non-finite entry, or a relative residual
``||A x - b|| / ||b||`` above the solver's ``residual_tol`` (with single-precision factors:
above the larger of it and :data:`SINGLE_PRECISION_BOUND`), raises
:class:`~emcontact.errors.SolverError`, as does a singular factorisation.

Both backends can factorise in single precision (:class:`FactorPrecision`): the factors take
half the memory, and the factorisation and the substitutions, which are bound by the memory
traffic of the factors, take about 0.6 times as long. The solution then satisfies
``||A x - b|| <= c u_s ||b||`` (``u_s`` = 6e-8 the unit roundoff of single precision) rather than
``c u_d ||b||``. The Newton iterations use it as an approximate inverse of the Newton matrix, as
they use a factorisation of an earlier iterate: the residual is evaluated in double precision, and
the iteration contracts by about that relative residual per step on top of the staleness of the
matrix (mixed-precision iterative refinement; Moler 1967, Carson and Higham 2018). The first
solve after each single-precision factorisation is checked: a relative residual above
:data:`SINGLE_PRECISION_BOUND` (an ill-conditioned matrix) repeats that factorisation in double
precision.
"""

from __future__ import annotations

import ctypes
import functools
import glob
import math
import os
import sys
import time
import weakref
from dataclasses import dataclass, fields
from enum import StrEnum
from typing import Any, Final, Protocol, Self, runtime_checkable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray
from scipy.sparse import csr_matrix

from emcontact._typing import FloatArray
from emcontact.assembly.sparsity import is_symmetric
from emcontact.errors import SolverError

SINGULAR_HINT: Final = "(is every body held against rigid motion in a static solve?)"
"""Hint appended to every 'singular matrix' message."""

DEFAULT_RESIDUAL_TOL: Final = 1e-6
"""Default bound on the relative residual ``||A x - b|| / ||b||`` of an accepted solution."""

_INT32_MAX: Final = np.iinfo(np.int32).max

AUTO_SUPERLU_BELOW: Final = 100
"""``"auto"`` uses SuperLU for systems with fewer unknowns than this."""

SINGLE_PRECISION_BOUND: Final = 1e-4
"""Largest relative residual ``||A x - b|| / ||b||`` accepted from the first solve after a
single-precision factorisation (its first right-hand side where it has several); above it the
factorisation is repeated in double precision. A Newton iteration with such a solve contracts
by about this factor from the precision alone."""

AUTO_SINGLE_FROM: Final = 20_000
"""``"auto"`` precision factorises systems of at least this many unknowns in single precision
(and smaller ones in double). On the two-tori model (37 440 unknowns, 14.2 million non-zeros in
the factors) a single-precision PARDISO factorisation took 0.19-0.23 s against 0.29-0.37 s, a
solve 8-10 ms against 14 ms; 8 contact steps took 9.0 s against 11.1 s with the same Newton
iterations (benchmarks/README.md). Small systems gain little, and keep the quadratic Newton
convergence of double-precision factors."""


class FactorPrecision(StrEnum):
    """Floating-point precision of the factors."""

    AUTO = "auto"
    """Single precision from :data:`AUTO_SINGLE_FROM` unknowns on, else double."""
    DOUBLE = "double"
    """Factors and substitutions in double precision."""
    SINGLE = "single"
    """Factors and substitutions in single precision, checked at the first solve after each
    factorisation (:data:`SINGLE_PRECISION_BOUND`)."""


class LinearSolverKind(StrEnum):
    """Sparse direct solver backends."""

    AUTO = "auto"
    """PARDISO when pypardiso is importable and works, else SuperLU."""
    PARDISO = "pardiso"
    """Intel MKL PARDISO through pypardiso (real non-symmetric, mtype 11)."""
    SUPERLU = "superlu"
    """SciPy's SuperLU (``scipy.sparse.linalg.splu``)."""


@dataclass
class SolverStats:
    """Call counts and accumulated wall-clock seconds of one solver object.

    Attributes:
        n_analyse: Symbolic analyses done (explicit ones and those triggered by a pattern
            change in :meth:`SparseDirectSolver.factor`).
        n_factor: Numeric factorisations.
        n_solve: Solve calls (one call may carry several right-hand sides).
        t_analyse: Seconds spent in analyses.
        t_factor: Seconds spent in factorisations (an analysis triggered by ``factor`` is
            counted in ``t_analyse``, not here).
        t_solve: Seconds spent in solves, including the residual check.
        factor_nnz: Non-zeros of the last factorisation (``L`` plus ``U``), 0 before the first.
        n_precision_fallback: Single-precision factorisations repeated in double precision
            (singular in single precision, or the first solve missed
            :data:`SINGLE_PRECISION_BOUND`).
    """

    n_analyse: int = 0
    n_factor: int = 0
    n_solve: int = 0
    t_analyse: float = 0.0
    t_factor: float = 0.0
    t_solve: float = 0.0
    factor_nnz: int = 0
    n_precision_fallback: int = 0

    def reset(self) -> None:
        """Set every counter and timer back to zero."""
        for f in fields(self):
            setattr(self, f.name, f.default)


@runtime_checkable
class SparseDirectSolver(Protocol):
    """What the Newton solver needs from a sparse direct solver.

    A solver object holds at most one analysis and one factorisation at a time. The matrix
    passed to :meth:`factor` is copied, so the caller may overwrite its values afterwards
    (e.g. while assembling the next Newton matrix).
    """

    @property
    def name(self) -> str:
        """Short backend name (``"pardiso"``, ``"superlu"``)."""
        ...

    @property
    def stats(self) -> SolverStats:
        """Counters and timings of this solver object."""
        ...

    def analyse(self, A: csr_matrix) -> None:
        """Symbolic analysis of the sparsity pattern of ``A``.

        Args:
            A: Square sparse matrix, shape (n, n). Converted to CSR float64 if needed.

        Raises:
            SolverError: The pattern is structurally singular (an empty row or column) or the
                backend failed.
        """
        ...

    def factor(self, A: csr_matrix, *, copy: bool = True) -> None:
        """Numeric factorisation of ``A``, re-analysing first if its pattern changed.

        Args:
            A: Square sparse matrix, shape (n, n).
            copy: False hands a canonical CSR float64 ``A`` over to the solver without a copy
                of its values; the caller must not change it afterwards.

        Raises:
            SolverError: ``A`` is singular or the backend failed.
        """
        ...

    def solve(self, b: FloatArray) -> FloatArray:
        """Solve ``A x = b`` with the last factorised ``A``.

        Args:
            b: Right-hand side(s), shape (n,) or (n, k).

        Returns:
            The solution, same shape as ``b`` (several right-hand sides: column-major, each
            solution column contiguous).

        Raises:
            SolverError: No factorisation yet, or the solution is non-finite or inaccurate
                (singular or nearly singular matrix).
        """
        ...

    @property
    def analysed_matrix(self) -> csr_matrix | None:
        """The matrix of the current analysis (None before the first); see the base class."""
        ...

    @property
    def factored_matrix(self) -> csr_matrix | None:
        """The matrix of the current factorisation (None before the first)."""
        ...

    def close(self) -> None:
        """Release the factorisation and any memory held by the backend."""
        ...


# ---------------------------------------------------------------------------------------------
# shared machinery
# ---------------------------------------------------------------------------------------------


def _singular(backend: str, detail: str) -> SolverError:
    return SolverError(f"the Newton matrix is singular {SINGULAR_HINT} [{backend}: {detail}]")


def _all_finite(x: FloatArray) -> bool:
    """Whether every entry of ``x`` is finite.

    A finite sum proves it in one pass without a temporary; only a non-finite sum (NaN, an
    infinity, or an overflow of finite values) checks each entry.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        total = float(np.add.reduce(x, axis=None))
    if math.isfinite(total):
        return True
    return bool(np.all(np.isfinite(x)))


def _prepare_matrix(A: Any, backend: str, copy: bool = True) -> csr_matrix:
    """Canonical CSR float64 form of ``A`` (sorted indices, no duplicates), with its own values.

    Explicit zeros are kept, so that a pattern with explicitly stored zeros stays stable.
    ``copy=False`` takes the values of an ``A`` that is already canonical CSR float64 without a
    copy (the pattern arrays are shared in either case).
    """
    if not sp.issparse(A):
        raise TypeError(f"expected a scipy sparse matrix, got {type(A).__name__}")
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"the matrix must be square, got shape {A.shape}")
    if np.iscomplexobj(A.data):
        raise TypeError("complex matrices are not supported")
    if isinstance(A, csr_matrix) and A.dtype == np.float64 and A.has_canonical_format:
        # already canonical: a copy of the values suffices (the pattern arrays are shared)
        C = csr_matrix((A.data.copy() if copy else A.data, A.indices, A.indptr), shape=A.shape)
        C.has_canonical_format = True
    else:
        C = csr_matrix(A, dtype=np.float64, copy=True)
        C.sum_duplicates()  # sorts indices, merges duplicates, keeps explicit zeros
    if not _all_finite(C.data):
        raise SolverError(f"{backend}: the Newton matrix contains non-finite values")
    return C


def _check_structure(A: csr_matrix, backend: str) -> None:
    """Raise a 'singular' SolverError when ``A`` has a structurally empty row or column."""
    n = A.shape[0]
    if n == 0:
        raise ValueError("the matrix is empty (shape (0, 0))")
    empty_rows = np.flatnonzero(np.diff(A.indptr) == 0)
    if empty_rows.size:
        raise _singular(backend, f"{empty_rows.size} empty row(s), first: row {int(empty_rows[0])}")
    col_count = np.bincount(A.indices, minlength=n)
    empty_cols = np.flatnonzero(col_count == 0)
    if empty_cols.size:
        raise _singular(
            backend, f"{empty_cols.size} empty column(s), first: column {int(empty_cols[0])}"
        )


class _DirectSolverBase:
    """Pattern bookkeeping, statistics and solution checks shared by the backends."""

    name: str = ""

    def __init__(
        self,
        *,
        residual_tol: float | None = DEFAULT_RESIDUAL_TOL,
        precision: FactorPrecision | str = FactorPrecision.DOUBLE,
    ) -> None:
        if residual_tol is not None and not residual_tol > 0.0:
            raise ValueError(f"residual_tol must be positive or None, got {residual_tol}")
        self.residual_tol = residual_tol
        try:
            self.precision = FactorPrecision(str(precision).strip().lower())
        except ValueError:
            choices = ", ".join(repr(str(m)) for m in FactorPrecision)
            raise ValueError(f"unknown precision {precision!r}; choose one of {choices}") from None
        self.stats = SolverStats()
        self._pattern: tuple[Any, Any] | None = None  # (indptr, indices) analysed
        self._A: csr_matrix | None = None  # own copy of the factorised matrix
        self._analysed: csr_matrix | None = None  # the matrix the analysis saw
        self._single = False  # the current analysis (and factors) are in single precision
        self._verify = False  # check the next solve against SINGLE_PRECISION_BOUND

    # -- backend hooks -----------------------------------------------------------------------

    def _do_analyse(self, A: csr_matrix) -> None:
        raise NotImplementedError

    def _do_factor(self, A: csr_matrix) -> int:
        """Factorise; return nnz(L) + nnz(U)."""
        raise NotImplementedError

    def _do_solve(self, b: FloatArray) -> FloatArray:
        raise NotImplementedError

    def _do_release(self) -> None:
        """Drop the analysis and factorisation held by the backend."""

    def _retry_after_bad_solution(self) -> bool:
        """Try to repair an inaccurate solution (return True if :meth:`_do_solve` may retry)."""
        return False

    def _kind_changes(self, A: csr_matrix) -> bool:
        """Whether ``A``, of the analysed pattern, needs another kind of factorisation."""
        return False

    # -- public interface --------------------------------------------------------------------

    @property
    def single_precision(self) -> bool:
        """Whether the current factors are in single precision."""
        return self._single and self._A is not None

    def _wants_single(self, n: int) -> bool:
        """Whether a matrix with ``n`` rows is to be factorised in single precision."""
        if self.precision is FactorPrecision.AUTO:
            return n >= AUTO_SINGLE_FROM
        return self.precision is FactorPrecision.SINGLE

    @property
    def n(self) -> int:
        """Size of the analysed pattern (0 before the first analysis)."""
        return 0 if self._pattern is None else len(self._pattern[0]) - 1

    def analyse(self, A: csr_matrix) -> None:
        """Symbolic analysis of the sparsity pattern of ``A``.

        Args:
            A: Square sparse matrix, shape (n, n). Converted to CSR float64 if needed.

        Raises:
            SolverError: The pattern is structurally singular (an empty row or column), the
                values are non-finite, or the backend failed.
        """
        C = _prepare_matrix(A, self.name)
        self._single = self._wants_single(C.shape[0])
        self._analyse_prepared(C)

    def factor(self, A: csr_matrix, *, copy: bool = True) -> None:
        """Numeric factorisation of ``A``, re-analysing first if its pattern changed.

        Args:
            A: Square sparse matrix, shape (n, n). Copied (unless ``copy`` is False): the
                caller may change it afterwards.
            copy: False keeps the values of an ``A`` that is canonical CSR float64 without a
                copy (the Newton loop's matrices); the caller must not change them while this
                factorisation is in use.

        Raises:
            SolverError: ``A`` is singular, has non-finite values, or the backend failed.
        """
        t0 = time.perf_counter()
        self._A = None  # a failed call leaves no factorisation (nor a matrix) behind
        C = _prepare_matrix(A, self.name, copy)
        t_an = 0.0
        single = self._wants_single(C.shape[0])
        if (
            not self.has_pattern(C) or single != self._single or self._kind_changes(C)
        ):  # the analysis fixes the precision (and the kind of factorisation)
            self._single = single
            t_an = self._analyse_prepared(C)
        try:
            nnz = self._do_factor(C)
        except SolverError:
            if not self._single:
                raise
            # singular in single precision (SuperLU reports an exact zero pivot): double
            self._single = False
            t_an += self._analyse_prepared(C)
            nnz = self._do_factor(C)
            self.stats.n_precision_fallback += 1
        self._A = C
        self._verify = self._single
        self.stats.n_factor += 1
        self.stats.factor_nnz = nnz
        self.stats.t_factor += time.perf_counter() - t0 - t_an

    def solve(self, b: FloatArray) -> FloatArray:
        """Solve ``A x = b`` with the last factorised ``A``.

        Args:
            b: Right-hand side(s), shape (n,) or (n, k).

        Returns:
            The solution, shape of ``b``.

        Raises:
            SolverError: No factorisation yet, a non-finite right-hand side, or the solution
                is non-finite or its relative residual exceeds ``residual_tol`` (singular or
                nearly singular matrix).
            ValueError: ``b`` has the wrong shape.
        """
        if self._A is None:
            raise SolverError(f"{self.name}: solve() called before a successful factor()")
        t0 = time.perf_counter()
        rhs = np.asarray(b, dtype=np.float64)
        n = self._A.shape[0]
        if rhs.ndim not in (1, 2) or rhs.shape[0] != n:
            raise ValueError(f"right-hand side of shape {rhs.shape} does not fit a {n}x{n} matrix")
        if not _all_finite(rhs):
            raise SolverError(f"{self.name}: the right-hand side contains non-finite values")
        try:
            x = self._do_solve(rhs)
            if self._verify:  # the first solve with single-precision factors
                self._verify = False
                # (its first right-hand side: a border solves for many columns at once)
                b0, x0 = (rhs, x) if rhs.ndim == 1 else (rhs[:, :1], x[:, :1])
                if not self._relative_residual(b0, x0) <= SINGLE_PRECISION_BOUND:
                    self._refactor_in_double()
                    x = self._do_solve(rhs)
            problem = self._solution_problem(rhs, x)
            if problem is not None and self._retry_after_bad_solution():
                x = self._do_solve(rhs)
                problem = self._solution_problem(rhs, x)
            if problem is not None:
                raise _singular(self.name, problem)
        finally:
            self.stats.n_solve += 1
            self.stats.t_solve += time.perf_counter() - t0
        return x

    @property
    def analysed_matrix(self) -> csr_matrix | None:
        """The matrix of the current analysis (None before the first).

        The analysis of some backends depends on the values it saw (PARDISO's matching and
        scaling), so later factorisations depend on it too. Analysing this matrix again in a
        new solver object gives it the same state: that is how a resumed run repeats an
        uninterrupted one bit for bit.
        """
        return self._analysed

    @property
    def factored_matrix(self) -> csr_matrix | None:
        """The matrix of the current factorisation (None before the first, or after a failed one).

        Factorising it again after analysing :attr:`analysed_matrix` restores the solver's
        factors bit for bit (a resumed run whose next step reuses them).
        """
        return self._A

    def close(self) -> None:
        """Release the analysis, the factorisation and any backend memory (idempotent)."""
        self._do_release()
        self._pattern = None
        self._A = None
        self._analysed = None

    def has_pattern(self, A: csr_matrix) -> bool:
        """Whether ``A`` (canonical CSR) has the analysed sparsity pattern."""
        if self._pattern is None:
            return False
        indptr, indices = self._pattern
        return bool(
            A.shape[0] == len(indptr) - 1
            and A.nnz == len(indices)
            and np.array_equal(A.indptr, indptr)
            and np.array_equal(A.indices, indices)
        )

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- helpers -----------------------------------------------------------------------------

    def _analyse_prepared(self, A: csr_matrix) -> float:
        """Analyse a canonical CSR copy; return the seconds spent."""
        t0 = time.perf_counter()
        _check_structure(A, self.name)
        self._A = None
        self._pattern = None
        self._do_analyse(A)
        self._pattern = (A.indptr.copy(), A.indices.copy())
        # own values: a matrix handed over without a copy may be reused by its owner after a
        # later factorisation, and the analysis (checkpoints) must keep the values it saw
        self._analysed = csr_matrix((A.data.copy(), A.indices, A.indptr), shape=A.shape)
        self._analysed.has_canonical_format = True
        dt = time.perf_counter() - t0
        self.stats.n_analyse += 1
        self.stats.t_analyse += dt
        return dt

    def _analyse_and_factor_again(self) -> None:
        """Analyse the current matrix with its own values and factorise it again (in a solve).

        The time is booked as analysis and factorisation, not as solve.
        """
        A = self._A
        assert A is not None
        t_an = self._analyse_prepared(A)
        t0 = time.perf_counter()
        self._A = None
        self.stats.factor_nnz = self._do_factor(A)
        self._A = A
        t_fa = time.perf_counter() - t0
        self.stats.n_factor += 1
        self.stats.t_factor += t_fa
        self.stats.t_solve -= t_an + t_fa

    def _refactor_in_double(self) -> None:
        """Analyse and factorise the current matrix again in double precision.

        The next :meth:`factor` returns to single precision (with a new analysis).
        """
        self._single = False
        self._analyse_and_factor_again()
        self.stats.n_precision_fallback += 1

    def _relative_residual(self, b: FloatArray, x: FloatArray) -> float:
        """Largest ``||A x - b|| / ||b||`` over the columns (``||A x||`` where ``b`` = 0).

        NaN where ``x`` is not finite.
        """
        assert self._A is not None
        if not _all_finite(x):
            return float("nan")
        r = np.asarray(self._A @ x, dtype=np.float64) - b
        r_norm = np.linalg.norm(r, axis=0)
        b_norm = np.linalg.norm(b, axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.where(b_norm > 0.0, r_norm / np.where(b_norm > 0.0, b_norm, 1.0), r_norm)
        return float(np.max(rel, initial=0.0))

    def _solution_problem(self, b: FloatArray, x: FloatArray) -> str | None:
        """Describe what is wrong with ``x`` as a solution of ``A x = b`` (None: nothing)."""
        if not _all_finite(x):
            return "the solution contains non-finite values"
        if self.residual_tol is None:
            return None
        bound = self.residual_tol  # single-precision factors: not below what they can reach
        if self._single:
            bound = max(bound, SINGLE_PRECISION_BOUND)
        worst = self._relative_residual(b, x)
        if not worst <= bound:
            return f"relative residual {worst:.2e} exceeds {bound:.1e}"
        return None


# ---------------------------------------------------------------------------------------------
# SuperLU
# ---------------------------------------------------------------------------------------------

SUPERLU_ORDERINGS: Final = ("COLAMD", "MMD_ATA", "MMD_AT_PLUS_A", "NATURAL")
"""Column orderings accepted by :class:`SuperLUSolver`."""


class SuperLUSolver(_DirectSolverBase):
    """SciPy's SuperLU (``scipy.sparse.linalg.splu``) with partial pivoting.

    SuperLU has no separate symbolic phase in SciPy: the fill-reducing column ordering is
    computed inside every :meth:`factor` call. :meth:`analyse` therefore only checks the
    pattern for empty rows and columns and records it; ``stats.t_factor`` includes the
    ordering.

    The default ordering is ``COLAMD``: on 3D FE-like saddle-point matrices (27-point stencil,
    3 dofs per node, about 2 000 to 36 000 unknowns) it factorised 1.2 to 1.7 times faster
    than ``MMD_ATA`` with less fill. ``MMD_AT_PLUS_A`` is competitive for large structurally
    symmetric problems.

    Args:
        permc_spec: Column ordering, one of :data:`SUPERLU_ORDERINGS`.
        residual_tol: Bound on the relative residual of an accepted solution; None disables
            the residual check (the non-finite check stays).
        precision: Precision of the factors (:class:`FactorPrecision`).
    """

    name = "superlu"

    def __init__(
        self,
        permc_spec: str = "COLAMD",
        *,
        residual_tol: float | None = DEFAULT_RESIDUAL_TOL,
        precision: FactorPrecision | str = FactorPrecision.DOUBLE,
    ) -> None:
        super().__init__(residual_tol=residual_tol, precision=precision)
        spec = permc_spec.upper()
        if spec not in SUPERLU_ORDERINGS:
            raise ValueError(
                f"unknown SuperLU ordering {permc_spec!r}; choose one of {SUPERLU_ORDERINGS}"
            )
        self.permc_spec = spec
        self._lu: Any = None

    def _do_analyse(self, A: csr_matrix) -> None:
        self._lu = None

    def _do_factor(self, A: csr_matrix) -> int:
        self._lu = None
        try:
            M = A.tocsc()
            lu = spla.splu(M.astype(np.float32) if self._single else M, permc_spec=self.permc_spec)
        except RuntimeError as exc:  # "Factor is exactly singular"
            raise _singular(self.name, str(exc)) from exc
        except MemoryError as exc:
            raise SolverError(f"{self.name}: out of memory in the factorisation") from exc
        self._lu = lu
        return int(lu.L.nnz + lu.U.nnz)

    def _do_solve(self, b: FloatArray) -> FloatArray:
        rhs = b.astype(np.float32) if self._single else b
        return np.asarray(self._lu.solve(rhs), dtype=np.float64)

    def _do_release(self) -> None:
        self._lu = None


# ---------------------------------------------------------------------------------------------
# PARDISO
# ---------------------------------------------------------------------------------------------

_PARDISO_ERRORS: Final = {
    -1: "input inconsistent",
    -2: "not enough memory",
    -3: "reordering problem",
    -4: "zero pivot, numerical factorization or iterative refinement problem",
    -5: "unclassified (internal) error",
    -6: "reordering failed",
    -7: "diagonal matrix is singular",
    -8: "32-bit integer overflow problem",
    -9: "not enough memory for out-of-core solver",
    -10: "error opening out-of-core files",
    -11: "read/write error with out-of-core files",
    -12: "pardiso_64 called from 32-bit library",
    -13: "interrupted by the mkl_progress callback",
}

_PHASE_ANALYSE: Final = 11
_PHASE_FACTOR: Final = 22
_PHASE_SOLVE: Final = 33
_PHASE_RELEASE_ALL: Final = -1


_PARDISO_MINIMUM_DEGREE_BELOW: Final = 5000
"""Matrices with fewer rows are ordered by minimum degree, larger ones by METIS. Measured on
``rings`` (about 400 unknowns, 742 analyses): 0.9 ms per analysis instead of 1.9 ms, all the
solver's time 2.8 s instead of 3.2 s, 1 % more Newton iterations (other pivots), the same
energy error (2.4e-13)."""


def _mkl_threads(ps: Any) -> int:
    """The number of threads MKL will use, for PARDISO's CNR mode (0, CNR off, if unknown).

    With ``iparm[33]`` set to it, PARDISO's parallel factorisation and substitutions give the
    same results bit for bit from run to run (on the same machine with the same thread count).
    Without it, four factorisations of a tori Newton matrix in one process gave solutions that
    differed by up to 2.4e-15, and 8 contact steps of the full model from one checkpoint ended
    1e-13 apart from run to run (bit for bit equal with it). It costs time in the
    substitutions: on those 8 steps the solves took 1.18-1.38 s against 0.60-0.66 s without
    it, the factorisation about as long (0.65-0.69 against 0.53-0.72 s).
    """
    try:
        return max(0, int(ps.libmkl.MKL_Get_Max_Threads()))
    except (AttributeError, TypeError, ValueError, OSError):
        return 0


def _pardiso_iparm() -> NDArray[np.int32]:
    """PARDISO control parameters for real non-symmetric saddle-point matrices (0-based)."""
    iparm = np.zeros(64, dtype=np.int32)
    iparm[0] = 1  # use the values below instead of the defaults
    iparm[1] = 2  # nested dissection (METIS) ordering
    iparm[3] = 0  # no iterative (CGS) solve
    iparm[4] = 0  # no user permutation
    iparm[5] = 0  # write the solution to x, keep b
    iparm[7] = 0  # iterative refinement: automatic (2 steps when pivots were perturbed)
    iparm[9] = 13  # pivot perturbation 1e-13
    iparm[10] = 1  # nonsymmetric scaling (computed in the analysis) ...
    iparm[12] = 1  # ... with maximum weighted matching: needed for the zero (2,2) block
    iparm[17] = -1  # report nnz of the factors
    iparm[23] = 0  # classic parallel factorization
    iparm[24] = 0  # parallel forward/backward solve
    iparm[26] = 0  # no matrix checker (the input is validated in Python)
    iparm[27] = 0  # double precision
    iparm[34] = 0  # one-based ia/ja
    iparm[36] = 0  # CSR storage
    iparm[59] = 0  # in-core
    return iparm


_C_INT32_P = ctypes.POINTER(ctypes.c_int32)
_C_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


class _PardisoArgs:
    """ctypes views of the ``pardiso`` arguments that stay the same from call to call.

    The internal handle ``pt``, ``iparm``, ``perm`` and the constant scalars are converted once
    (the conversions cost about as much as a small solve); the index arrays of the analysed
    pattern once per analysis (:meth:`set_pattern`). pypardiso's own ``_call_pardiso``
    rebuilds the one-based index arrays on every call.
    """

    def __init__(self, ps: Any) -> None:
        self.ps = ps
        self.fn = ps._mkl_pardiso
        self.pt = ps.pt.ctypes.data_as(ctypes.POINTER(ps._pt_type[0]))
        self.iparm = ps.iparm.ctypes.data_as(_C_INT32_P)
        self.perm = ps.perm.ctypes.data_as(_C_INT32_P)
        self._one = ctypes.c_int32(1)
        self._mtype = ctypes.c_int32(ps.mtype)
        self._zero = ctypes.c_int32(0)
        self.ia: Any = None
        self.ja: Any = None
        self._pattern: tuple[Any, Any] | None = None  # keeps the arrays behind ia, ja alive

    def set_mtype(self, mtype: int) -> None:
        """The PARDISO matrix type of the calls from now on (after a release, phase -1)."""
        self.ps.set_matrix_type(mtype)
        self._mtype = ctypes.c_int32(mtype)

    def set_pattern(self, ia: NDArray[np.int32], ja: NDArray[np.int32]) -> None:
        """Point ``ia``, ``ja`` at the one-based int32 index arrays of a pattern."""
        self._pattern = (ia, ja)
        self.ia = ia.ctypes.data_as(_C_INT32_P)
        self.ja = ja.ctypes.data_as(_C_INT32_P)

    def call(
        self,
        phase: int,
        n: int,
        a: NDArray[np.floating[Any]],
        b: NDArray[np.floating[Any]],
        x: NDArray[np.floating[Any]],
        nrhs: int = 1,
    ) -> int:
        """One call of MKL ``pardiso`` on the current pattern; return the error code.

        ``a``, ``b`` and ``x`` are float64, or float32 with single-precision factors
        (``iparm[27]`` = 1).
        """
        error = ctypes.c_int32(0)
        self.fn(
            self.pt,  # pt: internal handle
            ctypes.byref(self._one),  # maxfct
            ctypes.byref(self._one),  # mnum
            ctypes.byref(self._mtype),  # mtype
            ctypes.byref(ctypes.c_int32(phase)),  # phase
            ctypes.byref(ctypes.c_int32(n)),  # n
            a.ctypes.data_as(_C_DOUBLE_P),  # a
            self.ia,  # ia
            self.ja,  # ja
            self.perm,  # perm (unused, iparm[4] = 0)
            ctypes.byref(ctypes.c_int32(nrhs)),  # nrhs
            self.iparm,  # iparm
            ctypes.byref(self._zero),  # msglvl
            b.ctypes.data_as(_C_DOUBLE_P),  # b
            x.ctypes.data_as(_C_DOUBLE_P),  # x
            ctypes.byref(error),  # error
        )
        return int(error.value)


def _pardiso_release(args: _PardisoArgs) -> None:
    """Free all PARDISO memory behind the handle (phase -1); no-op when nothing is held."""
    if not np.any(args.ps.pt):
        return
    one = np.ones(1, dtype=np.int32)
    dummy = np.zeros(1, dtype=np.float64)
    args.set_pattern(one, one)
    args.call(_PHASE_RELEASE_ALL, 0, dummy, dummy, dummy.copy())
    args.ps.pt[:] = 0


@functools.cache
def _locate_mkl_rt() -> None:
    """Point pypardiso at the MKL runtime library once per process.

    pypardiso looks for ``mkl_rt`` with a recursive search of the whole ``sys.prefix/lib`` tree
    on every solver it creates (about 0.5 s each in a full environment). The pip-installed MKL
    puts the library directly into ``sys.prefix/lib``; when it is found there (and
    ``PYPARDISO_MKL_RT`` is not set already) the path is stored in that variable, which
    pypardiso reads first. Otherwise nothing changes and pypardiso searches as usual.
    """
    if os.environ.get("PYPARDISO_MKL_RT"):
        return
    for prefix in dict.fromkeys((sys.prefix, sys.base_prefix)):
        hits = sorted(glob.glob(os.path.join(prefix, "lib", "libmkl_rt.so*")), key=len)
        if hits:
            os.environ["PYPARDISO_MKL_RT"] = hits[0]
            return


def _upper_positions(A: csr_matrix) -> NDArray[np.int64]:
    """Positions in ``A.data`` of the upper triangle (column >= row), row by row."""
    rows = np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))
    return np.flatnonzero(A.indices >= rows)


_MTYPE_NONSYMMETRIC: Final = 11
_MTYPE_SPD: Final = 2


class PardisoSolver(_DirectSolverBase):
    """Intel MKL PARDISO through pypardiso: LU (real non-symmetric, mtype 11), or Cholesky.

    A matrix that equals its transpose bit for bit is factorised as symmetric positive definite
    (mtype 2, its upper triangle): half the factors, and on the ``tori`` Newton matrices without
    contact rows about half the time of the analysis and the factorisation and two thirds of
    the time of a solve with many right-hand sides. If that analysis or factorisation fails (a
    non-positive pivot, a zero block such as that of a symmetric saddle-point matrix), the
    matrix is analysed and factorised with LU instead, and so are the later matrices of the
    same pattern.

    :meth:`analyse` runs PARDISO phase 11 (METIS ordering, symbolic factorisation, and the
    weighted matching and scaling that handle the zero multiplier block); :meth:`factor` runs
    phase 22 and re-runs phase 11 only when the pattern changes; :meth:`solve` runs phase 33.
    Zero pivots are perturbed (1e-13) rather than reported; the result is then improved by
    iterative refinement and checked by the residual test.

    The matching and scaling are computed from the values seen by the analysis. If a later
    factorisation with the same pattern but very different values gives an inaccurate
    solution, the solver re-runs the analysis with the current values once before it gives up.

    The MKL memory is released (phase -1) by :meth:`close`, when the object is garbage
    collected, and at interpreter exit. The number of threads follows MKL
    (``MKL_NUM_THREADS``).

    Args:
        residual_tol: Bound on the relative residual of an accepted solution; None disables
            the residual check (the non-finite check stays).
        precision: Precision of the factors (:class:`FactorPrecision`; PARDISO ``iparm[27]``,
            set at each analysis).
        reproducible: PARDISO's conditional numerical reproducibility mode (``iparm[33]``, with
            MKL's thread count): the same results bit for bit from run to run, with slower
            substitutions (about 2x on the tori matrix); see :func:`_mkl_threads`.

    Raises:
        SolverError: pypardiso is not installed or MKL cannot be loaded.
    """

    name = "pardiso"

    def __init__(
        self,
        *,
        residual_tol: float | None = DEFAULT_RESIDUAL_TOL,
        precision: FactorPrecision | str = FactorPrecision.DOUBLE,
        reproducible: bool = False,
    ) -> None:
        super().__init__(residual_tol=residual_tol, precision=precision)
        _locate_mkl_rt()  # before the import: importing pypardiso creates a solver already
        try:
            from pypardiso.pardiso_wrapper import PyPardisoSolver
        except ImportError as exc:
            raise SolverError(
                "the PARDISO linear solver needs the 'pypardiso' package (Intel MKL): "
                "install it with 'pip install pypardiso', or choose linear solver 'superlu'"
            ) from exc
        try:
            ps = PyPardisoSolver(mtype=11)
        except (ImportError, OSError) as exc:
            raise SolverError(
                f"the PARDISO linear solver could not load Intel MKL ({exc}); "
                "set PYPARDISO_MKL_RT to the mkl_rt library, or choose linear solver 'superlu'"
            ) from exc
        ps.set_matrix_type(11)
        ps.iparm[:] = _pardiso_iparm()
        if reproducible:  # conditional numerical reproducibility (CNR)
            ps.iparm[33] = _mkl_threads(ps)
        ps.perm = np.zeros(1, dtype=np.int32)
        self._ps: Any = ps
        self._args = _PardisoArgs(ps)  # holds the analysed pattern's one-based index arrays
        self._a: NDArray[np.floating[Any]] = np.zeros(0)  # the factorised values (as factorised)
        self._finalizer = weakref.finalize(self, _pardiso_release, self._args)
        self._cholesky = False  # the analysis (and factors) are those of mtype 2
        self._upper: NDArray[np.int64] | None = None  # the upper triangle's positions (mtype 2)
        self._lu_only = False  # the analysed pattern had a matrix that is not positive definite

    @property
    def cholesky(self) -> bool:
        """Whether the current factors are a Cholesky factorisation (mtype 2)."""
        return self._cholesky and self._A is not None

    @property
    def perturbed_pivots(self) -> int:
        """Pivots perturbed in the last factorisation (PARDISO ``iparm[13]``)."""
        return int(self._ps.iparm[13])

    @property
    def refinement_steps(self) -> int:
        """Iterative refinement steps done in the last solve (PARDISO ``iparm[6]``)."""
        return int(self._ps.iparm[6])

    def _check(self, error: int, what: str) -> None:
        if error == 0:
            return
        text = _PARDISO_ERRORS.get(error, "unknown error")
        if error in (-4, -7):
            raise _singular(self.name, f"{what}: error {error}, {text}")
        raise SolverError(f"{self.name}: {what} failed with error {error} ({text})")

    def _kind_changes(self, A: csr_matrix) -> bool:
        return (not self._lu_only and is_symmetric(A)) != self._cholesky

    def _do_analyse(self, A: csr_matrix, lu_only: bool = False) -> None:
        if A.nnz >= _INT32_MAX or A.shape[0] >= _INT32_MAX:
            raise SolverError(f"{self.name}: the matrix is too large for 32-bit PARDISO indices")
        self._do_release()
        if not self._finalizer.alive:
            self._finalizer = weakref.finalize(self, _pardiso_release, self._args)
        self._lu_only = lu_only
        self._cholesky = not lu_only and is_symmetric(A)
        self._args.set_mtype(_MTYPE_SPD if self._cholesky else _MTYPE_NONSYMMETRIC)
        # the nonsymmetric scaling and matching (zero multiplier block) for LU only
        self._ps.iparm[10] = self._ps.iparm[12] = 0 if self._cholesky else 1
        self._upper = _upper_positions(A) if self._cholesky else None
        if self._upper is not None:
            rows = np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))[self._upper]
            indptr = np.zeros(A.shape[0] + 1, dtype=np.int64)
            np.cumsum(np.bincount(rows, minlength=A.shape[0]), out=indptr[1:])
            indices = A.indices[self._upper]
        else:
            indptr, indices = A.indptr, A.indices
        ia = (indptr + 1).astype(np.int32)
        ja = (indices + 1).astype(np.int32)
        n = A.shape[0]
        # minimum degree orders small matrices faster than METIS, with about the same fill
        self._ps.iparm[1] = 0 if n < _PARDISO_MINIMUM_DEGREE_BELOW else 2
        self._ps.iparm[27] = 1 if self._single else 0  # all arrays in single precision
        dtype = np.float32 if self._single else np.float64
        dummy = np.zeros(n, dtype=dtype)
        self._args.set_pattern(ia, ja)
        values: NDArray[np.floating[Any]] = self._values_of(A).astype(dtype)
        error = self._args.call(_PHASE_ANALYSE, n, values, dummy, dummy.copy())
        if error != 0:
            _pardiso_release(self._args)
            if self._cholesky:  # e.g. a zero block without stored diagonal: LU for the pattern
                self._do_analyse(A, lu_only=True)
                return
        self._check(error, "analysis (phase 11)")

    def _values_of(self, A: csr_matrix) -> NDArray[np.float64]:
        """The values PARDISO takes: all of them, or the upper triangle's for Cholesky."""
        values: NDArray[np.float64] = A.data if self._upper is None else A.data[self._upper]
        return values

    def _do_factor(self, A: csr_matrix) -> int:
        n = A.shape[0]
        values = self._values_of(A)
        self._a = values.astype(np.float32) if self._single else values
        dummy = np.zeros(n, dtype=self._a.dtype)
        error = self._args.call(_PHASE_FACTOR, n, self._a, dummy, dummy.copy())
        if error != 0 and self._cholesky:  # not positive definite: LU for this pattern
            t0 = time.perf_counter()
            self._do_analyse(A, lu_only=True)
            self.stats.n_analyse += 1
            self.stats.t_analyse += time.perf_counter() - t0
            return self._do_factor(A)
        self._check(error, "numerical factorisation (phase 22)")
        return int(self._ps.iparm[17])

    def _do_solve(self, b: FloatArray) -> FloatArray:
        assert self._A is not None
        n = self._A.shape[0]
        rhs = np.array(b, dtype=self._a.dtype, order="F", copy=True)
        x = np.zeros_like(rhs, order="F")
        nrhs = 1 if rhs.ndim == 1 else rhs.shape[1]
        if nrhs == 0:
            return np.zeros(b.shape, dtype=np.float64)
        error = self._args.call(_PHASE_SOLVE, n, self._a, rhs, x, nrhs)
        self._check(error, "solve (phase 33)")
        # the columns stay contiguous (column-major): the bordered systems store them so
        return np.asarray(x, dtype=np.float64, order="F")

    def _retry_after_bad_solution(self) -> bool:
        if self._A is None:
            return False
        # The matching and scaling of the analysis fit the factorised values only if they are
        # the same; then a new analysis cannot help.
        analysed = self._analysed
        if analysed is not None and np.array_equal(self._A.data, analysed.data):
            return False
        self._analyse_and_factor_again()  # with the current values
        return True

    def _do_release(self) -> None:
        _pardiso_release(self._args)


# ---------------------------------------------------------------------------------------------
# factory
# ---------------------------------------------------------------------------------------------


@functools.cache
def pardiso_available() -> bool:
    """Whether PARDISO can be used here: pypardiso imports and a tiny saddle system solves.

    The check runs once per process; the answer is cached.
    """
    A = csr_matrix(
        np.array(
            [
                [4.0, 1.0, 0.0, -1.0],
                [-1.0, 4.0, 1.0, 0.0],
                [0.0, -1.0, 4.0, -1.0],
                [1.0, 0.0, 1.0, 0.0],
            ]
        )
    )
    x_ref = np.array([1.0, -2.0, 3.0, 0.5])
    b = A @ x_ref
    try:
        solver = PardisoSolver()
        try:
            solver.factor(A)
            x = solver.solve(b)
        finally:
            solver.close()
    except Exception:
        return False
    return bool(np.allclose(x, x_ref, rtol=1e-10, atol=1e-12))


def make_linear_solver(
    kind: LinearSolverKind | str = LinearSolverKind.AUTO,
    *,
    residual_tol: float | None = DEFAULT_RESIDUAL_TOL,
    size_hint: int | None = None,
    precision: FactorPrecision | str = FactorPrecision.DOUBLE,
    reproducible: bool = False,
) -> SparseDirectSolver:
    """Create a sparse direct solver.

    Args:
        kind: Backend; ``"auto"`` picks PARDISO when pypardiso is installed and passes a small
            smoke solve (checked once per process), else SuperLU. Below
            ``AUTO_SUPERLU_BELOW`` unknowns (``size_hint``) ``"auto"`` takes SuperLU: on the
            66-unknown free-flight bar both take 1.7 ms per step, on the 192-unknown ring
            PARDISO (analysis reused) is already 30 % faster (benchmarks/README.md).
        residual_tol: Bound on the relative residual ``||A x - b|| / ||b||`` of an accepted
            solution; None disables the residual check.
        size_hint: Expected number of unknowns (used by ``"auto"`` only).
        precision: Precision of the factors (:class:`FactorPrecision`; ``"auto"`` decides
            from each matrix's size).
        reproducible: PARDISO in its reproducibility mode (SuperLU is sequential and always
            reproducible).

    Returns:
        A fresh solver object.

    Raises:
        SolverError: Unknown ``kind``, or PARDISO asked for explicitly but not usable.
    """
    try:
        k = LinearSolverKind(str(kind).strip().lower())
    except ValueError:
        choices = ", ".join(repr(str(m)) for m in LinearSolverKind)
        raise SolverError(f"unknown linear solver {kind!r}; choose one of {choices}") from None
    if k is LinearSolverKind.AUTO:
        small = size_hint is not None and size_hint < AUTO_SUPERLU_BELOW
        use_pardiso = not small and pardiso_available()
        k = LinearSolverKind.PARDISO if use_pardiso else LinearSolverKind.SUPERLU
    if k is LinearSolverKind.PARDISO:
        return PardisoSolver(
            residual_tol=residual_tol, precision=precision, reproducible=reproducible
        )
    return SuperLUSolver(residual_tol=residual_tol, precision=precision)


__all__ = [
    "AUTO_SINGLE_FROM",
    "AUTO_SUPERLU_BELOW",
    "DEFAULT_RESIDUAL_TOL",
    "SINGLE_PRECISION_BOUND",
    "SINGULAR_HINT",
    "SUPERLU_ORDERINGS",
    "FactorPrecision",
    "LinearSolverKind",
    "PardisoSolver",
    "SolverStats",
    "SparseDirectSolver",
    "SuperLUSolver",
    "make_linear_solver",
    "pardiso_available",
]
