"""3D contact verification: the mortar patch test, persistent contact and the coarse tori.

* Patch test: two stacked non-matching hex8 blocks in homogeneous uniaxial compression
  (Saint Venant-Kirchhoff, nu = 0, so F = diag(1, 1, 1 - e) is exact for the two-body
  problem). The interface pressure must be uniform and equal to |sigma_33|: <= 1e-8 relative.
* Persistent contact: a spinning tube inside a tube, pressed outward all round by its
  centrifugal action. Energy <= 1e-10, momenta <= 1e-12 (relative).
* The coarse two-tori impact (built-in ``tori`` with fewer cells), through impact and with
  the energy-consistent treatment: momenta <= 1e-10, energy <= 1e-8 (relative),
  min_gap >= -1e-8 x tube radius.

Newton tolerances are 1e-10 (the defaults) unless stated.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from emcontact.api import simulate
from emcontact.assembly.sparsity import is_symmetric
from emcontact.integrators import stepper as stepper_module
from emcontact.mesh import generate
from emcontact.mesh.io import write_mesh
from emcontact.mesh.mesh import CellType, Mesh
from emcontact.model import Model
from emcontact.scenario.build import build
from emcontact.scenario.load import load_scenario, scenario_from_dict
from emcontact.simulation import Results, run
from emcontact.solvers import linear

E_PATCH = 100.0
HALF = 0.5
PUSH = 1e-3


PATCH_MATERIAL = {"model": "saint_venant_kirchhoff", "youngs_modulus": E_PATCH,
                  "poisson_ratio": 0.0, "density": 1.0}  # fmt: skip


def _block(name: str, origin: list[float], size: list[float], cells: list[int],
           material: dict[str, Any] = PATCH_MATERIAL, **extra: Any) -> dict[str, Any]:  # fmt: skip
    mesh = {"generator": "box", "origin": origin, "size": size, "cells": cells}
    return {"name": name, "mesh": mesh, "material": dict(material), **extra}


def _patch(nonmortar: str, mortar: str) -> tuple[Model, Results]:
    sc = scenario_from_dict({
        "simulation": {"integrator": "static", "time_step": 0.5, "end_time": 1.0,
                       "output_every": 0},
        "solver": {"residual_tolerance": 1e-12, "increment_tolerance": 1e-12},
        "body": [
            _block("lower", [0.0, 0.0, 0.0], [1.0, 1.0, HALF], [3, 3, 1], fixed=["zmin"]),
            _block("upper", [0.0, 0.0, HALF], [1.0, 1.0, HALF], [2, 2, 1],
                   prescribed=[{"node_set": "zmax", "displacement": [0.0, 0.0, -PUSH],
                                "ramp_time": 1.0}]),
        ],
        "contact": [{"nonmortar": nonmortar, "mortar": mortar, "method": "mortar"}],
    })  # fmt: skip
    problem = build(sc)
    res = run(problem.model, problem.scheme, problem.settings)
    assert res.completed, res.message
    return problem.model, res


@pytest.mark.parametrize(
    ("nonmortar", "mortar"), [("upper.zmin", "lower.zmax"), ("lower.zmax", "upper.zmin")]
)
def test_mortar_3d_passes_the_contact_patch_test(nonmortar: str, mortar: str) -> None:
    model, res = _patch(nonmortar, mortar)
    c = model.contacts[0].constraint
    q = res.final_state.q
    p = c.pressures(q, res.final_state.contact_lam)
    e = PUSH / (2.0 * HALF)
    sigma33 = (1.0 - e) * E_PATCH * 0.5 * ((1.0 - e) ** 2 - 1.0)
    X = model.reference
    exact = np.column_stack([X[:, 0], X[:, 1], (1.0 - e) * X[:, 2]])
    pos_err = float(np.abs(q.reshape(-1, 3) - exact).max())
    spread = float(np.abs(p - p.mean()).max() / abs(p.mean()))
    mean_err = abs(p.mean() - abs(sigma33)) / abs(sigma33)
    print(
        f"\n3D mortar patch test {nonmortar} -> {mortar}: {p.size} nonmortar nodes, "
        f"mean p = {p.mean():.12g} (exact {abs(sigma33):.12g}, rel. error {mean_err:.2e}), "
        f"max |p - mean| / mean = {spread:.2e} (tol 1e-8), position error {pos_err:.2e}"
    )
    assert res.final_state.contact_active.all()
    assert spread <= 1e-8
    assert mean_err <= 1e-8
    assert pos_err <= 1e-10


def _errors(h: dict[str, np.ndarray]) -> tuple[float, float, float]:
    """Largest relative changes of E, |L| and |J| over a run (3D momenta as vectors)."""
    E = h["total_energy"]
    L = np.column_stack([h[f"linear_momentum_{a}"] for a in "xyz"])
    J = np.column_stack([h[f"angular_momentum_{a}"] for a in "xyz"])
    return (
        float(np.abs(E - E[0]).max() / E[0]),
        float(np.abs(L - L[0]).max() / np.linalg.norm(L[0])),
        float(np.abs(J - J[0]).max() / np.linalg.norm(J[0])),
    )


def _measured(res: Results) -> tuple[dict[str, np.ndarray], float, float, float, float]:
    """A completed run's history, its energy, L and J errors and its smallest gap."""
    assert res.completed, res.message
    h = res.history
    return (h, *_errors(h), float(np.nanmin(h["min_gap"])))


