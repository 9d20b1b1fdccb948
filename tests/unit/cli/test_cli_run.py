"""The command line end to end: list, validate, a small run and its files, a killed run, a
run that fails part-way, and the Python API giving the same history as the CLI."""

from __future__ import annotations

import contextlib
import io
import math
import os
import re
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import meshio
import numpy as np
import pytest

from emcontact.api import simulate
from emcontact.cli.main import main
from emcontact.io.history import read_history
from emcontact.scenario.build import run_settings
from emcontact.scenario.builtin import list_builtin
from emcontact.scenario.load import load_scenario

DATA = Path(__file__).parent / "data"

SMALL = ["simulation.end_time=0.2", "simulation.output_every=5"]
SMALL_ARGS = [arg for o in SMALL for arg in ("--set", o)]
N_SMALL_STEPS = 20  # end_time 0.2 / time_step 0.01 (the built-in runs to 2.0: 200 steps)

REQUIRED_COLUMNS = (
    "step",
    "time",
    "kinetic_energy",
    "strain_energy",
    "total_energy",
    "linear_momentum_x",
    "linear_momentum_y",
    "angular_momentum_z",
    "newton_iterations",
    "residual_norm",
)
PLOTS = ("energy.png", "momentum.png", "newton.png")


def emcontact(*args: str, cwd: Path, **kw: object) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "emcontact", *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=os.environ.copy(),
        **kw,  # type: ignore[arg-type]
    )


@dataclass(frozen=True)
class CliRun:
    status: int
    stdout: str
    stderr: str
    out: Path


def run_cli(argv: list[str], out: Path) -> CliRun:
    """``main(argv)`` in this process, in the folder above ``out``, stdout and stderr captured.

    (The output folder must lie inside the working folder.)
    """
    stdout, stderr = io.StringIO(), io.StringIO()
    with (
        contextlib.chdir(out.parent),
        contextlib.redirect_stdout(stdout),
        contextlib.redirect_stderr(stderr),
    ):
        status = main(argv)
    return CliRun(status, stdout.getvalue(), stderr.getvalue(), out)


def complete_rows(path: Path) -> list[str]:
    """Data lines of a history file that end with a line break (header excluded)."""
    text = path.read_text(encoding="utf-8") if path.exists() else ""
    lines = text.split("\n")[:-1]  # the piece after the last line break is incomplete
    return lines[1:]


def pvd_entries(path: Path) -> list[tuple[float, str]]:
    root = ET.parse(path).getroot()
    return [(float(d.get("timestep", "nan")), d.get("file", "")) for d in root.iter("DataSet")]


def is_png(path: Path) -> bool:
    return path.is_file() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# --------------------------------------------------------------------------------------------
# list and validate (real processes)
# --------------------------------------------------------------------------------------------


def test_list_and_validate_exit_statuses(tmp_path: Path) -> None:
    listing = emcontact("list", cwd=tmp_path)
    validate = emcontact("validate", "free_flight_2d", cwd=tmp_path)
    out, err = listing.communicate(timeout=120)
    assert listing.returncode == 0, err
    assert err == ""
    lines = out.splitlines()
    builtins = list_builtin()
    assert {"free_flight_2d", "free_flight_3d"} <= {name for name, _ in builtins}
    assert len(lines) == len(builtins)
    for (name, description), line in zip(builtins, lines, strict=True):
        assert description, f"built-in {name} has no description"
        assert line.split(maxsplit=1) == [name, description]

    out, err = validate.communicate(timeout=120)
    assert validate.returncode == 0, err
    assert "Traceback" not in err
    assert out.startswith("free_flight_2d: valid")
    assert "1 bodies, 33 nodes, 20 cells" in out
    assert not (tmp_path / "results").exists()


# --------------------------------------------------------------------------------------------
# A small run and the files it writes
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_run(tmp_path_factory: pytest.TempPathFactory) -> CliRun:
    out = tmp_path_factory.mktemp("small") / "out"
    return run_cli(["run", "free_flight_2d", *SMALL_ARGS, "--out", str(out), "--quiet"], out)


def test_small_run_exits_0(small_run: CliRun) -> None:
    assert small_run.status == 0, small_run.stderr
    assert small_run.stderr == ""
    assert f"{N_SMALL_STEPS} steps to t = 0.2" in small_run.stdout
    names = {p.name for p in small_run.out.iterdir()}
    expected = {"history.csv", "fields.pvd", "scenario.toml", "status.txt", *PLOTS}
    assert expected <= names
    assert (small_run.out / "status.txt").read_text(encoding="utf-8").strip() == "completed"
    for name in PLOTS:
        assert is_png(small_run.out / name), name


