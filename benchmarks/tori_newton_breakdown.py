"""Where the time of one energy-momentum Newton iteration goes, on the two-tori model.

The model is the built-in scenario ``tori_free_flight`` (two hollow tori, 2 x 3120 hex8 cells,
Neo-Hooke, 37 440 unknowns, no constraint rows), built with ``load_scenario`` + ``build``. The
scenario itself flies rigidly (C_n = C_{n+1} everywhere, one Newton iteration per step), which
would only time the cheap midpoint branch of the Gonzalez stress. The benchmark therefore works
at a moderately deformed state of the same model:

* ``q_n = X + u_a``: each torus strained by an affine field of size ``--strain`` (default 1 %)
  plus a quadratic (bending-like) part of the same size, with the scenario's velocities;
* the Newton iterate ``q_{n+1} = q_n + d``, ``d = dt v_n + dt^2/2 a_n`` with ``a_n`` from a
  lumped-mass explicit estimate, so that C_n != C_{n+1} (the full discrete-gradient branch).

Measured per Newton iteration:

(a) ``InternalForceAssembler.assemble`` in ``DISCRETE_GRADIENT`` mode with the tangent, as the
    stepper calls it for a step without constraint rows (the pass writes the Newton matrix
    ``w K + c_M M`` itself, ``MatrixCombination``), and
    separately its element kernel (with and without the tangent) computing the cell values
    without adding them to the global arrays; the kernel adds them itself (colour by colour,
    in parallel), so the scatter is reported as (a) minus the kernel;
(b) the rest of one iteration of ``Stepper.step`` -- mass term, residual, norms of the
    stopping rule, the increment update --
    re-enacted operation by operation;
(c) the sparse analysis (``solver.analyse``);
(d) the numeric refactorisation of the analysed pattern (``solver.factor``, as the stepper
    calls it in the Newton loop; the row below it is the part spent copying and checking the
    input before the backend runs). The first factorisation after an analysis also allocates
    the factors and is printed separately, under (c);
(e) the solve (``solver.solve``; below it, the residual check of the solution);
(f) full ``Stepper.step`` calls from the deformed state with their Newton iteration count; the
    time inside them spent in ``assemble``, ``factor`` and ``solve`` is recorded as well, and
    what remains is the stepper's own work. This is the authoritative measure of (b): the
    re-enactment in (b) follows the stepper's unconstrained path operation by operation and
    can miss work the stepper adds later. The ratio (assemble + rest) / factor over a whole
    step is printed too.

(a) to (e) are measured in interleaved rounds (one sample of each per round), so that a change
of the machine's load hits all of them alike; the ratio (a + b) / d, which the project targets
at <= 30 %, is formed per round and its median reported.

Run with ``python benchmarks/tori_newton_breakdown.py [--backends pardiso superlu]
[--rounds N] [--slow-rounds N] [--steps N] [--strain EPS]``. SuperLU factorises this matrix
about 20 times slower than PARDISO (seconds per factorisation): by default it gets one round
and one step (``--slow-rounds``, ``--slow-steps``).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import gc
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.sparse as sp
from machine import load_average, machine_lines

from emcontact.assembly.fused_kernel import assemble_cells
from emcontact.assembly.internal_force import ForceMode
from emcontact.assembly.sparsity import pattern_positions
from emcontact.assembly.system import InternalForceAssembler, MatrixCombination
from emcontact.errors import SolverError
from emcontact.integrators.base import State
from emcontact.integrators.residual import newton_residual
from emcontact.integrators.stepper import Stepper
from emcontact.model import Model
from emcontact.scenario.build import build
from emcontact.scenario.load import load_scenario
from emcontact.solvers.linear import (
    LinearSolverKind,
    _prepare_matrix,
    make_linear_solver,
    pardiso_available,
)
from emcontact.solvers.threads import single_threaded_openblas

SLOW_BACKENDS = ("superlu",)
"""Backends whose factorisation takes tens of seconds on this model (``--slow-rounds``)."""


# ---------------------------------------------------------------------------------------------
# machine
# ---------------------------------------------------------------------------------------------


# ---------------------------------------------------------------------------------------------
# timing
# ---------------------------------------------------------------------------------------------


def once(fn: Callable[[], Any]) -> float:
    """Wall-clock seconds of one call of ``fn`` (after a garbage collection)."""
    gc.collect()
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def med(ts: list[float]) -> float:
    """Median of a list of timings."""
    return float(statistics.median(ts))


# ---------------------------------------------------------------------------------------------
# the benchmark state
# ---------------------------------------------------------------------------------------------


def deformed_displacement(model: Model, strain: float) -> np.ndarray:
    """u_a: per body an affine strain of size ``strain`` plus a quadratic part; (n_dofs,)."""
    dim = model.dim
    u = np.zeros((model.reference.shape[0], dim))
    E = np.array([[1.0, 0.3, 0.0], [0.3, -0.5, 0.2], [0.0, 0.2, 0.4]])[:dim, :dim]
    n = np.ones(dim) / np.sqrt(dim)
    for b in model.bodies:
        X = model.reference[b.node_slice]
        r = X - X.mean(axis=0)
        R = float(np.max(np.linalg.norm(r, axis=1)))
        bend = 0.5 * np.sum(r * r, axis=1)[:, None] / R
        u[b.node_slice] = strain * (r @ E.T) + strain * bend * n[None, :]
    return u.ravel()


def newton_iterate(
    model: Model, asm: InternalForceAssembler, u_a: np.ndarray, v: np.ndarray, dt: float
) -> np.ndarray:
    """d = dt v + dt^2/2 a with a = -M_lumped^-1 f_int(u_a): a realistic Newton iterate."""
    f, _, bad = asm.assemble(ForceMode.ENDPOINT, u_a, u_a, False)
    if bad is not None:
        raise SystemExit(f"the deformed state has an inverted cell ({bad}); lower --strain")
    m_lumped = np.asarray(model.mass.sum(axis=1)).ravel()
    return np.asarray(dt * v - 0.5 * dt**2 * f / m_lumped)


def mass_on_pattern(model: Model, asm: InternalForceAssembler) -> np.ndarray:
    """Values of the mass matrix on the stiffness pattern (what the stepper precomputes)."""
    m = model.mass.tocoo()
    pos = pattern_positions(asm.pattern, m.row, m.col)
    out = np.zeros(asm.pattern.indices.shape[0])
    np.add.at(out, pos, m.data)
    return np.asarray(out)


# ---------------------------------------------------------------------------------------------
# the measured operations
# ---------------------------------------------------------------------------------------------


class Operations:
    """The operations of one Newton iteration at the benchmark state, as zero-argument calls.

    ``stepper_*`` re-enact what ``Stepper.step`` does besides assembling and solving, for a model
    without constraint or contact rows (the tori have none).
    """

    def __init__(
        self,
        model: Model,
        asm: InternalForceAssembler,
        scheme: Any,
        state: State,
        d: np.ndarray,
        dt: float,
    ) -> None:
        self.model, self.asm, self.scheme, self.state, self.d = model, asm, scheme, state, d
        self.co = scheme.coefficients(state, dt)
        self.u_a = state.q - model.reference.ravel()
        self.u_b = self.u_a + d
        f_int, K, bad = asm.assemble(scheme.force_mode, self.u_a, self.u_b, True)
        assert K is not None and bad is None
        self.f_int = f_int.copy()
        self.K = K.copy()
        self.f_ext = model.external_force(self.co.load_time)
        self.mass_data = mass_on_pattern(model, asm)
        self.values = np.empty_like(self.mass_data)  # the stepper's Newton matrix buffer
        self.mass_rows = np.asarray(abs(model.mass).sum(axis=1)).ravel()
        self.dq = 1e-6 * np.random.default_rng(0).standard_normal(model.n_dofs)
        self.A = self.newton_matrix()

    def newton_matrix(self) -> sp.csr_matrix:
        """The matrix the stepper factorises (own copy of the pattern)."""
        co, K = self.co, self.K
        data = co.w_new * K.data + co.c_mass * self.mass_data
        return sp.csr_matrix((data, K.indices.copy(), K.indptr.copy()), shape=K.shape)

    # (a)
    def assemble(self) -> None:
        co = self.co
        combine = MatrixCombination(co.w_new, co.c_mass, self.mass_data, self.values)
        self.asm.assemble(ForceMode.DISCRETE_GRADIENT, self.u_a, self.u_b, True, combine)

    def _kernels(self, tangent: bool) -> None:
        """The assembler's kernel calls with the global additions switched off."""
        asm, ua, ub = (
            self.asm,
            self.u_a.reshape(-1, self.model.dim),
            self.u_b.reshape(-1, self.model.dim),
        )
        f = np.zeros(self.model.n_dofs)
        data = asm._matrix.data
        for k, b in enumerate(self.model.bodies):
            lay = asm.layouts[k]
            assemble_cells(
                int(ForceMode.DISCRETE_GRADIENT),
                b.material_model,
                b.lame_lambda,
                b.shear_modulus,
                b.cells,
                b.geometry.dNdX,
                b.geometry.wdV,
                ua,
                ub,
                tangent,
                lay.tiles,
                lay.cell_dofs,
                asm._indptr,
                lay.offsets,
                f,
                data,
                asm._status[k],
                lay.parallel,
                scatter=False,
            )

    def kernel(self) -> None:
        self._kernels(True)

    def kernel_force(self) -> None:
        self._kernels(False)

    # (b)
    def stepper_residual(self) -> None:
        model, co, d = self.model, self.co, self.d
        q1 = self.state.q + d
        u_b = self.u_a + d
        Md = model.mass @ (d - co.d_hat)
        zero = np.zeros(model.n_dofs)  # constraint and contact forces: none in this model
        res = newton_residual(
            co.c_mass, co.w_new, co.w_old, Md, self.f_int, self.f_ext, zero, zero, None,
            self.mass_rows, d, co.d_hat, u_b,
        )  # fmt: skip
        if not res.finite:
            raise RuntimeError("non-finite residual")
        _ = q1, max(res.inertia, res.internal, res.external, res.constraint)

    def stepper_update(self) -> None:
        d1 = self.d + self.dq
        _ = d1, float(np.linalg.norm(self.dq))


