import dataclasses
from pathlib import Path

import numpy as np
import pytest

from emcontact.errors import ScenarioError
from emcontact.scenario.schema import (
    GENERATOR_SETS,
    MAX_CELLS_PER_BODY,
    BodySpec,
    BoxMeshSpec,
    FileMeshSpec,
    HollowTorusMeshSpec,
    IntegratorKind,
    LinearSolverChoice,
    MassKind,
    MaterialModel,
    MaterialSpec,
    MeshGenerator,
    PrescribedMotionSpec,
    RectangleMeshSpec,
    RingMeshSpec,
    Scenario,
    SimulationSpec,
    SolverSpec,
)

MAT = MaterialSpec(
    model=MaterialModel.NEO_HOOKEAN, youngs_modulus=100, poisson_ratio=0.3, density=1e-3
)


def test_enum_spellings() -> None:
    assert [k.value for k in IntegratorKind] == [
        "energy_momentum", "midpoint", "newmark", "hht", "static"
    ]  # fmt: skip
    assert [k.value for k in MassKind] == ["consistent", "lumped"]
    assert [k.value for k in MaterialModel] == ["saint_venant_kirchhoff", "neo_hookean"]
    assert [k.value for k in MeshGenerator] == ["ring", "rectangle", "box", "hollow_torus", "file"]
    assert [k.value for k in LinearSolverChoice] == ["auto", "pardiso", "superlu"]


def test_defaults() -> None:
    sim = SimulationSpec(time_step=0.01, end_time=1)
    assert sim.integrator is IntegratorKind.ENERGY_MOMENTUM
    assert sim.output_every == 10
    assert sim.mass is MassKind.CONSISTENT
    assert sim.hht_alpha == -0.1
    assert sim.description == ""
    assert isinstance(sim.end_time, float)
    solver = SolverSpec()
    assert solver.linear_solver is LinearSolverChoice.AUTO
    assert (solver.residual_tolerance, solver.increment_tolerance) == (1e-10, 1e-10)
    assert (solver.max_iterations, solver.max_step_cuts) == (30, 4)


def test_strings_become_enum_members() -> None:
    sim = SimulationSpec(integrator="hht", time_step=0.1, end_time=1, mass="lumped")  # type: ignore[arg-type]
    assert sim.integrator is IntegratorKind.HHT
    assert sim.mass is MassKind.LUMPED
    mat = MaterialSpec(model="neo_hookean", youngs_modulus=1, poisson_ratio=0, density=1)  # type: ignore[arg-type]
    assert mat.model is MaterialModel.NEO_HOOKEAN


def test_frozen_and_hashable() -> None:
    sim = SimulationSpec(time_step=0.1, end_time=1)
    with pytest.raises(dataclasses.FrozenInstanceError):
        sim.time_step = 0.2  # type: ignore[misc]
    assert hash(sim) == hash(SimulationSpec(time_step=0.1, end_time=1.0))


def test_mesh_properties() -> None:
    ring = RingMeshSpec(inner_radius=1, outer_radius=2, cells_around=8, cells_through=2)
    assert (ring.generator, ring.dim, ring.n_cells, ring.center) == (
        MeshGenerator.RING, 2, 16, (0.0, 0.0)
    )  # fmt: skip
    rect = RectangleMeshSpec(size=(2, 1), cells=(4, 2))
    assert (rect.generator, rect.dim, rect.n_cells, rect.origin) == (
        MeshGenerator.RECTANGLE, 2, 8, (0.0, 0.0)
    )  # fmt: skip
    box = BoxMeshSpec(size=(1, 1, 1), cells=(2, 3, 4))
    assert (box.generator, box.dim, box.n_cells) == (MeshGenerator.BOX, 3, 24)
    torus = HollowTorusMeshSpec(
        major_radius=76, tube_outer_radius=24, wall_thickness=4.5,
        cells_major=104, cells_minor=30, cells_wall=1,
    )  # fmt: skip
    assert (torus.generator, torus.dim, torus.n_cells) == (MeshGenerator.HOLLOW_TORUS, 3, 3120)
    assert torus.axis == (0.0, 0.0, 1.0)
    assert torus.center == (0.0, 0.0, 0.0)
    f = FileMeshSpec(path="a/b.msh", dim=3)  # type: ignore[arg-type]
    assert (f.generator, f.dim, f.path, f.named_sets) == (
        MeshGenerator.FILE, 3, Path("a/b.msh"), None
    )  # fmt: skip
    assert ring.named_sets == GENERATOR_SETS[MeshGenerator.RING] == ("outer", "inner")
    assert rect.named_sets == ("left", "right", "bottom", "top")
    assert box.named_sets == ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")
    assert torus.named_sets == ("outer", "inner")