def test_small_run_history(small_run: CliRun) -> None:
    path = small_run.out / "history.csv"
    header = path.read_text(encoding="utf-8").splitlines()[0].split(",")
    for column in REQUIRED_COLUMNS:
        assert column in header
    h = read_history(path)
    assert list(h) == header
    # --set simulation.end_time=0.2 took effect: 20 steps of 0.01 instead of 200.
    assert len(h["step"]) == N_SMALL_STEPS + 1 == len(complete_rows(path))
    np.testing.assert_array_equal(h["step"], np.arange(N_SMALL_STEPS + 1))
    np.testing.assert_allclose(h["time"], 0.01 * np.arange(N_SMALL_STEPS + 1), atol=1e-12)
    for name, values in h.items():
        assert np.all(np.isfinite(values)), name
    assert h["newton_iterations"][0] == 0
    assert np.all(h["newton_iterations"][1:] >= 1)
    e = h["total_energy"]
    assert np.max(np.abs(e - e[0])) <= 1e-8 * abs(e[0])


def test_small_run_fields(small_run: CliRun) -> None:
    entries = pvd_entries(small_run.out / "fields.pvd")
    # --set simulation.output_every=5 took effect: frames at steps 0, 5, 10, 15, 20.
    np.testing.assert_allclose([t for t, _ in entries], [0.0, 0.05, 0.1, 0.15, 0.2], atol=1e-12)
    files = [small_run.out / f for _, f in entries]
    assert [f.name for f in files] == [f"fields_{k:05d}.vtu" for k in range(5)]
    assert sorted(small_run.out.glob("fields_*.vtu")) == files

    first, last = meshio.read(files[0]), meshio.read(files[-1])
    for m in (first, last):
        assert m.points.shape[0] == 33
        assert sum(len(block.data) for block in m.cells) == 20
        assert {"displacement", "velocity"} <= set(m.point_data)
        assert {"cauchy_stress", "von_mises"} <= set(m.cell_data)
        for name in ("cauchy_stress", "von_mises"):
            values = np.concatenate([np.asarray(b) for b in m.cell_data[name]])
            assert values.shape[0] == 20
            assert np.all(np.isfinite(values))
        for name in ("displacement", "velocity"):
            values = np.asarray(m.point_data[name])
            assert values.shape[0] == 33
            assert np.all(np.isfinite(values))

    # t = 0: no displacement or stress; the velocity is the throw [1.0, 0.5] plus the spin
    # 2.0 about the centre of mass (the origin): v = (1 - 2 y, 0.5 + 2 x).
    x, y = first.points[:, 0], first.points[:, 1]
    v0 = np.asarray(first.point_data["velocity"])
    np.testing.assert_allclose(v0[:, 0], 1.0 - 2.0 * y, atol=1e-12)
    np.testing.assert_allclose(v0[:, 1], 0.5 + 2.0 * x, atol=1e-12)
    np.testing.assert_allclose(np.asarray(first.point_data["displacement"]), 0.0, atol=1e-14)
    np.testing.assert_allclose(np.concatenate(first.cell_data["von_mises"]), 0.0, atol=1e-12)
    # t = 0.2: the bar has moved and the spin has stretched it.
    u = np.asarray(last.point_data["displacement"])
    assert np.max(np.abs(u)) > 0.1
    assert np.max(np.concatenate(last.cell_data["von_mises"])) > 0.0


def test_small_run_scenario_toml_reproduces_the_settings(small_run: CliRun) -> None:
    written = small_run.out / "scenario.toml"
    reloaded = load_scenario(written)
    requested = load_scenario("free_flight_2d", SMALL)
    assert reloaded == requested
    assert run_settings(reloaded) == run_settings(requested)
    assert reloaded.simulation.end_time == 0.2
    assert reloaded.simulation.output_every == 5
    again = run_cli(["validate", str(written)], small_run.out)
    assert again.status == 0, again.stderr
    assert "valid" in again.stdout


def test_api_matches_cli_history(small_run: CliRun) -> None:
    """``emcontact.api.simulate`` in memory gives the history the CLI wrote, to round-off."""
    res = simulate(load_scenario("free_flight_2d", SMALL))
    assert res.completed
    assert res.output_dir is None
    csv = read_history(small_run.out / "history.csv")
    assert list(res.history) == list(csv)
    for name, values in csv.items():
        api = res.history[name]
        assert api.shape == values.shape, name
        scale = max(1.0, float(np.max(np.abs(values))))
        np.testing.assert_allclose(api, values, rtol=1e-12, atol=1e-12 * scale, err_msg=name)


