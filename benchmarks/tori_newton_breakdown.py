"""Where the time of one energy-momentum Newton iteration goes, on the two-tori model.

The model is the built-in scenario ``tori_free_flight`` (two hollow tori, 2 x 3120 hex8 cells,
Neo-Hooke, 37 440 unknowns, no constraints), built with ``load_scenario`` + ``build``. The
scenario itself flies rigidly (C_n = C_{n+1} everywhere, one Newton iteration per step), which
would time the cheap midpoint branch of the Gonzalez stress. The benchmark therefore starts from a
moderately deformed configuration of the same model:

* ``q_n = X + u_a``: each torus strained by an affine field of size ``--strain`` (default 1 %)
  plus a quadratic (bending-like) part of the same size, velocities of the scenario;
* the Newton iterate ``q_{n+1} = q_n + d`` with ``d = dt v_n + dt^2/2 a_n`` and ``a_n`` from a
  lumped-mass explicit estimate, so that C_n != C_{n+1} (the full discrete-gradient branch).

Measured per Newton iteration (medians over repetitions):

(a) ``InternalForceAssembler.assemble`` in ``DISCRETE_GRADIENT`` mode with the tangent, split
    into the element kernel and the serial scatter;
(b) the rest of an iteration of ``Stepper.step``: mass term, residual, norms and tolerances,
    the Newton matrix ``c_M M + K`` as a new CSR matrix, the increment update -- the same
    operations the stepper does, timed one by one;
(c) the sparse analysis (``solver.analyse``);
(d) the numeric factorisation (``solver.factor`` as the stepper calls it; the row below it is the
    part spent copying and checking the input matrix before the backend is called);
(e) the solve (``solver.solve``; below it, the residual check of the solution);
(f) one full ``Stepper.step`` from the deformed state, with its Newton iteration count and the
    time the parts above predict for it.

The ratio (a + b) / d is the one the project targets at <= 30 %.

Run with ``python benchmarks/tori_newton_breakdown.py [--backends pardiso superlu]
[--repeat N] [--slow-repeat N] [--strain EPS]``. SuperLU needs about half a minute or more per
factorisation on this model: by default its factorisation and its step run once.
"""

from __future__ import annotations

import argparse
import gc
import os
import platform
import statistics
import time
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
import scipy
import scipy.sparse as sp

from emcontact.assembly.internal_force import (
    ForceMode,
    element_forces,
    scatter_matrix,
    scatter_vector,
)
from emcontact.assembly.sparsity import pattern_positions
from emcontact.assembly.system import InternalForceAssembler
from emcontact.errors import SolverError
from emcontact.integrators.base import State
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

SLOW_BACKENDS = ("superlu",)
"""Backends whose factorisation takes tens of seconds on this model (``--slow-repeat``)."""


# ---------------------------------------------------------------------------------------------
# machine
# ---------------------------------------------------------------------------------------------


