"""One time step of any scheme: Newton on the saddle-point system inside an active-set loop.

The Newton unknowns are the increment d = q_{n+1} - q_n and the scaled multipliers
mu = lambda / s, s = mean |diagonal| of the top-left block below, so that the constraint
rows s Phi and the force columns -w s F^T have the size of the stiffness:

    [ c_M M + w (K_int - d(F^T lambda)/dq)   -w s F^T ] [dd ]     [ R   ]
    [ s G(q_{n+1})                              0     ] [dmu] = - [ s Phi ].

The rows are the bilateral constraints plus the *active* contact rows. Around Newton sits a
primal-dual active-set loop: after each converged solve, inactive rows that penetrate
(Phi_A < -tol_A) are added and active rows in tension (lambda_A < 0) are dropped, until the
set no longer changes. A step is accepted only then, i.e. when the KKT conditions hold at
t_{n+1}: Phi_A = 0 and lambda_A >= 0 on the active rows, Phi_A >= -tol_A elsewhere.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from emcontact._typing import BoolArray, FloatArray, IntArray
from emcontact.assembly.internal_force import ForceMode
from emcontact.assembly.sparsity import (
    merge_pattern,
    merged_values,
    mirror_slots,
    pattern_positions,
    unique_positions,
)
from emcontact.assembly.system import InternalForceAssembler, MatrixCombination
from emcontact.assembly.triplets import Triplets
from emcontact.constraints.nodal import NodalConstraint
from emcontact.errors import SolverError
from emcontact.integrators.base import Scheme, State, StepCoefficients
from emcontact.integrators.residual import newton_residual
from emcontact.model import Model
from emcontact.solvers.bordered import BorderedSystem
from emcontact.solvers.linear import LinearSolverKind, SparseDirectSolver, make_linear_solver
from emcontact.solvers.newton import (
    REUSE_CONTRACTION,
    REUSE_CONTRACTION_ROWS,
    REUSE_TIGHTENING,
    NewtonOptions,
    StepFailedError,
    StepReport,
)

_ROUNDING = 100.0 * np.finfo(np.float64).eps


@dataclass(frozen=True)
class _RowBlock:
    """Force matrix F and Jacobian G of one constraint block.

    ``rows`` marks the enforced rows (None: all of them).
    """

    F: sp.spmatrix | Triplets
    G: sp.spmatrix | Triplets
    rows: BoolArray | None


@dataclass
class _Solution:
    d: FloatArray
    lam: FloatArray  # bilateral rows
    lam_c: FloatArray  # all contact rows (zero where inactive)
    iterations: int
    residual_norm: float
    residual_reference: float
    constraint_norm: float
    work: float
    settled: bool = True  # False: stopped before convergence because the active set changes


_SetCheck = Callable[[FloatArray, FloatArray], bool]
"""Whether the active set changes at an iterate (q_{n+1}, contact multipliers)."""

ACTIVE_SET_CHECK = 1e-1
"""A Newton solve with contact rows checks the active set once, at the first iterate with
||R|| <= ACTIVE_SET_CHECK F_ref and every |Phi_A| <= ACTIVE_SET_CHECK_GAP tolerance_A: if the
set changes there, the solve stops and the next set starts from that iterate instead of from
the converged one. A step is accepted only after a converged solve whose set does not change.
Measured on 8 steps of the ``tori`` contact phase (t = 2.02, about 33 active rows): 149
iterations with the bounds (1e-6, 1e6), 113 with (1e-3, 1e3), 100 with (1e-2, 1e5), the same
active sets at the end of every step. Once the bordered systems kept their columns
(:data:`BORDER_CACHE`), a change of set cost less: 103 iterations with 1e-2, 95 with 1e-1, 0.3
or 1; on the first 26 contact steps 285 with 1e-2 and 274 with 1e-1."""

ACTIVE_SET_CHECK_GAP = 1e5
"""The gap bound of that check, in units of the rows' tolerances (gaps within about 1e-5 of the
model size)."""

ACTIVE_SET_LATE_CHECK = 6
"""A solve that has not met the bounds of :data:`ACTIVE_SET_CHECK` after this many iterations
and has stalled (``||(R, s Phi_A)||`` not halved over the last two iterations) checks the
active set there anyway (once per solve, as the early check). A wrong set can keep Newton
from converging at all: on the coarse ``tori`` (26 x 10 cells) at t = 2.5825 the single active
row belongs to a node whose body is leaving the contact; with its gap held at zero, full
Newton cycles between two iterates (weighted gap +36.7 and -20.2, multiplier -147 and -297,
the mortar integral not smooth across them), and without the check the step is halved four
times (with the vertex-average fan of earlier versions it failed even at dt/16). The
multiplier is tensile at every iterate, so the check drops the row and the step converges.
A step whose early or late checks lead back to a set it has tried already solves each further
set to convergence before changing it (no early stops), so that the checks cannot cycle."""


_CsrPlan = tuple[int, IntArray, IntArray, IntArray, IntArray, NDArray[np.int32], NDArray[np.int32]]
"""(size, extra triplet rows, extra triplet cols, CSR slot of each stiffness entry, CSR slot of
each extra triplet, CSR indices, CSR indptr)."""


def _csr_plan(
    size: int, k_indptr: IntArray, k_cols: IntArray, rows: IntArray, cols: IntArray
) -> _CsrPlan:
    """Where the stiffness entries and the extra triplets land in the CSR storage of their sum.

    The stiffness entries are the stored positions of K (canonical CSR): only the extra
    positions (the constraint rows and contact tangents, far fewer) are made distinct, row by
    row (:func:`~emcontact.assembly.sparsity.unique_positions`), and merged into K's rows in
    one pass (:func:`~emcontact.assembly.sparsity.merge_pattern`).
    """
    u_rows, u_cols, x_inverse = unique_positions(rows, cols, size, size)
    indptr, indices, k_slot, u_slot = merge_pattern(size, k_indptr, k_cols, u_rows, u_cols)
    x_slot = u_slot[x_inverse]
    return (size, rows.copy(), cols.copy(), k_slot, x_slot, indices, indptr)


MAX_BORDER = 32
"""At most this many contact rows may differ from those of a held factorisation for a solve to
use it (through :class:`~emcontact.solvers.bordered.BorderedSystem`); with more, the Newton
matrix is factorised afresh: the border costs one solve per changed row."""

BORDER_CACHE = 4 * MAX_BORDER
"""The bordered systems of one step with the same held factorisation share their columns: a row
added (or dropped) again by a later active set of the step keeps its F_E and G_E rows and its
solved column K_H^{-1} U_j from the first time instead of one more solve and a new evaluation.
Its values are then those of an earlier iterate, as those of the held rows are; the iteration
converges to the same solution, since the residual is evaluated afresh. Each step starts
without columns, so that a run resumed from a checkpoint (written between steps) repeats the
uninterrupted one bit for bit. Measured on 8 steps of the ``tori`` contact phase (t = 2.02):
the borders took 2.3 s without the columns kept, 1.1 s with them (0.8 s when kept from step to
step as well). At most this many columns are kept (beyond it, those not in the current border
are forgotten); 0 keeps none."""

REFRESH_ROWS = True
"""A step whose held factorisation has contact rows from an earlier step replaces their values:
its bordered systems drop every held row and add every wanted row with its F_E and G_E at the
step's first iterate that needs them (:class:`~emcontact.solvers.bordered.BorderedSystem`'s
``refresh``); a fresh factorisation in the step ends it. Sliding contact changes the rows'
gradients from step to step, and a held matrix with rows of an earlier step contracts slowly
where the contact is: on 8 steps of the ``tori`` contact phase (t = 2.02) the residual of its
iterations sat in the contact nodes (95 % of ||R||^2 in 60 of 37 440 unknowns) and fell by
about 0.1 to 0.5 per iteration, and 3 of the 8 steps factorised afresh. With the rows
refreshed: about 0.02 per iteration, one factorisation in the 8 steps. The border then has
|H| + |N| columns (about 70 there). The |H| columns that drop the held rows depend on the held
factors alone and are solved for once per factorisation, all in one block (so that a resumed
run gets the same ones); the |N| columns of the rows' new values once per step, shared by the
step's bordered systems through :data:`BORDER_CACHE`."""

