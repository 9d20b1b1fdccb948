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

    def kernels() -> None:
        for k, b in enumerate(model.bodies):
            element_forces(
                int(mode), b.material_model, b.lame_lambda, b.shear_modulus, b.cells,
                b.geometry.dNdX, b.geometry.wdV, ua, ub, True, asm._fe[k], asm._ke[k],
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
        "scatter": timed(scatters, repeat),
    }


def measure_overhead(stepper: Stepper, state: State, d: np.ndarray, dt: float,
                     repeat: int) -> dict[str, list[float]]:
    """(b): the stepper's own work in one Newton iteration, the same operations as ``step``."""
    model = stepper.model
    co = stepper.scheme.coefficients(state, dt)
    u_n = state.q - stepper._X
    f_int, K, _ = stepper.assembler.assemble(stepper.scheme.force_mode, u_n, u_n + d, True)
    assert K is not None
    f_ext = model.external_force(co.load_time)
    m = model.n_constraint_rows
    lam = np.zeros(m)
    t1 = state.t + dt
    rng = np.random.default_rng(0)
    dq = 1e-6 * rng.standard_normal(model.n_dofs)
    eps100 = 100.0 * np.finfo(np.float64).eps

    def residual() -> None:
        q1 = state.q + d
        inertia = co.c_mass * (model.mass @ (d - co.d_hat))
        f_c, phi, _Fs, _Gs, _Ts = stepper._constraint_terms(state.q, q1, lam, t1)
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
        phi_norm = float(np.linalg.norm(phi)) if m else 0.0
        noise = eps100 * (
            co.c_mass * float(np.linalg.norm(stepper._abs_mass @ (np.abs(d) + np.abs(co.d_hat))))
            + f_ref
        )
        _ = (R_norm, phi_norm, noise)

    def matrix() -> None:
        data = co.w_new * K.data + co.c_mass * stepper._mass_data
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


def newton_matrix(stepper: Stepper, state: State, d: np.ndarray, dt: float) -> sp.csr_matrix:
    """The matrix the stepper factorises at the benchmark state (no constraints here)."""
    co = stepper.scheme.coefficients(state, dt)
    u_n = state.q - stepper._X
    _, K, _ = stepper.assembler.assemble(stepper.scheme.force_mode, u_n, u_n + d, True)
    assert K is not None
    data = co.w_new * K.data + co.c_mass * stepper._mass_data
    return sp.csr_matrix((data, K.indices.copy(), K.indptr.copy()), shape=K.shape)


# ---------------------------------------------------------------------------------------------
# (c)-(f) per backend
# ---------------------------------------------------------------------------------------------


def measure_backend(kind: str, model: Model, problem: Any, asm: InternalForceAssembler,
                    state: State, d: np.ndarray, dt: float, repeat: int) -> dict[str, Any]:
    """Analysis, factorisation, solve and full steps with one backend."""
    solver = make_linear_solver(kind)
    stepper = Stepper(model, problem.scheme, solver, problem.settings.newton, assembler=asm)
    A = newton_matrix(stepper, state, d, dt)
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

    steps, iters, n_an, n_fa = [], [], [], []
    for _ in range(repeat):
        s0 = dict(n_analyse=solver.stats.n_analyse, n_factor=solver.stats.n_factor)
        gc.collect()
        t0 = time.perf_counter()
        _new, rep = stepper.step(state, dt)
        steps.append(time.perf_counter() - t0)
        iters.append(rep.iterations)
        n_an.append(solver.stats.n_analyse - s0["n_analyse"])
        n_fa.append(solver.stats.n_factor - s0["n_factor"])
    res["step"] = steps
    res["iterations"] = iters
    res["step_analyses"] = n_an
    res["step_factors"] = n_fa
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
    parser.add_argument("--repeat", type=int, default=7, help="repetitions of each measurement")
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

    ref_stepper = Stepper(model, problem.scheme, make_linear_solver("superlu"),
                          problem.settings.newton, assembler=asm)  # fmt: skip
    a = measure_assembly(asm, u_a, u_a + d, max(args.repeat, 10))
    b = measure_overhead(ref_stepper, state, d, dt, max(args.repeat, 10))
    t_a = med(a["assemble"])
    t_b_res = med(b["residual"])
    t_b_mat = med(b["matrix"]) + med(b["update"])
    t_b = t_b_res + t_b_mat

    print()
    print("per Newton iteration, independent of the linear solver (median [min], ms):")
    rows = [
        ("(a) assembly: residual + tangent", a["assemble"]),
        ("    element kernel (parallel)", a["kernel"]),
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
    line("    analyses / factorisations in step",
         [f"{max(r['step_analyses'])} / {statistics.median(r['step_factors']):g}"
          for r in results])  # fmt: skip
    line("repetitions (c, d / step)", [f"{len(r['factor'])} / {len(r['step'])}" for r in results])
    line("nnz(L+U)", [f"{r['factor_nnz']:.3g}" for r in results])
    line("solve rel. residual", [f"{r['rel_residual']:.1e}" for r in results])
    line("ratio (a+b) / d  [target <= 30 %]",
         [f"{100 * (t_a + t_b) / med(r['factor']):.1f} %" for r in results])  # fmt: skip
    line("ratio (a+b+copy) / (d-copy)",
         [f"{100 * (t_a + t_b + med(r['factor_copy'])) / (med(r['factor']) - med(r['factor_copy'])):.1f} %"
          for r in results])  # fmt: skip
    print()
    print(f"load average at the end: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
