"""Run the gmsh arch example through the Python API and print its checked figures.

Usage (from the repository root)::

    python examples/gmsh_arch/run.py [OUTPUT_FOLDER]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from emcontact.api import simulate
from emcontact.scenario.load import load_scenario


def main() -> None:
    """Run the scenario next to this file and print contact, energy and gap figures."""
    here = Path(__file__).resolve().parent
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("results") / "gmsh_arch"
    res = simulate(load_scenario(here / "scenario.toml"), out)
    h = res.history
    active = np.flatnonzero(h["active_contacts"] > 0)
    E = h["total_energy"]
    drift = np.abs(E - E[0] - h["external_work"]).max() / E[0]
    print(f"completed: {res.completed}; contact from t = {h['time'][active[0]]:.3f} "
          f"to {h['time'][active[-1]]:.3f}; relative energy drift {drift:.2e}; "
          f"min gap {np.nanmin(h['min_gap']):.2e}; outputs in {out}")  # fmt: skip


if __name__ == "__main__":
    main()
