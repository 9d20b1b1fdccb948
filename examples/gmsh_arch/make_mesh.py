"""Make ``arch.msh``: a half-annulus arch of quad cells, meshed with gmsh.

Needs the gmsh Python module (``pip install gmsh``), which emcontact itself does not use.
Running the example does not need it: ``arch.msh`` ships next to this script. Rerun this
script only to change the mesh::

    python examples/gmsh_arch/make_mesh.py

The arch is the upper half of the annulus between the radii ``INNER`` and ``OUTER`` about the
origin, standing on its two feet on the line y = 0. The surface is meshed transfinite
(``CELLS_AROUND`` x ``CELLS_THROUGH`` cells) and recombined into quads. Physical groups:

* curve ``support``: the two feet (the straight edges on y = 0);
* curve ``outer``: the outer arc (the contact surface of the example);
* curve ``inner``: the inner arc;
* surface ``body``: the arch (gmsh saves only the elements of physical groups).

The file is written as MSH 4.1 ASCII.
"""

from __future__ import annotations

import math
from pathlib import Path

import gmsh

INNER = 4.0
OUTER = 5.0
CELLS_AROUND = 48
CELLS_THROUGH = 4
OUT = Path(__file__).with_name("arch.msh")


def build() -> None:
    """Define the geometry, the physical groups and the quad mesh in the current model."""
    geo = gmsh.model.geo
    centre = geo.addPoint(0.0, 0.0, 0.0)
    # corners, counter-clockwise around the arch: right foot in/out, left foot out/in
    p_ri = geo.addPoint(INNER, 0.0, 0.0)
    p_ro = geo.addPoint(OUTER, 0.0, 0.0)
    p_top_o = geo.addPoint(0.0, OUTER, 0.0)
    p_lo = geo.addPoint(-OUTER, 0.0, 0.0)
    p_li = geo.addPoint(-INNER, 0.0, 0.0)
    p_top_i = geo.addPoint(0.0, INNER, 0.0)
    right_foot = geo.addLine(p_ri, p_ro)
    outer_r = geo.addCircleArc(p_ro, centre, p_top_o)
    outer_l = geo.addCircleArc(p_top_o, centre, p_lo)
    left_foot = geo.addLine(p_lo, p_li)
    inner_l = geo.addCircleArc(p_li, centre, p_top_i)
    inner_r = geo.addCircleArc(p_top_i, centre, p_ri)
    loop = geo.addCurveLoop([right_foot, outer_r, outer_l, left_foot, inner_l, inner_r])
    surface = geo.addPlaneSurface([loop])
    geo.synchronize()

    mesh = gmsh.model.mesh
    for arc in (outer_r, outer_l, inner_l, inner_r):
        mesh.setTransfiniteCurve(arc, CELLS_AROUND // 2 + 1)
    for foot in (right_foot, left_foot):
        mesh.setTransfiniteCurve(foot, CELLS_THROUGH + 1)
    mesh.setTransfiniteSurface(surface, cornerTags=[p_ri, p_ro, p_lo, p_li])
    mesh.setRecombine(2, surface)

    groups = {
        "support": (1, [right_foot, left_foot]),
        "outer": (1, [outer_r, outer_l]),
        "inner": (1, [inner_l, inner_r]),
        "body": (2, [surface]),
    }
    for name, (dim, tags) in groups.items():
        gmsh.model.setPhysicalName(dim, gmsh.model.addPhysicalGroup(dim, tags), name)
    mesh.generate(2)


def main() -> None:
    """Mesh the arch and write ``arch.msh``."""
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("arch")
        build()
        gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
        gmsh.option.setNumber("Mesh.Binary", 0)
        gmsh.write(str(OUT))
        _, elem_tags, _ = gmsh.model.mesh.getElements(2)
        n_quads = sum(len(t) for t in elem_tags)
    finally:
        gmsh.finalize()
    print(f"wrote {OUT.name}: {n_quads} quads ({CELLS_AROUND} x {CELLS_THROUGH}), "
          f"radii {INNER} .. {OUTER}, {math.pi * (OUTER**2 - INNER**2) / 2:.4f} area")  # fmt: skip


if __name__ == "__main__":
    main()
