"""Dynamic contact: persistent contact conserves energy and momenta exactly; impacts lose
exactly the reported energy with the plain step and none with the energy-consistent update;
no penetration at any accepted step.

Tolerances (printed): persistent contact energy <= 1e-10, momenta <= 1e-12 (relative);
impact energy <= 1e-8 relative (energy-consistent), momenta <= 1e-10 relative to m |v|,
min_gap >= -1e-8 R, with Newton tolerances 1e-10.
"""

from __future__ import annotations

import numpy as np
import pytest

from emcontact.api import simulate
from emcontact.scenario.load import scenario_from_dict

METHODS = ["mortar", "node_to_segment"]


def _ring(name, center, r_in, r_out, n, v, omega=0.0, through=1, model="saint_venant_kirchhoff"):
    rho = 0.01
    return {
        "name": name,
        "mesh": {"generator": "ring", "center": list(center), "inner_radius": r_in,
                 "outer_radius": r_out, "cells_around": n, "cells_through": through},
        "material": {"model": model, "youngs_modulus": 100.0, "poisson_ratio": 0.1,
                     "density": rho},
        "initial_velocity": list(v),
        "initial_angular_velocity": omega,
    }  # fmt: skip


def _impact(method: str, impact: str, end: float = 1.5):
    return scenario_from_dict({
        "simulation": {"time_step": 0.01, "end_time": end, "output_every": 0},
        "body": [_ring("left", (-6.0, 1.5), 4.0, 5.0, 24, (5.0, 0.0)),
                 _ring("right", (6.0, -1.5), 4.0, 5.0, 24, (-5.0, 0.0))],
        "contact": [{"nonmortar": "left.outer", "mortar": "right.outer", "method": method,
                     "impact": impact}],
    })  # fmt: skip


def _momentum_errors(h):
    L = np.column_stack([h["linear_momentum_x"], h["linear_momentum_y"]])
    J = h["angular_momentum_z"]
    return L, J


@pytest.mark.parametrize("method", METHODS)
def test_impact_energy_consistent_conserves_everything(method: str) -> None:
    res = simulate(_impact(method, "energy_consistent"))
    assert res.completed, res.message
    h = res.history
    act = h["active_contacts"]
    assert act.max() >= 1 and act[-1] == 0  # impact and release both happen
    E = h["total_energy"]
    dE = np.abs(E - E[0]).max() / E[0]
    L, J = _momentum_errors(h)
    p_scale = 2 * 0.01 * np.pi * (25 - 16) * 5.0  # sum of m |v|
    dL = np.abs(L - L[0]).max() / p_scale
    dJ = np.abs(J - J[0]).max() / abs(J[0])
    min_gap = np.nanmin(h["min_gap"])
    print(f"\n{method} energy-consistent impact: energy {dE:.2e} (tol 1e-8), L {dL:.2e}, "
          f"J {dJ:.2e} (tol 1e-10), min gap {min_gap:.2e} (tol -5e-8), "
          f"restored {h['impact_energy_restored'].sum():.4e}")  # fmt: skip
    assert h["impact_energy_loss"].sum() > 1e-3 * E[0]  # the plain step would lose energy here
    assert dE <= 1e-8
    assert dL <= 1e-10 and dJ <= 1e-10
    assert min_gap >= -1e-8 * 5.0
    assert np.ptp(h["strain_energy"]) > 0.1 * E[0]  # a real, deforming impact


@pytest.mark.parametrize("method", METHODS)
def test_impact_plain_loses_exactly_the_reported_energy(method: str) -> None:
    res = simulate(_impact(method, "plain"))
    assert res.completed, res.message
    h = res.history
    E = h["total_energy"]
    drop = E[0] - E
    reported = np.cumsum(h["impact_energy_loss"])
    err = np.abs(drop - reported).max() / E[0]
    L, J = _momentum_errors(h)
    p_scale = 2 * 0.01 * np.pi * (25 - 16) * 5.0
    print(f"\n{method} plain impact: energy lost {drop[-1] / E[0]:.3%}, "
          f"bookkeeping error {err:.2e}, largest one-step gain "
          f"{np.diff(E).max() / E[0]:.2e}")  # fmt: skip
    assert reported[-1] > 1e-3 * E[0]
    assert err <= 1e-10
    assert np.abs(L - L[0]).max() / p_scale <= 1e-10
    assert np.abs(J - J[0]).max() / abs(J[0]) <= 1e-10
    assert np.nanmin(h["min_gap"]) >= -1e-8 * 5.0
    if method == "mortar":
        # one constraint function for the whole run: energy can only be lost, never gained
        assert np.diff(E).max() <= 1e-12 * E[0]


def test_persistent_contact_conserves_energy_and_momenta() -> None:
    """A spinning ring inside a ring (matching surfaces, touching at rest): the centrifugal
    action presses it outward on the whole circumference, so contact never releases."""
    sc = scenario_from_dict({
        "simulation": {"time_step": 0.05, "end_time": 10.0, "output_every": 0},
        "body": [
            _ring("outer", (0.0, 0.0), 4.0, 5.0, 32, (1.0, 0.5), 0.0, 2, model="neo_hookean"),
            _ring("inner", (0.0, 0.0), 3.0, 4.0, 32, (1.0, 0.5), 3.0, 2, model="neo_hookean"),
        ],
        "contact": [{"nonmortar": "inner.outer", "mortar": "outer.inner"}],
    })  # fmt: skip
    res = simulate(sc)
    assert res.completed, res.message
    h = res.history
    assert np.all(h["active_contacts"][1:] == 32)  # every node in contact at every step
    E = h["total_energy"]
    dE = np.abs(E - E[0]).max() / E[0]
    L, J = _momentum_errors(h)
    dL = np.abs(L - L[0]).max() / np.abs(L[0]).max()
    dJ = np.abs(J - J[0]).max() / abs(J[0])
    print(f"\npersistent contact, 200 steps: energy {dE:.2e} (tol 1e-10), L {dL:.2e}, "
          f"J {dJ:.2e} (tol 1e-12)")  # fmt: skip
    assert np.ptp(h["strain_energy"]) > 0.01 * E[0]  # it vibrates
    assert dE <= 1e-10
    assert dL <= 1e-12 and dJ <= 1e-12


