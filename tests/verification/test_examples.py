"""Every built-in scenario runs through the command line at a coarse size and checks a number.

docs/examples.md describes each example; the test ``test_example_<name>`` below is its CI
check. ``COARSE`` holds the ``--set`` overrides of each coarse run (none where the example is
small already), and ``test_every_builtin_has_an_example_check`` fails when a built-in is
added without an entry there and a ``test_example_<name>``.

Longer runs of the same scenarios live elsewhere: the full ``rings`` run in test_rings.py, the
coarse ``tori`` to t = 1.6 in test_contact_3d.py, the patch test with both surface choices and
Hertz on a graded mesh in test_contact_static.py.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import meshio
import numpy as np
import pytest

from emcontact.cli.main import main
from emcontact.io import read_history
from emcontact.scenario.builtin import list_builtin
from emcontact.scenario.load import load_scenario
from emcontact.scenario.schema import RectangleMeshSpec
from tests.conftest import relative_drift

_TORI_CELLS = (
    "body[0].mesh.cells_major=16", "body[0].mesh.cells_minor=8",
    "body[1].mesh.cells_major=16", "body[1].mesh.cells_minor=8",
)  # fmt: skip

COARSE: dict[str, tuple[str, ...]] = {
    "free_flight_2d": (),
    "free_flight_3d": (),
    "hertz": (),
    "patch_test": (),
    # through the first contacts (from t ~ 6.3) instead of to t = 20
    "rings": ("simulation.end_time=8", "simulation.output_every=0"),
    # 16 x 8 x 1 cells per torus instead of 104 x 30 x 1, through the first impact (t ~ 1.27)
    "tori": (*_TORI_CELLS, "simulation.end_time=1.35", "simulation.output_every=0"),
    "tori_free_flight": _TORI_CELLS,
}

History = dict[str, np.ndarray]


def _run(name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[Path, History]:
    """``emcontact run NAME --out out --quiet --set ...`` (COARSE) in ``tmp_path``."""
    monkeypatch.chdir(tmp_path)  # the output folder must lie inside the working folder
    argv = ["run", name, "--out", "out", "--quiet"]
    for override in COARSE[name]:
        argv += ["--set", override]
    assert main(argv) == 0
    out = tmp_path / "out"
    assert (out / "status.txt").read_text(encoding="utf-8") == "completed\n"
    return out, read_history(out / "history.csv")


def _momenta(h: History, dim: int) -> tuple[np.ndarray, np.ndarray]:
    lin = np.column_stack([h[f"linear_momentum_{a}"] for a in "xyz"[:dim]])
    ang = (
        h["angular_momentum_z"][:, None]
        if dim == 2
        else np.column_stack([h[f"angular_momentum_{a}"] for a in "xyz"])
    )
    return lin, ang


def _last_frame(out: Path) -> meshio.Mesh:
    return meshio.read(sorted(out.glob("fields_*.vtu"))[-1])


def _hertz_compare() -> ModuleType:
    """examples/hertz_compare.py, imported as a module."""
    path = Path(__file__).resolve().parents[2] / "examples" / "hertz_compare.py"
    spec = importlib.util.spec_from_file_location("hertz_compare", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def _free_flight(name: str, dim: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _, h = _run(name, tmp_path, monkeypatch)
    lin, ang = _momenta(h, dim)
    dE, dL, dJ = relative_drift(h["total_energy"]), relative_drift(lin), relative_drift(ang)
    stretch = np.ptp(h["strain_energy"]) / h["total_energy"][0]
    print(f"\n{name}: {len(h['step']) - 1} steps: energy {dE:.2e} (tol 1e-10), L {dL:.2e}, "
          f"J {dJ:.2e} (tol 1e-12); strain energy varies by {stretch:.2e} of E0")  # fmt: skip
    assert stretch > 1e-5  # the body deforms: not a rigid motion
    assert dE <= 1e-10
    assert dL <= 1e-12 and dJ <= 1e-12


def test_example_free_flight_2d(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _free_flight("free_flight_2d", 2, tmp_path, monkeypatch)


def test_example_free_flight_3d(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _free_flight("free_flight_3d", 3, tmp_path, monkeypatch)


def test_example_rings(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _, h = _run("rings", tmp_path, monkeypatch)
    t, active = h["time"], h["active_contacts"]
    lin, ang = _momenta(h, 2)
    m_v = 2 * 0.001 * np.pi * (42.0**2 - 41.0**2) * 10.0  # |momentum| of one ring
    dE = relative_drift(h["total_energy"])
    dJ = relative_drift(ang)
    dL = float(np.abs(lin - lin[0]).max() / m_v)
    gap = float(np.nanmin(h["min_gap"]))
    loss, restored = h["impact_energy_loss"].sum(), h["impact_energy_restored"].sum()
    first = float(t[active > 0][0])
    print(f"\nrings to t = 8: first contact t = {first:.2f}, {int((active > 0).sum())} contact "
          f"steps; energy {dE:.2e} (tol 1e-8), J {dJ:.2e}, L {dL:.2e} (tol 1e-10), min gap "
          f"{gap:.2e}; impact loss {loss:.4e} restored {restored:.4e} "
          f"(E0 = {h['total_energy'][0]:.4e})")  # fmt: skip
    assert 6.0 <= first <= 6.6
    assert (active > 0).sum() >= 20
    assert abs(ang[0, 0]) > 0.1 * 14.0 * m_v  # oblique: the angular momentum is far from zero
    assert dE <= 1e-8
    assert dJ <= 1e-10 and dL <= 1e-10
    assert gap >= -1e-8 * 42.0
    assert loss > 0.01 * h["total_energy"][0]  # a plain step would lose energy at impact ...
    assert abs(restored - loss) <= 1e-10 * h["total_energy"][0]  # ... the update gives it back


def test_example_tori(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _, h = _run("tori", tmp_path, monkeypatch)
    active = h["active_contacts"]
    lin, ang = _momenta(h, 3)
    dE, dL, dJ = relative_drift(h["total_energy"]), relative_drift(lin), relative_drift(ang)
    gap = float(np.nanmin(h["min_gap"]))
    loss, restored = h["impact_energy_loss"].sum(), h["impact_energy_restored"].sum()
    print(f"\ncoarse tori to t = 1.35: first contact t = {h['time'][active > 0][0]:.2f}, "
          f"{int((active > 0).sum())} contact steps; energy {dE:.2e} (tol 1e-8), L {dL:.2e}, "
          f"J {dJ:.2e} (tol 1e-10), min gap {gap:.2e}, impact energy restored "
          f"{restored:.3e} (E0 = {h['total_energy'][0]:.4e})")  # fmt: skip
    assert (active > 0).sum() >= 2  # the tori do collide
    assert np.all(np.abs(ang[0]) > 1e-2 * np.abs(ang[0]).max())  # J far from zero in x, y, z
    assert dE <= 1e-8
    assert dL <= 1e-10 and dJ <= 1e-10
    assert gap >= -1e-8 * 24.0
    assert loss > 0.0
    assert abs(restored - loss) <= 1e-10 * h["total_energy"][0]


def test_example_tori_free_flight(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _, h = _run("tori_free_flight", tmp_path, monkeypatch)
    lin, ang = _momenta(h, 3)
    dE, dL, dJ = relative_drift(h["total_energy"]), relative_drift(lin), relative_drift(ang)
    strain = float(np.abs(h["strain_energy"]).max() / h["total_energy"][0])
    print(f"\ncoarse tori_free_flight: energy {dE:.2e} (tol 1e-10), L {dL:.2e}, J {dJ:.2e} "
          f"(tol 1e-12); max strain energy {strain:.2e} of E0 (rigid translation)")  # fmt: skip
    assert dE <= 1e-10
    assert dL <= 1e-12 and dJ <= 1e-12
    assert strain <= 1e-12  # the exact motion is a rigid translation of the left torus


def _patch_pressure(out: Path) -> float:
    """|sigma_22| of the homogeneous state of the run's patch test (SVK, nu = 0)."""
    s = load_scenario(out / "scenario.toml")
    lower, upper = s.body("lower"), s.body("upper")
    assert isinstance(lower.mesh, RectangleMeshSpec) and isinstance(upper.mesh, RectangleMeshSpec)
    assert lower.material == upper.material and lower.material.poisson_ratio == 0.0
    height = lower.mesh.size[1] + upper.mesh.size[1]
    e = -upper.prescribed[0].displacement[1] / height
    return (1.0 - e) * lower.material.youngs_modulus * (1.0 - (1.0 - e) ** 2) / 2.0