def cpu_model() -> str:
    """CPU model name from /proc/cpuinfo (or the platform's processor string)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def mkl_threads() -> str:
    """Threads MKL (PARDISO) uses, or 'n/a' without pypardiso."""
    try:
        from pypardiso.pardiso_wrapper import PyPardisoSolver

        return str(int(PyPardisoSolver().libmkl.mkl_get_max_threads()))
    except Exception:  # noqa: BLE001 - informative only
        return "n/a"


def machine_lines() -> list[str]:
    """CPU, cores, threads, library versions and the current load average."""
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count() or 0
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    return [
        f"CPU: {cpu_model()} ({os.cpu_count()} logical cores, {usable} usable)",
        f"threads: numba {numba.get_num_threads()} ({numba.config.THREADING_LAYER} layer), "
        f"MKL {mkl_threads()}",
        f"Python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
        f"numba {numba.__version__}",
        f"load average (1, 5, 15 min): {load}",
    ]


# ---------------------------------------------------------------------------------------------
# timing
# ---------------------------------------------------------------------------------------------


def timed(fn: Callable[[], Any], repeat: int) -> list[float]:
    """Wall-clock seconds of ``repeat`` calls of ``fn`` (garbage collected before each)."""
    out = []
    for _ in range(max(1, repeat)):
        gc.collect()
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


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
        u[b.node_slice] = strain * (r @ E.T) + strain * 0.5 * (
            np.sum(r * r, axis=1)[:, None] / R
        ) * n[None, :]
    return u.ravel()


def newton_iterate(model: Model, asm: InternalForceAssembler, u_a: np.ndarray, v: np.ndarray,
                   dt: float) -> np.ndarray:
    """d = dt v + dt^2/2 a with a = -M_lumped^-1 f_int(u_a): a realistic Newton iterate."""
    f, _, bad = asm.assemble(ForceMode.ENDPOINT, u_a, u_a, False)
    if bad is not None:
        raise SystemExit(f"deformed state has an inverted cell ({bad}); lower --strain")
    m_lumped = np.asarray(model.mass.sum(axis=1)).ravel()
    return dt * v - 0.5 * dt**2 * f / m_lumped


# ---------------------------------------------------------------------------------------------
# (a) assembly and (b) stepper overhead
# ---------------------------------------------------------------------------------------------


def measure_assembly(asm: InternalForceAssembler, u_a: np.ndarray, u_b: np.ndarray,
                     repeat: int) -> dict[str, list[float]]:
    """(a): the full assemble call, its element kernel and its scatter."""
    mode = ForceMode.DISCRETE_GRADIENT
    model = asm.model
    ua = u_a.reshape(-1, model.dim)
    ub = u_b.reshape(-1, model.dim)

    def kernels(tangent: bool = True) -> None:
        for k, b in enumerate(model.bodies):
            element_forces(
                int(mode), b.material_model, b.lame_lambda, b.shear_modulus, b.cells,
                b.geometry.dNdX, b.geometry.wdV, ua, ub, tangent, asm._fe[k], asm._ke[k],
                asm._status[k],
            )  # fmt: skip

    def scatters() -> None:
        f = np.zeros(model.n_dofs)
        data = asm._matrix.data
        data[:] = 0.0
        for k, b in enumerate(model.bodies):
            scatter_vector(b.cell_dofs, asm._fe[k], f)
            scatter_matrix(asm.pattern.positions[k], asm._ke[k], data)

    return {
        "assemble": timed(lambda: asm.assemble(mode, u_a, u_b, True), repeat),
        "kernel": timed(kernels, repeat),
        "kernel_force": timed(lambda: kernels(False), repeat),
        "scatter": timed(scatters, repeat),
    }


def mass_on_pattern(model: Model, asm: InternalForceAssembler) -> np.ndarray:
    """Values of the mass matrix on the stiffness pattern (what the stepper precomputes)."""
    m = model.mass.tocoo()
    pos = pattern_positions(asm.pattern, m.row, m.col)
    out = np.zeros(asm.pattern.indices.shape[0])
    np.add.at(out, pos, m.data)
    return out


def measure_overhead(model: Model, asm: InternalForceAssembler, scheme: Any, state: State,
                     d: np.ndarray, dt: float, repeat: int) -> dict[str, list[float]]:
    """(b): the stepper's own work in one Newton iteration, re-enacted operation by operation.

    These are the operations of ``Stepper.step`` for a model without constraint or contact
    rows (the tori have none): mass term, residual, finiteness check, the norms of the
    stopping rule, the Newton matrix c_M M + w K as a new CSR matrix, the increment update.
    """
    co = scheme.coefficients(state, dt)
    X = model.reference.ravel()
    u_n = state.q - X
    f_int, K, _ = asm.assemble(scheme.force_mode, u_n, u_n + d, True)
    assert K is not None
    K = K.copy()
    f_ext = model.external_force(co.load_time)
    mass_data = mass_on_pattern(model, asm)
    abs_mass = abs(model.mass)
    rng = np.random.default_rng(0)
    dq = 1e-6 * rng.standard_normal(model.n_dofs)
    eps100 = 100.0 * np.finfo(np.float64).eps

    def residual() -> None:
        q1 = state.q + d
        inertia = co.c_mass * (model.mass @ (d - co.d_hat))
        f_c = np.zeros(model.n_dofs)  # constraint forces: none in this model
        R = inertia + co.w_new * (f_int - f_ext - f_c)
        if not np.all(np.isfinite(R)):
            raise RuntimeError("non-finite residual")
        R_norm = float(np.linalg.norm(R))
        f_ref = max(
            float(np.linalg.norm(inertia)),
            float(np.linalg.norm(f_int)),
            float(np.linalg.norm(f_ext)),
            float(np.linalg.norm(f_c)),
        )
        noise = eps100 * (
            co.c_mass * float(np.linalg.norm(abs_mass @ (np.abs(d) + np.abs(co.d_hat)))) + f_ref
        )
        _ = (q1, R_norm, noise)

    def matrix() -> None:
        data = co.w_new * K.data + co.c_mass * mass_data
        Kt = sp.csr_matrix((data, K.indices, K.indptr), shape=K.shape)
        _ = -f_int, Kt

    def update() -> None:
        d1 = d + dq
        _ = d1, float(np.linalg.norm(dq))

    return {
        "residual": timed(residual, repeat),
        "matrix": timed(matrix, repeat),
        "update": timed(update, repeat),
    }


def newton_matrix(model: Model, asm: InternalForceAssembler, scheme: Any, state: State,
                  d: np.ndarray, dt: float) -> sp.csr_matrix:
    """The matrix the stepper factorises at the benchmark state (no constraint rows here)."""
    co = scheme.coefficients(state, dt)
    u_n = state.q - model.reference.ravel()
    _, K, _ = asm.assemble(scheme.force_mode, u_n, u_n + d, True)
    assert K is not None
    data = co.w_new * K.data + co.c_mass * mass_on_pattern(model, asm)
    return sp.csr_matrix((data, K.indices.copy(), K.indptr.copy()), shape=K.shape)


class TimedAssembler:
    """Delegates to an assembler and accumulates the seconds spent in ``assemble``."""

    def __init__(self, inner: InternalForceAssembler) -> None:
        self.inner = inner
        self.seconds = 0.0
        self.calls = 0

    def assemble(self, *args: Any) -> Any:
        t0 = time.perf_counter()
        out = self.inner.assemble(*args)
        self.seconds += time.perf_counter() - t0
        self.calls += 1
        return out

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


# ---------------------------------------------------------------------------------------------
# (c)-(f) per backend
# ---------------------------------------------------------------------------------------------


def measure_backend(kind: str, model: Model, problem: Any, asm: InternalForceAssembler,
                    state: State, d: np.ndarray, dt: float, repeat: int) -> dict[str, Any]:
    """Analysis, factorisation, solve and full steps with one backend."""
    solver = make_linear_solver(kind)
    stepper = Stepper(model, problem.scheme, solver, problem.settings.newton, assembler=asm)
    A = newton_matrix(model, asm, problem.scheme, state, d, dt)
    b = np.random.default_rng(1).standard_normal(A.shape[0])
    res: dict[str, Any] = {"name": solver.name}

    res["analyse"] = timed(lambda: solver.analyse(A), repeat)
    res["factor"] = timed(lambda: solver.factor(A), repeat)
    res["factor_nnz"] = solver.stats.factor_nnz

    def copy_and_checks() -> None:  # what factor() does before the backend's numeric phase
        C = _prepare_matrix(A, solver.name)
        solver.has_pattern(C)
        if solver.name == "pardiso":  # the value comparison in PardisoSolver._do_factor
            np.array_equal(C.data, A.data)

    res["factor_copy"] = timed(copy_and_checks, max(repeat, 5))
    x = solver.solve(b)
    res["solve"] = timed(lambda: solver.solve(b), max(repeat, 5))
    res["solve_check"] = timed(lambda: solver._solution_problem(b, x), max(repeat, 5))
    res["rel_residual"] = float(np.linalg.norm(A @ x - b) / np.linalg.norm(b))

    # (f): full steps; inside them, the time in assemble, factor and solve is recorded too,
    # and the stepper's own work is what remains
    timed_asm = TimedAssembler(asm)
    stepper.assembler = timed_asm  # type: ignore[assignment]
    keys = ("step", "iterations", "step_analyses", "step_factors", "in_assemble", "in_factor",
            "in_solve", "in_rest")  # fmt: skip
    for k in keys:
        res[k] = []
    st = solver.stats
    for _ in range(repeat):
        before = (st.n_analyse, st.n_factor, st.t_analyse, st.t_factor, st.t_solve)
        timed_asm.seconds = 0.0
        gc.collect()
        t0 = time.perf_counter()
        _new, rep = stepper.step(state, dt)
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
    solver.close()
    return res


# ---------------------------------------------------------------------------------------------
# main
# ---------------------------------------------------------------------------------------------


def _ms(x: float) -> str:
    return f"{1e3 * x:10.1f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--backends", nargs="+", default=None,
        help="linear solver backends (default: pardiso if available, and superlu)",
    )  # fmt: skip
    parser.add_argument(
        "--repeat", type=int, default=9,
        help="repetitions of each measurement (assembly and overhead: at least 20)",
    )  # fmt: skip
    parser.add_argument(
        "--slow-repeat", type=int, default=1,
        help=f"repetitions of factorisation/analysis/step for {', '.join(SLOW_BACKENDS)}",
    )  # fmt: skip
    parser.add_argument("--strain", type=float, default=0.01, help="size of the deformation")
    parser.add_argument("--scenario", default="tori_free_flight")
    args = parser.parse_args()
    if args.backends is None:
        args.backends = [LinearSolverKind.SUPERLU.value]
        if pardiso_available():
            args.backends.insert(0, LinearSolverKind.PARDISO.value)

    print("machine:")
    for line in machine_lines():
        print(f"  {line}")

    t0 = time.perf_counter()
    problem = build(load_scenario(args.scenario))
    model = problem.model
    dt = problem.settings.time_step
    t_build = time.perf_counter() - t0
    cells = " + ".join(f"{b.mesh.n_cells}" for b in model.bodies)
    t0 = time.perf_counter()
    asm = InternalForceAssembler(model)
    t_asm_init = time.perf_counter() - t0
    print(
        f"model: {args.scenario}, {cells} cells, {model.n_dofs} unknowns, "
        f"{model.n_constraint_rows} constraint rows, K nnz = {asm.pattern.indices.shape[0]}, "
        f"dt = {dt}, scheme {problem.scheme.name}"
    )
    print(f"  build {t_build:.2f} s, assembler set-up (pattern) {t_asm_init:.2f} s")

    # numba: the first call compiles (or loads the on-disk cache)
    u_a = deformed_displacement(model, args.strain)
    t0 = time.perf_counter()
    d = newton_iterate(model, asm, u_a, model.v0, dt)
    t_warm_end = time.perf_counter() - t0
    t0 = time.perf_counter()
    asm.assemble(ForceMode.DISCRETE_GRADIENT, u_a, u_a + d, True)
    t_warm_dg = time.perf_counter() - t0
    asm.strain_energy(u_a)
    print(
        f"  numba first calls (compile or cache load): endpoint force {t_warm_end:.1f} s, "
        f"discrete-gradient force + tangent {t_warm_dg:.1f} s"
    )
    state = State(0, 0.0, model.reference.ravel() + u_a, model.v0.copy(),
                  np.zeros(model.n_constraint_rows))  # fmt: skip
    print(
        f"state: deformed by --strain {args.strain:g}; strain energy "
        f"{asm.strain_energy(u_a):.4g}, kinetic energy "
        f"{0.5 * float(model.v0 @ (model.mass @ model.v0)):.4g}"
    )

    a = measure_assembly(asm, u_a, u_a + d, max(args.repeat, 20))
    b = measure_overhead(model, asm, problem.scheme, state, d, dt, max(args.repeat, 20))
    t_a = med(a["assemble"])
    t_b_res = med(b["residual"])
    t_b_mat = med(b["matrix"]) + med(b["update"])
    t_b = t_b_res + t_b_mat

    print()
    print("per Newton iteration, independent of the linear solver (median [min], ms):")
    rows = [
        ("(a) assembly: residual + tangent", a["assemble"]),
        ("    element kernel (parallel)", a["kernel"]),
        ("      same kernel, force only", a["kernel_force"]),
        ("    scatter f and K (serial)", a["scatter"]),
        ("(b) stepper overhead", None),
        ("    mass term, residual, norms", b["residual"]),
        ("    Newton matrix c_M M + K (CSR)", b["matrix"]),
        ("    increment update", b["update"]),
    ]
    for label, ts in rows:
        if ts is None:
            print(f"  {label:<36} {_ms(t_b)}")
        else:
            print(f"  {label:<36} {_ms(med(ts))} [{1e3 * min(ts):.1f}]  n={len(ts)}")

    results = []
    for kind in args.backends:
        rep = args.slow_repeat if kind in SLOW_BACKENDS else args.repeat
        print(f"\nmeasuring {kind} ({rep} repetition(s)) ...", flush=True)
        try:
            results.append(measure_backend(kind, model, problem, asm, state, d, dt, rep))
        except SolverError as exc:
            print(f"  {kind} unavailable: {exc}")

    if not results:
        return
    names = [r["name"] for r in results]
    width = 14
    print()
    print("per backend (median, ms; n = repetitions):")
    print(f"  {'':<40}" + "".join(f"{n:>{width}}" for n in names))

    def line(label: str, vals: list[str]) -> None:
        print(f"  {label:<40}" + "".join(f"{v:>{width}}" for v in vals))

    line("(a) assembly + tangent", [f"{1e3 * t_a:.1f}" for _ in results])
    line("(b) stepper overhead", [f"{1e3 * t_b:.1f}" for _ in results])
    line("(c) analysis", [f"{1e3 * med(r['analyse']):.1f}" for r in results])
    line("(d) factorisation (solver.factor)", [f"{1e3 * med(r['factor']):.1f}" for r in results])
    line("    of which input copy + checks", [f"{1e3 * med(r['factor_copy']):.1f}" for r in results])
    line("(e) solve (solver.solve)", [f"{1e3 * med(r['solve']):.1f}" for r in results])
    line("    of which residual check", [f"{1e3 * med(r['solve_check']):.1f}" for r in results])
    line("(f) full step (Stepper.step)", [f"{1e3 * med(r['step']):.1f}" for r in results])
    line("    Newton iterations", [f"{statistics.median(r['iterations']):g}" for r in results])
    predicted = []
    for r in results:
        n = statistics.median(r["iterations"])
        t_it = t_a + t_b + med(r["factor"]) + med(r["solve"])
        predicted.append(n * t_it + t_a + t_b_res)
    line("    predicted n (a+b+d+e) + a + b_res", [f"{1e3 * p:.1f}" for p in predicted])
    line("    inside it: assembly (n+1 calls)", [f"{1e3 * med(r['in_assemble']):.1f}" for r in results])
    line("    inside it: factor (+ any analysis)", [f"{1e3 * med(r['in_factor']):.1f}" for r in results])
    line("    inside it: solve", [f"{1e3 * med(r['in_solve']):.1f}" for r in results])
    line("    inside it: the rest (stepper's own)", [f"{1e3 * med(r['in_rest']):.1f}" for r in results])
    line("    the rest per iteration",
         [f"{1e3 * med(r['in_rest']) / max(1, statistics.median(r['iterations'])):.1f}"
          for r in results])  # fmt: skip
    line("    analyses / factorisations in step",
         [f"{max(r['step_analyses'])} / {statistics.median(r['step_factors']):g}"
          for r in results])  # fmt: skip
    line("repetitions (c, d / step)", [f"{len(r['factor'])} / {len(r['step'])}" for r in results])
    line("nnz(L+U)", [f"{r['factor_nnz']:.3g}" for r in results])
    line("solve rel. residual", [f"{r['rel_residual']:.1e}" for r in results])
    line("ratio (a+b) / d  [target <= 30 %]",
         [f"{100 * (t_a + t_b) / med(r['factor']):.1f} %" for r in results])  # fmt: skip
    t_ab_min = min(a["assemble"]) + sum(min(b[k]) for k in ("residual", "matrix", "update"))
    line("ratio (a+b) / d from the minima",
         [f"{100 * t_ab_min / min(r['factor']):.1f} %" for r in results])  # fmt: skip
    line("ratio (a+b+copy) / (d-copy)",
         [f"{100 * (t_a + t_b + med(r['factor_copy'])) / (med(r['factor']) - med(r['factor_copy'])):.1f} %"
          for r in results])  # fmt: skip
    print()
    print(f"load average at the end: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