# --------------------------------------------------------------------------------------------
# A run killed with SIGKILL keeps a readable history
# --------------------------------------------------------------------------------------------


def test_killed_run_keeps_a_readable_history(tmp_path: Path) -> None:
    out = tmp_path / "out"
    history = out / "history.csv"
    proc = emcontact(
        "run", "free_flight_2d", "--set", "simulation.end_time=1000", "--out", str(out),
        "--quiet", cwd=tmp_path,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120.0
        while len(complete_rows(history)) < 20:
            if proc.poll() is not None:
                pytest.fail(f"the run ended by itself (status {proc.returncode}):\n"
                            f"{proc.communicate()[1]}")  # fmt: skip
            if time.monotonic() > deadline:
                pytest.fail("history.csv did not reach 20 rows within 120 s")
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
        proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL

    h = read_history(history)
    rows = complete_rows(history)
    n = len(h["step"])
    assert n >= 20
    assert n == len(rows)  # every complete line is read back; at most a cut-off tail is dropped
    np.testing.assert_array_equal(h["step"], np.arange(n))
    np.testing.assert_allclose(h["time"], 0.01 * np.arange(n), rtol=1e-12, atol=1e-12)
    for name in REQUIRED_COLUMNS:
        assert name in h
    for name, values in h.items():
        assert values.shape == (n,), name
        assert np.all(np.isfinite(values)), name
    status = out / "status.txt"
    assert not status.exists() or status.read_text(encoding="utf-8").strip() != "completed"


# --------------------------------------------------------------------------------------------
# A run that fails part-way
# --------------------------------------------------------------------------------------------


def check_failed_run(r: CliRun, reason: str) -> dict[str, np.ndarray]:
    assert r.status == 1, r.stderr
    assert "Traceback" not in r.stderr
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("emcontact: run failed:"), lines[0]
    assert reason in lines[0]
    status = (r.out / "status.txt").read_text(encoding="utf-8").strip()
    assert status.startswith("failed:"), status
    assert reason in status
    assert status.removeprefix("failed:").strip() in lines[0]
    for name in PLOTS:
        assert is_png(r.out / name), name
    assert (r.out / "scenario.toml").is_file()

    h = read_history(r.out / "history.csv")
    n = len(h["step"])
    assert n == len(complete_rows(r.out / "history.csv"))
    np.testing.assert_array_equal(h["step"], np.arange(n))
    for name, values in h.items():
        assert np.all(np.isfinite(values)), name
    assert f"{n - 1} steps to t = {h['time'][-1]:.6g}" in r.stdout
    return h


def test_run_failing_part_way_keeps_its_outputs(tmp_path: Path) -> None:
    out = tmp_path / "out"
    r = run_cli(["run", str(DATA / "crush.toml"), "--out", str(out), "--quiet"], out)
    h = check_failed_run(r, "inverted element")
    n = len(h["step"])
    assert n >= 4  # several steps were accepted before the failure
    assert np.all(np.diff(h["time"]) > 0.0)
    assert h["time"][-1] < 1.0
    assert np.any(h["step_cuts"] > 0)  # rows of halved steps are kept too
    status = (out / "status.txt").read_text(encoding="utf-8")
    m = re.search(r"step from t = ([0-9.eE+-]+)", status)
    assert m is not None, status
    t_fail = float(m.group(1))
    assert h["time"][-1] - 1e-6 <= t_fail < h["time"][-1] + 0.05
    # the last accepted state is also the last frame of the field series
    entries = pvd_entries(out / "fields.pvd")
    assert math.isclose(entries[-1][0], h["time"][-1], rel_tol=0.0, abs_tol=1e-12)
    assert all((out / f).is_file() for _, f in entries)


def test_run_failing_at_the_first_step(tmp_path: Path) -> None:
    """One Newton iteration and no step cuts: the first step fails, row 0 is kept."""
    out = tmp_path / "out"
    argv = [
        "run", "free_flight_2d", "--set", "solver.max_iterations=1",
        "--set", "solver.max_step_cuts=0", "--out", str(out), "--quiet",
    ]  # fmt: skip
    r = run_cli(argv, out)
    h = check_failed_run(r, "step from t = 0 failed after 0 step cuts")
    np.testing.assert_array_equal(h["step"], [0.0])
