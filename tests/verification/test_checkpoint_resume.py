"""Checkpoint and resume: a killed or interrupted run, resumed, writes the same history.csv as
an uninterrupted run, bit for bit, for every row after the checkpoint; no row lost or doubled.

The scenario is an oblique impact of two rings (24 cells each) with contact: mortar, and
node-to-segment, whose segment choice carries over from step to step (hysteresis) and so must
be part of the checkpoint.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from emcontact.api import resume, simulate
from emcontact.cli.main import main
from emcontact.integrators import stepper as stepper_module
from emcontact.io.checkpoint import read_checkpoint
from emcontact.scenario.load import load_scenario
from emcontact.simulation import Progress


def _ring(name: str, center: tuple[float, float], v: float, omega: float) -> dict:
    return {
        "name": name,
        "mesh": {"generator": "ring", "center": list(center), "inner_radius": 4.0,
                 "outer_radius": 5.0, "cells_around": 24, "cells_through": 1},
        "material": {"model": "neo_hookean", "youngs_modulus": 100.0, "poisson_ratio": 0.1,
                     "density": 0.01},
        "initial_velocity": [v, 0.0],
        "initial_angular_velocity": omega,
    }  # fmt: skip


def _impact_dict(method: str, end: float = 1.5, **simulation: object) -> dict:
    return {
        "name": "impact",
        "simulation": {"time_step": 0.01, "end_time": end, "output_every": 10, **simulation},
        "body": [_ring("left", (-6.0, 1.5), 5.0, 0.3), _ring("right", (6.0, -1.5), -5.0, 0.0)],
        "contact": [{"nonmortar": "left.outer", "mortar": "right.outer", "method": method}],
    }


def _write(path: Path, data: dict) -> Path:
    path.write_bytes(tomli_w.dumps(data).encode())
    return path


def _rows(path: Path) -> list[str]:
    return path.read_text(encoding="utf-8").splitlines(keepends=True)


@pytest.mark.parametrize("method", ["mortar", "node_to_segment"])
def test_resume_after_a_crash_gives_the_same_history_bit_for_bit(
    tmp_path: Path, method: str
) -> None:
    """A copy of the run folder taken mid-run (checkpoint at step 100, in contact, history
    already past it, plus a cut-off last line) is resumed; its history must equal the
    uninterrupted one."""
    scenario = load_scenario(_write(tmp_path / "impact.toml", _impact_dict(method)))
    a, b = tmp_path / "a", tmp_path / "b"
    taken: list[int] = []

    def copy_mid_run(p: Progress) -> None:
        if p.step == 107 and not taken:  # checkpoint of step 100 on disk, rows up to 107
            shutil.copytree(a, b)
            taken.append(p.step)

    res_a = simulate(scenario, a, copy_mid_run, checkpoint_every=20)
    assert res_a.completed and taken
    with open(b / "history.csv", "a", encoding="utf-8") as fh:
        fh.write("108,1.08,0.01,1.2")  # a row cut off by the kill
    ck = read_checkpoint(b)
    assert (ck.state.step, ck.history_rows) == (100, 101)
    assert ck.state.contact_active is not None and ck.state.contact_active.any()
    assert len(_rows(b / "history.csv")) == 1 + 108 + 1  # header, rows 0..107, partial row

    res_b = resume(b)
    assert res_b.completed, res_b.message
    rows_a, rows_b = _rows(a / "history.csv"), _rows(b / "history.csv")
    assert rows_a == rows_b  # bit for bit, no row lost or duplicated
    assert len(rows_b) == 1 + 151
    h = res_a.history
    for name in h:
        assert np.array_equal(h[name], res_b.history[name], equal_nan=True)
    assert (b / "fields.pvd").read_text() == (a / "fields.pvd").read_text()
    assert (b / "status.txt").read_text() == "completed\n"


def _cli(*args: str, cwd: Path) -> subprocess.Popen[bytes]:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen(
        [sys.executable, "-m", "emcontact", *args],
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )


def _wait_for(predicate, proc: subprocess.Popen[bytes], timeout: float = 120.0) -> None:  # type: ignore[no-untyped-def]
    t0 = time.monotonic()
    while not predicate():
        if proc.poll() is not None:
            _out, err = proc.communicate()
            pytest.fail(f"run ended early ({proc.returncode}): {err.decode()[-2000:]}")
        if time.monotonic() - t0 > timeout:
            proc.kill()
            pytest.fail("timed out waiting for the run")
        time.sleep(0.05)


def _checkpoint_step(folder: Path) -> int:
    path = folder / "checkpoint" / "checkpoint.toml"
    try:
        return int(tomllib.loads(path.read_text())["step"])
    except (OSError, tomllib.TOMLDecodeError, KeyError):
        return -1


def test_sigkill_then_resume_matches_an_uninterrupted_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``emcontact run --checkpoint-every 10`` killed with SIGKILL, then ``emcontact resume``."""
    monkeypatch.chdir(tmp_path)
    _write(tmp_path / "impact.toml", _impact_dict("node_to_segment", end=2.0))
    ref = tmp_path / "ref"
    assert main(["run", "impact.toml", "--out", "ref", "--quiet"]) == 0

    proc = _cli("run", "impact.toml", "--out", "killed", "--checkpoint-every", "10", "--quiet",
                cwd=tmp_path)  # fmt: skip
    killed = tmp_path / "killed"
    _wait_for(lambda: _checkpoint_step(killed) >= 80, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    step = _checkpoint_step(killed)
    assert step < 200  # killed before the end
    assert not (killed / "status.txt").exists()

    done = subprocess.run(
        [sys.executable, "-m", "emcontact", "resume", "killed", "--quiet"],
        cwd=tmp_path, capture_output=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr.decode()
    assert _rows(killed / "history.csv") == _rows(ref / "history.csv")
    print(f"\nSIGKILL after the checkpoint of step {step}; resumed history equals the "
          f"uninterrupted one ({len(_rows(ref / 'history.csv')) - 1} rows)")  # fmt: skip


def test_ctrl_c_stops_cleanly_and_resume_completes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """SIGINT: the current step finishes, outputs are flushed and closed, a checkpoint is
    written, exit status 130; ``resume`` then completes the same history."""
    monkeypatch.chdir(tmp_path)
    _write(tmp_path / "impact.toml", _impact_dict("mortar", end=2.0))
    ref = tmp_path / "ref"
    assert main(["run", "impact.toml", "--out", "ref", "--quiet"]) == 0

    proc = _cli("run", "impact.toml", "--out", "stopped", "--quiet", cwd=tmp_path)
    stopped = tmp_path / "stopped"
    history = stopped / "history.csv"
    _wait_for(lambda: history.is_file() and len(_rows(history)) > 40, proc)
    proc.send_signal(signal.SIGINT)
    _out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err.decode()
    assert b"Traceback" not in err
    assert b"emcontact resume" in err
    rows = _rows(history)
    assert all(r.endswith("\n") for r in rows)  # no cut-off line: flushed and closed
    n = len(rows) - 1
    assert 40 <= n < 201
    assert rows == _rows(ref / "history.csv")[: len(rows)]
    assert (stopped / "status.txt").read_text().startswith("stopped: interrupted")
    for png in ("energy.png", "momentum.png", "contact.png", "snapshots.png"):
        assert (stopped / png).is_file()
    ck = read_checkpoint(stopped)
    assert ck.history_rows == n  # the checkpoint is the last accepted step

    assert main(["resume", str(stopped), "--quiet"]) == 0
    assert _rows(history) == _rows(ref / "history.csv")


def test_resume_refuses_a_changed_scenario_and_a_missing_checkpoint(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    _write(tmp_path / "impact.toml", _impact_dict("mortar", end=0.05))
    out = tmp_path / "run"
    assert main(["run", "impact.toml", "--out", "run", "--quiet", "--checkpoint-every", "2"]) == 0
    capsys.readouterr()
    scenario = out / "scenario.toml"
    scenario.write_text(scenario.read_text().replace("end_time = 0.05", "end_time = 0.07"))
    assert main(["resume", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("emcontact: error: DIR:") and "changed" in err
    assert "Traceback" not in err
    assert main(["resume", str(tmp_path), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "no checkpoint" in err and err.count("\n") == 1
    assert main(["resume", str(tmp_path / "nowhere"), "--quiet"]) == 2
    assert "not a run folder" in capsys.readouterr().err


def test_checkpoint_files_are_data_not_code(tmp_path: Path) -> None:
    """npz read without pickle + TOML; one state file kept; digests recorded."""
    scenario = load_scenario(_write(tmp_path / "impact.toml", _impact_dict("mortar", end=0.1)))
    out = tmp_path / "run"
    assert simulate(scenario, out, checkpoint_every=3).completed
    folder = out / "checkpoint"
    assert sorted(p.name for p in folder.iterdir()) == ["checkpoint.toml", "state_00000009.npz"]
    with np.load(folder / "state_00000009.npz", allow_pickle=False) as data:
        assert all(data[name].dtype != object for name in data.files)
    meta = tomllib.loads((folder / "checkpoint.toml").read_text())
    assert meta["step"] == 9 and meta["history_rows"] == 10 and len(meta["arrays_sha256"]) == 64


# --------------------------------------------------------------------------------------------
# Other schemes, damaged checkpoints, changed inputs, reused folders, locks, late signals
# --------------------------------------------------------------------------------------------


def _copy_mid_run(scenario_data: dict, tmp_path: Path, every: int, at: int) -> tuple[Path, Path]:
    """Run to the end with checkpoints every ``every`` steps; copy the folder at step ``at``."""
    scenario = load_scenario(_write(tmp_path / "s.toml", scenario_data))
    a, b = tmp_path / "a", tmp_path / "b"

    def copy(p: Progress) -> None:
        if p.step == at and not b.exists():
            shutil.copytree(a, b)

    assert simulate(scenario, a, copy, checkpoint_every=every).completed
    assert b.exists()
    return a, b


@pytest.mark.parametrize("integrator", ["hht", "newmark", "midpoint"])
def test_other_schemes_resume_bit_for_bit(tmp_path: Path, integrator: str) -> None:
    """HHT and Newmark carry accelerations (and HHT the force term r) over steps."""
    d = _impact_dict("mortar", end=1.2, integrator=integrator)
    a, b = _copy_mid_run(d, tmp_path, every=25, at=104)
    assert read_checkpoint(b).state.step == 100
    assert resume(b).completed
    assert (a / "history.csv").read_bytes() == (b / "history.csv").read_bytes()


def test_quasi_static_run_resumes_bit_for_bit(tmp_path: Path) -> None:
    from emcontact.scenario.load import read_scenario_dict, scenario_to_dict

    data = scenario_to_dict(load_scenario("patch_test"))
    assert data["simulation"]["integrator"] == "static"
    a, b = _copy_mid_run(data, tmp_path, every=1, at=3)
    assert resume(b).completed
    assert (a / "history.csv").read_bytes() == (b / "history.csv").read_bytes()
    assert read_scenario_dict("patch_test")  # the built-in exists as a file


def _damaged(tmp_path: Path, edit: str) -> tuple[Path, bytes]:
    """A run folder after a kill (checkpoint at step 20, rows to 25) with a damaged TOML."""
    _a, b = _copy_mid_run(_impact_dict("mortar", end=0.3), tmp_path, every=10, at=25)
    toml = b / "checkpoint" / "checkpoint.toml"
    key, value = edit.split("=", 1)
    lines = [f"{key} = {value}" if ln.startswith(f"{key} =") else ln
             for ln in toml.read_text().splitlines()]  # fmt: skip
    toml.write_text("\n".join(lines) + "\n")
    return b, (b / "history.csv").read_bytes()


@pytest.mark.parametrize(
    "edit",
    ["history_rows=1", "history_rows=-3", "nominal_steps=-100", "nominal_steps=7", "work=nan",
     "time=0.55", "step=5", "contact_blocks=99999", 'model_sha256="0"'],
)  # fmt: skip
def test_a_damaged_checkpoint_is_refused_before_anything_changes(
    tmp_path: Path, edit: str, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    b, history = _damaged(tmp_path, edit)
    monkeypatch.chdir(tmp_path)
    assert main(["resume", "b", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("emcontact: error: DIR: cannot resume") and err.count("\n") == 1
    assert (b / "history.csv").read_bytes() == history  # nothing truncated


def test_a_missing_field_file_is_refused_before_the_history_is_cut(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    b, history = _damaged(tmp_path, "format=1")
    (b / "fields_00001.vtu").unlink()
    monkeypatch.chdir(tmp_path)
    assert main(["resume", "b", "--quiet"]) == 2
    assert "fields_00001.vtu" in capsys.readouterr().err
    assert (b / "history.csv").read_bytes() == history


def test_a_changed_mesh_file_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The scenario names a mesh file; scaling its nodes after the checkpoint must be seen."""
    import meshio

    from emcontact.mesh import generate
    from emcontact.mesh.io import write_mesh

    monkeypatch.chdir(tmp_path)
    write_mesh(tmp_path / "ring.msh", generate.ring(4.0, 5.0, 24, 1, center=(6.0, -1.5)))
    d = _impact_dict("mortar", end=0.3)
    d["body"][1]["mesh"] = {"generator": "file", "path": "ring.msh", "dim": 2}
    _copy_mid_run(d, tmp_path, every=10, at=25)
    m = meshio.read(tmp_path / "ring.msh")
    m.points *= 1.01
    meshio.write(tmp_path / "ring.msh", m, file_format="gmsh22", binary=False)
    assert main(["resume", "b", "--quiet"]) == 2
    assert "differs from the checkpoint" in capsys.readouterr().err


def test_a_reused_folder_loses_the_old_status_plots_and_checkpoint_at_start(
    tmp_path: Path,
) -> None:
    scenario = load_scenario(_write(tmp_path / "s.toml", _impact_dict("mortar", end=0.2)))
    out = tmp_path / "out"
    assert simulate(scenario, out, checkpoint_every=5).completed
    assert (out / "status.txt").is_file() and (out / "checkpoint").is_dir()
    seen: list[bool] = []

    def look(p: Progress) -> None:
        if p.step == 3:
            stale = ("status.txt", "energy.png", "contact.png", "checkpoint")
            seen.append(any((out / name).exists() for name in stale))

    assert simulate(scenario, out, look).completed
    assert seen == [False]


def test_two_runs_cannot_share_a_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from emcontact.output import locked_folder

    monkeypatch.chdir(tmp_path)
    _write(tmp_path / "s.toml", _impact_dict("mortar", end=0.05))
    with locked_folder(tmp_path / "busy"):  # another run holds the folder
        assert main(["run", "s.toml", "--out", "busy", "--quiet"]) == 2
        assert "in use by another emcontact run" in capsys.readouterr().err
    assert main(["run", "s.toml", "--out", "busy", "--quiet"]) == 0


def test_a_signal_during_the_final_plots_lets_them_finish(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The signal guard stays up through the plots: a first Ctrl-C there does not cut them."""
    import emcontact.output as output_module

    plot = output_module.plot_energies

    def interrupted_plot(*args, **kwargs):  # type: ignore[no-untyped-def]
        os.kill(os.getpid(), signal.SIGINT)
        return plot(*args, **kwargs)

    monkeypatch.setattr(output_module, "plot_energies", interrupted_plot)
    scenario = load_scenario(_write(tmp_path / "s.toml", _impact_dict("mortar", end=0.05)))
    res = simulate(scenario, tmp_path / "out", catch_interrupt=True)
    assert res.completed
    for name in ("status.txt", "energy.png", "momentum.png", "contact.png"):
        assert (tmp_path / "out" / name).is_file()


def test_the_checkpoint_carries_the_scenario(tmp_path: Path) -> None:
    """A deleted scenario.toml is restored from the checkpoint's copy, checked by its digest."""
    a, b = _copy_mid_run(_impact_dict("mortar", end=0.3), tmp_path, every=10, at=25)
    meta = tomllib.loads((b / "checkpoint" / "checkpoint.toml").read_text())
    assert meta["scenario"] == (b / "scenario.toml").read_text()
    (b / "scenario.toml").unlink()
    assert resume(b).completed
    assert (a / "history.csv").read_bytes() == (b / "history.csv").read_bytes()
    assert (a / "scenario.toml").read_bytes() == (b / "scenario.toml").read_bytes()


def test_resume_reuses_the_same_factorisation_bit_for_bit(tmp_path: Path) -> None:
    """After the impact the rings fly apart vibrating: those steps start from the last
    factorisation of the Newton matrix. The checkpoint keeps it (with the matrix it factorised),
    so the resumed steps solve with the same factors and the history is the same bit for bit."""
    a, b = _copy_mid_run(_impact_dict("mortar", end=1.8), tmp_path, every=20, at=144)
    ck = read_checkpoint(b)
    assert ck.state.step == 140
    assert ck.state.contact_active is not None and not ck.state.contact_active.any()
    assert ck.reuse_factorisation is not None and ck.solver_factor is not None
    assert (
        ck.solver_analysis is not None and ck.solver_factor.shape == ck.solver_analysis.data.shape
    )
    assert resume(b).completed
    assert (a / "history.csv").read_bytes() == (b / "history.csv").read_bytes()
    # with reuse switched off nothing of the kind is kept
    d = _impact_dict("mortar", end=1.55)
    d["solver"] = {"reuse_factorisation": False}
    (tmp_path / "off").mkdir()
    a2, b2 = _copy_mid_run(d, tmp_path / "off", every=20, at=141)
    ck2 = read_checkpoint(b2)
    assert ck2.reuse_factorisation is None and ck2.solver_factor is None
    assert resume(b2).completed
    assert (a2 / "history.csv").read_bytes() == (b2 / "history.csv").read_bytes()


@pytest.mark.parametrize("rows_in_factor", [False, True])
def test_tori_resumed_in_contact_repeat_the_run_bit_for_bit(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, rows_in_factor: bool
) -> None:
    """3D mortar contact (coarse tori): the checkpoint carries the held factorisation (the
    symmetric matrix without the contact rows, which come through the borders, or the matrix
    with its contact rows) with its multiplier scale, and the kept second derivatives of the
    pairs; a run resumed in the contact phase repeats the uninterrupted one bit for bit."""
    monkeypatch.setattr(stepper_module, "FACTOR_CONTACT_ROWS", rows_in_factor)
    overrides = [
        "body[0].mesh.cells_major=26", "body[0].mesh.cells_minor=10",
        "body[1].mesh.cells_major=26", "body[1].mesh.cells_minor=10",
        "simulation.end_time=1.5", "simulation.output_every=0",
    ]  # fmt: skip
    scenario = load_scenario("tori", overrides=overrides)
    a, b = tmp_path / "a", tmp_path / "b"
    taken: list[int] = []

    def copy_mid_run(p: Progress) -> None:
        if p.step == 121 and not taken:  # checkpoint of step 120 (in contact) on disk
            shutil.copytree(a, b)
            taken.append(p.step)

    res_a = simulate(scenario, a, copy_mid_run, checkpoint_every=4)
    assert res_a.completed and taken
    ck = read_checkpoint(b)
    assert ck.state.step == 120
    assert ck.state.contact_active is not None and ck.state.contact_active.any()
    assert ck.reuse_factorisation is not None and len(ck.reuse_factorisation) == 3
    assert ck.reuse_rows is not None and ck.solver_analysis is not None
    n_rows = int(ck.reuse_rows.sum())
    assert (n_rows > 0) == rows_in_factor  # a matrix with its contact rows, or without
    assert ck.solver_analysis.shape[0] == ck.state.q.size + n_rows
    assert ck.contact_memory[0]["hessian_keys"].size > 0
    res_b = resume(b)
    assert res_b.completed, res_b.message
    assert (res_a.history["active_contacts"][121:] > 0).sum() >= 5  # contact goes on after it
    assert _rows(a / "history.csv") == _rows(b / "history.csv")
    for name in res_a.history:
        assert np.array_equal(res_a.history[name], res_b.history[name], equal_nan=True)
