"""Static contact verification (plane strain, quasi-static load steps).

* Contact patch test on non-matching meshes: two stacked blocks in homogeneous uniaxial
  compression. With Saint Venant-Kirchhoff and nu = 0 (so lambda = 0) the state
  F = diag(1, 1 - e) is an exact solution of the two-body problem: S = 2 mu E has S_11 = 0,
  so the free sides carry no traction and the held bottom and the prescribed top (no lateral
  motion) are consistent with it. The interface pressure must then be uniform and equal to
  |sigma_22| of that state.
* Hertz: an elastic cylinder pressed on an elastic block; the contact half-width and the peak
  pressure are compared with the plane-strain Hertz solution for two elastic bodies.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from emcontact.constraints.nodal import NodalConstraint
from emcontact.mesh import generate
from emcontact.mesh.io import write_mesh
from emcontact.model import Model
from emcontact.scenario.build import build
from emcontact.scenario.load import scenario_from_dict
from emcontact.simulation import Results, run

# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------


def _solve(scenario_dict: dict) -> tuple[Model, Results]:
    """Build and run a scenario, keeping the model (its contact blocks hold the pairs)."""
    problem = build(scenario_from_dict(scenario_dict))
    res = run(problem.model, problem.scheme, problem.settings)
    assert res.completed, res.message
    return problem.model, res


def _contact_forces(model: Model, res: Results, k: int = 0) -> np.ndarray:
    """Nodal forces G^T lambda of contact pair k on both bodies. *Shape:* ``(n_nodes, 2)``."""
    c = model.contacts[k].constraint
    offsets = np.cumsum([0] + [b.constraint.n_rows for b in model.contacts])
    lam = res.final_state.contact_lam[offsets[k] : offsets[k + 1]]
    return np.asarray(c.jacobian(res.final_state.q).T @ lam).reshape(-1, 2)


def _body_nodes(model: Model, body: str, node_set: str | None = None) -> np.ndarray:
    """Global ids of a body's nodes (all, or one node set)."""
    b = next(b for b in model.bodies if b.name == body)
    if node_set is None:
        return np.arange(b.node_slice.start, b.node_slice.stop)
    return np.asarray(b.mesh.node_sets[node_set]) + b.node_offset


