"""Mass matrices: total mass, lumping, and momenta computed with the same matrix."""

from __future__ import annotations

import numpy as np
import pytest

from emcontact.diagnostics.conserved import momenta
from emcontact.scenario.build import build_model
from emcontact.scenario.load import scenario_from_dict


def _ring(mass: str, thickness: float = 1.0):
    return build_model(scenario_from_dict({
        "simulation": {"time_step": 0.1, "end_time": 1.0, "mass": mass},
        "body": [{"name": "r", "thickness": thickness,
                  "mesh": {"generator": "ring", "inner_radius": 1.0, "outer_radius": 2.0,
                           "cells_around": 16, "cells_through": 2},
                  "material": {"model": "neo_hookean", "youngs_modulus": 1.0,
                               "poisson_ratio": 0.3, "density": 3.0},
                  "initial_velocity": [1.0, -2.0]}],
    }))  # fmt: skip


@pytest.mark.parametrize("mass", ["consistent", "lumped"])
def test_total_mass_is_density_times_volume(mass: str) -> None:
    m = _ring(mass, thickness=0.5)
    n = 16
    area = 0.5 * n * np.sin(2 * np.pi / n) * (2.0**2 - 1.0**2)  # polygonal annulus
    ones = np.tile([1.0, 0.0], m.n_nodes)
    assert ones @ (m.mass @ ones) == pytest.approx(3.0 * area * 0.5, rel=1e-13)


def test_lumped_mass_is_row_sum_of_consistent() -> None:
    mc, ml = _ring("consistent").mass, _ring("lumped").mass
    assert np.allclose(np.asarray(mc.sum(axis=1)).ravel(), ml.diagonal(), rtol=1e-14)
    assert ml.nnz == ml.shape[0]


@pytest.mark.parametrize("mass", ["consistent", "lumped"])
def test_rigid_translation_momentum(mass: str) -> None:
    m = _ring(mass, thickness=0.5)
    T, L, J = momenta(m.mass, m.q0, m.v0, 2)
    total = 3.0 * 0.5 * 0.5 * 16 * np.sin(2 * np.pi / 16) * 3.0
    assert np.allclose(L, total * np.array([1.0, -2.0]), rtol=1e-13)
    assert T == pytest.approx(0.5 * total * 5.0, rel=1e-13)
    assert abs(J[0]) < 1e-12  # ring centred at the origin
