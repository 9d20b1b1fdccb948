import pytest

from emcontact.errors import ScenarioError
from emcontact.scenario.builtin import builtin_names, builtin_path, list_builtin
from emcontact.scenario.load import load_scenario
from emcontact.scenario.schema import (
    BoxMeshSpec,
    HollowTorusMeshSpec,
    IntegratorKind,
    MaterialModel,
    RectangleMeshSpec,
)

EXPECTED = {"free_flight_2d", "free_flight_3d", "tori_free_flight"}


def test_list_builtin_has_names_and_one_line_descriptions() -> None:
    entries = list_builtin()
    assert EXPECTED <= {name for name, _ in entries}
    assert [name for name, _ in entries] == sorted(name for name, _ in entries)
    for name, description in entries:
        assert description, name
        assert "\n" not in description


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_each_builtin_loads(name: str) -> None:
    path = builtin_path(name)
    assert path.is_file()
    assert path.suffix == ".toml"
    scenario = load_scenario(name)
    assert scenario.name == name
    assert scenario.base_dir == path.parent.resolve()
    assert scenario.simulation.description
    assert scenario == load_scenario(path)


@pytest.mark.parametrize("name", sorted(builtin_names()))
def test_every_shipped_builtin_loads(name: str) -> None:
    load_scenario(name)


def test_free_flight_2d_content() -> None:
    s = load_scenario("free_flight_2d")
    assert s.dim == 2
    assert s.simulation.integrator is IntegratorKind.ENERGY_MOMENTUM
    assert s.simulation.time_step == 0.01
    assert s.simulation.end_time == 2.0
    (bar,) = s.bodies
    assert isinstance(bar.mesh, RectangleMeshSpec)
    assert bar.mesh.size == (10.0, 2.0)
    assert bar.mesh.cells == (10, 2)
    assert bar.material.model is MaterialModel.NEO_HOOKEAN
    assert (bar.material.youngs_modulus, bar.material.poisson_ratio) == (100.0, 0.3)
    assert bar.material.density == 0.001
    assert bar.initial_velocity == (1.0, 0.5)
    assert bar.initial_angular_velocity == (2.0,)
    assert s.simulation.description == (
        "Free flight of a spinning elastic bar (2D): energy and momenta conserved"
    )


def test_free_flight_3d_content() -> None:
    s = load_scenario("free_flight_3d")
    assert s.dim == 3
    (block,) = s.bodies
    assert isinstance(block.mesh, BoxMeshSpec)
    assert block.mesh.size == (4.0, 1.0, 1.0)
    assert block.mesh.cells == (4, 1, 1)
    assert block.initial_angular_velocity == (0.0, 0.0, 2.0)
    assert s.simulation.end_time == 1.0
    assert s.simulation.time_step == 0.01


def test_tori_free_flight_content() -> None:
    s = load_scenario("tori_free_flight")
    assert s.dim == 3
    left, right = s.bodies
    for body in (left, right):
        mesh = body.mesh
        assert isinstance(mesh, HollowTorusMeshSpec)
        assert (mesh.major_radius, mesh.tube_outer_radius, mesh.wall_thickness) == (
            76.0,
            24.0,
            4.5,
        )
        assert mesh.n_cells == 3120
        assert body.material.youngs_modulus == 2250.0
        assert body.material.poisson_ratio == 0.3
        assert body.material.density == 0.1
    assert isinstance(left.mesh, HollowTorusMeshSpec)
    assert isinstance(right.mesh, HollowTorusMeshSpec)
    assert left.mesh.center == (-110.0, 0.0, 0.0)
    assert left.mesh.axis == (0.0, 0.0, 1.0)
    assert right.mesh.center == (110.0, 0.0, 0.0)
    assert right.mesh.axis == (1.0, 0.0, 0.0)
    assert left.initial_velocity == (30.0, 0.0, 23.0)
    assert right.initial_velocity == (0.0, 0.0, 0.0)
    assert (s.simulation.time_step, s.simulation.end_time) == (0.01, 0.1)


def test_unknown_builtin_name() -> None:
    with pytest.raises(ScenarioError) as info:
        builtin_path("free_flight_2")
    assert info.value.key == "scenario"
    assert "did you mean 'free_flight_2d'?" in str(info.value)
    assert "tori_free_flight" in str(info.value)