def _reaction(model: Model, res: Results, body: str, node_set: str) -> np.ndarray:
    """Resultant of the nodal-constraint multipliers on one node set: the force the support
    exerts on the body. *Shape:* ``(2,)``."""
    nodes = _body_nodes(model, body, node_set)
    out = np.zeros(2)
    row = 0
    for c in model.constraints:
        if isinstance(c, NodalConstraint):
            lam = res.final_state.lam[row : row + c.n_rows]
            mine = np.isin(c.dofs // 2, nodes)
            np.add.at(out, c.dofs[mine] % 2, lam[mine])
        row += c.n_rows
    return out


def _graded(length: float, h0: float, n_fine: int, ratio: float) -> np.ndarray:
    """Coordinates 0 = x_0 < ... < x_n = length: n_fine cells of size h0, then cells growing
    geometrically by ``ratio`` (the graded part scaled to end exactly at ``length``)."""
    fine = h0 * np.arange(n_fine + 1)
    rest = length - fine[-1]
    m = int(np.ceil(np.log(1.0 + rest * (ratio - 1.0) / (h0 * ratio)) / np.log(ratio)))
    cells = h0 * ratio ** np.arange(1, m + 1)
    cells *= rest / cells.sum()
    return np.concatenate([fine, fine[-1] + np.cumsum(cells)])


# --------------------------------------------------------------------------------------------
# contact patch test on non-matching meshes
# --------------------------------------------------------------------------------------------

E_PATCH = 100.0
WIDTH = 1.0
HALF_HEIGHT = 0.5
PUSH = 1e-3  # prescribed downward displacement of the upper block's top


def _patch_scenario(method: str, nonmortar: str, mortar: str, thickness: float) -> dict:
    mat = {"model": "saint_venant_kirchhoff", "youngs_modulus": E_PATCH, "poisson_ratio": 0.0,
           "density": 1.0}  # fmt: skip
    return {
        "simulation": {"integrator": "static", "time_step": 0.25, "end_time": 1.0,
                       "output_every": 0},
        "solver": {"residual_tolerance": 1e-12, "increment_tolerance": 1e-12},
        "body": [
            {"name": "lower", "thickness": thickness, "material": mat, "fixed": ["bottom"],
             "mesh": {"generator": "rectangle", "origin": [0.0, 0.0],
                      "size": [WIDTH, HALF_HEIGHT], "cells": [5, 2]}},
            {"name": "upper", "thickness": thickness, "material": mat,
             "mesh": {"generator": "rectangle", "origin": [0.0, HALF_HEIGHT],
                      "size": [WIDTH, HALF_HEIGHT], "cells": [3, 2]},
             "prescribed": [{"node_set": "top", "displacement": [0.0, -PUSH],
                             "ramp_time": 1.0}]},
        ],
        "contact": [{"nonmortar": nonmortar, "mortar": mortar, "method": method}],
    }  # fmt: skip


def _exact_patch_stress() -> tuple[float, float]:
    """Strain e and Cauchy stress sigma_22 of the homogeneous state.

    Both blocks are of one material, so the strain is uniform over the total height:
    e = PUSH / (2 HALF_HEIGHT), F = diag(1, 1 - e), E_22 = ((1 - e)^2 - 1) / 2. With nu = 0,
    lambda = 0 and mu = E / 2, so S_22 = 2 mu E_22 = E E_22 (and S_11 = 0), and
    sigma = F S F^T / J with J = 1 - e gives sigma_22 = (1 - e) S_22.
    """
    e = PUSH / (2.0 * HALF_HEIGHT)
    s22 = E_PATCH * 0.5 * ((1.0 - e) ** 2 - 1.0)
    return e, (1.0 - e) * s22


SURFACES = [("upper.bottom", "lower.top"), ("lower.top", "upper.bottom")]


@pytest.mark.parametrize("thickness", [1.0, 0.5])
@pytest.mark.parametrize(("nonmortar", "mortar"), SURFACES)
def test_mortar_passes_the_contact_patch_test_on_non_matching_meshes(
    nonmortar: str, mortar: str, thickness: float
) -> None:
    model, res = _solve(_patch_scenario("mortar", nonmortar, mortar, thickness))
    c = model.contacts[0].constraint
    q = res.final_state.q
    p = c.pressures(q, res.final_state.contact_lam)
    e, sigma22 = _exact_patch_stress()

    assert res.final_state.contact_active.all()
    spread = float(np.abs(p - p.mean()).max() / abs(p.mean()))
    mean_err = abs(p.mean() - abs(sigma22)) / abs(sigma22)
    # the exact solution is homogeneous: every node where it belongs
    X = model.reference
    exact = np.column_stack([X[:, 0], (1.0 - e) * X[:, 1]])
    pos_err = float(np.abs(q.reshape(-1, 2) - exact).max())
    # the contact force on the upper body balances the load applied at its top
    upper = _body_nodes(model, "upper")
    f_c = _contact_forces(model, res)[upper].sum(axis=0)
    f_top = _reaction(model, res, "upper", "top")
    applied = -f_top[1]  # the downward push, as a positive force
    exact_force = abs(sigma22) * WIDTH * thickness
    print(
        f"\nmortar patch test {nonmortar} -> {mortar}, thickness {thickness}: "
        f"{p.size} nonmortar nodes, mean p = {p.mean():.12g} (exact |sigma_22| = "
        f"{abs(sigma22):.12g}, rel. error {mean_err:.2e}), max |p - mean| / mean = "
        f"{spread:.2e}, max position error {pos_err:.2e}, contact force {f_c[1]:.12g} vs "
        f"applied {applied:.12g} vs exact {exact_force:.12g}"
    )
    assert spread <= 1e-8
    assert mean_err <= 1e-8
    assert pos_err <= 1e-10 * 2.0 * HALF_HEIGHT
    assert abs(f_c[0]) <= 1e-12 * applied
    assert f_c[1] == pytest.approx(applied, rel=1e-8)
    assert applied == pytest.approx(exact_force, rel=1e-8)


@pytest.mark.parametrize(("nonmortar", "mortar"), SURFACES)
def test_node_to_segment_on_the_patch_test_balances_forces(nonmortar: str, mortar: str) -> None:
    """NTS does not pass the contact patch test in general on non-matching meshes: nodal
    constraints at the slave nodes cannot transmit a uniform traction consistently, so the
    pressure is not uniform and the fields are not the homogeneous ones. What must still hold
    is equilibrium: the contact forces act equal and opposite on the two bodies, and on the
    upper block they balance the load applied at its top."""
    model, res = _solve(_patch_scenario("node_to_segment", nonmortar, mortar, 1.0))
    c = model.contacts[0].constraint
    q = res.final_state.q
    p = c.pressures(q, res.final_state.contact_lam)
    _, sigma22 = _exact_patch_stress()
    f = _contact_forces(model, res)
    upper, lower = _body_nodes(model, "upper"), _body_nodes(model, "lower")
    f_up, f_low = f[upper].sum(axis=0), f[lower].sum(axis=0)
    applied = -_reaction(model, res, "upper", "top")[1]
    support = _reaction(model, res, "lower", "bottom")[1]
    spread = float(np.abs(p - p.mean()).max() / abs(p.mean()))
    print(
        f"\nNTS patch test {nonmortar} -> {mortar}: pressures {np.array2string(p, precision=5)}"
        f" (exact |sigma_22| = {abs(sigma22):.5f}): max |p - mean| / mean = {spread:.2%}, "
        f"max |p - |sigma_22|| / |sigma_22| = {np.abs(p - abs(sigma22)).max() / abs(sigma22):.2%}"
        f"; total contact force {f_up[1]:.8f} vs |sigma_22| W = {abs(sigma22) * WIDTH:.8f} "
        f"({f_up[1] / (abs(sigma22) * WIDTH) - 1.0:+.2%})"
    )
    assert res.final_state.contact_active.all()
    assert np.all(p > 0.0)
    assert np.abs(f_up + f_low).max() <= 1e-12 * applied
    assert abs(f_up[0]) <= 1e-12 * applied
    assert f_up[1] == pytest.approx(applied, rel=1e-8)
    assert -f_low[1] == pytest.approx(support, rel=1e-8)


# --------------------------------------------------------------------------------------------
# Hertz: cylinder on a block
# --------------------------------------------------------------------------------------------

R = 1.0
E_HERTZ = 1.0
NU_HERTZ = 0.3
CELLS_AROUND = 512  # nonmortar node spacing 2 pi R / 512 = 0.0123 R
DELTA = 0.03  # downward displacement of the cylinder's hole; gives a ~ 0.14 R


def _hertz_meshes(folder: Path) -> tuple[Path, Path, float]:
    """A ring (hole radius 0.15 R) centred at (0, R), touching y = 0 at one node, graded
    radially towards its outer surface; and a 4R x 2R block below y = 0, fine near the top
    centre and graded outwards. Returns the two files and the nonmortar node spacing."""
    h = 2.0 * np.pi * R / CELLS_AROUND
    radii = R - _graded(0.85 * R, h, 0, 1.15)[::-1]  # outer cells about h x h
    n_through = radii.size - 1
    theta = 2.0 * np.pi * np.arange(CELLS_AROUND) / CELLS_AROUND
    ring = generate.ring(1.0, 2.0, CELLS_AROUND, n_through)  # topology and sets
    xy = np.stack(
        [np.outer(radii, np.cos(theta)).ravel(), R + np.outer(radii, np.sin(theta)).ravel()],
        axis=1,
    )
    ring = ring.with_nodes(xy)

    hb = 0.01 * R  # block top spacing: non-matching with h
    half = _graded(2.0 * R, hb, 25, 1.15)  # 0.25 R of uniform cells either side of x = 0
    xs = np.concatenate([-half[:0:-1], half])
    ys = -_graded(2.0 * R, hb, 20, 1.15)[::-1]
    nx, ny = xs.size - 1, ys.size - 1
    block = generate.rectangle((0.0, 0.0), (nx, ny), (nx, ny))  # nodes at integer (i, j)
    ij = np.rint(block.nodes).astype(np.int64)
    block = block.with_nodes(np.column_stack([xs[ij[:, 0]], ys[ij[:, 1]]]))

    ring_file, block_file = folder / "cylinder.msh", folder / "block.msh"
    write_mesh(ring_file, ring)
    write_mesh(block_file, block)
    return ring_file, block_file, h


def test_hertz_cylinder_on_block(tmp_path: Path) -> None:
    """Plane-strain Hertz contact of a cylinder (radius R) on a block, both neo-Hookean with
    E = 1, nu = 0.3: a = sqrt(4 P R / (pi E*)), 1/E* = 2 (1 - nu^2) / E, p0 = 2 P / (pi a).
    The hole moves down by DELTA (a / R ~ 0.14, peak strain ~ 4 %); the load P is the reaction
    at the hole. The meshes are graded towards the contact so that a spans ~ 11 nonmortar
    node spacings at ~ 27k dofs."""
    ring_file, block_file, h = _hertz_meshes(tmp_path)
    mat = {"model": "neo_hookean", "youngs_modulus": E_HERTZ, "poisson_ratio": NU_HERTZ,
           "density": 1.0}  # fmt: skip
    scenario = {
        "simulation": {"integrator": "static", "time_step": 0.5, "end_time": 1.0,
                       "output_every": 0},
        "body": [
            {"name": "cylinder", "material": mat,
             "mesh": {"generator": "file", "path": str(ring_file), "dim": 2},
             "prescribed": [{"node_set": "inner", "displacement": [0.0, -DELTA],
                             "ramp_time": 1.0}]},
            {"name": "block", "material": mat, "fixed": ["bottom"],
             "mesh": {"generator": "file", "path": str(block_file), "dim": 2}},
        ],
        "contact": [{"nonmortar": "cylinder.outer", "mortar": "block.top",
                     "method": "mortar"}],
    }  # fmt: skip
    t0 = time.perf_counter()
    model, res = _solve(scenario)
    elapsed = time.perf_counter() - t0

    c = model.contacts[0].constraint
    q = res.final_state.q
    lam = res.final_state.contact_lam
    active = res.final_state.contact_active
    p = c.pressures(q, lam)
    x, y = q.reshape(-1, 2)[c.row_nodes].T

    # load per unit thickness: the reaction at the hole, and the contact force on the cylinder
    P = -_reaction(model, res, "cylinder", "inner")[1]
    f_c = _contact_forces(model, res)[_body_nodes(model, "cylinder")].sum(axis=0)
    assert f_c[1] == pytest.approx(P, rel=1e-8)
    assert abs(f_c[0]) <= 1e-8 * P

    # half-width from a least-squares fit p^2 = p0^2 (1 - x^2 / a^2) on the loaded nodes
    loaded = active & (p > 0.0)
    assert np.all(p[active] >= 0.0)
    xl, pl = x[loaded], p[loaded]
    c0, c1 = np.linalg.lstsq(np.column_stack([np.ones(xl.size), xl**2]), pl**2, rcond=None)[0]
    a_fit = float(np.sqrt(-c0 / c1))
    x_in = float(np.abs(xl).max())  # outermost loaded node ...
    x_out = float(np.abs(x[~loaded & (y < 0.5 * R)]).min())  # ... and first unloaded one
    p_max = float(pl.max())

    # Hertz, plane strain, two elastic bodies (here of one material)
    e_star = 1.0 / (2.0 * (1.0 - NU_HERTZ**2) / E_HERTZ)
    a_hertz = float(np.sqrt(4.0 * P * R / (np.pi * e_star)))
    p0_hertz = 2.0 * P / (np.pi * a_hertz)
    order = np.argsort(xl)
    p_hertz = p0_hertz * np.sqrt(np.clip(1.0 - (xl / a_hertz) ** 2, 0.0, None))
    rms = float(np.sqrt(np.mean((pl - p_hertz) ** 2)) / p0_hertz)
    print(
        f"\nHertz cylinder on block ({model.n_dofs} dofs, {elapsed:.1f} s): P = {P:.6g}, "
        f"{loaded.sum()} loaded nonmortar nodes (spacing h = {h:.4g}), "
        f"a_Hertz / h = {a_hertz / h:.1f}\n"
        f"  x = {np.array2string(xl[order], precision=4)}\n"
        f"  p = {np.array2string(pl[order], precision=5)}\n"
        f"  half-width: fit a = {a_fit:.5f}, Hertz a = {a_hertz:.5f} "
        f"({a_fit / a_hertz - 1.0:+.2%}); pressure drops to zero between |x| = {x_in:.4f} "
        f"and {x_out:.4f}\n"
        f"  peak pressure: p_max = {p_max:.5f}, fitted p0 = {np.sqrt(c0):.5f}, "
        f"2P/(pi a_Hertz) = {p0_hertz:.5f} ({p_max / p0_hertz - 1.0:+.2%}), "
        f"2P/(pi a_fit) = {2.0 * P / (np.pi * a_fit):.5f}; RMS of p - p_Hertz(x) over the "
        f"loaded nodes {rms:.2%} of p0"
    )
    assert a_hertz >= 8.0 * h  # the contact zone is resolved
    assert np.allclose(pl[order], pl[order][::-1], rtol=1e-6)  # symmetric about x = 0
    assert a_fit == pytest.approx(a_hertz, rel=0.05)
    assert x_in <= a_hertz <= x_out + h  # the edge is resolved to one node spacing
    assert p_max == pytest.approx(p0_hertz, rel=0.05)