def _tube(path: Path, r_in: float, r_out: float, around: int, z0: float, z1: float) -> str:
    """A hollow cylinder of hex8 cells (one cell through the wall and along the axis), the
    2D ring extruded from z0 to z1; facet sets ``outer`` and ``inner``. Written to ``path``."""
    ring = generate.ring(r_in, r_out, around, 1)
    n = ring.nodes.shape[0]
    nodes = np.concatenate([np.column_stack([ring.nodes, np.full(n, z)]) for z in (z0, z1)])
    cells = np.concatenate([ring.cells, ring.cells + n], axis=1)

    def faces(edges: np.ndarray) -> np.ndarray:
        return np.column_stack([edges[:, 0], edges[:, 1], edges[:, 1] + n, edges[:, 0] + n])

    mesh = Mesh(
        nodes, cells, CellType.HEX8,
        facet_sets={k: faces(np.asarray(ring.facet_sets[k])) for k in ("outer", "inner")},
    )  # fmt: skip
    write_mesh(path, mesh)
    return str(path)


def _tube_body(name: str, path: str, v: list[float], omega: float) -> dict[str, Any]:
    return {
        "name": name,
        "mesh": {"generator": "file", "path": path, "dim": 3},
        "material": {"model": "neo_hookean", "youngs_modulus": 100.0, "poisson_ratio": 0.1,
                     "density": 0.01},
        "initial_velocity": v,
        "initial_angular_velocity": [0.0, 0.0, omega],
    }  # fmt: skip


def test_persistent_3d_contact_conserves_energy_and_momenta(tmp_path: Path) -> None:
    """A spinning tube inside a tube (matching surfaces, touching at rest), the 3D version of
    the 2D ring test: the centrifugal action presses the inner tube outward all round, so its
    whole outer surface stays in contact while both drift and deform."""
    # the inner tube is shorter: flush ends would make nonmortar and mortar edges coincide,
    # where the exact segmentation has a kink (docs/theory/contact-3d.md)
    outer = _tube(tmp_path / "outer.vtu", 4.0, 5.0, 24, 0.0, 1.2)
    inner = _tube(tmp_path / "inner.vtu", 3.0, 4.0, 24, 0.1, 1.1)
    sc = scenario_from_dict({
        "simulation": {"time_step": 0.05, "end_time": 2.0, "output_every": 0},
        "body": [_tube_body("outer", outer, [1.0, 0.5, 0.2], 0.0),
                 _tube_body("inner", inner, [1.0, 0.5, 0.2], 3.0)],
        "contact": [{"nonmortar": "inner.outer", "mortar": "outer.inner", "method": "mortar",
                     "impact": "plain"}],
    }, base_dir=tmp_path)  # fmt: skip
    res = simulate(sc)
    assert res.completed, res.message
    h = res.history
    act = h["active_contacts"][1:]
    E = h["total_energy"]
    dE, dL, dJ = _errors(h)
    print(
        f"\npersistent 3D contact, {act.size} steps, active nodes {act.min():.0f}..{act.max():.0f}"
        f" of 48: energy {dE:.2e} (tol 1e-10), L {dL:.2e}, J {dJ:.2e} (tol 1e-12), "
        f"impact loss {h['impact_energy_loss'].sum():.2e}, min gap {np.nanmin(h['min_gap']):.2e}"
    )
    assert np.all(act == 48)  # every nonmortar node in contact at every step
    assert np.ptp(h["strain_energy"]) > 0.01 * E[0]  # it vibrates
    assert dE <= 1e-10
    assert dL <= 1e-12 and dJ <= 1e-12
    assert np.nanmin(h["min_gap"]) >= -1e-8


