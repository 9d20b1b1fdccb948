"""Shared helpers: small scenarios built in code."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from emcontact.scenario.build import build_model
from emcontact.scenario.load import scenario_from_dict
from emcontact.scenario.schema import Scenario


def bar_2d(
    integrator: str = "energy_momentum",
    model: str = "neo_hookean",
    dt: float = 0.05,
    end: float = 10.0,
    **solver: Any,
) -> Scenario:
    """A 10 x 2 bar of 10 x 2 quads, spinning and translating (free flight)."""
    return scenario_from_dict(
        {
            "simulation": {"integrator": integrator, "time_step": dt, "end_time": end,
                           "output_every": 0},
            "solver": solver,
            "body": [{
                "name": "bar",
                "mesh": {"generator": "rectangle", "origin": [-5.0, -1.0], "size": [10.0, 2.0],
                         "cells": [10, 2]},
                "material": {"model": model, "youngs_modulus": 100.0, "poisson_ratio": 0.3,
                             "density": 0.001},
                "initial_velocity": [1.0, 0.5],
                "initial_angular_velocity": 2.0,
            }],
        }
    )  # fmt: skip


def block_3d(
    integrator: str = "energy_momentum",
    model: str = "neo_hookean",
    dt: float = 0.05,
    end: float = 10.0,
    **solver: Any,
) -> Scenario:
    """A 4 x 1 x 1 block of 4 x 2 x 2 hexes, tumbling about a tilted axis (free flight)."""
    return scenario_from_dict(
        {
            "simulation": {"integrator": integrator, "time_step": dt, "end_time": end,
                           "output_every": 0},
            "solver": solver,
            "body": [{
                "name": "block",
                "mesh": {"generator": "box", "origin": [-2.0, -0.5, -0.5], "size": [4.0, 1.0, 1.0],
                         "cells": [4, 2, 2]},
                "material": {"model": model, "youngs_modulus": 10.0, "poisson_ratio": 0.3,
                             "density": 0.001},
                "initial_velocity": [1.0, 0.5, -0.25],
                "initial_angular_velocity": [0.5, 0.8, 4.0],
            }],
        }
    )  # fmt: skip


def block_model(dim: int, material: str, cells: list[int]) -> Any:
    """The model of one 2 x 1 (x 1) block of ``cells`` quad4 or hex8 cells, E = 10, nu = 0.3."""
    if dim == 2:
        mesh = {"generator": "rectangle", "origin": [0.0, 0.0], "size": [2.0, 1.0], "cells": cells}
    else:
        mesh = {"generator": "box", "origin": [0.0, 0.0, 0.0], "size": [2.0, 1.0, 1.0],
                "cells": cells}  # fmt: skip
    sc = scenario_from_dict({
        "simulation": {"time_step": 0.1, "end_time": 1.0},
        "body": [{"name": "b", "mesh": mesh,
                  "material": {"model": material, "youngs_modulus": 10.0, "poisson_ratio": 0.3,
                               "density": 1.0}}],
    })  # fmt: skip
    return build_model(sc)


def relative_drift(values: np.ndarray) -> float:
    """max |x_n - x_0| / max(|x_0|, tiny), for one history column or a (n, k) stack."""
    v = np.atleast_2d(np.asarray(values).T).T if np.ndim(values) == 1 else np.asarray(values)
    ref = max(float(np.abs(v[0]).max()), 1e-300)
    return float(np.abs(v - v[0]).max() / ref)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)
