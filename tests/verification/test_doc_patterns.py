"""The scenario patterns of docs/examples.md ("Further scenario patterns") run as written and
give the numbers the page states: the TOML blocks are taken from the page itself, so the page
and the test cannot drift apart."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from emcontact.cli.main import main
from emcontact.io import read_history

PAGE = Path(__file__).resolve().parents[2] / "docs" / "examples.md"


def _patterns() -> dict[str, str]:
    """Section title -> the TOML block of that section, for the "Further scenario patterns"."""
    text = PAGE.read_text(encoding="utf-8")
    part = text.split("## Further scenario patterns", 1)[1].split("\n## ", 1)[0]
    out = {}
    for section in re.split(r"\n### ", part)[1:]:
        title = section.splitlines()[0].strip()
        block = re.search(r"```toml\n(.*?)```", section, re.S)
        if block:
            out[title] = block.group(1)
    return out


PATTERNS = _patterns()


def _balance_drift(h: dict[str, np.ndarray]) -> float:
    """max |E - W - E_0| / |E_0| (the CLI's summary figure)."""
    b = h["total_energy"] - h["external_work"]
    return float(np.abs(b - b[0]).max() / abs(b[0]))


def _run(tmp_path: Path, title_start: str, *extra: str) -> tuple[int, dict[str, np.ndarray]]:
    (title,) = [t for t in PATTERNS if t.startswith(title_start)]
    (tmp_path / "pattern.toml").write_text(PATTERNS[title], encoding="utf-8")
    out = "out" + "".join(c for c in "_".join(extra) if c.isalnum())
    status = main(["run", "pattern.toml", "--out", out, "--quiet", *extra])
    return status, read_history(tmp_path / out / "history.csv")


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)


def test_the_page_has_the_four_patterns() -> None:
    assert len(PATTERNS) == 4, sorted(PATTERNS)


def test_held_bar_balances_energy_and_work(tmp_path: Path) -> None:
    status, h = _run(tmp_path, "A held bar")
    assert status == 0
    drift = _balance_drift(h)
    print(f"\nheld bar: |E - W - E0| / |E0| = {drift:.2e} (tol 1e-8)")
    assert np.ptp(h["external_work"]) > 0.0  # the loads and the motion do work
    assert drift <= 1e-8


def test_cantilever_bends_quasi_statically(tmp_path: Path) -> None:
    status, h = _run(tmp_path, "Quasi-static bending")
    assert status == 0
    assert h["step"].size == 11 and np.all(h["kinetic_energy"][1:] == 0.0)
    assert np.all(np.diff(h["strain_energy"]) > 0.0)  # the load grows every step


@pytest.mark.parametrize("method", ["mortar", "node_to_segment"])
def test_block_drop_conserves_energy_through_impact(tmp_path: Path, method: str) -> None:
    status, h = _run(tmp_path, "A block dropped", "--set", f"contact[0].method={method}")
    assert status == 0
    active = h["time"][h["active_contacts"] > 0]
    drift = _balance_drift(h)
    loss = float(h["impact_energy_loss"].sum())
    print(f"\nblock drop ({method}): contact at t = {active}, energy {drift:.2e} (tol 1e-8), "
          f"loss {loss / h['total_energy'][0]:.0%} of E0 restored")  # fmt: skip
    assert active.size >= 1 and active[0] == pytest.approx(0.03)
    assert drift <= 1e-8
    assert h["impact_energy_restored"].sum() == pytest.approx(loss, rel=1e-10)
    if method == "mortar":
        assert np.allclose(active, [0.03, 0.04])
        assert loss / h["total_energy"][0] == pytest.approx(0.56, abs=0.01)


def test_block_drop_plain_loses_exactly_the_reported_energy(tmp_path: Path) -> None:
    status, h = _run(tmp_path, "A block dropped", "--set", "contact[0].impact=plain")
    assert status == 0
    E = h["total_energy"]
    loss = h["impact_energy_loss"].sum()
    assert (E[0] - E[-1]) / E[0] == pytest.approx(0.56, abs=0.01)
    assert E[0] - E[-1] == pytest.approx(loss, rel=1e-8)


def test_crush_fails_part_way_with_the_reason(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status, h = _run(tmp_path, "A run that fails")
    assert status == 1
    err = capsys.readouterr().err
    assert "step from t = 0.325 failed after 1 step cuts" in err and "inverted element" in err
    assert h["step"].size - 1 == 7
