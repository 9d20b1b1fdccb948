"""Free flight of spinning, deforming bodies: the energy-momentum scheme conserves energy and
both momenta for a large step, while the implicit midpoint rule drifts in energy.

Tolerances (printed by the tests): energy <= 1e-10 relative, linear and angular momentum
<= 1e-12 relative, with Newton residual and increment tolerances of 1e-10 (relative).
"""

from __future__ import annotations

import numpy as np
import pytest

from emcontact.api import simulate
from tests.conftest import bar_2d, block_3d, relative_drift

E_TOL = 1e-10
MOMENTUM_TOL = 1e-12


def _momenta(h: dict[str, np.ndarray], dim: int) -> tuple[np.ndarray, np.ndarray]:
    lin = np.column_stack([h[f"linear_momentum_{a}"] for a in "xyz"[:dim]])
    ang = (
        h["angular_momentum_z"][:, None]
        if dim == 2
        else np.column_stack([h[f"angular_momentum_{a}"] for a in "xyz"])
    )
    return lin, ang


@pytest.mark.parametrize("model", ["neo_hookean", "saint_venant_kirchhoff"])
@pytest.mark.parametrize("dim", [2, 3])
def test_energy_momentum_conserves_energy_and_momenta(dim: int, model: str) -> None:
    sc = (bar_2d if dim == 2 else block_3d)("energy_momentum", model, dt=0.05, end=10.0)
    res = simulate(sc)
    assert res.completed, res.message
    h = res.history
    assert len(h["step"]) - 1 == 200
    dE = relative_drift(h["total_energy"])
    lin, ang = _momenta(h, dim)
    dL = float(np.abs(lin - lin[0]).max() / np.abs(lin[0]).max())
    dJ = float(np.abs(ang - ang[0]).max() / np.abs(ang[0]).max())
    print(f"\n{dim}D {model}: 200 steps dt=0.05, Newton tol 1e-10: energy {dE:.2e} (tol {E_TOL}), "
          f"L {dL:.2e}, J {dJ:.2e} (tol {MOMENTUM_TOL})")  # fmt: skip
    # the body really deforms: strain energy varies by a sizeable fraction of the total
    assert np.ptp(h["strain_energy"]) > 1e-3 * h["total_energy"][0]
    assert dE <= E_TOL
    assert dL <= MOMENTUM_TOL
    assert dJ <= MOMENTUM_TOL


@pytest.mark.parametrize("dim", [2, 3])
def test_midpoint_rule_does_not_conserve_energy_for_neo_hooke(dim: int) -> None:
    sc = (bar_2d if dim == 2 else block_3d)("midpoint", "neo_hookean", dt=0.05, end=2.0)
    res = simulate(sc)
    h = res.history
    dE = relative_drift(h["total_energy"])
    _, ang = _momenta(h, dim)
    print(f"\nmidpoint {dim}D neo-Hooke: energy drift {dE:.2e}")
    assert dE > 1e-4  # visibly not conserved (the check above could fail)
    assert float(np.abs(ang - ang[0]).max() / np.abs(ang[0]).max()) <= MOMENTUM_TOL


def test_newmark_does_not_conserve_angular_momentum() -> None:
    res = simulate(bar_2d("newmark", dt=0.05, end=2.0))
    assert relative_drift(res.history["angular_momentum_z"]) > 1e-6


def test_hht_dissipates_energy() -> None:
    res = simulate(bar_2d("hht", dt=0.05, end=5.0))
    E = res.history["total_energy"]
    assert E[-1] < E[0] * (1 - 1e-4)


