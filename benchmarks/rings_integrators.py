"""The built-in `rings` collision with every time integrator, same contact: energy histories.

Runs the energy-momentum scheme, the implicit midpoint rule, trapezoidal Newmark and HHT-alpha
on the same mesh, contact and step, prints a table (energy change, momenta, min gap, Newton
iterations, wall time) and writes `rings_energy_comparison.png` with all total-energy histories.

    python benchmarks/rings_integrators.py [--out DIR] [--end-time T]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from emcontact.api import simulate
from emcontact.plotting.contact import plot_energy_comparison
from emcontact.scenario.load import load_scenario

INTEGRATORS = ("energy_momentum", "midpoint", "newmark", "hht")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("results/rings_integrators"))
    ap.add_argument("--end-time", type=float, default=20.0)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    histories = {}
    rows = []
    for name in INTEGRATORS:
        sc = load_scenario(
            "rings",
            [f'simulation.integrator="{name}"', f"simulation.end_time={args.end_time}",
             "simulation.output_every=0"],
        )  # fmt: skip
        t0 = time.perf_counter()
        res = simulate(sc)
        wall = time.perf_counter() - t0
        h = res.history
        histories[name] = h
        E = h["total_energy"]
        J = h["angular_momentum_z"]
        L = np.hypot(h["linear_momentum_x"], h["linear_momentum_y"])
        rows.append((
            name, res.completed, (E[-1] - E[0]) / E[0], np.abs(E - E[0]).max() / E[0],
            np.abs(J - J[0]).max() / abs(J[0]), np.abs(L - L[0]).max(),
            np.nanmin(h["min_gap"]), h["newton_iterations"][1:].mean(), wall,
        ))  # fmt: skip
    print(f"rings, dt = 0.01, t = 0..{args.end_time}")
    head = ("integrator", "done", "dE_end/E0", "max|dE|/E0", "max|dJ|/J0", "max|dL|",
            "min gap", "newton", "wall s")  # fmt: skip
    widths = (16, 5, 11, 11, 11, 9, 10, 7, 7)
    print(" ".join(f"{h:<{w}s}" if i == 0 else f"{h:>{w}s}"
                   for i, (h, w) in enumerate(zip(head, widths, strict=True))))  # fmt: skip
    for r in rows:
        print(f"{r[0]:16s} {r[1]!s:>5s} {r[2]:+11.3e} {r[3]:11.3e} {r[4]:11.3e} {r[5]:9.2e} "
              f"{r[6]:10.2e} {r[7]:7.2f} {r[8]:7.1f}")  # fmt: skip
    path = plot_energy_comparison(histories, args.out / "rings_energy_comparison.png",
                                  "two rings, same mesh, contact and step")  # fmt: skip
    print(f"figure: {path}")


if __name__ == "__main__":
    main()
