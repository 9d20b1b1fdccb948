"""Compare a run of the built-in ``hertz`` scenario with the plane-strain Hertz solution.

Usage::

    emcontact run hertz --out results/hertz
    python examples/hertz_compare.py results/hertz

The script reads only the run's outputs: the resolved ``scenario.toml`` (radius of the
cylinder, materials) and the last field frame (``fields_*.vtu``), whose point data carry the
displacement and, on the nonmortar nodes, ``contact_pressure`` and ``contact_gap`` (NaN on
all other nodes). From the pressure profile p(x) on the lower half of the cylinder it takes

* the load per unit thickness, P = integral of p dx (the trapezoidal rule is exact for the
  linear interpolation of the nodal pressures),
* the measured half-width a from a least-squares fit of p^2 = p0^2 (1 - x^2 / a^2) over the
  loaded nodes, and the peak pressure p_max,

and compares them with Hertz for two elastic bodies: 1/E* = (1 - nu_1^2) / E_1 +
(1 - nu_2^2) / E_2, a = sqrt(4 P R / (pi E*)), p0 = 2 P / (pi a).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import meshio
import numpy as np

from emcontact.scenario.load import load_scenario
from emcontact.scenario.schema import RingMeshSpec


@dataclass(frozen=True)
class HertzComparison:
    """Measured and Hertz values of one run (lengths and pressures in the scenario's units).

    Attributes:
        load: P, the contact force per unit thickness.
        half_width: a from the fit of p^2 against x^2.
        hertz_half_width: a of Hertz for the load P.
        peak_pressure: Largest nodal contact pressure.
        hertz_peak_pressure: p0 of Hertz for the load P.
        loaded_nodes: Nonmortar nodes with positive pressure.
        node_spacing: Largest distance between neighbouring loaded nodes.
        edge_inside: |x| of the outermost loaded node (from the centre of pressure).
        edge_outside: |x| of the nearest unloaded node below the cylinder's centre.
        symmetry: max |p(x) - p(-x)| / p_max over the loaded nodes, in sorted order.
    """

    load: float
    half_width: float
    hertz_half_width: float
    peak_pressure: float
    hertz_peak_pressure: float
    loaded_nodes: int
    node_spacing: float
    edge_inside: float
    edge_outside: float
    symmetry: float


def _trapezoid(y: np.ndarray, x: np.ndarray) -> float:
    return float(0.5 * np.sum((y[1:] + y[:-1]) * np.diff(x)))


def last_frame(out: Path) -> meshio.Mesh:
    """The last ``fields_*.vtu`` frame of a run folder."""
    frames = sorted(Path(out).glob("fields_*.vtu"))
    if not frames:
        raise FileNotFoundError(f"no fields_*.vtu in {str(out)!r}")
    return meshio.read(frames[-1])


def compare(out: Path, cylinder: str = "cylinder") -> HertzComparison:
    """Measure P, a and p_max in the last frame of the run in ``out`` and compute Hertz's.

    ``cylinder`` names the body meshed with ``generator = "ring"``; the other body of the
    first contact pair is the flat one.
    """
    out = Path(out)
    scenario = load_scenario(out / "scenario.toml")
    body = scenario.body(cylinder)
    if not isinstance(body.mesh, RingMeshSpec):
        raise ValueError(f"body {cylinder!r} is not a ring mesh (got {body.mesh.generator})")
    radius = body.mesh.outer_radius
    centre_y = body.mesh.center[1]
    pair = scenario.contacts[0]
    other = pair.mortar_body if pair.nonmortar_body == cylinder else pair.nonmortar_body
    compliance = sum(
        (1.0 - m.poisson_ratio**2) / m.youngs_modulus
        for m in (body.material, scenario.body(other).material)
    )

    frame = last_frame(out)
    x = frame.points[:, :2] + frame.point_data["displacement"][:, :2]
    p = np.asarray(frame.point_data["contact_pressure"], dtype=float)
    on_surface = np.isfinite(frame.point_data["contact_gap"]) & (x[:, 1] < centre_y)
    order = np.argsort(x[on_surface, 0])
    xs, ps = x[on_surface, 0][order], p[on_surface][order]
    load = _trapezoid(ps, xs)
    x0 = _trapezoid(ps * xs, xs) / load  # centre of pressure
    loaded = ps > 0.0
    xl, pl = xs[loaded] - x0, ps[loaded]
    c0, c1 = np.linalg.lstsq(np.column_stack([np.ones(xl.size), xl**2]), pl**2, rcond=None)[0]
    a_hertz = math.sqrt(4.0 * load * radius / (math.pi / compliance))
    return HertzComparison(
        load=load,
        half_width=math.sqrt(-c0 / c1),
        hertz_half_width=a_hertz,
        peak_pressure=float(pl.max()),
        hertz_peak_pressure=2.0 * load / (math.pi * a_hertz),
        loaded_nodes=int(loaded.sum()),
        node_spacing=float(np.diff(xl).max()),
        edge_inside=float(np.abs(xl).max()),
        edge_outside=float(np.abs(xs[~loaded] - x0).min()),
        symmetry=float(np.abs(pl - pl[::-1]).max() / pl.max()),
    )


def main(argv: list[str] | None = None) -> int:
    """Print the comparison for the run folder given on the command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="output folder of an 'emcontact run hertz'")
    parser.add_argument("--cylinder", default="cylinder", help="name of the ring body")
    args = parser.parse_args(argv)
    r = compare(args.out, args.cylinder)
    print(f"load per unit thickness P = {r.load:.6g}")
    print(f"loaded nonmortar nodes    {r.loaded_nodes} (spacing {r.node_spacing:.4g})")
    print(
        f"half-width a              {r.half_width:.5f}   Hertz {r.hertz_half_width:.5f}"
        f"   ({r.half_width / r.hertz_half_width - 1.0:+.2%})"
    )
    print(
        f"peak pressure p_max       {r.peak_pressure:.5f}   Hertz {r.hertz_peak_pressure:.5f}"
        f"   ({r.peak_pressure / r.hertz_peak_pressure - 1.0:+.2%})"
    )
    print(f"pressure drops to zero between |x| = {r.edge_inside:.4f} and {r.edge_outside:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