@pytest.mark.parametrize("dim", [2, 3])
def test_reused_factorisations_keep_the_balances_at_rounding_level(dim: int) -> None:
    # the free flight steps solve with the factorisation of earlier iterates (linear
    # convergence, tightened stopping rule) and conserve as the plain Newton iteration does,
    # with fewer factorisations (on the strongly deforming 3D block, dt = 0.05, a reused start
    # often contracts too slowly: the step then factorises afresh, and so does the next one)
    from emcontact.solvers import linear

    counts: dict[bool, int] = {}
    drifts: dict[bool, float] = {}
    original = linear._DirectSolverBase.factor
    for reuse in (True, False):
        calls = [0]

        def counted(self, A, calls=calls, **kw):  # type: ignore[no-untyped-def]
            calls[0] += 1
            return original(self, A, **kw)

        linear._DirectSolverBase.factor = counted  # type: ignore[method-assign]
        try:
            make = bar_2d if dim == 2 else block_3d
            res = simulate(make("energy_momentum", "neo_hookean", dt=0.05, end=5.0,
                                reuse_factorisation=reuse))  # fmt: skip
        finally:
            linear._DirectSolverBase.factor = original  # type: ignore[method-assign]
        assert res.completed, res.message
        counts[reuse] = calls[0]
        drifts[reuse] = relative_drift(res.history["total_energy"])
    print(f"\n{dim}D free flight: factorisations {counts[True]} (reuse) vs {counts[False]}, "
          f"energy drift {drifts[True]:.1e} vs {drifts[False]:.1e} (tol {E_TOL:.0e})")  # fmt: skip
    assert counts[True] < (0.8 if dim == 2 else 0.95) * counts[False]
    assert drifts[True] <= E_TOL and drifts[False] <= E_TOL
    assert drifts[True] <= 10.0 * max(drifts[False], 1e-14)  # the same rounding level


@pytest.mark.parametrize("dim", [2, 3])
def test_factorisation_in_use_keeps_its_matrix(dim: int) -> None:
    # the Newton matrix of these steps is written by the assembly pass into one of two buffers
    # and handed to the solver without a copy: the values of the factorisation in use (solves,
    # their residual checks, checkpoints) must stay as they were factorised, across iterations
    # and across the steps that reuse them
    from emcontact.integrators.stepper import Stepper
    from emcontact.scenario.build import build
    from emcontact.simulation import initial_state
    from emcontact.solvers.linear import make_linear_solver

    make = bar_2d if dim == 2 else block_3d
    problem = build(make("energy_momentum", "neo_hookean", dt=0.05, end=2.0))
    model = problem.model
    solver = make_linear_solver("superlu")
    held: list[np.ndarray] = []
    counts = {"factor": 0, "solve": 0}
    factor, solve = solver.factor, solver.solve

    def checked_factor(A, **kw):  # type: ignore[no-untyped-def]
        factor(A, **kw)
        counts["factor"] += 1
        held[:] = [solver.factored_matrix.data.copy()]

    def checked_solve(b):  # type: ignore[no-untyped-def]
        assert np.array_equal(solver.factored_matrix.data, held[0])
        counts["solve"] += 1
        return solve(b)

    solver.factor = checked_factor  # type: ignore[method-assign]
    solver.solve = checked_solve  # type: ignore[method-assign]
    stepper = Stepper(model, problem.scheme, solver, problem.settings.newton)
    assemble = stepper.assembler.assemble
    writes = [0]

    def checked_assemble(*args, **kw):  # type: ignore[no-untyped-def]
        combine = args[4] if len(args) > 4 else kw.get("combine")
        if combine is not None and args[3]:  # a Newton matrix is written into combine.out
            writes[0] += 1
            in_use = solver.factored_matrix
            assert in_use is None or not np.shares_memory(combine.out, in_use.data)
        return assemble(*args, **kw)

    stepper.assembler.assemble = checked_assemble  # type: ignore[method-assign]
    state = initial_state(model, problem.scheme, stepper)
    for _ in range(40):
        state, _ = stepper.step(state, 0.05)
    # more solves than factorisations: many solves used a factorisation of an earlier iterate
    assert counts["solve"] > 1.3 * counts["factor"] > 0
    assert writes[0] >= counts["factor"]  # every factorised matrix came from the assembly pass
