"""Command line: ``emcontact run | resume | validate | list``.

Bad input ends with one message naming the key and the value, exit status 2 and nothing
written; a run that fails mid-way keeps its outputs, says why, and exits with status 1; a run
stopped by Ctrl-C (or SIGTERM) finishes its current step, flushes its outputs, writes a
checkpoint and exits with status 130 (``emcontact resume DIR`` continues it).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from emcontact.api import resume, simulate
from emcontact.errors import CheckpointError, EmcontactError, ScenarioError
from emcontact.output import OutputLockedError
from emcontact.scenario.build import build
from emcontact.scenario.builtin import list_builtin
from emcontact.scenario.load import load_scenario
from emcontact.simulation import Progress, Results


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        self.exit(2, f"emcontact: error: {message}\n")


def _non_negative_int(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0 (got {text!r})") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0 (got {text!r})")
    return n


def _parser() -> argparse.ArgumentParser:
    p = _ArgumentParser(prog="emcontact", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a scenario (TOML file or built-in name)")
    r.add_argument("scenario", help="TOML scenario file, or the name of a built-in scenario")
    r.add_argument(
        "--out", type=Path, default=None,
        help="output folder inside the working folder (default results/NAME)",
    )  # fmt: skip
    r.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
        help="override one scenario value (repeatable)",
    )  # fmt: skip
    r.add_argument("--quiet", action="store_true", help="no progress line")
    r.add_argument(
        "--checkpoint-every", type=_non_negative_int, default=0, metavar="N",
        help="write a checkpoint every N steps (0: only when interrupted)",
    )  # fmt: skip
    c = sub.add_parser("resume", help="continue a run from the checkpoint in its output folder")
    c.add_argument("directory", type=Path, help="the run's output folder")
    c.add_argument("--quiet", action="store_true", help="no progress line")
    v = sub.add_parser("validate", help="check a scenario without running it")
    v.add_argument("scenario", help="TOML scenario file, or the name of a built-in scenario")
    v.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
        help="override one scenario value (repeatable)",
    )  # fmt: skip
    sub.add_parser("list", help="list the built-in scenarios")
    return p


class _ProgressLine:
    """Prints one updating progress line on stderr once a run takes longer than 2 s."""

    def __init__(self) -> None:
        self._last = 0.0
        self.shown = False

    def __call__(self, p: Progress) -> None:
        if p.elapsed < 2.0 or p.elapsed - self._last < 0.5:
            return
        self._last = p.elapsed
        self.shown = True
        sys.stderr.write(
            f"\rstep {p.step}  t = {p.time:.4g}/{p.end_time:.4g}  newton {p.newton_iterations}"
            f"  energy drift {p.energy_drift:+.2e}  ({p.elapsed:.0f} s)   "
        )
        sys.stderr.flush()


def _cmd_list() -> int:
    for name, desc in list_builtin():
        print(f"{name:24s} {desc}")
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario, args.overrides)
    problem = build(scenario)
    m = problem.model
    print(
        f"{args.scenario}: valid ({len(m.bodies)} bodies, {m.n_nodes} nodes, "
        f"{sum(b.mesh.n_cells for b in m.bodies)} cells, {m.n_constraint_rows} constraint rows, "
        f"integrator {scenario.simulation.integrator.value})"
    )
    return 0


def _output_folder(given: Path | None, name: str) -> Path:
    """The output folder, ``--out`` or else ``results/NAME``, checked before anything is written.

    Raises:
        ScenarioError: Key ``--out`` (``name`` for the default folder) when the folder does not
            lie inside the working folder after resolving symlinks (the working folder itself
            counts as inside), or exists and is not a folder.
    """
    out = given if given is not None else Path("results") / (name or "run")
    key = "--out" if given is not None else "name"
    got = f"got {str(out)!r}"
    try:
        cwd = Path.cwd().resolve()
        resolved = out.resolve()
        taken = out.exists() and not out.is_dir()
    except (OSError, RuntimeError) as err:  # name too long, symlink loop
        reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        raise ScenarioError(key, f"cannot use this output folder: {reason} ({got})") from None
    if not resolved.is_relative_to(cwd):
        via = "" if resolved == out else f", which resolves to {str(resolved)!r}"
        hint = "" if given is not None else "; give --out DIR or a plain scenario name"
        inside = f"the output folder must lie inside the working folder {str(cwd)!r}"
        raise ScenarioError(key, f"{inside}{hint} ({got}{via})")
    if taken:
        raise ScenarioError(key, f"exists and is not a folder ({got})")
    return out


def _one_line(text: str) -> str:
    """``text`` with line breaks and other control characters escaped: one line on stderr."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _cmd_run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario, args.overrides)
    build(scenario)  # every input error surfaces here, before anything is written
    out = _output_folder(args.out, scenario.name)
    progress = None if args.quiet else _ProgressLine()
    t0 = time.perf_counter()
    try:
        res = simulate(
            scenario, out, progress, checkpoint_every=args.checkpoint_every, catch_interrupt=True
        )
    except OutputLockedError as exc:
        raise ScenarioError("--out", str(exc)) from None
    return _report(res, out, t0, progress)


def _cmd_resume(args: argparse.Namespace) -> int:
    out: Path = args.directory
    if not out.is_dir():
        raise ScenarioError("DIR", f"not a run folder (got {str(out)!r})")
    try:
        _output_folder(out, "")
    except ScenarioError as exc:
        raise ScenarioError("DIR", exc.message) from None
    progress = None if args.quiet else _ProgressLine()
    t0 = time.perf_counter()
    try:
        res = resume(out, progress, catch_interrupt=True)
    except (CheckpointError, OutputLockedError) as exc:
        raise ScenarioError("DIR", f"cannot resume {str(out)!r}: {exc}") from None
    return _report(res, out, t0, progress)


def _report(res: Results, out: Path, t0: float, progress: _ProgressLine | None) -> int:
    """Summary line; exit status 0 (completed), 1 (failed) or 130 (interrupted)."""
    if progress is not None and progress.shown:
        sys.stderr.write("\n")
    h = res.history
    e0 = h["total_energy"][0]
    drift = (h["total_energy"] - h["external_work"] - e0) / (abs(e0) or 1.0)
    print(
        f"{len(h['step']) - 1} steps to t = {h['time'][-1]:.6g} "
        f"in {time.perf_counter() - t0:.2f} s; "
        f"max |relative energy drift| {abs(drift).max():.3e}; outputs in {out}"
    )
    if res.interrupted:
        print(
            f"emcontact: {res.message}; outputs flushed and a checkpoint written in {out} "
            f"(continue with: emcontact resume {out})",
            file=sys.stderr,
        )
        return 130
    if not res.completed:
        print(
            f"emcontact: run failed: {res.message} (outputs so far kept in {out})", file=sys.stderr
        )
        return 1
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "list":
            return _cmd_list()
        if args.command == "validate":
            return _cmd_validate(args)
        if args.command == "resume":
            return _cmd_resume(args)
        return _cmd_run(args)
    except ScenarioError as exc:
        print(f"emcontact: error: {_one_line(str(exc))}", file=sys.stderr)
        return 2
    except EmcontactError as exc:
        print(f"emcontact: run failed: {exc}", file=sys.stderr)
        return 1
    except MemoryError:
        print("emcontact: run failed: out of memory (outputs written so far are kept)",
              file=sys.stderr)  # fmt: skip
        return 1
    except KeyboardInterrupt:
        print("emcontact: interrupted; outputs written so far are kept", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