COARSE_TORI = [
    "body[0].mesh.cells_major=16", "body[0].mesh.cells_minor=8",
    "body[1].mesh.cells_major=16", "body[1].mesh.cells_minor=8",
    "simulation.end_time=1.6", "simulation.output_every=0",
]  # fmt: skip


COARSE_TORI_26 = [
    "body[0].mesh.cells_major=26", "body[0].mesh.cells_minor=10",
    "body[1].mesh.cells_major=26", "body[1].mesh.cells_minor=10",
    "simulation.end_time=1.5", "simulation.output_every=0",
]  # fmt: skip
"""The coarse variant of the scenario's own notes: contact from step 120, up to 2 rows."""


def test_coarse_tori_impact_conserves_momenta_and_energy() -> None:
    res = simulate(load_scenario("tori", overrides=COARSE_TORI))
    h, dE, dL, dJ, min_gap = _measured(res)
    act = h["active_contacts"]
    E = h["total_energy"]
    print(
        f"\ncoarse tori to t = 1.6: {int((act > 0).sum())} contact steps (max {act.max():.0f} "
        f"active), energy {dE:.2e} (tol 1e-8), L {dL:.2e}, J {dJ:.2e} (tol 1e-10), min gap "
        f"{min_gap:.2e} (tol {-1e-8 * 24.0:.1e}), impact energy restored "
        f"{h['impact_energy_restored'].sum():.3e} of E0 = {E[0]:.4e}"
    )
    assert (act > 0).sum() >= 5  # the tori do collide
    assert dE <= 1e-8
    assert dL <= 1e-10 and dJ <= 1e-10
    assert min_gap >= -1e-8 * 24.0