CHEAP = (
    "assemble",
    "kernel",
    "kernel_force",
    "stepper_residual",
    "stepper_update",
)
"""Operations sampled several times per round (they take milliseconds)."""


class TimedAssembler:
    """Delegates to an assembler and accumulates the seconds spent in ``assemble``."""

    def __init__(self, inner: InternalForceAssembler) -> None:
        self.inner = inner
        self.seconds = 0.0

    def assemble(self, *args: Any) -> Any:
        t0 = time.perf_counter()
        out = self.inner.assemble(*args)
        self.seconds += time.perf_counter() - t0
        return out

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


# ---------------------------------------------------------------------------------------------
# per backend
# ---------------------------------------------------------------------------------------------


def measure_backend(
    kind: str,
    ops: Operations,
    problem: Any,
    dt: float,
    rounds: int,
    cheap_per_round: int,
    n_steps: int,
    warm_up: bool,
) -> dict[str, Any]:
    """Interleaved rounds of (a)-(e), then full steps, with one backend."""
    solver: Any = make_linear_solver(kind)  # the private checks below are timed as well
    A = ops.A
    b = np.random.default_rng(1).standard_normal(A.shape[0])
    res: dict[str, Any] = {"name": solver.name}
    samples: dict[str, list[float]] = {
        k: []
        for k in (
            *CHEAP,
            "analyse",
            "first_factor",
            "factor",
            "factor_copy",
            "solve",
            "solve_check",
        )
    }
    ratios: list[float] = []

    def copy_and_checks() -> None:  # what factor() does before the backend's numeric phase
        C = _prepare_matrix(A, solver.name, copy=False)
        solver.has_pattern(C)

    if warm_up:  # first MKL calls start its threads; SuperLU has nothing to warm up
        solver.analyse(A)
        solver.factor(A)
        solver.solve(b)
    for _ in range(rounds):
        round_cheap: dict[str, list[float]] = {k: [] for k in CHEAP}
        for _ in range(cheap_per_round):
            for k in CHEAP:
                round_cheap[k].append(once(getattr(ops, k)))
        for k in CHEAP:
            samples[k] += round_cheap[k]
        samples["analyse"].append(once(lambda: solver.analyse(A)))
        # the first factorisation after an analysis also allocates the factors; the Newton
        # loop refactorises an analysed pattern, so (d) is the second one
        samples["first_factor"].append(once(lambda: solver.factor(A, copy=False)))
        t_fac = once(lambda: solver.factor(A, copy=False))  # as the stepper calls it
        samples["factor"].append(t_fac)
        samples["factor_copy"].append(once(copy_and_checks))
        x = solver.solve(b)
        samples["solve"].append(once(lambda: solver.solve(b)))
        samples["solve_check"].append(once(functools.partial(solver._solution_problem, b, x)))
        ab = sum(med(round_cheap[k]) for k in ("assemble", "stepper_residual", "stepper_update"))
        ratios.append(ab / t_fac)
    res.update(samples)
    res["ratio"] = ratios
    res["factor_nnz"] = solver.stats.factor_nnz
    res["rel_residual"] = float(np.linalg.norm(A @ x - b) / np.linalg.norm(b))

    # (f): full steps; the time inside them spent in assemble, factor and solve is recorded,
    # what remains is the stepper's own work
    timed_asm: Any = TimedAssembler(ops.asm)
    plain = dataclasses.replace(problem.settings.newton, reuse_factorisation=False)
    stepper = Stepper(ops.model, problem.scheme, solver, plain, assembler=timed_asm)
    keys = (
        "step",
        "iterations",
        "step_analyses",
        "step_factors",
        "in_assemble",
        "in_factor",
        "in_solve",
        "in_rest",
    )
    for k in keys:
        res[k] = []
    st = solver.stats
    for _ in range(n_steps):
        before = (st.n_analyse, st.n_factor, st.t_analyse, st.t_factor, st.t_solve)
        timed_asm.seconds = 0.0
        gc.collect()
        t0 = time.perf_counter()
        _new, rep = stepper.step(ops.state, dt)
        t_step = time.perf_counter() - t0
        t_fac = (st.t_analyse - before[2]) + (st.t_factor - before[3])
        t_sol = st.t_solve - before[4]
        res["step"].append(t_step)
        res["iterations"].append(rep.iterations)
        res["step_analyses"].append(st.n_analyse - before[0])
        res["step_factors"].append(st.n_factor - before[1])
        res["in_assemble"].append(timed_asm.seconds)
        res["in_factor"].append(t_fac)
        res["in_solve"].append(t_sol)
        res["in_rest"].append(t_step - timed_asm.seconds - t_fac - t_sol)
    # (g): the same steps with factorisation reuse (the default): the first step factorises,
    # the later ones start from its factorisation
    reuse = Stepper(ops.model, problem.scheme, solver, problem.settings.newton)
    for k in ("reuse_step", "reuse_iterations", "reuse_factors"):
        res[k] = []
    reuse.step(ops.state, dt)
    for _ in range(n_steps):
        before_f = st.n_factor
        gc.collect()
        t0 = time.perf_counter()
        _new, rep = reuse.step(ops.state, dt)
        res["reuse_step"].append(time.perf_counter() - t0)
        res["reuse_iterations"].append(rep.iterations)
        res["reuse_factors"].append(st.n_factor - before_f)
    solver.close()
    return res


