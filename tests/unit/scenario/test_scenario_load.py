from pathlib import Path

import pytest

from emcontact.errors import ScenarioError
from emcontact.scenario.load import load_scenario, scenario_from_dict
from emcontact.scenario.schema import FileMeshSpec, RingMeshSpec

RING_TOML = """
[simulation]
integrator = "energy_momentum"
time_step = 0.01
end_time = 2.0
output_every = 10
[[body]]
name = "ring"
mesh = { generator = "ring", center = [0.0, 0.0], inner_radius = 9.0, outer_radius = 10.0, cells_around = 32, cells_through = 2 }
material = { model = "saint_venant_kirchhoff", youngs_modulus = 100.0, poisson_ratio = 0.1, density = 0.001 }
initial_velocity = [1.0, 0.0]
initial_angular_velocity = 0.5
fixed = []
"""  # noqa: E501


def test_load_example_file(tmp_path: Path) -> None:
    path = tmp_path / "my_ring.toml"
    path.write_text(RING_TOML)
    s = load_scenario(path)
    assert s.name == "my_ring"
    assert s.base_dir == tmp_path.resolve()
    assert s.dim == 2
    (ring,) = s.bodies
    assert isinstance(ring.mesh, RingMeshSpec)
    assert ring.mesh.cells_around == 32
    assert ring.initial_angular_velocity == (0.5,)
    assert ring.thickness == 1.0
    assert s.solver.max_iterations == 30
    assert load_scenario(str(path)) == s


def test_top_level_name_and_description(tmp_path: Path) -> None:
    path = tmp_path / "x.toml"
    path.write_text('name = "demo"\ndescription = "hello"\n' + RING_TOML)
    s = load_scenario(path)
    assert s.name == "demo"
    assert s.simulation.description == "hello"


def test_description_in_both_places_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "x.toml"
    path.write_text(
        'description = "a"\n' + RING_TOML.replace("[simulation]", '[simulation]\ndescription = "b"')
    )
    with pytest.raises(ScenarioError, match="description"):
        load_scenario(path)


def test_missing_file_lists_builtins(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario(tmp_path / "nope.toml")
    assert info.value.key == "scenario"
    assert "free_flight_2d" in str(info.value)


def test_unknown_name_suggests_builtin() -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario("tori_free_fligth")
    assert info.value.key == "scenario"
    assert "did you mean 'tori_free_flight'?" in str(info.value)


def test_directory_is_not_a_scenario(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario(tmp_path)
    assert info.value.key == "scenario"


def test_toml_syntax_error_names_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text("[simulation]\ntime_step = 0.01\nend_time = = 2\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert "broken.toml" in str(info.value)
    assert "line 3" in str(info.value)


def test_file_local_file_wins_over_builtin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "free_flight_2d").write_text('name = "local"\n' + RING_TOML)
    monkeypatch.chdir(tmp_path)
    assert load_scenario("free_flight_2d").name == "local"


def test_file_mesh_resolved_against_scenario_folder(tmp_path: Path) -> None:
    (tmp_path / "meshes").mkdir()
    mesh_file = tmp_path / "meshes" / "m.msh"
    mesh_file.write_text("dummy")
    path = tmp_path / "s.toml"
    path.write_text(
        RING_TOML.replace(
            'mesh = { generator = "ring", center = [0.0, 0.0], inner_radius = 9.0, '
            "outer_radius = 10.0, cells_around = 32, cells_through = 2 }",
            'mesh = { generator = "file", path = "meshes/m.msh", dim = 2 }',
        ).replace("fixed = []", 'fixed = ["anything_goes"]')
    )
    s = load_scenario(path)
    mesh = s.bodies[0].mesh
    assert isinstance(mesh, FileMeshSpec)
    assert mesh.path == mesh_file.resolve()
    assert mesh.dim == 2
    assert s.bodies[0].fixed == ("anything_goes",)


def test_file_mesh_without_base_uses_cwd(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "m.vtu").write_text("dummy")
    monkeypatch.chdir(tmp_path)
    data = {
        "simulation": {"time_step": 0.1, "end_time": 1.0},
        "body": [
            {
                "name": "b",
                "mesh": {"generator": "file", "path": "m.vtu", "dim": 3},
                "material": {
                    "model": "neo_hookean",
                    "youngs_modulus": 1.0,
                    "poisson_ratio": 0.2,
                    "density": 1.0,
                },
            }
        ],
    }
    s = scenario_from_dict(data)
    assert s.base_dir is None
    mesh = s.bodies[0].mesh
    assert isinstance(mesh, FileMeshSpec)
    assert mesh.path == (tmp_path / "m.vtu").resolve()
    assert s.bodies[0].initial_velocity == (0.0, 0.0, 0.0)
    assert s.bodies[0].initial_angular_velocity == (0.0, 0.0, 0.0)
