"""The public path from a scenario to results, shared by the CLI and by scripts."""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path

from emcontact.io.checkpoint import CheckpointError, file_sha256, read_checkpoint
from emcontact.output import RunOutput, locked_folder
from emcontact.scenario.build import build
from emcontact.scenario.load import dump_scenario, load_scenario
from emcontact.scenario.schema import Scenario
from emcontact.simulation import Progress, Results, run

SCENARIO_FILE = "scenario.toml"
"""Name of the resolved scenario a run writes into its output folder (resume reads it)."""


def _output(scenario: Scenario, out: Path) -> RunOutput:
    sol = scenario.solver
    note = (
        f"Newton tolerances: residual {sol.residual_tolerance:.0e}, "
        f"increment {sol.increment_tolerance:.0e}"
    )
    title = f"{scenario.name or 'scenario'} ({scenario.simulation.integrator.value})"
    return RunOutput(out, title=title, tolerance_note=note)


def simulate(
    scenario: Scenario,
    out: str | Path | None = None,
    progress: Callable[[Progress], None] | None = None,
    *,
    checkpoint_every: int = 0,
    catch_interrupt: bool = False,
) -> Results:
    """Build and run a scenario.

    Args:
        scenario: A validated scenario (``load_scenario`` or constructed in code).
        out: Output folder (history.csv, VTU/PVD, plots, resolved scenario.toml); None keeps
            everything in memory.
        progress: Optional callback after every accepted step.
        checkpoint_every: Write a checkpoint into ``out/checkpoint`` every this many steps
            (0: none; needs ``out``). :func:`resume` continues from the last one.
        catch_interrupt: Stop cleanly after the current step on Ctrl-C / SIGTERM (outputs
            flushed, a checkpoint written when ``out`` is given).

    Returns:
        The run's :class:`~emcontact.simulation.Results` (history as arrays).

    Raises:
        OutputLockedError: Another run or resume is writing into ``out``.
    """
    problem = build(scenario)
    if out is None:
        if checkpoint_every:
            raise ValueError("checkpoint_every needs an output folder")
        return run(problem.model, problem.scheme, problem.settings, None, progress,
                   catch_interrupt=catch_interrupt)  # fmt: skip
    out = Path(out)
    with locked_folder(out):
        dump_scenario(scenario, out / SCENARIO_FILE)
        return run(
            problem.model, problem.scheme, problem.settings, _output(scenario, out), progress,
            checkpoint_every=checkpoint_every, scenario_sha256=file_sha256(out / SCENARIO_FILE),
            catch_interrupt=catch_interrupt,
        )  # fmt: skip


def resume(
    run_dir: str | Path,
    progress: Callable[[Progress], None] | None = None,
    *,
    catch_interrupt: bool = False,
) -> Results:
    """Continue a run from the last checkpoint in its output folder.

    The scenario is the folder's ``scenario.toml`` (it must be unchanged since the checkpoint;
    a deleted one is restored from the copy in the checkpoint);
    the run goes on with the same checkpoint cadence. The history rows after the checkpoint
    are those of an uninterrupted run, bit for bit.

    Raises:
        CheckpointError: No checkpoint, a damaged one, a changed ``scenario.toml``, or a model
            that differs from the checkpoint's (a mesh file changed).
        OutputLockedError: Another run or resume is writing into ``run_dir``.
    """
    run_dir = Path(run_dir)
    with locked_folder(run_dir):
        ck = read_checkpoint(run_dir)
        scenario_path = run_dir / SCENARIO_FILE
        if not scenario_path.exists() and ck.scenario_text:  # restore it from the checkpoint
            text = ck.scenario_text.encode("utf-8")
            if hashlib.sha256(text).hexdigest() != ck.scenario_sha256:
                raise CheckpointError("the scenario stored in the checkpoint is damaged")
            scenario_path.write_bytes(text)
        if not scenario_path.is_file():
            raise CheckpointError(f"{scenario_path} is missing")
        if file_sha256(scenario_path) != ck.scenario_sha256:
            raise CheckpointError(f"{scenario_path} has changed since the checkpoint was written")
        scenario = load_scenario(scenario_path)
        problem = build(scenario)
        return run(
            problem.model, problem.scheme, problem.settings, _output(scenario, run_dir), progress,
            checkpoint_every=ck.checkpoint_every, resume_from=ck,
            scenario_sha256=ck.scenario_sha256, catch_interrupt=catch_interrupt,
        )  # fmt: skip


__all__ = ["SCENARIO_FILE", "resume", "simulate"]