HELD_RATE = 0.04
"""A step that refreshed the contact rows of a held factorisation of an earlier step
(:data:`REFRESH_ROWS`) and contracted the residual ``(R, s Phi_A)`` by less than this per
iteration (geometric mean over its iterations well above the rounding floor) leaves the next
step a fresh factorisation. A held matrix ages: with its contact rows refreshed, the test per
iteration (:data:`~emcontact.solvers.newton.REUSE_CONTRACTION_ROWS`) no longer fires, and on
30 steps of the ``tori`` contact phase (t = 2.02) the mean contraction crept from about 0.01 to
0.11, the iterations per step from 9 to 15. With the bound, 291 iterations and 3
factorisations instead of 350 and 1 (0.03: the same). Steps without refreshed rows keep the
test per iteration alone."""

MAX_REFRESH = 160
"""At most this many columns (held plus wanted rows) for a refreshing border; with more, the
step keeps the held rows' values (and :data:`MAX_BORDER` applies)."""

FACTOR_CONTACT_ROWS = False
"""Whether a fresh factorisation of a contact step holds its enforced contact rows. Without them
(the default) the solver factorises ``w K + c_M M`` with the contact second derivatives alone,
and every enforced row comes in through the bordered system
(:class:`~emcontact.solvers.bordered.BorderedSystem`) with its values at the iterate that needs
it: the operator is the same as that of a held factorisation whose rows are refreshed
(:data:`REFRESH_ROWS`, which drops every held row), without the |H| columns that drop them and
with a Schur complement of |N| instead of |H| + |N|. Steps with more than
:data:`MAX_REFRESH` enforced rows, or with bilateral rows, factorise their rows as before."""

SYMMETRIC_HELD = True
"""A fresh Newton matrix without its contact rows (:data:`FACTOR_CONTACT_ROWS`) is factorised
as its symmetric part (A + A^T) / 2, which the linear solver may factorise as symmetric
positive definite (PARDISO's Cholesky: half the factors, about half the analysis and
factorisation time and two thirds of the time of the borders' solves on the ``tori``). The
skew part of the algorithmic (energy-momentum) stress tangent is small, about 0.3 % of the
matrix there; the iteration converges to the same solution, since the residual is exact, and
took the same 93 iterations on 10 steps from t = 3.12. Steps that factorise their rows keep
the matrix as it is."""

ReuseKey = tuple[float, float, float]
"""(c_M, w, s) of a factored Newton matrix: its coefficients and its multiplier scale."""

_EPS = float(np.finfo(np.float64).eps)
INC_FLOOR = 1.0  # the increment bound of a reused step: not below eps |q_{n+1}|


def _norm(x: FloatArray) -> float:
    """Euclidean norm of a vector, bit for bit ``np.linalg.norm`` (which sums ``x.dot(x)``).

    Without its argument handling, which costs more than the sum on small models' vectors.
    """
    return math.sqrt(float(np.dot(x, x)))


def _close(a: float, b: float) -> bool:
    """Equal up to rounding-level differences (relative 1e-8)."""
    return abs(a - b) <= 1e-8 * max(abs(a), abs(b))


_SparseRow = tuple[IntArray, FloatArray]
"""One row of a CSR matrix: its column indices and values, in the matrix's order."""

_ColumnRef = tuple[FloatArray, int]
"""A solved column of a bordered system: (block, column of the block), not copied."""


def _row_of(M: sp.csr_matrix, r: int) -> _SparseRow:
    """Row ``r`` of ``M`` (copies): *shapes* ``(k,)`` and ``(k,)``, k its stored entries."""
    a, b = M.indptr[r], M.indptr[r + 1]
    return M.indices[a:b].copy(), M.data[a:b].copy()


def _stacked(rows: list[_SparseRow], n: int) -> sp.csr_matrix:
    """The CSR matrix ``(len(rows), n)`` with the given rows (the values of ``sp.vstack``)."""
    if not rows:
        return sp.csr_matrix((0, n))
    indptr = np.zeros(len(rows) + 1, dtype=np.int32)
    indptr[1:] = np.cumsum([r[0].shape[0] for r in rows])
    indices = np.concatenate([r[0] for r in rows])
    data = np.concatenate([r[1] for r in rows])
    return sp.csr_matrix((data, indices, indptr), shape=(len(rows), n))


def _coo_parts(M: sp.spmatrix | Triplets) -> tuple[np.ndarray, np.ndarray, FloatArray]:
    """Row, column and value arrays of a sparse matrix's entries, in its COO order."""
    if isinstance(M, Triplets):
        return M.row, M.col, M.data
    Mc = M.tocoo()
    return Mc.row, Mc.col, Mc.data


def _check_finite(state: State) -> None:
    """Raise :class:`StepFailedError` if any array of ``state`` holds NaN or Inf."""
    for name in ("q", "v", "lam", "a", "r", "contact_lam"):
        value = getattr(state, name)
        if value is not None and not np.all(np.isfinite(value)):
            raise StepFailedError(f"non-finite {name} in the new state")


