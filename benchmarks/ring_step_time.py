"""Time per step of a small 2D free-flight problem, for each linear solver choice.

A ring of 64 quad4 cells (generator ``ring``: 32 cells around, 2 through, inner radius 9,
outer radius 10; 96 nodes, 192 unknowns), Saint Venant-Kirchhoff (E = 100, nu = 0.1,
rho = 0.001), thrown with an initial velocity and spin, energy-momentum scheme, dt = 0.01, about
500 steps. On a problem this small the per-call overheads of the solver and the stepper, not
the arithmetic, set the time per step.

For every solver choice (``auto`` -- resolved as ``simulation.run`` resolves it -- and each
backend) it measures

* ``Stepper.step`` in a plain loop: time per step (median, mean, 90th percentile) and Newton
  iterations per step, and inside the steps the time spent in ``assemble``, ``factor`` (with any
  analysis) and ``solve``; the rest is the stepper's own work;
* ``simulation.run`` over the same steps (no output): wall time per step, which adds the
  per-step diagnostics (energies, momenta) and bookkeeping.

Each loop runs ``--repeat`` times after a warm-up, the solvers taking turns (so that a change
of the machine's load hits all of them alike); the per-step statistics pool all repeats.

Run with ``python benchmarks/ring_step_time.py [--steps 500] [--repeat 3]
[--solvers auto pardiso superlu]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import statistics
import time
from typing import Any

import numpy as np
from machine import load_average, machine_lines

from emcontact.assembly.system import InternalForceAssembler
from emcontact.errors import SolverError
from emcontact.integrators.stepper import Stepper
from emcontact.scenario.build import Problem, build
from emcontact.scenario.load import scenario_from_dict
from emcontact.simulation import Progress, initial_state, run
from emcontact.solvers.linear import make_linear_solver, pardiso_available
from emcontact.solvers.threads import single_threaded_openblas

DT = 0.01


def ring_scenario(n_steps: int) -> dict[str, Any]:
    """The benchmark scenario as a TOML-shaped mapping."""
    return {
        "name": "ring_step_time",
        "simulation": {
            "integrator": "energy_momentum",
            "time_step": DT,
            "end_time": n_steps * DT,
            "output_every": 0,
        },
        "body": [
            {
                "name": "ring",
                "mesh": {
                    "generator": "ring",
                    "inner_radius": 9.0,
                    "outer_radius": 10.0,
                    "cells_around": 32,
                    "cells_through": 2,
                },
                "material": {
                    "model": "saint_venant_kirchhoff",
                    "youngs_modulus": 100.0,
                    "poisson_ratio": 0.1,
                    "density": 0.001,
                },
                "initial_velocity": [1.0, 0.5],
                "initial_angular_velocity": 2.0,
            }
        ],
    }


# ---------------------------------------------------------------------------------------------
# machine
# ---------------------------------------------------------------------------------------------


# ---------------------------------------------------------------------------------------------
# measurement
# ---------------------------------------------------------------------------------------------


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


def stepper_loop(problem: Problem, kind: str, n_steps: int) -> dict[str, Any]:
    """``Stepper.step`` n_steps times from t = 0; per-step times, iterations and split."""
    model, scheme = problem.model, problem.scheme
    solver = make_linear_solver(kind, size_hint=model.n_dofs + model.n_constraint_rows)
    asm: Any = TimedAssembler(InternalForceAssembler(model))
    stepper = Stepper(model, scheme, solver, problem.settings.newton, assembler=asm)
    state = initial_state(model, scheme, stepper)
    st = solver.stats
    out: dict[str, Any] = {k: [] for k in ("step", "it", "asm", "fac", "sol")}
    out["backend"] = solver.name
    gc.collect()
    gc.disable()
    try:
        with single_threaded_openblas():  # as simulation.run steps
            for _ in range(n_steps):
                before = (st.t_analyse + st.t_factor, st.t_solve)
                asm.seconds = 0.0
                t0 = time.perf_counter()
                state, rep = stepper.step(state, DT)
                out["step"].append(time.perf_counter() - t0)
                out["it"].append(rep.iterations)
                out["asm"].append(asm.seconds)
                out["fac"].append(st.t_analyse + st.t_factor - before[0])
                out["sol"].append(st.t_solve - before[1])
    finally:
        gc.enable()
    out["n_analyse"] = st.n_analyse
    solver.close()
    return out


def run_loop(problem: Problem, kind: str) -> dict[str, Any]:
    """``simulation.run`` without output; per-step wall times from the progress callback."""
    settings = dataclasses.replace(problem.settings, linear_solver=kind)
    elapsed: list[float] = []

    def progress(p: Progress) -> None:
        elapsed.append(p.elapsed)

    t0 = time.perf_counter()
    res = run(problem.model, problem.scheme, settings, None, progress)
    total = time.perf_counter() - t0
    if not res.completed:
        raise SystemExit(f"run with {kind} stopped early: {res.message}")
    steps = np.diff(np.concatenate([[0.0], elapsed]))
    h = res.history
    e = h["total_energy"] - h.get("external_work", np.zeros_like(h["total_energy"]))
    drift = float(np.max(np.abs(e - e[0])) / abs(e[0]))
    return {"step": list(steps), "total": total, "drift": drift}


def pct(ts: list[float], q: float) -> float:
    """q-th percentile."""
    return float(np.percentile(ts, q))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=500, help="steps per loop")
    parser.add_argument("--repeat", type=int, default=3, help="loops per solver and mode")
    parser.add_argument("--warmup", type=int, default=20, help="warm-up steps per solver")
    parser.add_argument(
        "--solvers",
        nargs="+",
        default=None,
        help="solver choices (default: auto, pardiso if available, superlu)",
    )
    args = parser.parse_args()
    solvers = args.solvers or ["auto", *(["pardiso"] if pardiso_available() else []), "superlu"]

    print("machine:")
    for text in machine_lines():
        print(f"  {text}")
    problem = build(scenario_from_dict(ring_scenario(args.steps)))
    model = problem.model
    print(
        f"model: ring, {sum(b.mesh.n_cells for b in model.bodies)} quad4 cells, "
        f"{model.n_dofs} unknowns, SVK E=100 nu=0.1 rho=0.001, v0 = (1, 0.5), omega0 = 2, "
        f"dt = {DT}, {args.steps} steps, scheme {problem.scheme.name}; {args.repeat} loop(s) "
        f"per solver and mode after {args.warmup} warm-up steps"
    )

    active = []
    for kind in solvers:
        try:
            stepper_loop(problem, kind, args.warmup)  # numba compile / cache load, MKL start
            run_loop(problem, kind)
        except SolverError as exc:
            print(f"  {kind} unavailable: {exc}")
            continue
        active.append(kind)
    loops: dict[str, list[dict[str, Any]]] = {k: [] for k in active}
    runs: dict[str, list[dict[str, Any]]] = {k: [] for k in active}
    for i in range(args.repeat):  # interleaved, so that load changes hit every solver alike
        print(f"loop {i + 1} of {args.repeat} ...", flush=True)
        for kind in active:
            loops[kind].append(stepper_loop(problem, kind, args.steps))
            runs[kind].append(run_loop(problem, kind))
    rows = []
    for kind in active:
        pooled = {
            k: [x for lp in loops[kind] for x in lp[k]] for k in ("step", "it", "asm", "fac", "sol")
        }
        run_steps = [x for r in runs[kind] for x in r["step"]]
        rows.append((kind, loops[kind][0]["backend"], pooled, run_steps, loops[kind], runs[kind]))

    print()
    print("Stepper.step loop (ms per step; iterations per step):")
    hdr = (
        f"  {'solver':<8} {'backend':<8} {'median':>7} {'mean':>7} {'p90':>7} {'max':>7} "
        f"{'it mean':>7} {'it min-max':>10} {'assemble':>8} {'factor':>7} {'solve':>7} "
        f"{'rest':>7}"
    )
    print(hdr)
    print("  " + "-" * (len(hdr) - 2))
    for kind, backend, p, _rs, _lp, _r in rows:
        st = np.array(p["step"])
        rest = st - np.array(p["asm"]) - np.array(p["fac"]) - np.array(p["sol"])
        print(
            f"  {kind:<8} {backend:<8} {1e3 * np.median(st):7.2f} {1e3 * st.mean():7.2f} "
            f"{1e3 * pct(p['step'], 90):7.2f} {1e3 * st.max():7.2f} "
            f"{statistics.mean(p['it']):7.2f} {min(p['it']):>4d}-{max(p['it']):<5d} "
            f"{1e3 * np.mean(p['asm']):8.2f} {1e3 * np.mean(p['fac']):7.2f} "
            f"{1e3 * np.mean(p['sol']):7.2f} {1e3 * rest.mean():7.2f}"
        )
    print("  (assemble, factor, solve, rest: means per step; factor includes any analysis)")
    print()
    print("simulation.run (no output; ms per step, including the per-step diagnostics):")
    hdr2 = (
        f"  {'solver':<8} {'backend':<8} {'median':>7} {'mean':>7} {'p90':>7} "
        f"{'run total s':>11} {'energy drift':>12}"
    )
    print(hdr2)
    print("  " + "-" * (len(hdr2) - 2))
    for kind, backend, _p, rs, _lp, kind_runs in rows:
        totals = [r["total"] for r in kind_runs]
        print(
            f"  {kind:<8} {backend:<8} {1e3 * np.median(rs):7.2f} {1e3 * np.mean(rs):7.2f} "
            f"{1e3 * pct(rs, 90):7.2f} {statistics.median(totals):11.2f} "
            f"{max(r['drift'] for r in kind_runs):12.1e}"
        )
    print("  (run total: median over loops, includes set-up; energy drift: max |E - E0| / |E0|)")
    print()
    print(f"load average at the end (1, 5, 15 min): {load_average()}")


if __name__ == "__main__":
    main()
