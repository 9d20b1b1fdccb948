import tomllib
from pathlib import Path

import pytest

from emcontact.scenario.builtin import builtin_names
from emcontact.scenario.load import (
    dump_scenario,
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
)
from emcontact.scenario.schema import (
    BodySpec,
    BoxMeshSpec,
    FileMeshSpec,
    IntegratorKind,
    LinearSolverChoice,
    MassKind,
    MaterialModel,
    MaterialSpec,
    PrescribedMotionSpec,
    RectangleMeshSpec,
    RingMeshSpec,
    Scenario,
    SimulationSpec,
    SolverSpec,
    TractionSpec,
)


def rich_2d(tmp_path: Path) -> Scenario:
    mesh_file = tmp_path / "meshes" / "plate.msh"
    mesh_file.parent.mkdir(exist_ok=True)
    mesh_file.write_text("dummy")
    mat = MaterialSpec(
        model=MaterialModel.SAINT_VENANT_KIRCHHOFF,
        youngs_modulus=210.0,
        poisson_ratio=0.25,
        density=7.8e-3,
    )
    return Scenario(
        name="rich",
        simulation=SimulationSpec(
            integrator=IntegratorKind.HHT,
            time_step=0.002,
            end_time=0.5,
            output_every=0,
            mass=MassKind.LUMPED,
            hht_alpha=-0.3,
            description="A scenario that uses every feature",
        ),
        solver=SolverSpec(
            linear_solver=LinearSolverChoice.SUPERLU,
            residual_tolerance=1e-8,
            increment_tolerance=1e-9,
            max_iterations=12,
            max_step_cuts=0,
        ),
        bodies=(
            BodySpec(
                name="ring",
                mesh=RingMeshSpec(
                    center=(1.0, -2.0),
                    inner_radius=0.9,
                    outer_radius=1.0,
                    cells_around=48,
                    cells_through=3,
                ),
                material=mat,
                thickness=0.1,
                initial_velocity=(0.5, -0.25),
                initial_angular_velocity=(1.5,),
                traction=(TractionSpec(facet_set="outer", traction=(0.0, -1.0), ramp_time=0.1),),
            ),
            BodySpec(
                name="block_1",
                mesh=RectangleMeshSpec(origin=(-5.0, -3.0), size=(10.0, 1.0), cells=(20, 2)),
                material=mat,
                fixed=("bottom",),
                prescribed=(
                    PrescribedMotionSpec(node_set="top", displacement=(0.1, -0.2), ramp_time=0.2),
                ),
            ),
            BodySpec(name="plate", mesh=FileMeshSpec(path=mesh_file, dim=2), material=mat),
        ),
    )


def test_round_trip_rich_scenario(tmp_path: Path) -> None:
    s = rich_2d(tmp_path)
    out = tmp_path / "out" / "rich.toml"
    out.parent.mkdir()
    dump_scenario(s, out)
    back = load_scenario(out)
    assert back == s
    assert back.base_dir == out.parent.resolve()
    assert scenario_from_dict(scenario_to_dict(s)) == s


@pytest.mark.parametrize("name", builtin_names())
def test_round_trip_builtins(tmp_path: Path, name: str) -> None:
    s = load_scenario(name)
    path = tmp_path / f"{name}.toml"
    dump_scenario(s, path)
    assert load_scenario(path) == s
    assert scenario_from_dict(scenario_to_dict(s), name=name) == s


def test_round_trip_3d_defaults(tmp_path: Path) -> None:
    s = Scenario(
        simulation=SimulationSpec(time_step=0.1, end_time=1),
        bodies=(
            BodySpec(
                name="b",
                mesh=BoxMeshSpec(size=(1, 2, 3), cells=(1, 2, 3)),
                material=MaterialSpec(
                    model=MaterialModel.NEO_HOOKEAN, youngs_modulus=1, poisson_ratio=0, density=1
                ),
            ),
        ),
    )
    path = tmp_path / "x.toml"
    dump_scenario(s, path)
    assert load_scenario(path) == s


def test_to_dict_writes_every_default(tmp_path: Path) -> None:
    d = scenario_to_dict(load_scenario("free_flight_2d"))
    assert set(d) == {"name", "description", "simulation", "solver", "body"}
    assert set(d["simulation"]) == {
        "integrator", "time_step", "end_time", "output_every", "mass", "hht_alpha",
        "segmentation_times", "adaptive", "min_time_step", "max_time_step", "step_growth",
        "grow_after",
    }  # fmt: skip
    assert set(d["solver"]) == {
        "linear_solver", "residual_tolerance", "increment_tolerance", "max_iterations",
        "max_step_cuts", "reuse_factorisation", "factor_precision", "reproducible",
    }  # fmt: skip
    body = d["body"][0]
    assert set(body) == {
        "name", "mesh", "material", "thickness", "initial_velocity",
        "initial_angular_velocity", "fixed", "prescribed", "traction",
    }  # fmt: skip
    assert body["mesh"]["generator"] == "rectangle"
    assert body["initial_angular_velocity"] == 2.0
    assert d["simulation"]["integrator"] == "energy_momentum"
    assert type(d["simulation"]["integrator"]) is str


def test_dumped_file_is_plain_toml(tmp_path: Path) -> None:
    s = rich_2d(tmp_path)
    path = tmp_path / "rich.toml"
    dump_scenario(s, path)
    data = tomllib.loads(path.read_text())
    assert data["body"][2]["mesh"]["path"] == str((tmp_path / "meshes" / "plate.msh").resolve())
    assert data["body"][1]["prescribed"][0]["node_set"] == "top"
    assert data["description"] == "A scenario that uses every feature"
