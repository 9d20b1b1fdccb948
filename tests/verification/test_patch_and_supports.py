"""Patch test (homogeneous deformation on distorted meshes), held supports, static loads and
second-order accuracy of the energy-momentum scheme."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from emcontact.api import simulate
from emcontact.constraints.nodal import NodalConstraint
from emcontact.integrators.energy_momentum import EnergyMomentum
from emcontact.integrators.static import QuasiStatic
from emcontact.mesh import generate
from emcontact.mesh.topology import boundary_facets
from emcontact.scenario.build import build_model
from emcontact.scenario.load import scenario_from_dict
from emcontact.simulation import RunSettings, run
from emcontact.solvers.newton import NewtonOptions
from tests.conftest import bar_2d, relative_drift


def _body(mesh: dict, model: str = "neo_hookean", **extra) -> dict:
    return {"name": "b", "mesh": mesh,
            "material": {"model": model, "youngs_modulus": 10.0, "poisson_ratio": 0.3,
                         "density": 1.0}, **extra}  # fmt: skip


@pytest.mark.parametrize("model", ["neo_hookean", "saint_venant_kirchhoff"])
@pytest.mark.parametrize("dim", [2, 3])
def test_patch_test_distorted_mesh_reproduces_homogeneous_deformation(dim, model, rng) -> None:
    if dim == 2:
        spec = {"generator": "rectangle", "size": [1.0, 1.0], "cells": [3, 3]}
        mesh = generate.rectangle((0, 0), (1, 1), (3, 3))
    else:
        spec = {"generator": "box", "size": [1.0, 1.0, 1.0], "cells": [3, 3, 3]}
        mesh = generate.box((0, 0, 0), (1, 1, 1), (3, 3, 3))
    sc = scenario_from_dict(
        {
            "simulation": {"integrator": "static", "time_step": 0.5, "end_time": 1.0},
            "body": [_body(spec, model)],
        }
    )
    model_ = build_model(sc)
    bnodes = np.unique(boundary_facets(mesh.cells, mesh.cell_type))
    interior = np.setdiff1d(np.arange(mesh.n_nodes), bnodes)
    X = mesh.nodes.copy()
    X[interior] += 0.08 * rng.uniform(-1, 1, (interior.size, dim))  # distort interior nodes
    model_ = build_model(sc)
    model_ = dataclasses.replace(model_, reference=X, q0=X.ravel().copy())
    from emcontact.elements.geometry import cell_geometry

    body = dataclasses.replace(model_.bodies[0], geometry=cell_geometry(mesh.with_nodes(X)))
    A = np.eye(dim) + 0.15 * rng.standard_normal((dim, dim))  # large homogeneous F
    assert np.linalg.det(A) > 0.5
    target = X @ A.T + 0.3
    dofs = (bnodes[:, None] * dim + np.arange(dim)).ravel()
    c = NodalConstraint(dofs, X.ravel()[dofs], (target - X).ravel()[dofs],
                        np.full(dofs.size, 1.0), X.size)  # fmt: skip
    model_ = dataclasses.replace(model_, bodies=(body,), constraints=(c,))
    res = run(model_, QuasiStatic(), RunSettings(0.25, 1.0, 0, NewtonOptions(1e-12, 1e-12)))
    assert res.completed, res.message
    q = res.final_state.q.reshape(-1, dim)
    err = np.abs(q[interior] - target[interior]).max()
    print(f"\npatch test {dim}D {model}: max interior error {err:.2e}")
    assert err < 1e-10


def _cantilever(integrator: str):
    sc = scenario_from_dict({
        "simulation": {"integrator": integrator, "time_step": 0.05, "end_time": 5.0,
                       "output_every": 0},
        "body": [_body({"generator": "rectangle", "size": [5.0, 1.0], "cells": [10, 2]},
                       fixed=["left"])],
    })  # fmt: skip
    model = build_model(sc)
    X = model.reference
    u = np.zeros_like(X)
    u[:, 1] = 0.04 * X[:, 0] ** 2  # bent, released from rest; zero on the held edge
    return sc, dataclasses.replace(model, q0=(X + u).ravel())


def test_held_support_conserves_energy_but_not_linear_momentum() -> None:
    _, model = _cantilever("energy_momentum")
    res = run(model, EnergyMomentum(), RunSettings(0.05, 5.0, 0))
    assert res.completed, res.message
    h = res.history
    E0 = h["total_energy"][0]
    dE = np.abs(h["total_energy"] - E0).max() / E0
    # momentum scale: sqrt(2 m E0)
    p_scale = np.sqrt(2 * 5.0 * E0)
    dLy = np.abs(h["linear_momentum_y"] - h["linear_momentum_y"][0]).max() / p_scale
    print(f"\nheld cantilever: energy drift {dE:.2e} (tol 1e-10); linear momentum changes by "
          f"{dLy:.2f} x sqrt(2 m E0): the support reaction is an external force")  # fmt: skip
    assert h["kinetic_energy"].max() > 0.5 * E0  # it really vibrates
    assert dE <= 1e-10
    assert dLy > 0.1  # not conserved, as expected with a support


def test_static_traction_is_balanced_by_support_reactions() -> None:
    sc = scenario_from_dict({
        "simulation": {"integrator": "static", "time_step": 0.25, "end_time": 1.0},
        "body": [_body({"generator": "rectangle", "size": [4.0, 1.0], "cells": [8, 2]},
                       "saint_venant_kirchhoff", fixed=["left"],
                       traction=[{"facet_set": "right", "traction": [0.5, -0.1],
                                  "ramp_time": 1.0}])],
    })  # fmt: skip
    res = simulate(sc)
    assert res.completed, res.message
    lam = res.final_state.lam.reshape(-1, 2)  # rows: held dofs, node-major
    assert np.allclose(lam.sum(axis=0), [-0.5, 0.1], rtol=1e-9)
    assert res.history["newton_iterations"][1:].max() < 10


def _soft_bar(n: int, T: float = 1.0):
    """A coarse, soft spinning bar whose highest mode is resolved by the steps below (omega_max
    dt < 0.4), so that the errors are in the asymptotic range."""
    return scenario_from_dict({
        "simulation": {"time_step": T / n, "end_time": T, "output_every": 0},
        "body": [{"name": "bar",
                  "mesh": {"generator": "rectangle", "origin": [-5.0, -1.0], "size": [10.0, 2.0],
                           "cells": [4, 1]},
                  "material": {"model": "neo_hookean", "youngs_modulus": 1.0,
                               "poisson_ratio": 0.3, "density": 0.01},
                  "initial_velocity": [1.0, 0.5], "initial_angular_velocity": 0.3}],
    })  # fmt: skip


def test_second_order_convergence_in_time() -> None:
    ref = simulate(_soft_bar(2560)).final_state.q
    ns = np.array([40, 80, 160, 320])
    errs = [np.abs(simulate(_soft_bar(int(n))).final_state.q - ref).max() for n in ns]
    slope = np.polyfit(np.log(1.0 / ns), np.log(errs), 1)[0]
    print(f"\nenergy-momentum: errors {[f'{e:.2e}' for e in errs]}, fitted slope {slope:.3f}")
    assert abs(slope - 2.0) <= 0.2


def test_failed_newton_is_retried_with_halved_steps_and_stays_conservative() -> None:
    res = simulate(bar_2d(dt=0.4, end=4.0, max_iterations=4, max_step_cuts=6))
    h = res.history
    assert res.completed, res.message
    assert h["step_cuts"].max() >= 1
    assert h["time"][-1] == pytest.approx(4.0)
    assert relative_drift(h["total_energy"]) <= 1e-10


def test_unconverged_step_is_never_accepted() -> None:
    res = simulate(bar_2d(dt=0.4, end=4.0, max_iterations=2, max_step_cuts=0))
    assert not res.completed
    assert "Newton did not converge" in res.message
    assert len(res.history["step"]) == 1  # only the initial state