def test_single_precision_factors_give_the_double_precision_steps(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Single-precision factors (``solver.factor_precision``) change how the Newton iteration
    converges, not where: the coarse tori through impact conserve as with double-precision
    factors, with the same active sets and positions to the Newton tolerance."""
    precisions: list[bool] = []
    factor = linear._DirectSolverBase.factor
    mass = build(load_scenario("tori", overrides=COARSE_TORI)).model.mass

    def recorded(self: Any, A: Any, **kwargs: Any) -> None:
        factor(self, A, **kwargs)
        is_mass = A.shape == mass.shape and A.nnz == mass.nnz and np.array_equal(A.data, mass.data)
        if A.shape[0] > 100 and not is_mass:  # not the smoke test of pardiso_available(), nor
            precisions.append(self.single_precision)  # the mass system of the impact update

    monkeypatch.setattr(linear._DirectSolverBase, "factor", recorded)
    runs, used = {}, {}
    for precision in ("single", "double"):
        precisions.clear()
        sc = load_scenario("tori", overrides=[*COARSE_TORI, f"solver.factor_precision={precision}"])
        runs[precision] = simulate(sc)
        assert runs[precision].completed, runs[precision].message
        used[precision] = set(precisions)
    assert used == {"single": {True}, "double": {False}}  # every factorisation as asked
    single, double = runs["single"], runs["double"]
    act = single.history["active_contacts"]
    assert np.array_equal(act, double.history["active_contacts"]) and act.max() >= 1
    q_s, q_d = single.final_state.q, double.final_state.q
    dq = float(np.abs(q_s - q_d).max() / np.abs(q_d).max())
    dE, dL, dJ = _errors(single.history)
    min_gap = float(np.nanmin(single.history["min_gap"]))
    its = [int(r.history["newton_iterations"].sum()) for r in (single, double)]
    print(
        f"\ncoarse tori, single- vs double-precision factors: positions differ by {dq:.1e} "
        f"relative (tol 1e-8), Newton iterations {its[0]} vs {its[1]}; single: energy {dE:.1e} "
        f"(tol 1e-8), L {dL:.1e}, J {dJ:.1e} (tol 1e-10), min gap {min_gap:.1e}"
    )
    assert dq <= 1e-8
    assert dE <= 1e-8 and dL <= 1e-10 and dJ <= 1e-10
    assert min_gap >= -1e-8 * 24.0


@pytest.mark.parametrize("rows_in_factor", [False, True])
def test_contact_steps_on_a_held_factorisation_match_fresh_factorisations(
    monkeypatch: pytest.MonkeyPatch, rows_in_factor: bool
) -> None:
    """Contact steps that solve with the factorisation of an earlier iterate or step (through a
    bordered system where their active rows differ from its rows) converge to the steps that
    factorise in every iteration, to the Newton tolerance, with fewer factorisations: with the
    contact rows left to the borders (the default, the factored matrices symmetric and without
    rows) and with the rows factorised (held rows of earlier steps refreshed)."""
    monkeypatch.setattr(stepper_module, "FACTOR_CONTACT_ROWS", rows_in_factor)
    counts: list[list[int]] = []  # per run: factorisations, those with contact rows, symmetric
    factor = linear._DirectSolverBase.factor

    def counted(self: Any, A: Any, **kwargs: Any) -> None:
        if A.shape[0] >= self_size[0]:  # (not the mass system's)
            counts[-1][0] += 1
            counts[-1][1] += A.shape[0] > self_size[0]
            counts[-1][2] += is_symmetric(A.tocsr())
        factor(self, A, **kwargs)

    monkeypatch.setattr(linear._DirectSolverBase, "factor", counted)
    borders: list[int] = []
    solved: list[int] = []
    refreshed: list[int] = []

    class CountedBorder(stepper_module.BorderedSystem):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            borders.append(self.border)
            solved.append(self.solved_columns)
            refresh = args[7] if len(args) > 7 else None
            refreshed.append(0 if refresh is None else len(refresh))

    monkeypatch.setattr(stepper_module, "BorderedSystem", CountedBorder)
    runs = {}
    for reuse in (True, False):
        counts.append([0, 0, 0])
        overrides = [*COARSE_TORI_26, f"solver.reuse_factorisation={str(reuse).lower()}"]
        problem = build(load_scenario("tori", overrides=overrides))
        self_size = [problem.model.n_dofs]
        runs[reuse] = run(problem.model, problem.scheme, problem.settings)
        assert runs[reuse].completed, runs[reuse].message
    held, fresh = runs[True], runs[False]
    act = held.history["active_contacts"]
    assert np.array_equal(act, fresh.history["active_contacts"])
    assert (act > 0).sum() >= 10 and act.max() >= 2  # the rows change from step to step
    q_h, q_f = held.final_state.q, fresh.final_state.q
    dq = float(np.abs(q_h - q_f).max() / np.abs(q_f).max())
    dE, dL, dJ = _errors(held.history)
    print(
        f"\nheld vs fresh factorisations (contact rows {'in' if rows_in_factor else 'apart'}): "
        f"{counts[0][0]} vs {counts[1][0]} factorisations ({counts[0][1]} vs {counts[1][1]} "
        f"with contact rows, {counts[0][2]} vs {counts[1][2]} symmetric), {len(borders)} "
        f"bordered systems (border sizes {sorted(set(borders))}, {sum(solved)} of their "
        f"{sum(borders)} columns solved for, the others kept; "
        f"{sum(r > 0 for r in refreshed)} of them refreshed held rows), "
        f"positions differ by {dq:.1e} relative (tol 1e-8); held: energy {dE:.1e} "
        f"(tol 1e-8), L {dL:.1e}, J {dJ:.1e} (tol 1e-10)"
    )
    assert counts[0][0] < 0.5 * counts[1][0]
    assert counts[1][2] == 0  # Newton in every iteration: the matrices as they are
    assert borders  # some solves had other rows than the held matrix
    assert sum(solved) < sum(borders)  # later borders kept columns of earlier ones
    if rows_in_factor:
        assert any(refreshed)  # held rows of an earlier step were refreshed
        assert counts[0][1] > 0
    else:  # every held matrix without rows and symmetric, the rows all through the borders
        assert counts[0][1] == 0 and not any(refreshed)
        assert counts[0][2] > 0
    assert dq <= 1e-8
    assert dE <= 1e-8 and dL <= 1e-10 and dJ <= 1e-10


def test_a_late_active_set_check_frees_newton_from_a_wrong_set(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The coarse tori (26 x 10 cells) at t = 2.58: the one active row belongs to a node whose
    body is leaving the contact, and with its gap held at zero Newton does not converge (the
    weighted gap is far from zero at every iterate, so the early check's bounds are never met).
    The check at iteration ``ACTIVE_SET_LATE_CHECK`` drops the row (its multiplier is tensile)
    and the step converges, conserving as everywhere else. Without the late check the same run
    fails that step and has to cut it."""
    late: list[tuple[float, int]] = []
    attempt = stepper_module.Stepper._newton_attempt

    def recorded(self: Any, state: Any, *args: Any) -> Any:
        sol = attempt(self, state, *args)
        if not sol.settled and sol.iterations >= stepper_module.ACTIVE_SET_LATE_CHECK:
            late.append((float(state.t), sol.iterations))  # stopped by the late set check
        return sol

    monkeypatch.setattr(stepper_module.Stepper, "_newton_attempt", recorded)
    overrides = [*COARSE_TORI_26, "simulation.end_time=2.62"]
    res = simulate(load_scenario("tori", overrides=overrides))
    h, dE, dL, dJ, min_gap = _measured(res)
    cuts = int(h["step_cuts"].sum())
    print(
        f"\ncoarse tori (26 x 10) to t = {res.final_state.t:.4g}: {len(late)} solve(s) stopped "
        f"by the late active-set check (step start, iterations: {late}), {cuts} step cuts; "
        f"energy {dE:.1e} (tol 1e-8), L {dL:.1e}, J {dJ:.1e} (tol 1e-10), min gap "
        f"{min_gap:.1e} (tol {-1e-8 * 24.0:.1e})"
    )
    assert res.final_state.t >= 2.62 - 1e-9
    assert any(2.57 < t < 2.59 for t, _ in late)  # the set changed at a late check
    assert cuts == 0
    assert dE <= 1e-8 and dL <= 1e-10 and dJ <= 1e-10
    assert min_gap >= -1e-8 * 24.0

    # the same run without the late check: Newton fails the step from t = 2.58
    monkeypatch.setattr(stepper_module, "ACTIVE_SET_LATE_CHECK", 10**6)
    late.clear()
    without = simulate(load_scenario("tori", overrides=overrides))
    hw = without.history
    cut_at = [float(t) for t, c in zip(hw["time"], hw["step_cuts"], strict=True) if c]
    print(f"without the late check: step cuts on the steps ending at t = {cut_at}")
    assert not late
    assert any(2.57 < t < 2.6 for t in cut_at)


@pytest.mark.parametrize("method", ["mortar", "node_to_segment"])
def test_block_impact_3d_conserves_everything(method: str) -> None:
    """A spinning block thrown obliquely onto a free block, through impact and release, with
    the energy-consistent update: energy <= 1e-8, momenta <= 1e-10, no penetration."""
    nh = {"model": "neo_hookean", "youngs_modulus": 200.0, "poisson_ratio": 0.3, "density": 1.0}

    def blk(name: str, origin: list[float], cells: list[int], v: list[float],
            w: list[float]) -> dict[str, Any]:  # fmt: skip
        return _block(name, origin, [1.0, 1.0, 0.5], cells, nh, initial_velocity=v,
                      initial_angular_velocity=w)  # fmt: skip

    sc = scenario_from_dict({
        "simulation": {"time_step": 0.01, "end_time": 0.6, "output_every": 0},
        "body": [blk("lower", [0.0, 0.0, 0.0], [3, 3, 1], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
                 blk("upper", [0.15, 0.1, 0.55], [2, 2, 1], [0.3, 0.1, -0.5],
                     [0.0, 0.0, 0.5])],
        "contact": [{"nonmortar": "upper.zmin", "mortar": "lower.zmax", "method": method}],
    })  # fmt: skip
    res = simulate(sc)
    assert res.completed, res.message
    h = res.history
    act = h["active_contacts"]
    E = h["total_energy"]
    dE, dL, dJ = _errors(h)
    min_gap = float(np.nanmin(h["min_gap"]))
    print(
        f"\n3D block impact ({method}): {int((act > 0).sum())} contact steps, energy {dE:.2e} "
        f"(tol 1e-8), L {dL:.2e}, J {dJ:.2e} (tol 1e-10), min gap {min_gap:.2e} (tol -1e-8), "
        f"restored {h['impact_energy_restored'].sum():.3e} of E0 = {E[0]:.4f}"
    )
    assert act.max() >= 4 and act[-1] == 0  # impact and release
    assert h["impact_energy_loss"].sum() > 1e-4 * E[0]  # the plain step would lose energy
    assert dE <= 1e-8
    assert dL <= 1e-10 and dJ <= 1e-10
    assert min_gap >= -1e-8
