"""The `examples/gmsh_arch` example: a soft ring thrown onto an arch meshed with gmsh.

Checks the shipped mesh file (MSH 4.1 from gmsh: 192 quads, 245 nodes, the physical groups
as node and facet sets) and the run: the ring hits the arch's `outer` group (first contact
near t = 0.11) and bounces off; the feet (`support`) are held, so the external work is zero
and the total energy must stay constant to 1e-8 relative (energy-consistent impacts); the
smallest gap must stay >= -1e-8 times the arch's outer radius. Linear momentum is not
conserved (the supports react), so it is not checked.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from emcontact.api import simulate
from emcontact.mesh.io import read_mesh_with_report
from emcontact.mesh.topology import cell_jacobian_determinants, facet_normals
from emcontact.scenario.build import build
from emcontact.scenario.load import load_scenario

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "gmsh_arch"
INNER, OUTER = 4.0, 5.0
E_TOL = 1e-8
GAP_TOL = 1e-8 * OUTER


def test_gmsh_arch_mesh_file_imports_with_its_physical_groups() -> None:
    path = EXAMPLE / "arch.msh"
    assert path.read_text().startswith("$MeshFormat\n4.1 0 8\n")  # ASCII MSH 4.1 from gmsh
    mesh, report = read_mesh_with_report(path)
    area = float(cell_jacobian_determinants(mesh.nodes, mesh.cells, mesh.cell_type).sum())
    exact = 0.5 * np.pi * (OUTER**2 - INNER**2)
    r = np.linalg.norm(mesh.nodes, axis=1)
    print(f"\narch.msh: {mesh.n_cells} quads, {mesh.n_nodes} nodes, area {area:.5f} "
          f"(half annulus {exact:.5f}), sets {sorted(mesh.node_sets)}, "
          f"re-oriented {report.n_reoriented}")  # fmt: skip
    assert (mesh.n_cells, mesh.n_nodes) == (192, 245)
    assert report.n_reoriented == 0 and report.n_unused_nodes == 0 and report.dropped_z
    assert set(mesh.node_sets) == {"support", "outer", "inner", "body"}
    assert set(mesh.facet_sets) == {"support", "outer", "inner"}
    sizes = {k: v.shape[0] for k, v in mesh.facet_sets.items()}
    assert sizes == {"support": 8, "outer": 48, "inner": 48}
    assert mesh.node_sets["body"].size == mesh.n_nodes
    np.testing.assert_allclose(mesh.nodes[mesh.node_sets["support"], 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(r[mesh.node_sets["outer"]], OUTER, rtol=1e-12)
    np.testing.assert_allclose(r[mesh.node_sets["inner"]], INNER, rtol=1e-12)
    assert abs(area - exact) / exact < 1e-3  # chords of 48 segments per arc
    # outward facet normals: away from the centre on "outer", towards it on "inner"
    mid = mesh.nodes[mesh.facet_sets["outer"]].mean(axis=1)
    assert np.all(np.sum(facet_normals(mesh.nodes, mesh.facet_sets["outer"]) * mid, axis=1) > 0)
    mid = mesh.nodes[mesh.facet_sets["inner"]].mean(axis=1)
    assert np.all(np.sum(facet_normals(mesh.nodes, mesh.facet_sets["inner"]) * mid, axis=1) < 0)
    np.testing.assert_allclose(facet_normals(mesh.nodes, mesh.facet_sets["support"])[:, 1], -1.0)


def test_gmsh_arch_example_contact_and_energy(tmp_path: Path) -> None:
    scenario = load_scenario(EXAMPLE / "scenario.toml")
    model = build(scenario).model
    arch, ring = model.bodies
    assert arch.name == "arch" and arch.mesh.n_cells == 192
    res = simulate(scenario, tmp_path)
    assert res.completed, res.message
    h = res.history
    t = h["time"]
    active = np.flatnonzero(h["active_contacts"] > 0)
    assert active.size > 0
    start, end = float(t[active[0]]), float(t[active[-1]])
    E, W = h["total_energy"], h["external_work"]
    dE = float(np.abs(E - E[0] - W).max() / E[0])
    gap = float(np.nanmin(h["min_gap"]))
    ring_rows = model.mass[2 * ring.node_slice.start : 2 * ring.node_slice.stop]
    p_ring = np.asarray(ring_rows @ res.final_state.v).reshape(-1, 2).sum(axis=0)
    print(f"\ngmsh_arch: contact {start:.3f} .. {end:.3f}, max active rows "
          f"{int(h['active_contacts'].max())}, energy {dE:.2e} (tol {E_TOL:.0e}), "
          f"external work {float(np.abs(W).max()):.1e}, min gap {gap:.2e} "
          f"(tol {-GAP_TOL:.0e}), ring momentum at the end {p_ring.round(4)}")  # fmt: skip
    assert 0.09 <= start <= 0.13 and end < t[-1]  # the ring has left the arch again
    assert dE <= E_TOL
    assert float(np.abs(W).max()) == 0.0  # held feet do no work
    assert gap >= -GAP_TOL
    assert p_ring[1] > 0.0 and p_ring[0] > 0.0  # bounced up and to the right
    assert (tmp_path / "history.csv").stat().st_size > 0