class Stepper:
    """Advances a :class:`State` by one step of a :class:`Scheme`."""

    def __init__(
        self,
        model: Model,
        scheme: Scheme,
        linear_solver: SparseDirectSolver,
        options: NewtonOptions,
        assembler: InternalForceAssembler | None = None,
        contact_tolerance: float = 1e-10,
        max_active_set_iterations: int = 25,
        mass_solver: SparseDirectSolver | None = None,
    ) -> None:
        """Prepare buffers: mass values on the stiffness pattern, scales.

        ``mass_solver`` factorises the (constant) mass system of the impact velocity update
        once, at its first use (None: SuperLU); it must be another object than
        ``linear_solver``, whose factors the Newton iterations keep.
        """
        if mass_solver is not None and mass_solver is linear_solver:
            raise ValueError("the mass system needs a solver object of its own")
        self.model = model
        self.scheme = scheme
        self.solver = linear_solver
        self.options = options
        self.contact_tolerance = contact_tolerance
        self.max_active_set_iterations = max_active_set_iterations
        self.assembler = assembler or InternalForceAssembler(model)
        m = model.mass.tocoo()
        pos = pattern_positions(self.assembler.pattern, m.row, m.col)
        self._mass_data = np.zeros(self.assembler.pattern.indices.shape[0])
        np.add.at(self._mass_data, pos, m.data)
        pat = self.assembler.pattern
        self._diag_pos = pattern_positions(pat, np.arange(pat.n), np.arange(pat.n))
        # row sums of |M|: the size of the mass terms that cancel in the inertia residual
        self._mass_rows = np.asarray(abs(model.mass).sum(axis=1)).ravel()
        # stiffness scale for the rounding floor of f_int: positions carry eps |u| each
        u0 = np.zeros(model.n_dofs)
        _, K0, _ = self.assembler.assemble(ForceMode.ENDPOINT, u0, u0, True)
        assert K0 is not None
        self._k_scale = float(np.abs(K0.diagonal()).max(initial=0.0)) * np.sqrt(model.n_dofs)
        if mass_solver is None:
            mass_solver = make_linear_solver(LinearSolverKind.SUPERLU, residual_tol=None)
        self._mass_solver = mass_solver  # factorised at its first use (_kick_direction)
        self._X = model.reference.ravel()
        # two value buffers of the Newton matrix w K + c_M M (steps without enforced rows):
        # one may be held by the solver's factorisation, the next matrix goes into the other
        self._values: list[FloatArray] = []
        self._L = max(model.length_scale(), 1e-300)
        self._row_offsets = np.cumsum([0] + [c.n_rows for c in model.constraints])
        self._contact_offsets = np.cumsum([0] + [c.constraint.n_rows for c in model.contacts])
        # how the triplets of the last Newton matrix map onto CSR storage (reused while the
        # triplet pattern repeats, i.e. for every iteration of one Newton solve)
        self._csr_plan: _CsrPlan | None = None
        # (CSR indices of a Newton matrix without rows, the slot of each entry's mirror)
        self._mirror: tuple[IntArray, IntArray | None] | None = None
        # (c_M, w, s) of the Newton matrix whose factorisation the solver holds, when later
        # iterates and steps may reuse it (no bilateral rows); None otherwise. Its contact rows
        # are _reuse_active (later sets differ from them through a bordered system).
        self._reuse_key: ReuseKey | None = None
        self._reuse_active = np.zeros(model.n_contact_rows, dtype=bool)
        # the columns of the bordered systems built with the held factorisation (its matrix
        # object is _border_owner): contact row id -> (F_E row, G_E row, solved column) for
        # added rows, -> solved column for dropped ones; a solved column is (block, column)
        # of the border that solved it (kept by reference)
        self._border_owner: sp.csr_matrix | None = None
        self._border_added: dict[int, tuple[_SparseRow, _SparseRow, _ColumnRef | None]] = {}
        self._border_dropped: dict[int, _ColumnRef] = {}
        # the columns that drop every held row, for the factorisation _drops_owner
        self._drops_owner: sp.csr_matrix | None = None
        self._drops: FloatArray | None = None
        # the held rows are those of an earlier step: borders refresh them (REFRESH_ROWS)
        self._refresh_rows = False
        # contraction factors of this step's iterations with a held factorisation (HELD_RATE)
        self._step_rates: list[float] = []

    # -- factorisation reuse ----------------------------------------------------------------
    @property
    def reusable_factorisation(self) -> ReuseKey | None:
        """(c_M, w, s) of the Newton matrix whose factorisation the solver holds for later steps.

        s is the multiplier scale of its contact rows (1 without rows), which are
        :attr:`reusable_rows`. None when the next step starts with a new factorisation. A
        checkpoint keeps both with the solver's factored matrix, so that a resumed run reuses
        the same factors.
        """
        return self._reuse_key

    @property
    def reusable_rows(self) -> BoolArray | None:
        """The contact rows of the reusable factorisation (None when there is none).

        *Shape:* ``(n_contact_rows,)``. They may differ from the last step's active rows: a
        step whose rows changed solves with a bordered system (:data:`MAX_BORDER`).
        """
        return None if self._reuse_key is None else self._reuse_active.copy()

    def restore_reusable_factorisation(
        self, key: tuple[float, ...] | None, active: BoolArray | None = None
    ) -> None:
        """Mark the solver's current factorisation as reusable (``key``) or not (None).

        ``key`` is (c_M, w, s), or (c_M, w) for a matrix without rows (s = 1); ``active`` the
        contact rows of the factored matrix (None: none).
        """
        if key is None:
            self._reuse_key = None
            return
        if self.solver.factored_matrix is None:
            raise ValueError("no factorisation to reuse")
        if len(key) not in (2, 3):
            raise ValueError(f"a reuse key has 2 or 3 entries, not {len(key)}")
        n_c = self.model.n_contact_rows
        rows = np.zeros(n_c, dtype=bool) if active is None else np.asarray(active, dtype=bool)
        if rows.shape != (n_c,):
            raise ValueError(f"active rows of shape {rows.shape}, expected ({n_c},)")
        size = self.model.n_dofs + int(rows.sum())
        if self.solver.factored_matrix.shape != (size, size):
            raise ValueError("the factored matrix does not have the size of the reuse key")
        s = float(key[2]) if len(key) == 3 else 1.0
        self._reuse_key = (float(key[0]), float(key[1]), s)
        self._reuse_active = rows.copy()

    # -- contact helpers --------------------------------------------------------------------
    def _contact_slices(self) -> list[slice]:
        o = self._contact_offsets
        return [slice(int(o[k]), int(o[k + 1])) for k in range(len(self.model.contacts))]

    def _contact_eval(self, q: FloatArray) -> tuple[FloatArray, FloatArray, BoolArray]:
        """Phi, tolerance and evaluability of all contact rows at q."""
        n = self.model.n_contact_rows
        phi, tol, ev = np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool)
        for sl, c in zip(self._contact_slices(), self.model.contacts, strict=True):
            phi[sl] = c.constraint.values(q)
            tol[sl] = c.constraint.tolerance(q, self.contact_tolerance)
            ev[sl] = c.constraint.evaluable(q)
        return phi, tol, ev

    def _set_update(
        self, q1: FloatArray, lam_c: FloatArray, active: BoolArray
    ) -> tuple[BoolArray, BoolArray]:
        """Rows to add and rows to drop at the iterate q1 with multipliers lam_c.

        Added: inactive, evaluable and penetrating (Phi_A < -tol_A); dropped: in tension
        (lambda_A < 0 beyond rounding) or no longer evaluable.
        """
        phi1, tol1, ev1 = self._contact_eval(q1)
        lam_tol = 1e-10 * max(float(np.abs(lam_c).max(initial=0.0)), 1e-300)
        add = ~active & ev1 & (phi1 < -tol1)
        drop = active & ((lam_c < -lam_tol) | ~ev1)
        return add, drop

    def _set_changes(self, q1: FloatArray, lam_c: FloatArray, active: BoolArray) -> bool:
        """Whether the active set changes at an iterate (pairs redefined, rows added/dropped)."""
        if not all(blk.constraint.covers(q1) for blk in self.model.contacts):
            return True
        add, drop = self._set_update(q1, lam_c, active)
        return bool(add.any() or drop.any())

    def contact_gaps(self, q: FloatArray) -> FloatArray:
        """Physical gaps of all contact rows (NaN where not evaluable)."""
        out = [c.constraint.gaps(q) for c in self.model.contacts]
        return np.concatenate(out) if out else np.zeros(0)

    # -- pieces ---------------------------------------------------------------------------
    def _constraint_terms(
        self,
        q_n: FloatArray,
        q1: FloatArray,
        lam: FloatArray,
        lam_c: FloatArray,
        active: BoolArray,
        t1: float,
        want_tangent: bool = True,
        pattern_rows: bool = True,
    ) -> tuple[
        FloatArray,
        FloatArray,
        FloatArray,
        FloatArray,
        list[_RowBlock],
        list[sp.spmatrix | Triplets],
    ]:
        """Constraint forces, residuals, matrices and tangents of one Newton iterate.

        Returns F^T lambda of the bilateral and of the contact rows, Phi of the enforced rows and
        their tolerances (increment_tolerance * L for nodal rows, the block's own tolerance for
        contact rows, whose Phi is a weighted gap), their F and G (as :class:`_RowBlock`,
        enforced rows marked) and the force tangents.
        """
        mode = self.scheme.force_mode
        f_b = np.zeros(self.model.n_dofs)
        f_k = np.zeros(self.model.n_dofs)
        phis, tols, blocks, Ts = [], [], [], []
        rel = self.options.increment_tolerance
        for k, c in enumerate(self.model.constraints):
            lk = lam[self._row_offsets[k] : self._row_offsets[k + 1]]
            F = c.force_matrix(q_n, q1, mode)
            f_b += F.T @ lk
            phis.append(c.values(q1, t1))
            tols.append(np.full(c.n_rows, rel * self._L))
            if want_tangent:
                blocks.append(_RowBlock(F, c.jacobian(q1, t1), None))
                T = c.force_tangent(q_n, q1, lk, mode)
                if T is not None:
                    Ts.append(T)
        for sl, blk in zip(self._contact_slices(), self.model.contacts, strict=True):
            act = active[sl]
            if not act.any():
                continue
            c = blk.constraint
            lk = lam_c[sl]
            need = act | (lk != 0.0)  # rows whose force or Jacobian row is used below
            phi_c, tol_c = c.values_and_tolerances(q1, rel, rows=need)  # the pairs of need
            F = c.force_rows(q_n, q1, mode, rows=need)
            f_k += F.transpose_times(lk)
            phis.append(phi_c[act])
            tols.append(tol_c[act])  # rows in their own units (e.g. gap x length)
            if want_tangent:
                blocks.append(_RowBlock(F, c.jacobian_rows(q1, rows=need), act))
                # pattern by the enforced rows: the solver's analysis survives the first
                # iterate of a newly enforced row, whose multiplier is still zero (a matrix
                # without rows is analysed anew at each factorisation: the blocks alone)
                T = c.tangent_rows(q_n, q1, lk, mode, rows=need if pattern_rows else None)
                if T is not None:
                    Ts.append(T)
        phi = np.concatenate(phis) if phis else np.zeros(0)
        tol = np.concatenate(tols) if tols else np.zeros(0)
        return f_b, f_k, phi, tol, blocks, Ts

    def _border(
        self, q_n: FloatArray, q1: FloatArray, active: BoolArray, w: float, scale: float
    ) -> BorderedSystem:
        """The bordered system for the active rows ``active`` with the held factorisation.

        The added rows get their force columns -w s F_E^T and rows s G_E (the held rows keep
        the values of the held matrix). A row added by an earlier border of the same held
        factorisation keeps the F_E, G_E and solved column it had there (see
        :data:`BORDER_CACHE`); new rows get theirs at q1. Raises :class:`SolverError` when
        the changed rows make the bordered system singular.
        """
        held = self.solver.factored_matrix
        if held is not self._border_owner:
            self._border_added.clear()
            self._border_dropped.clear()
            self._border_owner = held
        mode = self.scheme.force_mode
        held_rows = self._reuse_active
        if self._refresh_rows:  # every wanted row with its values at q1, every held one dropped
            added, dropped = active.copy(), held_rows.copy()
        else:
            added, dropped = active & ~held_rows, held_rows & ~active
        missing = added.copy()
        if self._border_added:
            missing[list(self._border_added)] = False
        for sl, blk in zip(self._contact_slices(), self.model.contacts, strict=True):
            new = missing[sl]
            if not new.any():
                continue
            c = blk.constraint
            F = c.force_rows(q_n, q1, mode, rows=new).rows_csr(new)
            G = c.jacobian_rows(q1, rows=new).rows_csr(new)
            for k in np.flatnonzero(new).tolist():
                self._border_added[sl.start + k] = (_row_of(F, k), _row_of(G, k), None)
        n = self.model.n_dofs
        add_ids = [int(i) for i in np.flatnonzero(added)]
        drop_ids = [int(i) for i in np.flatnonzero(dropped)]
        entries = [self._border_added[i] for i in add_ids]
        F_E = _stacked([e[0] for e in entries], n)
        G_E = _stacked([e[1] for e in entries], n)
        drops: FloatArray | None = None
        if self._refresh_rows:  # every held row is dropped: the columns of the held matrix
            drops = self._held_drop_columns()  # (one block, not copied)
            known = [e[2] for e in entries]
        else:
            known = [e[2] for e in entries] + [self._border_dropped.get(i) for i in drop_ids]
        border = BorderedSystem(
            self.solver.solve, n, np.flatnonzero(self._reuse_active), np.flatnonzero(active),
            (-w * scale) * F_E.T, scale * G_E, known,
            np.flatnonzero(active & held_rows) if self._refresh_rows else None,
            dropped_columns=drops,
        )  # fmt: skip
        for j, (i, (F_i, G_i, col)) in enumerate(zip(add_ids, entries, strict=True)):
            if col is None:  # the solved column, by reference (its block stays alive)
                self._border_added[i] = (F_i, G_i, border.column_ref(j))
        for j, i in enumerate(drop_ids):
            if not self._refresh_rows and i not in self._border_dropped:
                self._border_dropped[i] = border.column_ref(len(add_ids) + j)
        if len(self._border_added) + len(self._border_dropped) > BORDER_CACHE:
            keep_a = set(add_ids) if BORDER_CACHE else set()
            keep_d = set(drop_ids) if BORDER_CACHE else set()
            for r in [r for r in self._border_added if r not in keep_a]:
                del self._border_added[r]
            for r in [r for r in self._border_dropped if r not in keep_d]:
                del self._border_dropped[r]
        return border

    def _symmetric_part(self, A: sp.csr_matrix) -> sp.csr_matrix:
        """(A + A^T) / 2 on A's pattern, for a factorisation that holds no rows.

        See :data:`SYMMETRIC_HELD`; A unchanged where the pattern is not structurally
        symmetric or the option is off. The mirror slots are kept with the pattern's plan.
        """
        if not SYMMETRIC_HELD:
            return A
        if self._mirror is None or self._mirror[0] is not A.indices:
            self._mirror = (A.indices, mirror_slots(A.indptr, A.indices))
        mirror = self._mirror[1]
        if mirror is None:
            return A
        S = sp.csr_matrix((0.5 * (A.data + A.data[mirror]), A.indices, A.indptr), shape=A.shape)
        S.has_canonical_format = True
        return S

    def _rows_apart(self, active: BoolArray, can_reuse: bool) -> bool:
        """Whether a fresh Newton matrix leaves the enforced contact rows to the border.

        See :data:`FACTOR_CONTACT_ROWS`: only where the factorisation may be reused (the
        border needs it) and there are enforced rows, at most :data:`MAX_REFRESH` of them.
        """
        n_act = int(np.count_nonzero(active))
        return not FACTOR_CONTACT_ROWS and can_reuse and 0 < n_act <= MAX_REFRESH

    def _held_drop_columns(self) -> FloatArray:
        """K_H^{-1} U for dropping every held row: one solve of all of them, per factorisation.

        Column j is K_H^{-1} (-e_{n+j}) for the j-th held row. They depend on the held factors
        alone, so they serve every later step with the same factorisation; solved as one block
        (all held rows in order), they come out the same in a run resumed from a checkpoint.
        *Shape:* ``(n + h, h)``.
        """
        held = self.solver.factored_matrix
        if self._drops_owner is not held or self._drops is None:
            n, h = self.model.n_dofs, int(self._reuse_active.sum())
            U = np.zeros((n + h, h), order="F")  # columns contiguous, as the border's
            U[n + np.arange(h), np.arange(h)] = -1.0
            self._drops = np.asarray(self.solver.solve(U)) if h else np.zeros((n + h, 0))
            self._drops_owner = held
        return self._drops

    def _combination(self, co: StepCoefficients) -> MatrixCombination:
        """Assembly request for ``w K + c_M M`` into the buffer the solver does not hold."""
        if not self._values:
            nnz = self._mass_data.shape[0]
            self._values = [np.empty(nnz), np.empty(nnz)]
        out = self._values[0]
        held = self.solver.factored_matrix  # its values may be one of the buffers (no copy)
        if held is not None and np.may_share_memory(held.data, out):
            out = self._values[1]
        return MatrixCombination(co.w_new, co.c_mass, self._mass_data, out)

    def _newton_matrix(
        self, K: sp.csr_matrix, co: StepCoefficients, blocks: list[_RowBlock],
        Ts: list[sp.spmatrix | Triplets], m: int, with_rows: bool = True,
    ) -> tuple[sp.csr_matrix, float]:  # fmt: skip
        """The saddle-point matrix of the module docstring, assembled from COO triplets at once.

        Returns the matrix and the multiplier scale s. With ``with_rows`` False, the matrix of the
        ``n`` unknowns alone (``w K + c_M M`` and the tangents ``Ts``) and the scale s that
        the ``m`` rows get in the bordered systems (:data:`FACTOR_CONTACT_ROWS`).
        """
        n = self.model.n_dofs
        w = co.w_new
        rows: list[IntArray] = []
        cols: list[IntArray] = []
        vals: list[FloatArray] = []
        for T in Ts:
            t_row, t_col, t_val = _coo_parts(T)
            rows.append(t_row)
            cols.append(t_col)
            vals.append(-w * t_val)
        scale = 1.0
        if m:
            dp = self._diag_pos
            diag = w * K.data[dp] + co.c_mass * self._mass_data[dp]
            scale = float(np.mean(np.abs(diag))) or 1.0
        if m and with_rows:
            offset = n
            for b in blocks:
                for M, is_force in ((b.F, True), (b.G, False)):
                    r, c, v = _coo_parts(M)
                    if b.rows is not None:
                        keep = b.rows[r]
                        rank = np.cumsum(b.rows) - 1
                        r, c, v = rank[r[keep]], c[keep], v[keep]
                    if is_force:  # -w s F^T in the top-right block
                        rows.append(c)
                        cols.append(offset + r)
                        vals.append(-w * scale * v)
                    else:  # s G in the bottom-left block
                        rows.append(offset + r)
                        cols.append(c)
                        vals.append(scale * v)
                offset += int(b.rows.sum()) if b.rows is not None else b.F.shape[0]
        size = n + m if with_rows else n
        empty = np.zeros(0, dtype=np.int64)
        r_x = np.concatenate(rows) if rows else empty
        c_x = np.concatenate(cols) if cols else empty
        v_x = np.concatenate(vals) if vals else np.zeros(0)
        plan = self._csr_plan
        if (
            plan is None
            or plan[0] != size
            or not (np.array_equal(plan[1], r_x) and np.array_equal(plan[2], c_x))
        ):
            plan = _csr_plan(size, K.indptr, K.indices, r_x, c_x)
            self._csr_plan = plan
        _, _, _, k_slot, x_slot, indices, indptr = plan
        # w K + c_M M on the stiffness slots, then the triplets added in their order
        data = merged_values(
            indices.shape[0], k_slot, w, K.data, co.c_mass, self._mass_data, x_slot, v_x
        )
        A = sp.csr_matrix((data, indices, indptr), shape=(size, size))
        A.has_canonical_format = True  # sorted, unique by construction
        return A, scale

    def force_term(self, state: State, q1: FloatArray, lam: FloatArray, t: float,
                   lam_c: FloatArray | None = None) -> FloatArray:  # fmt: skip
        """Force term r = f_int(q) - f_ext(t) - G(q)^T lambda at one state (HHT bookkeeping)."""
        u = q1 - self._X
        f, _, bad = self.assembler.assemble(ForceMode.ENDPOINT, u, u, False)
        if bad is not None:
            raise StepFailedError(f"inverted element in body {bad.body!r}, cell {bad.cell}")
        f_c = np.zeros(self.model.n_dofs)
        for k, c in enumerate(self.model.constraints):
            lk = lam[self._row_offsets[k] : self._row_offsets[k + 1]]
            f_c += c.jacobian(q1, t).T @ lk
        if lam_c is not None:
            for sl, blk in zip(self._contact_slices(), self.model.contacts, strict=True):
                if np.any(lam_c[sl]):
                    f_c += blk.constraint.jacobian(q1, rows=lam_c[sl] != 0.0).T @ lam_c[sl]
        return f - self.model.external_force(t) - f_c

    def _newton(
        self, state: State, co: StepCoefficients, dt: float, d: FloatArray, lam: FloatArray,
        lam_c: FloatArray, active: BoolArray, set_check: _SetCheck | None = None,
    ) -> _Solution:  # fmt: skip
        """Newton with a fixed active set.

        An attempt that may reuse an earlier factorisation and fails is repeated once from the
        same start with a new factorisation in every iteration, so that reuse never fails a
        step the plain iteration solves; the iterations of both attempts are counted.
        """
        try:
            return self._newton_attempt(state, co, dt, d, lam, lam_c, active, True, set_check)
        except StepFailedError as exc:
            if not exc.after_reuse:
                raise
            spent = exc.iterations
        sol = self._newton_attempt(state, co, dt, d, lam, lam_c, active, False, set_check)
        return dataclasses.replace(sol, iterations=sol.iterations + spent)

    def _newton_attempt(
        self, state: State, co: StepCoefficients, dt: float, d: FloatArray, lam: FloatArray,
        lam_c: FloatArray, active: BoolArray, allow_reuse: bool,
        set_check: _SetCheck | None = None,
    ) -> _Solution:  # fmt: skip
        """One Newton iteration to convergence (see :meth:`_newton`).

        With ``set_check``, the iteration may stop early (``settled`` False) where the active
        set changes (:data:`ACTIVE_SET_CHECK`, :data:`ACTIVE_SET_LATE_CHECK`).
        """
        sch = self.scheme
        t1 = state.t + dt
        n = self.model.n_dofs
        m_b = self.model.n_constraint_rows
        u_n = state.q - self._X
        f_ext = self.model.external_force(co.load_time)
        r_old = state.r if (co.w_old != 0.0 and state.r is not None) else None
        opts = self.options
        lam_c = np.where(active, lam_c, 0.0)
        dq_norm = np.inf
        R_prev = np.inf
        R_prev_stalled_ok = False
        it = 0
        # A step without bilateral rows may solve with the factorisation of an earlier iterate
        # (this step's or an earlier one's: same c_M and w, same active contact rows) while
        # the residual falls fast enough; it then converges linearly and iterates on to the
        # rounding level (tightened tolerances).
        key = (co.c_mass, co.w_new)
        can_reuse = allow_reuse and opts.reuse_factorisation and sch.is_dynamic and m_b == 0
        # fixed steps land on the nominal times, so dt (and c_M) differ at rounding level
        old = self._reuse_key
        held_ok = (
            can_reuse
            and old is not None
            and all(_close(a, b) for a, b in zip(old[:2], key, strict=True))
        )
        # rows added to or dropped from the held set are solved for with a bordered system
        if held_ok and self._refresh_rows:  # the border holds every wanted and held row
            if int(active.sum() + self._reuse_active.sum()) > MAX_REFRESH:
                self._refresh_rows = False
        changed = int(np.count_nonzero(self._reuse_active != active)) if held_ok else 0
        rows_apart = self._rows_apart(active, can_reuse)  # a fresh matrix without its rows
        use_old = held_ok and (
            self._refresh_rows
            or changed <= MAX_BORDER
            or (rows_apart and not self._reuse_active.any())  # all rows through the border
        )
        border: BorderedSystem | None = None  # built at the first solve that needs it
        held_scale = old[2] if use_old and old is not None else 1.0  # s of the held matrix
        merit_prev = np.inf  # ||(R, s Phi)|| of the last iterate: what a reused solve reduces
        merit_prev2 = np.inf  # ... and of the one before (ACTIVE_SET_LATE_CHECK)
        contraction = REUSE_CONTRACTION_ROWS if active.any() else REUSE_CONTRACTION
        reused = False  # some increment of this attempt came from a reused factorisation
        started_old = use_old  # the first solve uses the factorisation of an earlier step
        slow_start = False  # ... and it contracted too slowly
        # the last evaluation of a converging iteration needs no tangent: once the increment is
        # small, evaluate the residual alone first and assemble the tangent only if needed
        want_tangent = not use_old
        try:
            while True:
                q1 = state.q + d
                # without enforced rows the Newton matrix is w K + c_M M itself, written by the
                # assembly pass into a buffer the solver does not hold
                plain_rows = not self.model.constraints and not active.any()
                combine = self._combination(co) if want_tangent and plain_rows else None
                u_b = u_n + d
                f_int, K, bad = self.assembler.assemble(
                    sch.force_mode, u_n, u_b, want_tangent, combine
                )
                if bad is not None:
                    raise StepFailedError(f"inverted element in body {bad.body!r}, cell {bad.cell}")
                Md = self.model.mass @ (d - co.d_hat) if co.c_mass else None
                f_b, f_k, phi, phi_tol, blocks, Ts = self._constraint_terms(
                    state.q, q1, lam, lam_c, active, t1, want_tangent, not rows_apart
                )
                res = newton_residual(
                    co.c_mass, co.w_new, co.w_old, Md, f_int, f_ext, f_b, f_k, r_old,
                    self._mass_rows, d, co.d_hat, u_b,
                )  # fmt: skip
                if not res.finite:
                    raise StepFailedError("non-finite residual")
                R = res.R
                R_norm = res.norm
                f_ref = max(res.inertia, res.internal, res.external, res.constraint)
                m = phi.shape[0]
                phi_norm = _norm(phi) if m else 0.0
                # R cannot be resolved below the rounding error of its own evaluation: with
                # c_M ~ 1/dt^2 the inertia term is a difference of terms of size c_M |M| |d|, and
                # f_int carries about |K| eps |u| from the rounding of the nodal positions
                noise = _ROUNDING * (
                    co.c_mass * res.mass_scale + f_ref + co.w_new * self._k_scale * res.u_max
                )
                tight = REUSE_TIGHTENING if reused else 1.0
                inc_tol = opts.increment_tolerance * self._L
                res_ok = R_norm <= max(tight * opts.residual_tolerance * f_ref, noise)
                if m and reused:  # tightened too, not below the rounding level of the gaps
                    floor = 1e3 * _EPS * float(np.abs(q1).max()) / inc_tol
                    phi_ok = bool(np.all(np.abs(phi) <= max(tight, floor) * phi_tol))
                else:
                    phi_ok = bool(np.all(np.abs(phi) <= phi_tol)) if m else True
                merit = math.hypot(R_norm, held_scale * phi_norm) if m else R_norm
                # the predictor itself counts as converged when R is at rounding level there
                if reused:  # down to the rounding level of the positions, not below it
                    inc_tol = max(tight * inc_tol, INC_FLOOR * _EPS * _norm(q1))
                inc_ok = dq_norm <= inc_tol or (it == 0 and R_norm <= noise)
                # at the floating-point floor (positions carry eps |x|) R stops decreasing while
                # the increments are already below tolerance: that iterate is converged (with the
                # tightened bound after a reused factorisation, whose iteration may also stall
                # because its matrix is stale)
                stalled = (
                    it >= 2
                    and R_norm >= 0.5 * R_prev
                    and R_prev_stalled_ok
                    and R_norm <= 1e3 * max(tight * opts.residual_tolerance * f_ref, noise)
                )
                if (res_ok or stalled) and phi_ok and inc_ok:
                    break
                due = set_check is not None and it > 0  # (bounds evaluated only where due)
                late = due and it >= ACTIVE_SET_LATE_CHECK and merit > 0.5 * merit_prev2
                near = due and R_norm <= ACTIVE_SET_CHECK * f_ref
                if near and m:
                    near = bool(np.all(np.abs(phi) <= ACTIVE_SET_CHECK_GAP * phi_tol))
                if late or near:
                    assert set_check is not None
                    check, set_check = set_check, None  # once per solve
                    if check(q1, lam_c):
                        work = float((f_ext + f_b) @ d)
                        return _Solution(
                            d, lam, lam_c, it, R_norm, f_ref, phi_norm, work, settled=False
                        )
                if (
                    can_reuse
                    and it > 0
                    and R_norm > 1e3 * max(tight * opts.residual_tolerance * f_ref, noise)
                ):  # well above the floor: how fast the held factorisation contracts
                    self._step_rates.append(merit / merit_prev)
                if use_old and it > 0 and merit > contraction * merit_prev:
                    use_old = False  # too slow: factorise afresh at this iterate
                    slow_start = slow_start or (started_old and it == 1)
                if (
                    use_old
                    and border is None
                    and (active.any() or self._reuse_active.any())
                    and (self._refresh_rows or not np.array_equal(self._reuse_active, active))
                ):
                    try:
                        border = self._border(state.q, q1, active, co.w_new, held_scale)
                    except SolverError:  # the changed rows do not fit the held matrix
                        use_old = False
                if not want_tangent and not use_old:
                    want_tangent = True
                    continue
                R_prev_stalled_ok = dq_norm <= opts.increment_tolerance * self._L
                R_prev = R_norm
                merit_prev2, merit_prev = merit_prev, merit
                if it >= opts.max_iterations:
                    raise StepFailedError(
                        f"Newton did not converge in {it} iterations "
                        f"(|R| = {R_norm:.3e}, F_ref = {f_ref:.3e}, |Phi| = {phi_norm:.3e})"
                    )
                try:
                    if use_old:  # the factorisation of an earlier iterate
                        scale = held_scale
                        reused = True
                    else:
                        assert K is not None
                        if combine is not None:  # no rows: K is w K + c_M M already
                            A, scale = K, 1.0
                        elif rows_apart:  # the contact rows come through a border
                            A, scale = self._newton_matrix(K, co, blocks, Ts, m, with_rows=False)
                            A = self._symmetric_part(A)
                        else:
                            A, scale = self._newton_matrix(K, co, blocks, Ts, m)
                        self._reuse_key = None
                        self.solver.factor(A, copy=False)  # A is not changed later
                        if can_reuse:
                            self._reuse_key = (key[0], key[1], scale)
                            self._reuse_active = (  # the factored matrix's own rows
                                np.zeros_like(active) if rows_apart else active.copy()
                            )
                        held_scale = scale
                        border = None
                        self._refresh_rows = False  # the held rows are this iterate's
                        use_old = can_reuse  # the next iterates solve with this factorisation
                        if rows_apart:
                            try:
                                border = self._border(state.q, q1, active, co.w_new, scale)
                            except SolverError as exc:  # the step repeats with its rows factorised
                                reused = True
                                raise StepFailedError(str(exc)) from exc
                    rhs = -np.concatenate([R, scale * phi]) if m else -R
                    dx = self.solver.solve(rhs) if border is None else border.solve(rhs)
                except SolverError as exc:
                    raise StepFailedError(str(exc)) from exc
                if not np.all(np.isfinite(dx)):
                    raise StepFailedError("Newton diverged: non-finite increment")
                dq = dx[:n]
                d = d + dq
                if m_b:
                    lam = lam + scale * dx[n : n + m_b]
                if m > m_b:
                    lam_c = lam_c.copy()
                    lam_c[active] += scale * dx[n + m_b :]
                dq_norm = _norm(dq)
                it += 1
                want_tangent = not use_old and dq_norm > 10.0 * opts.increment_tolerance * self._L
        except StepFailedError as exc:
            exc.after_reuse = reused
            exc.iterations = it
            raise
        if slow_start:  # the last step's factorisation did not pay: the next step starts afresh
            self._reuse_key = None
        work = float((f_ext + f_b) @ d)
        return _Solution(d, lam, lam_c, it, R_norm, f_ref, phi_norm, work)

    # -- impact ---------------------------------------------------------------------------
    def _kick_direction(self, w: FloatArray) -> FloatArray:
        """Velocity change u of an impulse w that respects the bilateral constraints.

        Solves [M G^T; G 0] [u; mu] = [w; 0] (G of the held/prescribed rows, constant), i.e.
        u = M^-1 w without supports; held and prescribed dofs get no kick.
        """
        n = self.model.n_dofs
        if self._mass_solver.factored_matrix is None:
            if self.model.constraints:
                G = sp.vstack([c.jacobian(self.model.q0, 0.0) for c in self.model.constraints])
                A = sp.bmat([[self.model.mass, G.T], [G, None]], format="csr")
            else:
                A = sp.csr_matrix(self.model.mass)
            try:
                self._mass_solver.factor(A)
            except SolverError as exc:
                raise StepFailedError(f"the mass system of the impact update: {exc}") from exc
        rhs = np.concatenate([w, np.zeros(self.model.n_constraint_rows)])
        return np.asarray(self._mass_solver.solve(rhs)[:n])

    def _restore_impact_energy(
        self, q1: FloatArray, v1: FloatArray, lam_c: FloatArray, phi_n: FloatArray,
        active: BoolArray, energy_scale: float,
    ) -> tuple[FloatArray, float]:  # fmt: skip
        """Velocity update v += alpha M^-1 w, w = sum_A lambda_A Phi_A(q_n) grad Phi_A(q_{n+1}).

        The step changes the energy by -loss, loss = sum_A lambda_A Phi_A(q_n) over the active
        rows: loss > 0 for rows that enter contact with a gap at t_n (impact), and loss of
        either sign where a node-to-segment row changed its segment. alpha closes the energy
        balance, 1/2 (v + alpha u)^T M (v + alpha u) = 1/2 v^T M v + loss with u = M^-1 w; of
        the two roots the one of smaller magnitude is taken (none exists if the kinetic energy
        along u cannot give up -loss; then nothing is changed). w is a combination of constraint
        gradients at q_{n+1}, which have no net force and no torque about q_{n+1} (invariance of
        Phi), so both momenta are unchanged (held supports excepted: they take no kick);
        positions are not touched, so the gaps at t_{n+1} stay closed. Losses at rounding level
        (persistent contact) are left alone.
        """
        restored = 0.0
        for sl, blk in zip(self._contact_slices(), self.model.contacts, strict=True):
            if not blk.energy_consistent:
                continue
            act = active[sl]
            weight = np.where(act, lam_c[sl] * phi_n[sl], 0.0)
            loss = float(weight.sum())
            if loss == 0.0:
                continue
            if abs(loss) <= 100.0 * np.finfo(np.float64).eps * energy_scale:
                continue  # rounding-level loss (persistent contact): nothing to restore
            w = blk.constraint.jacobian_rows(q1, rows=weight != 0.0).transpose_times(weight)
            u = self._kick_direction(w)
            Mu = self.model.mass @ u
            a = float(u @ Mu)
            # v.Mu, not v.w: M u = w - G^T mu differs from w where prescribed nodes move
            b = float(v1 @ Mu)
            disc = b * b + 2.0 * a * loss
            if a <= 0.0 or disc < 0.0:
                continue
            root = np.sqrt(disc)
            alpha = (-b + root) / a if b >= 0.0 else (-b - root) / a
            v1 = v1 + alpha * u
            restored += loss
        return v1, restored

    def _prescribed_velocities(self, new: State) -> tuple[State, float]:
        """Set the velocity of prescribed-motion dofs to the motion's own rate at t_{n+1}.

        The midpoint-type update v_{n+1} = 2 d / dt - v_n leaves a constrained dof alternating
        in sign once its prescribed rate changes (at the end of a ramp); the exact rate is
        imposed instead. The kinetic energy this changes is work done by the prescribed motion
        and is added to the step's work. The Newmark family keeps its own update.
        """
        if not self.scheme.is_dynamic or self.scheme.needs_acceleration:
            return new, 0.0
        v = new.v
        changed = False
        for c in self.model.constraints:
            if isinstance(c, NodalConstraint) and c.is_time_dependent:
                if not changed:
                    v = v.copy()
                    changed = True
                v[c.dofs] = c.rate(new.t)
        if not changed:
            return new, 0.0
        M = self.model.mass
        dT = 0.5 * float(v @ (M @ v)) - 0.5 * float(new.v @ (M @ new.v))
        return dataclasses.replace(new, v=v), dT

    # -- the step -------------------------------------------------------------------------
    def step(self, state: State, dt: float) -> tuple[State, StepReport]:
        """Solve one step. Raises :class:`StepFailedError` if it does not converge."""
        sch = self.scheme
        co = sch.coefficients(state, dt)
        self._border_owner = None  # a step starts without border columns (see BORDER_CACHE)
        self._step_rates = []
        self._refresh_rows = (
            REFRESH_ROWS
            and self._reuse_key is not None
            and (bool(self._reuse_active.any()) or not FACTOR_CONTACT_ROWS)
        )
        refreshing = self._refresh_rows  # (a fresh factorisation in the step ends it)
        held_at_start = self.solver.factored_matrix
        m_b = self.model.n_constraint_rows
        n_c = self.model.n_contact_rows
        d = sch.predictor(state, dt)
        lam = state.lam.copy() if state.lam.shape[0] == m_b else np.zeros(m_b)
        lam_c = state.contact_lam.copy() if state.contact_lam is not None else np.zeros(n_c)
        active = (
            state.contact_active.copy()
            if state.contact_active is not None
            else np.zeros(n_c, dtype=bool)
        )
        for blk in self.model.contacts:
            blk.constraint.begin_step(state.q, state.q + d)
        if n_c:
            phi_p, tol_p, ev_p = self._contact_eval(state.q + d)
            active = (active | (phi_p < -tol_p)) & ev_p
        sol = None
        as_it = 0
        newton_total = 0
        early = n_c > 0  # solves may stop early where the active set changes
        tried = {active.tobytes()}  # the sets of this step's solves (ACTIVE_SET_LATE_CHECK)
        while True:
            as_it += 1
            if as_it > self.max_active_set_iterations:
                raise StepFailedError(
                    f"active set did not settle in {self.max_active_set_iterations} solves"
                )
            check = (lambda q, lc, a=active: self._set_changes(q, lc, a)) if early else None
            sol = self._newton(state, co, dt, d, lam, lam_c, active, check)
            newton_total += sol.iterations
            d, lam, lam_c = sol.d, sol.lam, sol.lam_c
            if not n_c:
                break
            q1 = state.q + d
            redefined = not all(blk.constraint.covers(q1) for blk in self.model.contacts)
            if redefined:  # the contact moved out of the step's pair definition: widen it
                for blk in self.model.contacts:
                    blk.constraint.begin_step(state.q, q1)
            add, drop = self._set_update(q1, lam_c, active)
            if not (redefined or add.any() or drop.any()):
                if sol.settled:
                    break
                early = False  # (not expected: the early check saw a change) converge the set
                continue
            active = (active | add) & ~drop
            lam_c = np.where(active, lam_c, 0.0)
            if active.tobytes() in tried:  # back to a tried set: converge each set from now on
                early = False
            tried.add(active.tobytes())
        if not n_c:
            q1 = state.q + d
        # with contact, q1 is the array of the last evaluation: the blocks keep what they
        # computed there (overlap weights, values) for the gaps below
        r1 = np.zeros(0)
        if sch.needs_acceleration and co.w_old != 0.0:
            r1 = self.force_term(state, q1, lam, state.t + dt, lam_c)
        new = sch.finish(state, d, lam, dt, r1)
        loss = restored = 0.0
        min_gap = float("nan")
        if n_c:
            lam_c = np.where(active, lam_c, 0.0)
            phi_n = np.concatenate([blk.constraint.values(state.q) for blk in self.model.contacts])
            loss = float(lam_c[active] @ phi_n[active])
            v1 = new.v
            if sch.force_mode is ForceMode.DISCRETE_GRADIENT:
                scale = 0.5 * float(v1 @ (self.model.mass @ v1)) + abs(loss)
                v1, restored = self._restore_impact_energy(q1, v1, lam_c, phi_n, active, scale)
            gaps = self.contact_gaps(q1)
            min_gap = float(np.nanmin(gaps)) if np.any(np.isfinite(gaps)) else float("nan")
            new = dataclasses.replace(new, v=v1, contact_lam=lam_c, contact_active=active)
        kept = self.solver.factored_matrix is held_at_start  # no fresh factorisation in the step
        if refreshing and kept and self._step_rates and self._reuse_key:
            rate = math.exp(sum(math.log(max(r, 1e-300)) for r in self._step_rates)
                            / len(self._step_rates))  # fmt: skip
            if rate > HELD_RATE:  # the held factorisation has aged: the next step factorises
                self._reuse_key = None
        new, prescribed_work = self._prescribed_velocities(new)
        _check_finite(new)
        report = StepReport(
            newton_total, sol.residual_norm, sol.residual_reference, sol.constraint_norm,
            sol.work + prescribed_work, int(active.sum()), as_it, min_gap, loss, restored,
        )  # fmt: skip
        return new, report


__all__ = ["Stepper"]
