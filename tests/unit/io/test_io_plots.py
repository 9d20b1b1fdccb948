from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from emcontact.io import HistoryWriter, history_columns, read_history
from emcontact.plotting import plot_energies, plot_momenta, plot_newton

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _history(dim: int, n: int) -> dict[str, np.ndarray]:
    t = np.linspace(0.0, 1.0, n)
    kinetic = 1.0 + 0.5 * np.cos(8 * t) ** 2
    strain = 2.0 - 0.5 * np.cos(8 * t) ** 2
    hist: dict[str, np.ndarray] = {
        "step": np.arange(n, dtype=float),
        "time": t,
        "time_step": np.full(n, 1.0 / max(n - 1, 1)),
        "kinetic_energy": kinetic,
        "strain_energy": strain,
        "total_energy": kinetic + strain + 1e-12 * t,
        "external_work": np.zeros(n),
        "newton_iterations": 3.0 + (np.arange(n) % 3),
        "residual_norm": 1e-11 * (1.0 + np.arange(n) % 4),
        "step_cuts": (np.arange(n) % 7 == 5).astype(float),
    }
    for c in "xyz"[:dim]:
        hist[f"linear_momentum_{c}"] = 0.3 + 1e-14 * np.sin(5 * t)
    for c in ("z",) if dim == 2 else ("x", "y", "z"):
        hist[f"angular_momentum_{c}"] = -1.2 + 1e-13 * t
    return hist


def _assert_png(path: Path) -> None:
    assert path.is_file()
    data = path.read_bytes()
    assert data.startswith(PNG_SIGNATURE)
    assert len(data) > 5000


@pytest.mark.parametrize("n", [1, 2, 60])
def test_plots_create_pngs(tmp_path: Path, n: int) -> None:
    hist = _history(2, n)
    e = plot_energies(hist, tmp_path / "energy.png", title="two blocks", tolerance_note="tol 1e-10")
    m = plot_momenta(hist, tmp_path / "momenta.png", dim=2)
    k = plot_newton(hist, tmp_path / "sub" / "newton.png")
    assert e == tmp_path / "energy.png"
    assert k == tmp_path / "sub" / "newton.png"
    for p in (e, m, k):
        _assert_png(p)


def test_plots_from_history_file_3d(tmp_path: Path) -> None:
    hist = _history(3, 20)
    cols = history_columns(3)
    path = tmp_path / "history.csv"
    with HistoryWriter(path, cols) as out:
        for i in range(20):
            out.write({c: float(hist[c][i]) for c in cols})
    back = read_history(path)
    _assert_png(plot_momenta(back, tmp_path / "m3.png", dim=3))
    _assert_png(plot_energies(back, tmp_path / "e3.png"))
    _assert_png(plot_newton(back, tmp_path / "n3.png"))


def test_plots_edge_cases(tmp_path: Path) -> None:
    hist = _history(2, 5)
    hist["total_energy"] = np.zeros(5)  # E0 = 0: absolute drift
    hist["residual_norm"] = np.zeros(5)  # nothing positive for the log axis
    _assert_png(plot_energies(hist, tmp_path / "e.png"))
    _assert_png(plot_newton(hist, tmp_path / "n.png"))
    minimal = {"newton_iterations": np.array([4.0, 5.0])}
    _assert_png(plot_newton(minimal, tmp_path / "n_min.png"))
    empty = {name: np.zeros(0) for name in _history(2, 1)}
    _assert_png(plot_energies(empty, tmp_path / "e0.png"))
    _assert_png(plot_momenta(empty, tmp_path / "m0.png", dim=2))
    _assert_png(plot_newton(empty, tmp_path / "n0.png"))


def test_plot_errors(tmp_path: Path) -> None:
    hist = _history(2, 4)
    del hist["strain_energy"]
    with pytest.raises(ValueError, match="strain_energy"):
        plot_energies(hist, tmp_path / "e.png")
    with pytest.raises(ValueError, match="linear_momentum_z"):
        plot_momenta(_history(2, 4), tmp_path / "m.png", dim=3)
    with pytest.raises(ValueError, match="dim"):
        plot_momenta(_history(2, 4), tmp_path / "m.png", dim=1)
