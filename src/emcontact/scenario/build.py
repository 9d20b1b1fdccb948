"""Scenario -> Model, Scheme and RunSettings.

Builds the meshes, the global node numbering (bodies in scenario order), materials, the mass
matrix, the nodal constraints (held sets and prescribed motion, merged without duplicate
rows), the dead loads and the initial state (rigid translation plus spin about each body's
centre of mass).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from emcontact._typing import FloatArray, IntArray
from emcontact.assembly.loads import DeadLoad, facet_load_vector
from emcontact.assembly.mass import dof_mass_matrix, node_mass_matrix
from emcontact.assembly.sparsity import cell_dof_table
from emcontact.constraints.base import Constraint
from emcontact.constraints.nodal import NodalConstraint
from emcontact.constraints.unilateral import UnilateralConstraint
from emcontact.contact.mortar_contact_2d import MortarContact2D
from emcontact.contact.mortar_contact_3d import MortarContact3D, face_areas
from emcontact.contact.nts_contact_2d import NodeToSegmentContact2D
from emcontact.contact.nts_contact_3d import NodeToSegmentContact3D
from emcontact.elements.geometry import cell_geometry
from emcontact.errors import MeshError, ScenarioError
from emcontact.integrators.base import Scheme
from emcontact.integrators.energy_momentum import EnergyMomentum, ImplicitMidpoint
from emcontact.integrators.newmark import NewmarkHHT
from emcontact.integrators.static import QuasiStatic
from emcontact.integrators.step_control import AdaptiveStepping
from emcontact.materials.base import MODEL_NEO_HOOKE, MODEL_SVK, lame_parameters
from emcontact.mesh import generate
from emcontact.mesh.io import read_mesh
from emcontact.mesh.mesh import Mesh
from emcontact.mesh.topology import boundary_facets
from emcontact.model import BodyModel, ContactBlock, Model
from emcontact.scenario.schema import (
    MAX_CELLS_PER_BODY,
    BodySpec,
    BoxMeshSpec,
    ContactMethod,
    ContactSpec,
    FileMeshSpec,
    HollowTorusMeshSpec,
    ImpactTreatment,
    IntegratorKind,
    MassKind,
    MaterialModel,
    MeshSpec,
    RectangleMeshSpec,
    RingMeshSpec,
    Scenario,
)
from emcontact.simulation import RunSettings
from emcontact.solvers.newton import NewtonOptions


@dataclass(frozen=True)
class Problem:
    """What ``build`` returns: the model and how to integrate it."""

    model: Model
    scheme: Scheme
    settings: RunSettings


def build_mesh(spec: MeshSpec, key: str) -> Mesh:
    """Generate or read the mesh of one body; mesh errors are reported at ``key``."""
    try:
        if isinstance(spec, RingMeshSpec):
            return generate.ring(
                spec.inner_radius, spec.outer_radius, spec.cells_around, spec.cells_through,
                center=spec.center,
            )  # fmt: skip
        if isinstance(spec, RectangleMeshSpec):
            return generate.rectangle(spec.origin, spec.size, spec.cells)
        if isinstance(spec, BoxMeshSpec):
            return generate.box(spec.origin, spec.size, spec.cells)
        if isinstance(spec, HollowTorusMeshSpec):
            return generate.hollow_torus(
                spec.major_radius, spec.tube_outer_radius, spec.wall_thickness,
                spec.cells_major, spec.cells_minor, spec.cells_wall,
                center=spec.center, axis=spec.axis,
            )  # fmt: skip
        if isinstance(spec, FileMeshSpec):
            try:
                mesh = read_mesh(spec.path)
            except MeshError as exc:  # a bad file is an input error of the path key
                raise ScenarioError(f"{key}.path", str(exc)) from exc
            if mesh.n_cells > MAX_CELLS_PER_BODY:
                raise ScenarioError(
                    f"{key}.path",
                    f"{spec.path.name} has {mesh.n_cells} cells, more than the limit of "
                    f"{MAX_CELLS_PER_BODY} cells per body",
                )
            return mesh
    except MeshError as exc:
        raise ScenarioError(key, str(exc)) from exc
    raise ScenarioError(key, f"unsupported mesh spec {type(spec).__name__}")


def make_scheme(scenario: Scenario) -> Scheme:
    """The time-integration scheme named in ``simulation.integrator``."""
    kind = scenario.simulation.integrator
    if kind is IntegratorKind.ENERGY_MOMENTUM:
        return EnergyMomentum()
    if kind is IntegratorKind.MIDPOINT:
        return ImplicitMidpoint()
    if kind is IntegratorKind.NEWMARK:
        return NewmarkHHT(0.0)
    if kind is IntegratorKind.HHT:
        return NewmarkHHT(scenario.simulation.hht_alpha)
    return QuasiStatic()


def _spin_velocity(
    X: FloatArray, masses: FloatArray, v0: FloatArray, omega: FloatArray
) -> FloatArray:
    """V = v0 + omega x (X - X_c), X_c the centre of mass. *Shape:* ``(n_nodes, dim)``."""
    xc = (masses[:, None] * X).sum(axis=0) / masses.sum()
    r = X - xc
    if X.shape[1] == 2:
        w = float(omega[0]) if omega.size else 0.0
        spin = w * np.column_stack([-r[:, 1], r[:, 0]])
    else:
        spin = np.cross(omega if omega.size else np.zeros(3), r)
    return v0[None, :] + spin


def _check_set(mesh: Mesh, name: str, key: str, facets: bool) -> None:
    sets = mesh.facet_sets if facets else mesh.node_sets
    if name not in sets:
        kind = "facet" if facets else "node"
        known = ", ".join(sorted(sets)) or "none"
        raise ScenarioError(key, f"unknown {kind} set {name!r} in the mesh (known: {known})")


def _nodal_constraints(
    bodies: list[tuple[BodySpec, BodyModel]], dim: int, X: FloatArray
) -> list[Constraint]:
    """Merge held sets and prescribed motions into one block, one row per constrained dof."""
    per_dof: dict[int, tuple[float, float, str]] = {}
    for i, (spec, b) in enumerate(bodies):
        items: list[tuple[str, FloatArray, float, str]] = []
        for j, name in enumerate(spec.fixed):
            key = f"body[{i}].fixed[{j}]"
            _check_set(b.mesh, name, key, facets=False)
            items.append((name, np.zeros(dim), 0.0, key))
        for j, p in enumerate(spec.prescribed):
            key = f"body[{i}].prescribed[{j}].node_set"
            _check_set(b.mesh, p.node_set, key, facets=False)
            items.append((p.node_set, np.asarray(p.displacement, float), p.ramp_time, key))
        for name, disp, ramp, key in items:
            for node in b.mesh.node_sets[name] + b.node_offset:
                for k in range(dim):
                    dof = int(node) * dim + k
                    new = (float(disp[k]), float(ramp), key)
                    old = per_dof.get(dof)
                    if old is not None and (old[0], old[1]) != new[:2]:
                        raise ScenarioError(
                            key, f"node {int(node) - b.node_offset} is also constrained by "
                            f"{old[2]} with a different motion"
                        )  # fmt: skip
                    per_dof[dof] = new
    if not per_dof:
        return []
    dofs = np.array(sorted(per_dof), dtype=np.int64)
    disp_all = np.array([per_dof[d][0] for d in dofs])
    ramp_all = np.array([per_dof[d][1] for d in dofs])
    return [
        NodalConstraint(dofs, X.ravel()[dofs], disp_all, ramp_all, X.size, "fixed/prescribed sets")
    ]


def _surface(body: BodyModel, set_name: str | None, key: str) -> IntArray:
    """Outward facets of a contact surface in global node ids."""
    if set_name is None:
        facets = boundary_facets(body.mesh.cells, body.mesh.cell_type)
    else:
        _check_set(body.mesh, set_name, key, facets=True)
        facets = np.asarray(body.mesh.facet_sets[set_name])
    return np.ascontiguousarray(facets + body.node_offset, dtype=np.int64)


def _contact_blocks(
    specs: tuple[ContactSpec, ...], bodies: dict[str, BodyModel], X: FloatArray, L: float
) -> tuple[ContactBlock, ...]:
    """Unilateral constraint blocks of the declared contact pairs (2D or 3D)."""
    out = []
    for i, c in enumerate(specs):
        nm = bodies[c.nonmortar_body]
        mo = bodies[c.mortar_body]
        s = _surface(nm, c.nonmortar_set, f"contact[{i}].nonmortar")
        m = _surface(mo, c.mortar_set, f"contact[{i}].mortar")
        for key, facets in ((f"contact[{i}].nonmortar", s), (f"contact[{i}].mortar", m)):
            if facets.shape[0] == 0:
                raise ScenarioError(key, "the contact surface has no facets")
        label = f"{c.nonmortar} -> {c.mortar}"
        con: UnilateralConstraint
        if s.shape[1] == 4:  # quad faces of hex8 bodies
            size = max(face_areas(X, s).max(), face_areas(X, m).max()) ** 0.5
            margin3 = c.search_margin * float(size)
            if c.method is ContactMethod.MORTAR:
                con = MortarContact3D(label, s, m, X.size, margin3, L)
            else:
                con = NodeToSegmentContact3D(label, s, m, X.size, margin3, L, X)
        else:
            lengths = np.linalg.norm(X[s[:, 1]] - X[s[:, 0]], axis=1)
            lengths_m = np.linalg.norm(X[m[:, 1]] - X[m[:, 0]], axis=1)
            margin = c.search_margin * float(max(lengths.max(), lengths_m.max()))
            if c.method is ContactMethod.MORTAR:
                con = MortarContact2D(label, s, m, X.size, margin, L, nm.thickness)
            else:
                con = NodeToSegmentContact2D(label, s, m, X.size, margin, L, nm.thickness, X)
        out.append(ContactBlock(con, c.impact is ImpactTreatment.ENERGY_CONSISTENT))
    return tuple(out)


def build_model(scenario: Scenario) -> Model:
    """Assemble the :class:`Model` of a validated scenario.

    Raises:
        ScenarioError: For problems only visible with the meshes (unknown set names of file
            meshes, conflicting constraints, inverted reference cells), with the key path.
    """
    dim = scenario.dim
    lumped = scenario.simulation.mass is MassKind.LUMPED
    meshes = [build_mesh(b.mesh, f"body[{i}].mesh") for i, b in enumerate(scenario.bodies)]
    total = sum(m.n_cells for m in meshes)
    if total > MAX_CELLS_PER_BODY:
        raise ScenarioError(
            "body",
            f"the bodies have {total} cells together, more than the limit of "
            f"{MAX_CELLS_PER_BODY} (got {len(meshes)} bodies)",
        )
    for i, (body_spec, mesh) in enumerate(zip(scenario.bodies, meshes, strict=True)):
        if mesh.dim != body_spec.dim:
            raise ScenarioError(
                f"body[{i}].mesh.dim",
                f"the mesh file holds a {mesh.dim}D mesh ({mesh.cell_type.value} cells) "
                f"(got {body_spec.dim})",
            )
    n_nodes = sum(m.n_nodes for m in meshes)
    offsets = np.cumsum([0] + [m.n_nodes for m in meshes])
    bodies: list[tuple[BodySpec, BodyModel]] = []
    node_mass = sp.csr_matrix((n_nodes, n_nodes))
    for i, (spec, mesh) in enumerate(zip(scenario.bodies, meshes, strict=True)):
        thickness = spec.thickness if dim == 2 else 1.0
        try:
            geo = cell_geometry(mesh, thickness)
        except MeshError as exc:
            raise ScenarioError(f"body[{i}].mesh", str(exc)) from exc
        mat = spec.material
        lam, mu = lame_parameters(mat.youngs_modulus, mat.poisson_ratio)
        model_id = (
            MODEL_SVK if mat.model is MaterialModel.SAINT_VENANT_KIRCHHOFF else MODEL_NEO_HOOKE
        )
        cells = mesh.cells + int(offsets[i])
        b = BodyModel(
            spec.name, mesh, int(offsets[i]), model_id, lam, mu, mat.density, thickness, geo,
            np.ascontiguousarray(cells), cell_dof_table(cells, dim),
        )  # fmt: skip
        bodies.append((spec, b))
        node_mass = node_mass + node_mass_matrix(
            cells, geo.N, geo.wdV, mat.density, n_nodes, lumped
        )
    X = np.concatenate([m.nodes for m in meshes], axis=0)
    masses = np.asarray(node_mass.sum(axis=1)).ravel()
    v0 = np.zeros((n_nodes, dim))
    loads: list[DeadLoad] = []
    for i, (spec, b) in enumerate(bodies):
        sl = b.node_slice
        v_lin = np.asarray(spec.initial_velocity, float) if spec.initial_velocity else np.zeros(dim)
        omega = np.asarray(spec.initial_angular_velocity, float)
        v0[sl] = _spin_velocity(X[sl], masses[sl], v_lin, omega)
        for j, tr in enumerate(spec.traction):
            _check_set(b.mesh, tr.facet_set, f"body[{i}].traction[{j}].facet_set", facets=True)
            f_local = facet_load_vector(
                b.mesh.nodes, b.mesh.facet_sets[tr.facet_set], b.mesh.cell_type,
                np.asarray(tr.traction, float), b.thickness,
            )  # fmt: skip
            f = np.zeros((n_nodes, dim))
            f[sl] = f_local
            loads.append(DeadLoad(f.ravel(), tr.ramp_time, f"{spec.name}.{tr.facet_set}"))
    constraints = _nodal_constraints(bodies, dim, X)
    v_flat = v0.ravel()
    q0 = X.ravel().copy()
    for c in constraints:
        # constrained dofs start on their constraint with its velocity: at rest where held,
        # with the ramp rate where a motion is prescribed; a ramp of length 0 applies the whole
        # displacement at t = 0 (the set starts displaced, at rest)
        assert isinstance(c, NodalConstraint)
        v_flat[c.dofs] = c.rate(0.0)
        q0[c.dofs] = c.target(0.0)
    L = float(np.linalg.norm(X.max(axis=0) - X.min(axis=0)))
    contacts = _contact_blocks(scenario.contacts, {b.name: b for _, b in bodies}, X, L)
    return Model(
        dim=dim,
        bodies=tuple(b for _, b in bodies),
        reference=X,
        mass=dof_mass_matrix(node_mass.tocsr(), dim),
        constraints=tuple(constraints),
        loads=tuple(loads),
        q0=q0,
        v0=v_flat,
        contacts=contacts,
    )


def run_settings(scenario: Scenario) -> RunSettings:
    """Step size, end time, output cadence, Newton options and solver of a scenario."""
    sim, sol = scenario.simulation, scenario.solver
    adaptive = None
    if sim.adaptive:
        adaptive = AdaptiveStepping(
            min_step=sim.min_time_step or sim.time_step / 2.0**sol.max_step_cuts,
            max_step=sim.max_time_step or sim.time_step,
            growth=sim.step_growth,
            grow_after=sim.grow_after,
        )
    return RunSettings(
        time_step=sim.time_step,
        end_time=sim.end_time,
        output_every=sim.output_every,
        segmentation_times=sim.segmentation_times,
        newton=NewtonOptions(
            sol.residual_tolerance,
            sol.increment_tolerance,
            sol.max_iterations,
            sol.max_step_cuts,
            sol.reuse_factorisation,
        ),
        linear_solver=sol.linear_solver.value,
        factor_precision=sol.factor_precision.value,
        reproducible=sol.reproducible,
        contact_tolerance=sol.contact_tolerance,
        max_active_set_iterations=sol.max_active_set_iterations,
        adaptive=adaptive,
    )


def build(scenario: Scenario) -> Problem:
    """Model, scheme and settings of a scenario."""
    return Problem(build_model(scenario), make_scheme(scenario), run_settings(scenario))


__all__ = ["Problem", "build", "build_mesh", "build_model", "make_scheme", "run_settings"]