def test_impact_on_a_held_base_keeps_the_support_still_and_the_energy() -> None:
    """The energy-consistent update must not move held dofs (it solves with the supports)."""
    sc = scenario_from_dict({
        "simulation": {"time_step": 0.01, "end_time": 0.6, "output_every": 0},
        "body": [
            {"name": "block", "mesh": {"generator": "rectangle", "origin": [0.1, 1.05],
                                       "size": [0.8, 0.5], "cells": [4, 2]},
             "material": {"model": "neo_hookean", "youngs_modulus": 100.0,
                          "poisson_ratio": 0.3, "density": 1.0},
             "initial_velocity": [0.0, -1.0]},
            {"name": "base", "mesh": {"generator": "rectangle", "size": [1.0, 1.0],
                                      "cells": [3, 2]},
             "material": {"model": "neo_hookean", "youngs_modulus": 100.0,
                          "poisson_ratio": 0.3, "density": 1.0},
             "fixed": ["bottom"]},
        ],
        "contact": [{"nonmortar": "block.bottom", "mortar": "base.top"}],
    })  # fmt: skip
    from emcontact.scenario.build import build
    from emcontact.simulation import run

    problem = build(sc)
    res = run(problem.model, problem.scheme, problem.settings)
    assert res.completed, res.message
    h = res.history
    assert h["impact_energy_restored"].sum() > 0  # an impact happened and was treated
    held = problem.model.constraints[0].dofs
    assert np.abs(res.final_state.v[held]).max() == 0.0
    E = h["total_energy"]
    dE = np.abs(E - E[0]).max() / E[0]
    print(f"\nimpact on a held base: energy {dE:.2e} (tol 1e-8), held dofs at rest")
    assert dE <= 1e-8


def test_prescribed_motion_keeps_its_rate_and_balances_the_work() -> None:
    sc = scenario_from_dict({
        "simulation": {"time_step": 0.01, "end_time": 0.5, "output_every": 0},
        "body": [{"name": "bar", "mesh": {"generator": "rectangle", "size": [4.0, 1.0],
                                          "cells": [8, 2]},
                  "material": {"model": "neo_hookean", "youngs_modulus": 100.0,
                               "poisson_ratio": 0.3, "density": 1.0},
                  "fixed": ["left"],
                  "prescribed": [{"node_set": "right", "displacement": [0.5, 0.0],
                                  "ramp_time": 0.2}]}],
    })  # fmt: skip
    from emcontact.scenario.build import build
    from emcontact.simulation import run

    problem = build(sc)
    res = run(problem.model, problem.scheme, problem.settings)
    assert res.completed, res.message
    h = res.history
    c = problem.model.constraints[0]
    moving = c.dofs[c.displacement != 0.0]
    assert np.abs(res.final_state.v[moving]).max() == 0.0  # at rest after the ramp, no flip
    balance = h["total_energy"] - h["external_work"]
    err = np.abs(balance - balance[0]).max() / np.abs(h["total_energy"]).max()
    print(f"\nprescribed motion: energy balance E - W {err:.2e} (tol 1e-10)")
    assert err <= 1e-10


@pytest.mark.parametrize("method", METHODS)
def test_impact_driven_by_a_running_prescribed_motion_balances_energy_and_work(
    method: str,
) -> None:
    """A block pushed at constant rate (its left edge prescribed) hits a free block while the
    ramp runs: the impact kick must use the kinetic-energy rate v.Mu along its direction, not
    v.w, which differs where prescribed nodes move (the v.w version errs by 3e-4 / 7e-4)."""
    mat = {"model": "neo_hookean", "youngs_modulus": 100.0, "poisson_ratio": 0.3, "density": 1.0}
    sc = scenario_from_dict({
        "simulation": {"time_step": 0.01, "end_time": 0.6, "output_every": 0},
        "body": [{"name": "pusher", "material": mat,
                  "mesh": {"generator": "rectangle", "size": [2.0, 1.0], "cells": [4, 2]},
                  "prescribed": [{"node_set": "left", "displacement": [1.5, 0.0],
                                  "ramp_time": 0.6}]},
                 {"name": "target", "material": mat,
                  "mesh": {"generator": "rectangle", "origin": [2.3, -0.25], "size": [2.0, 1.5],
                           "cells": [5, 3]}}],
        "contact": [{"nonmortar": "pusher.right", "mortar": "target.left", "method": method}],
    })  # fmt: skip
    res = simulate(sc)
    assert res.completed, res.message
    h = res.history
    balance = h["total_energy"] - h["external_work"]
    err = np.abs(balance - balance[0]).max() / np.abs(h["total_energy"]).max()
    restored = h["impact_energy_restored"].sum()
    print(f"\n{method} impact during a ramp: E - W balance {err:.2e} (tol 1e-8), restored "
          f"{restored:.4f} of loss {h['impact_energy_loss'].sum():.4f}, "
          f"min gap {np.nanmin(h['min_gap']):.1e}")  # fmt: skip
    assert h["active_contacts"].max() > 0 and restored > 0.1 * h["total_energy"][-1]
    assert err <= 1e-8
    assert np.nanmin(h["min_gap"]) >= -1e-8
