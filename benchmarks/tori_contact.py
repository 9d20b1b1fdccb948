"""Where the time of the contact steps of the built-in ``tori`` collision goes.

Runs ``tori`` (by default the full 2 x 3120-cell model) from t = 0 to ``--end`` (default 1.3,
so about 30 contact steps after the first contact at t = 1.02) and accumulates the wall time
spent in

* ``assemble``: the internal forces and the tangent (``InternalForceAssembler.assemble``);
* ``factor`` and ``solve``: the sparse direct solver;
* ``search``: the broad phase and the pair bookkeeping (``begin_step``, ``covers``);
* ``segmentation``: values and row weights of the contact pairs (one real evaluation each);
* ``gradients``: exact pair gradients (``jacobian(_rows)``, ``force_matrix`` / ``force_rows``:
  complex step);
* ``hessians``: pair second derivatives for the Newton matrix (``force_tangent`` /
  ``tangent_rows``);
* ``border``: bordered systems for contact rows that differ from those of the held
  factorisation (the added rows' gradients and the solves of the border);
* ``other``: everything else of the run (stepper, Newton matrix, outputs off).

It prints the totals over the contact steps (steps with at least one active row), the Newton
iterations there, the time per Newton iteration, the number of sparse analyses (done inside
``factor`` whenever the pattern changed) and the ratio of everything but the factorisation to the
factorisation (the project's target is <= 30 %).

Run with ``python benchmarks/tori_contact.py [--end T] [--coarse]``; ``--coarse`` uses
26 x 10 x 1 cells per torus.
"""

from __future__ import annotations

import argparse
import functools
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import numpy as np
from machine import load_average, machine_lines

from emcontact.assembly.system import InternalForceAssembler
from emcontact.contact.mortar_contact_3d import MortarContact3D
from emcontact.integrators.stepper import Stepper
from emcontact.scenario.build import build
from emcontact.scenario.load import load_scenario
from emcontact.simulation import run
from emcontact.solvers import linear

TOTALS: dict[str, float] = defaultdict(float)
CALLS: dict[str, int] = defaultdict(int)
_ACTIVE: list[str] = []
ANALYSES: list[float] = []
STEPS: list[tuple[float, bool]] = []  # wall time of each step, whether it ends in contact
# the Newton solver's factorisations: (wall time, with contact rows, Cholesky), those of the
# step under way in _PENDING until it ends, then in FACTORS if it ended in contact
FACTORS: list[tuple[float, bool, bool]] = []
_PENDING: list[tuple[float, bool, bool]] = []
NEWTON_SOLVER: list[Any] = []
N_DOFS = [0]


def timed(owner: Any, name: str, label: str) -> None:
    """Wrap ``owner.name`` so that its wall time is added to ``TOTALS[label]`` (outermost only)."""
    fn: Callable[..., Any] = getattr(owner, name)

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        if _ACTIVE:  # nested inside another timed call: counted there
            return fn(*args, **kwargs)
        _ACTIVE.append(label)
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            TOTALS[label] += time.perf_counter() - t0
            CALLS[label] += 1
            _ACTIVE.pop()

    setattr(owner, name, wrapper)


def instrument() -> None:
    """Time the operations listed in the module docstring."""
    timed(InternalForceAssembler, "assemble", "assemble")
    for cls in (linear.PardisoSolver, linear.SuperLUSolver):
        timed(cls, "factor", "factor")
        timed(cls, "solve", "solve")
    timed(MortarContact3D, "begin_step", "search")
    timed(MortarContact3D, "covers", "search")
    timed(MortarContact3D, "values", "segmentation")
    timed(MortarContact3D, "weights", "segmentation")
    for name in ("jacobian", "jacobian_rows", "force_matrix", "force_rows"):
        timed(MortarContact3D, name, "gradients")
    for name in ("force_tangent", "tangent_rows"):
        timed(MortarContact3D, name, "hessians")
    timed(Stepper, "_border", "border")
    # analyses happen inside factor (when the pattern changed): counted, not subtracted
    analyse = linear._DirectSolverBase._analyse_prepared

    @functools.wraps(analyse)
    def counted(self: Any, A: Any) -> float:
        dt: float = analyse(self, A)
        ANALYSES.append(dt)
        return dt

    linear._DirectSolverBase._analyse_prepared = counted  # type: ignore[method-assign]
    step = Stepper.step

    @functools.wraps(step)
    def timed_step(self: Any, state: Any, dt: float) -> Any:
        if not NEWTON_SOLVER:
            NEWTON_SOLVER.append(self.solver)
        _PENDING.clear()
        t0 = time.perf_counter()
        out = step(self, state, dt)
        in_contact = out[1].active_contacts > 0
        STEPS.append((time.perf_counter() - t0, in_contact))
        if in_contact:
            FACTORS.extend(_PENDING)
        return out

    Stepper.step = timed_step  # type: ignore[method-assign]
    for cls in (linear.PardisoSolver, linear.SuperLUSolver):
        _time_newton_factorisations(cls)


