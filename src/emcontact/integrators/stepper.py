"""One time step of any scheme: Newton on the (non-symmetric) saddle-point system.

Unknowns x = (q_{n+1}, mu) with the multipliers scaled as lambda = s mu, s = mean |diag K|, so
that the constraint rows s Phi and the force columns -w s F^T have the size of the stiffness:

    [ c_M M + w (K_int - d(F^T lambda)/dq)   -w s F^T ] [dq ]     [ R   ]
    [ s G(q_{n+1})                              0     ] [dmu] = - [ s Phi ].
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from emcontact._typing import FloatArray
from emcontact.assembly.internal_force import ForceMode
from emcontact.assembly.sparsity import pattern_positions
from emcontact.assembly.system import InternalForceAssembler
from emcontact.errors import SolverError
from emcontact.integrators.base import Scheme, State, StepCoefficients
from emcontact.model import Model
from emcontact.solvers.linear import SparseDirectSolver
from emcontact.solvers.newton import NewtonOptions, StepFailedError, StepReport

_ROUNDING = 100.0 * np.finfo(np.float64).eps


class Stepper:
    """Advances a :class:`State` by one step of a :class:`Scheme`."""

    def __init__(
        self,
        model: Model,
        scheme: Scheme,
        linear_solver: SparseDirectSolver,
        options: NewtonOptions,
        assembler: InternalForceAssembler | None = None,
    ) -> None:
        """Prepare buffers: mass values on the stiffness pattern, scales."""
        self.model = model
        self.scheme = scheme
        self.solver = linear_solver
        self.options = options
        self.assembler = assembler or InternalForceAssembler(model)
        m = model.mass.tocoo()
        pos = pattern_positions(self.assembler.pattern, m.row, m.col)
        self._mass_data = np.zeros(self.assembler.pattern.indices.shape[0])
        np.add.at(self._mass_data, pos, m.data)
        self._abs_mass = abs(model.mass)
        self._X = model.reference.ravel()
        self._L = max(model.length_scale(), 1e-300)
        self._row_offsets = np.cumsum([0] + [c.n_rows for c in model.constraints])

    # -- pieces ---------------------------------------------------------------------------
    def _constraint_terms(
        self, q_n: FloatArray, q1: FloatArray, lam: FloatArray, t1: float
    ) -> tuple[
        FloatArray, FloatArray, list[sp.csr_matrix], list[sp.csr_matrix], list[sp.csr_matrix]
    ]:
        mode = self.scheme.force_mode
        f_c = np.zeros(self.model.n_dofs)
        phis, Fs, Gs, Ts = [], [], [], []
        for k, c in enumerate(self.model.constraints):
            lk = lam[self._row_offsets[k] : self._row_offsets[k + 1]]
            F = c.force_matrix(q_n, q1, mode)
            f_c += F.T @ lk
            phis.append(c.values(q1, t1))
            Fs.append(F)
            Gs.append(c.jacobian(q1, t1))
            T = c.force_tangent(q_n, q1, lk, mode)
            if T is not None:
                Ts.append(T)
        phi = np.concatenate(phis) if phis else np.zeros(0)
        return f_c, phi, Fs, Gs, Ts

    def force_term(self, state: State, q1: FloatArray, lam: FloatArray, t: float) -> FloatArray:
        """R = f_int(q) - f_ext(t) - G(q)^T lambda at one configuration (HHT bookkeeping)."""
        u = q1 - self._X
        f, _, bad = self.assembler.assemble(ForceMode.ENDPOINT, u, u, False)
        if bad is not None:
            raise StepFailedError(f"inverted element in body {bad.body!r}, cell {bad.cell}")
        f_c = np.zeros(self.model.n_dofs)
        for k, c in enumerate(self.model.constraints):
            lk = lam[self._row_offsets[k] : self._row_offsets[k + 1]]
            f_c += c.jacobian(q1, t).T @ lk
        return f - self.model.external_force(t) - f_c

    # -- the step -------------------------------------------------------------------------
    def step(self, state: State, dt: float) -> tuple[State, StepReport]:
        """Solve one step. Raises :class:`StepFailedError` if Newton does not converge."""
        sch = self.scheme
        co: StepCoefficients = sch.coefficients(state, dt)
        t1 = state.t + dt
        m = self.model.n_constraint_rows
        d = sch.predictor(state, dt)
        lam = state.lam.copy() if state.lam.shape[0] == m else np.zeros(m)
        u_n = state.q - self._X
        f_ext = self.model.external_force(co.load_time)
        r_old = state.r if (co.w_old != 0.0 and state.r is not None) else None
        opts = self.options
        dq_norm = np.inf
        scale = 1.0
        it = 0
        while True:
            q1 = state.q + d
            f_int, K, bad = self.assembler.assemble(sch.force_mode, u_n, u_n + d, True)
            if bad is not None:
                raise StepFailedError(f"inverted element in body {bad.body!r}, cell {bad.cell}")
            inertia = co.c_mass * (self.model.mass @ (d - co.d_hat)) if co.c_mass else 0.0
            f_c, phi, Fs, Gs, Ts = self._constraint_terms(state.q, q1, lam, t1)
            R = inertia + co.w_new * (f_int - f_ext - f_c)
            if r_old is not None:
                R = R + co.w_old * r_old
            if not np.all(np.isfinite(R)):
                raise StepFailedError("non-finite residual")
            R_norm = float(np.linalg.norm(R))
            f_ref = max(
                float(np.linalg.norm(inertia)) if co.c_mass else 0.0,
                float(np.linalg.norm(f_int)),
                float(np.linalg.norm(f_ext)),
                float(np.linalg.norm(f_c)),
            )
            phi_norm = float(np.linalg.norm(phi)) if m else 0.0
            # R cannot be resolved below the rounding error of its own evaluation: with
            # c_M ~ 1/dt^2 the inertia term is a difference of terms of size c_M |M| |d|
            noise = _ROUNDING * (
                (co.c_mass * float(np.linalg.norm(self._abs_mass @ (np.abs(d) + np.abs(co.d_hat)))))
                + f_ref
            )
            res_ok = R_norm <= max(opts.residual_tolerance * f_ref, noise)
            phi_ok = phi_norm <= opts.increment_tolerance * self._L
            inc_ok = dq_norm <= opts.increment_tolerance * self._L or (it == 0 and R_norm == 0.0)
            if res_ok and phi_ok and inc_ok:
                break
            if it >= opts.max_iterations:
                raise StepFailedError(
                    f"Newton did not converge in {it} iterations "
                    f"(|R| = {R_norm:.3e}, F_ref = {f_ref:.3e}, |Phi| = {phi_norm:.3e})"
                )
            assert K is not None
            data = co.w_new * K.data + co.c_mass * self._mass_data
            Kt = sp.csr_matrix((data, K.indices, K.indptr), shape=K.shape)
            for T in Ts:
                Kt = Kt - co.w_new * T
            if m:
                scale = float(np.mean(np.abs(Kt.diagonal()))) or 1.0
                F = sp.vstack(Fs, format="csr")
                G = sp.vstack(Gs, format="csr")
                A = sp.bmat([[Kt, -co.w_new * scale * F.T], [scale * G, None]], format="csr")
                rhs = -np.concatenate([R, scale * phi])
            else:
                A = Kt
                rhs = -R
            try:
                self.solver.factor(A)
                dx = self.solver.solve(rhs)
            except SolverError as exc:
                raise StepFailedError(str(exc)) from exc
            dq = dx[: self.model.n_dofs]
            d = d + dq
            if m:
                lam = lam + scale * dx[self.model.n_dofs :]
            dq_norm = float(np.linalg.norm(dq))
            it += 1
        work = float((f_ext + f_c) @ d)
        r1 = np.zeros(0)
        if sch.needs_acceleration and co.w_old != 0.0:
            r1 = self.force_term(state, q1, lam, t1)
        new = sch.finish(state, d, lam, dt, r1)
        return new, StepReport(it, R_norm, f_ref, phi_norm, work)


__all__ = ["Stepper"]
