"""The public path from a scenario to results, shared by the CLI and by scripts."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from emcontact.output import RunOutput
from emcontact.scenario.build import build
from emcontact.scenario.load import dump_scenario
from emcontact.scenario.schema import Scenario
from emcontact.simulation import Progress, Results, run


def simulate(
    scenario: Scenario,
    out: str | Path | None = None,
    progress: Callable[[Progress], None] | None = None,
) -> Results:
    """Build and run a scenario.

    Args:
        scenario: A validated scenario (``load_scenario`` or constructed in code).
        out: Output folder (history.csv, VTU/PVD, plots, resolved scenario.toml); None keeps
            everything in memory.
        progress: Optional callback after every accepted step.

    Returns:
        The run's :class:`~emcontact.simulation.Results` (history as arrays).
    """
    problem = build(scenario)
    output = None
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        dump_scenario(scenario, out / "scenario.toml")
        sol = scenario.solver
        note = (
            f"Newton tolerances: residual {sol.residual_tolerance:.0e}, "
            f"increment {sol.increment_tolerance:.0e}"
        )
        title = f"{scenario.name or 'scenario'} ({scenario.simulation.integrator.value})"
        output = RunOutput(out, title=title, tolerance_note=note)
    return run(problem.model, problem.scheme, problem.settings, output, progress)


__all__ = ["simulate"]
