import copy
from pathlib import Path
from typing import Any

import pytest

from emcontact.errors import ScenarioError
from emcontact.scenario.load import (
    apply_override,
    apply_overrides,
    load_scenario,
    parse_override_value,
    scenario_from_dict,
)
from emcontact.scenario.schema import IntegratorKind


def raw() -> dict[str, Any]:
    material = {
        "model": "neo_hookean",
        "youngs_modulus": 100.0,
        "poisson_ratio": 0.3,
        "density": 0.01,
    }
    return {
        "simulation": {"time_step": 0.01, "end_time": 1.0},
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
                "material": dict(material),
            },
            {
                "name": "bar-2",
                "mesh": {"generator": "rectangle", "size": [10.0, 2.0], "cells": [10, 2]},
                "material": dict(material),
                "prescribed": [{"node_set": "left", "displacement": [0.0, 0.0]}],
            },
        ],
    }


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("0.005", 0.005),
        ("1e-3", 1e-3),
        ("3", 3),
        ("true", True),
        ("[1.0, 0.0]", [1.0, 0.0]),
        ('"midpoint"', "midpoint"),
        ("midpoint", "midpoint"),
        ("{ a = 1 }", {"a": 1}),
        ("", ""),
        ("1\nx = 2", "1\nx = 2"),
    ],
)
def test_parse_override_value(text: str, value: Any) -> None:
    assert parse_override_value(text) == value


def test_simple_override() -> None:
    s = scenario_from_dict(apply_overrides(raw(), ["simulation.time_step=0.005"]))
    assert s.simulation.time_step == 0.005


def test_indexed_override() -> None:
    s = scenario_from_dict(apply_overrides(raw(), ["body[0].material.density=1e-3"]))
    assert s.bodies[0].material.density == 1e-3
    assert s.bodies[1].material.density == 0.01


def test_override_by_body_name() -> None:
    s = scenario_from_dict(
        apply_overrides(
            raw(),
            [
                "body.ring.initial_velocity=[1.0, 0.0]",
                "body.bar-2.initial_angular_velocity = 0.5",
                "body.bar-2.prescribed[0].ramp_time=2",
            ],
        )
    )
    assert s.bodies[0].initial_velocity == (1.0, 0.0)
    assert s.bodies[1].initial_angular_velocity == (0.5,)
    assert s.bodies[1].prescribed[0].ramp_time == 2.0


def test_override_list_element_and_string_fallback() -> None:
    s = scenario_from_dict(
        apply_overrides(raw(), ["body[1].mesh.size[0]=12", "simulation.integrator=midpoint"])
    )
    assert s.bodies[1].mesh.size == (12.0, 2.0)  # type: ignore[union-attr]
    assert s.simulation.integrator is IntegratorKind.MIDPOINT


def test_override_creates_missing_table() -> None:
    s = scenario_from_dict(apply_overrides(raw(), ["solver.max_iterations=50"]))
    assert s.solver.max_iterations == 50


def test_overrides_apply_in_order_and_do_not_touch_input() -> None:
    data = raw()
    before = copy.deepcopy(data)
    out = apply_overrides(data, ["simulation.end_time=3", "simulation.end_time=4"])
    assert out["simulation"]["end_time"] == 4
    assert data == before


def test_override_value_still_validated() -> None:
    data = apply_overrides(raw(), ["body.ring.material.poisson_ratio=0.5"])
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data)
    assert info.value.key == "body[0].material.poisson_ratio"


def test_override_typo_still_caught() -> None:
    data = apply_overrides(raw(), ["simulation.time_stp=0.1"])
    with pytest.raises(ScenarioError, match="did you mean 'time_step'"):
        scenario_from_dict(data)


@pytest.mark.parametrize(
    ("override", "key", "fragment"),
    [
        ("simulation.time_step", "--set simulation.time_step", "KEY=VALUE"),
        ("=3", "--set ", "empty KEY"),
        ("simulation..time_step=1", "--set simulation..time_step", "bad key segment"),
        ("simulation.time step=1", "--set simulation.time step", "bad key segment"),
        ("body[5].name=x", "--set body[5].name", "no item [5]"),
        ("body.rnig.thickness=2", "--set body.rnig.thickness", "did you mean 'ring'?"),
        ("body.ring=2", "--set body.ring", "whole table"),
        (
            "body[0].prescribed[0].ramp_time=1",
            "--set body[0].prescribed[0].ramp_time",
            "does not exist",
        ),
        ("simulation.time_step.x=1", "--set simulation.time_step.x", "not a table"),
        ("simulation[0]=1", "--set simulation[0]", "not a list"),
        (
            "body[1].prescribed[3].ramp_time=1",
            "--set body[1].prescribed[3].ramp_time",
            "has 1 item(s)",
        ),
    ],
)
def test_bad_overrides(override: str, key: str, fragment: str) -> None:
    data = raw()
    with pytest.raises(ScenarioError) as info:
        apply_override(data, override)
    assert info.value.key.rstrip() == key.rstrip()
    assert fragment in str(info.value)


def test_load_scenario_with_overrides(tmp_path: Path) -> None:
    s = load_scenario(
        "free_flight_2d",
        ["simulation.time_step=0.005", "body.bar.material.density=2e-3"],
    )
    assert s.simulation.time_step == 0.005
    assert s.bodies[0].material.density == 2e-3
    assert s.name == "free_flight_2d"
    assert load_scenario("free_flight_2d").simulation.time_step == 0.01


def test_load_scenario_bad_override_key() -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario("free_flight_2d", ["body[3].thickness=2"])
    assert info.value.key == "--set body[3].thickness"