def test_numpy_values_accepted() -> None:
    rect = RectangleMeshSpec(origin=np.array([1.0, 2.0]), size=np.array([2, 1]), cells=(4, 2))  # type: ignore[arg-type]
    assert rect.origin == (1.0, 2.0)
    assert all(type(x) is float for x in rect.size)
    body = BodySpec(name="b", mesh=rect, material=MAT, initial_velocity=np.zeros(2))  # type: ignore[arg-type]
    assert body.initial_velocity == (0.0, 0.0)


def test_body_defaults_depend_on_dimension() -> None:
    b2 = BodySpec(name="a", mesh=RectangleMeshSpec(size=(1, 1), cells=(1, 1)), material=MAT)
    assert b2.initial_velocity == (0.0, 0.0)
    assert b2.initial_angular_velocity == (0.0,)
    assert b2.thickness == 1.0
    assert (b2.fixed, b2.prescribed, b2.traction) == ((), (), ())
    b3 = BodySpec(name="b", mesh=BoxMeshSpec(size=(1, 1, 1), cells=(1, 1, 1)), material=MAT)
    assert b3.initial_velocity == (0.0, 0.0, 0.0)
    assert b3.initial_angular_velocity == (0.0, 0.0, 0.0)
    assert b3.dim == 3


def test_2d_angular_velocity_scalar_or_one_tuple() -> None:
    mesh = RectangleMeshSpec(size=(1, 1), cells=(1, 1))
    a = BodySpec(name="a", mesh=mesh, material=MAT, initial_angular_velocity=2)  # type: ignore[arg-type]
    b = BodySpec(name="a", mesh=mesh, material=MAT, initial_angular_velocity=(2.0,))
    assert a == b
    assert a.initial_angular_velocity == (2.0,)


def test_body_errors_use_relative_keys() -> None:
    mesh = RectangleMeshSpec(size=(1, 1), cells=(1, 1))
    with pytest.raises(ScenarioError) as info:
        BodySpec(
            name="a",
            mesh=mesh,
            material=MAT,
            prescribed=(PrescribedMotionSpec(node_set="lft", displacement=(0, 0)),),
        )
    assert info.value.key == "prescribed[0].node_set"
    assert "did you mean 'left'?" in info.value.message


def test_file_mesh_defers_set_check() -> None:
    body = BodySpec(
        name="f", mesh=FileMeshSpec(path=Path("x.msh"), dim=2), material=MAT, fixed=("clamp",)
    )
    assert body.fixed == ("clamp",)


def test_cell_limit() -> None:
    RectangleMeshSpec(size=(1, 1), cells=(1000, MAX_CELLS_PER_BODY // 1000))
    with pytest.raises(ScenarioError) as info:
        RectangleMeshSpec(size=(1, 1), cells=(1000, MAX_CELLS_PER_BODY // 1000 + 1))
    assert info.value.key == "cells"


def test_scenario_checks_and_helpers() -> None:
    mesh = RectangleMeshSpec(size=(1, 1), cells=(1, 1))
    a = BodySpec(name="left", mesh=mesh, material=MAT)
    b = BodySpec(name="right", mesh=mesh, material=MAT)
    sim = SimulationSpec(time_step=0.1, end_time=1)
    s = Scenario(simulation=sim, bodies=[a, b])  # type: ignore[arg-type]
    assert s.bodies == (a, b)
    assert s.dim == 2
    assert s.solver == SolverSpec()
    assert s.body("right") is b
    with pytest.raises(ScenarioError, match="did you mean 'right'"):
        s.body("rigth")
    assert s == Scenario(simulation=sim, bodies=(a, b), base_dir=Path("elsewhere"))
    assert s != Scenario(simulation=sim, bodies=(a, b), name="other")
    with pytest.raises(ScenarioError) as info:
        Scenario(simulation=sim, bodies=())
    assert info.value.key == "body"
    with pytest.raises(ScenarioError) as info:
        Scenario(simulation=sim, bodies=(a, a))
    assert info.value.key == "body[1].name"
