"""The built-in `rings` scenario (the first seed's example), full length, with its outputs.

Documented window (scenario file): first contact at t ~ 6.3, last contact at t ~ 15.5.
Tolerances: energy 1e-8 relative (energy-consistent impacts), momenta 1e-10 relative,
min_gap >= -1e-8 R.
"""

from __future__ import annotations

import meshio
import numpy as np

from emcontact.api import simulate
from emcontact.scenario.load import load_scenario


def test_rings_contact_window_conservation_and_outputs(tmp_path) -> None:
    sc = load_scenario("rings", ["simulation.output_every=200"])
    res = simulate(sc, tmp_path)
    assert res.completed, res.message
    h = res.history
    t = h["time"]
    contact = np.flatnonzero(h["active_contacts"] > 0)
    start, end = t[contact[0]], t[contact[-1]]
    E = h["total_energy"]
    J = h["angular_momentum_z"]
    L = np.column_stack([h["linear_momentum_x"], h["linear_momentum_y"]])
    m_v = 2 * 0.001 * np.pi * (42.0**2 - 41.0**2) * 10.0
    dE = np.abs(E - E[0]).max() / E[0]
    dJ = np.abs(J - J[0]).max() / abs(J[0])
    dL = np.abs(L - L[0]).max() / m_v
    gap = np.nanmin(h["min_gap"])
    print(f"\nrings: contact {start:.2f} .. {end:.2f}; energy {dE:.2e} (tol 1e-8), "
          f"J {dJ:.2e}, L {dL:.2e} (tol 1e-10), min gap {gap:.2e} (tol -4.2e-7)")  # fmt: skip
    assert 6.0 <= start <= 6.6
    assert 15.0 <= end <= 16.5
    assert abs(J[0]) > 0.1 * 14.0 * m_v  # oblique: the angular momentum is far from zero
    assert dE <= 1e-8
    assert dJ <= 1e-10 and dL <= 1e-10
    assert gap >= -1e-8 * 42.0
    for name in ("history.csv", "fields.pvd", "energy.png", "momentum.png", "snapshots.png",
                 "contact.png", "scenario.toml"):  # fmt: skip
        assert (tmp_path / name).stat().st_size > 0, name
    last = sorted(tmp_path.glob("fields_*.vtu"))[-1]
    mesh = meshio.read(last)
    for key in ("displacement", "velocity", "contact_pressure", "contact_gap"):
        assert key in mesh.point_data
