"""The adaptive-step keys of [simulation]: validation and what they become in RunSettings."""

from __future__ import annotations

from typing import Any

import pytest

from emcontact.errors import ScenarioError
from emcontact.integrators.step_control import AdaptiveStepping, StepControl
from emcontact.scenario.build import run_settings
from emcontact.scenario.load import load_scenario, scenario_from_dict, scenario_to_dict


def _with(**simulation: Any) -> dict[str, Any]:
    d = scenario_to_dict(load_scenario("free_flight_2d"))
    d["simulation"].update(simulation)
    return d


@pytest.mark.parametrize(
    ("simulation", "key", "text"),
    [
        ({"adaptive": "yes"}, "simulation.adaptive", "expected true or false"),
        ({"min_time_step": 0.02}, "simulation.min_time_step", "x <= time_step = 0.01"),
        ({"min_time_step": -1.0}, "simulation.min_time_step", "0 <= x"),
        ({"max_time_step": 0.005}, "simulation.max_time_step", "must be 0 or >= time_step"),
        ({"max_time_step": float("nan")}, "simulation.max_time_step", "finite"),
        ({"step_growth": 1.0}, "simulation.step_growth", "1 < x <= 4"),
        ({"grow_after": 0}, "simulation.grow_after", "1 <= x <= 1000"),
        ({"grow_after": 2.5}, "simulation.grow_after", "expected an integer"),
    ],
)
def test_bad_adaptive_keys_name_the_key(simulation: dict[str, Any], key: str, text: str) -> None:
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(_with(**simulation))
    assert err.value.key == key
    assert text in str(err.value)


def test_adaptive_defaults_follow_the_step_and_the_cut_bound() -> None:
    s = scenario_from_dict(_with(adaptive=True))
    rule = run_settings(s).adaptive
    assert rule == AdaptiveStepping(min_step=0.01 / 2**4, max_step=0.01, growth=1.5, grow_after=4)
    assert run_settings(scenario_from_dict(_with())).adaptive is None
    s = scenario_from_dict(_with(adaptive=True, min_time_step=0.001, max_time_step=0.1))
    rule = run_settings(s).adaptive
    assert rule is not None and (rule.min_step, rule.max_step) == (0.001, 0.1)


def test_step_control_halves_grows_and_lands_on_the_end() -> None:
    rule = AdaptiveStepping(min_step=0.01, max_step=0.08, growth=2.0, grow_after=2)
    c = StepControl(0.04)
    c = c.failed(0.04, rule)
    assert c is not None and (c.step, c.cuts) == (0.02, 1)
    c = c.accepted(rule)
    assert (c.step, c.successes, c.cuts) == (0.02, 1, 0)
    c = c.accepted(rule)
    assert (c.step, c.successes) == (0.04, 0)  # grown after 2 accepted steps
    for _ in range(4):
        c = c.accepted(rule)
    assert c.step == 0.08  # capped at max_step
    assert StepControl(0.01).failed(0.01, rule) is None  # below min_step: give up
    assert c.next_step(0.95, 1.0, rule) == pytest.approx(0.05)  # lands on the end
    # 0.04 would leave 0.005 < min_step behind: take the whole remainder instead
    assert StepControl(0.04).next_step(0.0, 0.045, rule) == pytest.approx(0.045)
    # ... or, when that is longer than max_step, two equal halves
    assert c.next_step(0.0, 0.085, rule) == pytest.approx(0.0425)


def test_factor_precision_key_is_checked_and_passed_to_the_run() -> None:
    d = scenario_to_dict(load_scenario("free_flight_2d"))
    assert d["solver"]["factor_precision"] == "auto"  # the default
    d["solver"]["factor_precision"] = "half"
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(d)
    assert err.value.key == "solver.factor_precision"
    assert "'half'" in str(err.value)
    d["solver"]["factor_precision"] = "single"
    assert run_settings(scenario_from_dict(d)).factor_precision == "single"


def test_reproducible_key_is_a_boolean_passed_to_the_run() -> None:
    d = scenario_to_dict(load_scenario("free_flight_2d"))
    assert d["solver"]["reproducible"] is False  # the default
    d["solver"]["reproducible"] = 1
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(d)
    assert err.value.key == "solver.reproducible"
    assert "expected true or false" in str(err.value)
    d["solver"]["reproducible"] = True
    assert run_settings(scenario_from_dict(d)).reproducible is True


def test_reuse_factorisation_key_is_a_boolean_passed_to_newton() -> None:
    d = scenario_to_dict(load_scenario("free_flight_2d"))
    assert d["solver"]["reuse_factorisation"] is True  # the default
    d["solver"]["reuse_factorisation"] = "no"
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(d)
    assert err.value.key == "solver.reuse_factorisation"
    assert "expected true or false" in str(err.value)
    d["solver"]["reuse_factorisation"] = False
    assert run_settings(scenario_from_dict(d)).newton.reuse_factorisation is False
