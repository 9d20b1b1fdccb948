"""Adaptive steps and failures.

* Adaptive stepping: a step that fails is halved, the step grows back after a run of accepted
  steps, every step size stays within [min, max], and energy and both momenta are conserved
  through an impact whatever the sizes (each accepted step is a full energy-momentum step).
* Failures: a non-finite state, a Newton iteration that does not converge, an active set
  that does not settle: the step is retried with smaller steps down to the minimum, then the
  run stops with a clear message and exit status 1, keeping every output written so far, and
  no unconverged or non-finite step is ever accepted.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from test_checkpoint_resume import _impact_dict

from emcontact.api import resume, simulate
from emcontact.cli.main import main
from emcontact.integrators.base import State
from emcontact.integrators.energy_momentum import EnergyMomentum
from emcontact.io.history import read_history
from emcontact.scenario.load import scenario_from_dict
from emcontact.simulation import Progress

TOL_ENERGY = 1e-8
TOL_MOMENTA = 1e-10


def _adaptive(max_iterations: int, **simulation: object) -> dict:
    options: dict[str, object] = {"adaptive": True, "time_step": 0.02, "max_time_step": 0.04,
                                  "min_time_step": 0.001, **simulation}  # fmt: skip
    d = _impact_dict("mortar", end=1.5, **options)
    d["solver"] = {"max_iterations": max_iterations}
    return d


def _errors(h: dict[str, np.ndarray]) -> tuple[float, float, float]:
    E = h["total_energy"]
    L = np.column_stack([h["linear_momentum_x"], h["linear_momentum_y"]])
    J = h["angular_momentum_z"]
    p_scale = 2 * 0.01 * np.pi * (25 - 16) * 5.0  # sum of m |v|
    return (
        float(np.abs(E - E[0]).max() / E[0]),
        float(np.abs(L - L[0]).max() / p_scale),
        float(np.abs(J - J[0]).max() / abs(J[0])),
    )


def _cut_warnings(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [r.getMessage() for r in caplog.records
            if r.name == "emcontact.simulation" and "cut in half" in r.getMessage()]  # fmt: skip


def test_adaptive_steps_shrink_grow_back_and_conserve_through_impact(
    caplog: pytest.LogCaptureFixture,
) -> None:
    res = simulate(scenario_from_dict(_adaptive(max_iterations=4)))
    assert res.completed, res.message
    h = res.history
    dt, cuts = h["time_step"][1:], h["step_cuts"][1:]
    dE, dL, dJ = _errors(h)
    print(f"\nadaptive impact: {dt.size} steps, dt in [{dt.min():.4g}, {dt.max():.4g}], "
          f"{int(cuts.sum())} halvings; energy {dE:.2e} (tol {TOL_ENERGY:g}), L {dL:.2e}, "
          f"J {dJ:.2e} (tol {TOL_MOMENTA:g})")  # fmt: skip
    assert h["time"][-1] == pytest.approx(1.5, abs=1e-12)
    assert np.all(dt >= 0.001 * (1 - 1e-12)) and np.all(dt <= 0.04 * (1 + 1e-12))
    first_cut = int(np.flatnonzero(cuts > 0)[0])
    assert dt[first_cut] < 0.04  # a halved step ...
    assert dt[first_cut:].max() > dt[first_cut]  # ... after which the step grows back
    assert dt.max() == pytest.approx(0.04)  # it grew beyond the initial 0.02
    assert h["active_contacts"].max() > 0
    assert dE <= TOL_ENERGY and dL <= TOL_MOMENTA and dJ <= TOL_MOMENTA
    assert np.nanmin(h["min_gap"]) >= -1e-8 * 5.0
    warned = _cut_warnings(caplog)  # each halving says why
    assert len(warned) == int(cuts.sum())
    assert all("Newton did not converge in 4 iterations" in w for w in warned)


def test_adaptive_run_resumes_bit_for_bit(tmp_path: Path) -> None:
    scenario = scenario_from_dict(_adaptive(max_iterations=4))
    a, b = tmp_path / "a", tmp_path / "b"
    taken: list[int] = []

    def copy_mid_run(p: Progress) -> None:
        if p.step == 23 and not taken:  # checkpoint of step 20 (after the first cuts)
            shutil.copytree(a, b)
            taken.append(p.step)

    assert simulate(scenario, a, copy_mid_run, checkpoint_every=5).completed
    assert taken
    assert read_history(b / "history.csv")["step_cuts"].sum() > 0
    assert resume(b).completed
    assert (a / "history.csv").read_bytes() == (b / "history.csv").read_bytes()


def test_adaptive_run_stops_at_the_minimum_step(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """With min_time_step = time_step / 4 and 2 Newton iterations allowed, the impact cannot
    be solved: two halvings, then exit 1 with the reason, outputs of the steps before kept."""
    monkeypatch.chdir(tmp_path)
    d = _adaptive(max_iterations=2, min_time_step=0.005)
    (tmp_path / "s.toml").write_text(tomli_w.dumps(d))
    assert main(["run", "s.toml", "--out", "out", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "min_time_step = 5.000e-03" in err and "Newton did not converge" in err
    h = read_history(tmp_path / "out" / "history.csv")
    assert h["time"][-1] > 0.1 and np.all(np.isfinite(h["total_energy"]))
    assert (tmp_path / "out" / "status.txt").read_text().startswith("failed: step from t =")
    assert (tmp_path / "out" / "energy.png").is_file()


def test_non_finite_state_is_never_accepted(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A scheme update that produces NaN velocities after t = 0.3: the step is cut (fixed
    stepping, 4 halvings), every try fails the same way, and the run ends with the reason."""
    finish = EnergyMomentum.finish

    def poisoned(self, state, d, lam, dt, r1):  # type: ignore[no-untyped-def]
        new: State = finish(self, state, d, lam, dt, r1)
        if new.t > 0.3 + 1e-9:
            v = new.v.copy()
            v[3] = np.nan
            return State(new.step, new.t, new.q, v, new.lam, new.a, new.r, None, None, new.v_mean)
        return new

    monkeypatch.setattr(EnergyMomentum, "finish", poisoned)
    res = simulate(scenario_from_dict(_impact_dict("mortar", end=1.0)), tmp_path / "out")
    assert not res.completed
    assert "non-finite v" in res.message and "4 step cuts" in res.message
    h = read_history(tmp_path / "out" / "history.csv")
    assert h["time"][-1] == pytest.approx(0.3)
    assert all(np.all(np.isfinite(h[k])) for k in h if k != "min_gap")
    assert np.all(np.isfinite(res.final_state.v))


def test_active_set_that_does_not_settle_fails_cleanly(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """One active-set solve allowed per step: the impact step cannot settle its active set."""
    d = _impact_dict("mortar", end=1.0)
    d["solver"] = {"max_active_set_iterations": 1, "max_step_cuts": 2}
    res = simulate(scenario_from_dict(d), tmp_path / "out")
    assert not res.completed
    assert "active set did not settle in 1 solves" in res.message
    h = read_history(tmp_path / "out" / "history.csv")
    assert 0.1 < h["time"][-1] < 1.0
    assert (tmp_path / "out" / "status.txt").read_text().startswith("failed:")
    warned = _cut_warnings(caplog)  # the two cuts before the failure, with their reason
    assert len(warned) == 2 and all("active set did not settle" in w for w in warned)