# ---------------------------------------------------------------------------------------------
# main
# ---------------------------------------------------------------------------------------------


def print_table(results: list[dict[str, Any]]) -> None:
    """The per-backend table: medians in ms (minimum in brackets for the cheap parts)."""
    names = [r["name"] for r in results]
    width = 18

    def line(label: str, vals: list[str]) -> None:
        print(f"  {label:<42}" + "".join(f"{v:>{width}}" for v in vals))

    def ms(key: str, with_min: bool = True) -> list[str]:
        out = []
        for r in results:
            ts = r[key]
            text = f"{1e3 * med(ts):.1f}"
            if with_min and len(ts) > 1:
                text += f" [{1e3 * min(ts):.1f}]"
            out.append(text)
        return out

    def b_total(r: dict[str, Any]) -> float:
        return sum(med(r[k]) for k in ("stepper_residual", "stepper_update"))

    print("  per Newton iteration (median [min] over all samples, ms):")
    line("", names)
    line("(a) assembly: residual + w K + c_M M", ms("assemble"))
    line("    element kernel (parallel)", ms("kernel"))
    line("      same kernel, force only", ms("kernel_force"))
    line(
        "    fill c_M M, scatter f and w K: (a) - kernel",
        [
            f"{1e3 * (med(r['assemble']) - med(r['kernel'])):.1f}"
            f" [{1e3 * (min(r['assemble']) - min(r['kernel'])):.1f}]"
            for r in results
        ],
    )
    line("(b) stepper overhead", [f"{1e3 * b_total(r):.1f}" for r in results])
    line("    mass term, residual, norms", ms("stepper_residual"))
    line("    increment update", ms("stepper_update"))
    line("(c) analysis (solver.analyse)", ms("analyse"))
    line("    first factorisation after it", ms("first_factor"))
    line("(d) refactorisation (solver.factor)", ms("factor"))
    line("    of which input checks", ms("factor_copy"))
    line("(e) solve (solver.solve)", ms("solve"))
    line("    of which residual check", ms("solve_check"))
    line(
        "samples: cheap parts / (c)-(e)",
        [f"{len(r['assemble'])} / {len(r['factor'])}" for r in results],
    )
    line("nnz(L+U)", [f"{r['factor_nnz']:.3g}" for r in results])
    line("solve rel. residual", [f"{r['rel_residual']:.1e}" for r in results])
    line("ratio (a+b)/d, median over rounds", [f"{100 * med(r['ratio']):.0f} %" for r in results])
    mins = []
    for r in results:
        ab = sum(min(r[k]) for k in ("assemble", "stepper_residual", "stepper_update"))
        mins.append(ab / min(r["factor"]))
    line("ratio (a+b)/d from the minima", [f"{100 * x:.0f} %" for x in mins])
    line("  target", ["<= 30 %" for _ in results])
    alt = []
    for r in results:
        copy = med(r["factor_copy"])
        alt.append((med(r["assemble"]) + b_total(r) + copy) / (med(r["factor"]) - copy))
    line("ratio (a+b+checks)/(d-checks), from medians", [f"{100 * x:.0f} %" for x in alt])
    print()
    print("  (f) full step Stepper.step from the deformed state (median, ms):")
    line("", names)
    line("step", ms("step"))
    line("Newton iterations", [f"{statistics.median(r['iterations']):g}" for r in results])
    line("inside: assemble (iterations + 1 calls)", ms("in_assemble", False))
    line("inside: factor (+ any analysis)", ms("in_factor", False))
    line("inside: solve", ms("in_solve", False))
    line("inside: the rest (stepper's own work)", ms("in_rest", False))
    line(
        "  the rest per iteration",
        [
            f"{1e3 * med(r['in_rest']) / max(1.0, statistics.median(r['iterations'])):.1f}"
            for r in results
        ],
    )
    predicted = []
    for r in results:
        n = statistics.median(r["iterations"])
        a, bt, bres = med(r["assemble"]), b_total(r), med(r["stepper_residual"])
        predicted.append(n * (a + bt + med(r["factor"]) + med(r["solve"])) + a + bres)
    line("predicted: n (a+b+d+e) + a + b_residual", [f"{1e3 * p:.1f}" for p in predicted])
    line(
        "analyses / factorisations per step",
        [f"{max(r['step_analyses'])} / {statistics.median(r['step_factors']):g}" for r in results],
    )
    line(
        "ratio (assemble + rest) / factor in the step",
        [
            f"{100 * (med(r['in_assemble']) + med(r['in_rest'])) / med(r['in_factor']):.0f} %"
            for r in results
        ],
    )
    line("steps timed", [f"{len(r['step'])}" for r in results])
    print()
    print("  (g) the same steps reusing the last factorisation (the default; median, ms):")
    line("", names)
    line("step", ms("reuse_step"))
    line("Newton iterations", [f"{statistics.median(r['reuse_iterations']):g}" for r in results])
    line("factorisations per step", [f"{statistics.median(r['reuse_factors']):g}" for r in results])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--backends",
        nargs="+",
        default=None,
        help="linear solver backends (default: pardiso if available, then superlu)",
    )
    parser.add_argument("--rounds", type=int, default=9, help="interleaved rounds of (a)-(e)")
    parser.add_argument(
        "--slow-rounds",
        type=int,
        default=1,
        help=f"rounds for {', '.join(SLOW_BACKENDS)} (one factorisation each)",
    )
    parser.add_argument(
        "--cheap-samples",
        type=int,
        default=27,
        help="samples of each cheap part (assembly, overhead) per backend, spread over rounds",
    )
    parser.add_argument("--steps", type=int, default=5, help="full steps timed per backend")
    parser.add_argument("--slow-steps", type=int, default=1, help="full steps for slow backends")
    parser.add_argument("--strain", type=float, default=0.01, help="size of the deformation")
    parser.add_argument("--scenario", default="tori_free_flight")
    args = parser.parse_args()
    if args.backends is None:
        args.backends = [LinearSolverKind.SUPERLU.value]
        if pardiso_available():
            args.backends.insert(0, LinearSolverKind.PARDISO.value)

    print("machine:")
    for text in machine_lines():
        print(f"  {text}")

    t0 = time.perf_counter()
    problem = build(load_scenario(args.scenario))
    model = problem.model
    dt = problem.settings.time_step
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    asm = InternalForceAssembler(model)
    t_asm_init = time.perf_counter() - t0
    cells = " + ".join(f"{b.mesh.n_cells}" for b in model.bodies)
    print(
        f"model: {args.scenario}, {cells} cells, {model.n_dofs} unknowns, "
        f"{model.n_constraint_rows} constraint rows, K nnz = {asm.pattern.indices.shape[0]}, "
        f"dt = {dt}, scheme {problem.scheme.name}"
    )
    print(f"  build {t_build:.2f} s, assembler set-up (pattern) {t_asm_init:.2f} s")

    # numba: the first calls compile (or load the on-disk cache)
    u_a = deformed_displacement(model, args.strain)
    t0 = time.perf_counter()
    d = newton_iterate(model, asm, u_a, model.v0, dt)
    t_warm_end = time.perf_counter() - t0
    t0 = time.perf_counter()
    asm.assemble(ForceMode.DISCRETE_GRADIENT, u_a, u_a + d, True)
    t_warm_dg = time.perf_counter() - t0
    print(
        f"  numba first calls (compile or cache load): endpoint force {t_warm_end:.1f} s, "
        f"discrete-gradient force + tangent {t_warm_dg:.1f} s"
    )
    state = State(
        0, 0.0, model.reference.ravel() + u_a, model.v0.copy(), np.zeros(model.n_constraint_rows)
    )
    ops = Operations(model, asm, problem.scheme, state, d, dt)
    for k in CHEAP:  # warm every code path once
        getattr(ops, k)()
    print(
        f"state: deformed by --strain {args.strain:g}: strain energy "
        f"{asm.strain_energy(u_a):.4g}, kinetic energy "
        f"{0.5 * float(model.v0 @ (model.mass @ model.v0)):.4g}"
    )

    print("  OpenBLAS on one thread, as in simulation.run (emcontact.solvers.threads)")
    results = []
    for kind in args.backends:
        slow = kind in SLOW_BACKENDS
        rounds = args.slow_rounds if slow else args.rounds
        per_round = max(1, -(-args.cheap_samples // rounds))
        n_steps = args.slow_steps if slow else args.steps
        print(f"measuring {kind}: {rounds} round(s), {n_steps} step(s) ...", flush=True)
        try:
            with single_threaded_openblas():
                results.append(
                    measure_backend(kind, ops, problem, dt, rounds, per_round, n_steps, not slow)
                )
        except SolverError as exc:
            print(f"  {kind} unavailable: {exc}")
    if results:
        print()
        print_table(results)
    print()
    print(f"load average at the end (1, 5, 15 min): {load_average()}")


if __name__ == "__main__":
    main()