def _time_newton_factorisations(cls: Any) -> None:
    """Record the wall time and the kind of each factorisation of the Newton solver."""
    factor = cls.factor

    @functools.wraps(factor)
    def sized(self: Any, A: Any, **kwargs: Any) -> None:
        t0 = time.perf_counter()
        factor(self, A, **kwargs)
        if NEWTON_SOLVER and self is NEWTON_SOLVER[0]:
            rows = A.shape[0] > N_DOFS[0]  # a Newton matrix with contact rows
            _PENDING.append((time.perf_counter() - t0, rows, bool(getattr(self, "cholesky", 0))))

    cls.factor = sized


def main() -> None:
    """Run the window and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--end", type=float, default=1.3)
    ap.add_argument("--coarse", action="store_true")
    args = ap.parse_args()
    overrides = [f"simulation.end_time={args.end}", "simulation.output_every=0"]
    if args.coarse:
        for b in (0, 1):
            overrides += [f"body[{b}].mesh.cells_major=26", f"body[{b}].mesh.cells_minor=10"]
    problem = build(load_scenario("tori", overrides=overrides))
    # warm-up of the compiled kernels on a tiny window, then the measured run
    warm = build(load_scenario("tori", overrides=[*overrides[1:], "simulation.end_time=0.02"]))
    run(warm.model, warm.scheme, warm.settings)
    N_DOFS[0] = problem.model.n_dofs
    instrument()
    load0 = load_average()
    t0 = time.perf_counter()
    res = run(problem.model, problem.scheme, problem.settings)
    wall = time.perf_counter() - t0
    h = res.history
    contact = h["active_contacts"] > 0
    its = int(h["newton_iterations"][contact].sum())
    its_all = int(h["newton_iterations"].sum())
    print("\n".join(machine_lines()))
    print(f"load average before/after: {load0} / {load_average()}")
    print(
        f"tori {'coarse 26x10x1' if args.coarse else 'full 104x30x1'}, t = 0 .. {args.end}: "
        f"{problem.model.n_dofs} dofs, {int(contact.sum())} contact steps of "
        f"{h['step'].size - 1}, Newton iterations {its} in contact steps ({its_all} in all), "
        f"step cuts {int(h['step_cuts'].sum())}, completed {res.completed}, wall {wall:.1f} s"
    )
    named = sum(TOTALS.values())
    TOTALS["other"] = wall - named
    print("\n| part | total s | calls | per Newton iteration (ms) | share |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for label in ("assemble", "factor", "solve", "search", "segmentation", "gradients",
                  "hessians", "border", "other"):  # fmt: skip
        t = TOTALS[label]
        print(
            f"| {label} | {t:.2f} | {CALLS.get(label, 0)} | "
            f"{1e3 * t / max(its_all, 1):.1f} | {t / wall:.1%} |"
        )
    print(
        f"\nsparse analyses inside factor: {len(ANALYSES)} of {CALLS.get('factor', 0)} "
        f"factorisations, {sum(ANALYSES):.2f} s"
    )
    rest = wall - TOTALS["factor"]
    drift = float(np.abs(h["total_energy"] / h["total_energy"][0] - 1.0).max())
    print(
        f"\nall but the factorisation / factorisation = {rest / max(TOTALS['factor'], 1e-12):.0%}"
        f" (whole run); energy drift {drift:.2e}"
    )
    t_contact = sum(t for t, c in STEPS if c)
    per_it = t_contact / max(its, 1)
    per_factor = float(np.mean([f[0] for f in FACTORS])) if FACTORS else float("nan")
    kinds = {
        "with contact rows (LU)": [f[0] for f in FACTORS if f[1]],
        "without rows, Cholesky": [f[0] for f in FACTORS if not f[1] and f[2]],
        "without rows, LU": [f[0] for f in FACTORS if not f[1] and not f[2]],
    }
    listed = ", ".join(
        f"{len(v)} {k} {1e3 * float(np.mean(v)):.0f} ms" for k, v in kinds.items() if v
    )
    print(
        f"contact steps: {t_contact:.1f} s, {1e3 * t_contact / max(int(contact.sum()), 1):.0f} ms "
        f"per step; {len(FACTORS)} factorisations of the Newton solver (analysis included: "
        f"{listed or 'none'}), {1e3 * per_factor:.0f} ms each on average; one Newton "
        f"iteration {1e3 * per_it:.0f} ms = {per_it / per_factor:.2f} x one factorisation "
        f"(target <= 1.3)"
    )


if __name__ == "__main__":
    main()