def test_example_patch_test(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out, _ = _run("patch_test", tmp_path, monkeypatch)
    frame = _last_frame(out)
    on = np.isfinite(frame.point_data["contact_gap"])  # the nonmortar nodes
    p = frame.point_data["contact_pressure"][on]
    gap = frame.point_data["contact_gap"][on]
    exact = _patch_pressure(out)
    err = float(np.abs(p - exact).max() / exact)
    spread = float(np.ptp(p) / exact)
    print(f"\npatch_test: {p.size} nonmortar nodes, p = {p.mean():.12g} (exact {exact:.12g}): "
          f"max |p - exact| / exact {err:.2e}, spread {spread:.2e} (tol 1e-8), "
          f"max |gap| {np.abs(gap).max():.1e}")  # fmt: skip
    assert np.all(frame.point_data["contact_active"][on] == 1.0)
    assert err <= 1e-8
    assert spread <= 1e-8
    assert np.abs(gap).max() <= 1e-12


def test_example_hertz(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out, _ = _run("hertz", tmp_path, monkeypatch)
    r = _hertz_compare().compare(out)
    da = r.half_width / r.hertz_half_width - 1.0
    dp = r.peak_pressure / r.hertz_peak_pressure - 1.0
    print(f"\nhertz: P = {r.load:.6g}, {r.loaded_nodes} loaded nodes, a = {r.half_width:.5f} vs "
          f"Hertz {r.hertz_half_width:.5f} ({da:+.2%}), p_max = {r.peak_pressure:.5f} vs "
          f"{r.hertz_peak_pressure:.5f} ({dp:+.2%}) (tol 5%); edge between "
          f"{r.edge_inside:.4f} and {r.edge_outside:.4f}")  # fmt: skip
    assert r.hertz_half_width >= 5.0 * r.node_spacing  # the contact zone is resolved
    assert r.hertz_half_width <= 0.2  # a << R = 1: small strains, Hertz applies
    assert r.symmetry <= 1e-6
    assert abs(da) <= 0.05
    assert abs(dp) <= 0.05
    assert r.edge_inside <= r.hertz_half_width <= r.edge_outside + r.node_spacing


def test_every_builtin_has_an_example_check() -> None:
    names = sorted(name for name, _ in list_builtin())
    missing = [n for n in names if n not in COARSE or f"test_example_{n}" not in globals()]
    assert not missing, (
        f"built-in scenarios without a check in this file: {missing}; add an entry to COARSE "
        "and a test_example_<name> (and a section in docs/examples.md)"
    )
    assert sorted(COARSE) == names, f"COARSE names no built-in: {sorted(set(COARSE) - set(names))}"
