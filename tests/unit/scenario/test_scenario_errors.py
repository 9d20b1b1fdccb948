"""A table of malformed scenarios: each must fail with the right key path in the message."""

import copy
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from emcontact.errors import ScenarioError
from emcontact.scenario.load import scenario_from_dict
from tests.scenario_edits import Data, drop, put, rename


def ring_body(name: str = "ring") -> Data:
    return {
        "name": name,
        "mesh": {
            "generator": "ring",
            "center": [0.0, 0.0],
            "inner_radius": 9.0,
            "outer_radius": 10.0,
            "cells_around": 32,
            "cells_through": 2,
        },
        "material": {
            "model": "saint_venant_kirchhoff",
            "youngs_modulus": 100.0,
            "poisson_ratio": 0.1,
            "density": 0.001,
        },
        "initial_velocity": [1.0, 0.0],
        "initial_angular_velocity": 0.5,
        "fixed": [],
    }


def box_body(name: str = "box") -> Data:
    return {
        "name": name,
        "mesh": {"generator": "box", "size": [4.0, 1.0, 1.0], "cells": [4, 1, 1]},
        "material": {
            "model": "neo_hookean",
            "youngs_modulus": 100.0,
            "poisson_ratio": 0.3,
            "density": 0.001,
        },
    }


def torus_mesh() -> Data:
    return {
        "generator": "hollow_torus",
        "major_radius": 76.0,
        "tube_outer_radius": 24.0,
        "wall_thickness": 4.5,
        "cells_major": 104,
        "cells_minor": 30,
        "cells_wall": 1,
    }


def base() -> Data:
    return {
        "simulation": {"integrator": "energy_momentum", "time_step": 0.01, "end_time": 2.0},
        "body": [ring_body()],
    }


def add_body(body: Data) -> Callable[[Data], None]:
    return lambda d: d["body"].append(body)


def only_box(**changes: Any) -> Callable[[Data], None]:
    def mutate(d: Data) -> None:
        body = box_body()
        body.update(changes)
        d["body"] = [body]

    return mutate


def only_torus(**mesh_changes: Any) -> Callable[[Data], None]:
    def mutate(d: Data) -> None:
        body = box_body("torus")
        body["mesh"] = torus_mesh() | mesh_changes
        d["body"] = [body]

    return mutate


def as_rectangle(**body_changes: Any) -> Callable[[Data], None]:
    def mutate(d: Data) -> None:
        body = d["body"][0]
        body["mesh"] = {"generator": "rectangle", "size": [10.0, 2.0], "cells": [10, 2]}
        body.update(body_changes)

    return mutate


M = "body/0/material"
G = "body/0/mesh"

CASES: list[tuple[str, Callable[[Data], None] | Data, str, str]] = [
    # material ranges
    ("nu_half", put(f"{M}/poisson_ratio", 0.5), "body[0].material.poisson_ratio", "-1 < x < 0.5"),
    ("nu_minus_one", put(f"{M}/poisson_ratio", -1), "body[0].material.poisson_ratio", "got -1"),
    ("density_zero", put(f"{M}/density", 0.0), "body[0].material.density", "x > 0"),
    ("density_neg", put(f"{M}/density", -1e-3), "body[0].material.density", "out of range"),
    ("E_zero", put(f"{M}/youngs_modulus", 0), "body[0].material.youngs_modulus", "got 0"),
    ("E_negative", put(f"{M}/youngs_modulus", -5.0), "body[0].material.youngs_modulus", "x > 0"),
    ("E_nan", put(f"{M}/youngs_modulus", math.nan), "body[0].material.youngs_modulus", "nan"),
    # time stepping
    ("dt_zero", put("simulation/time_step", 0.0), "simulation.time_step", "x > 0"),
    ("dt_negative", put("simulation/time_step", -0.01), "simulation.time_step", "got -0.01"),
    ("dt_nan", put("simulation/time_step", math.nan), "simulation.time_step", "got nan"),
    ("dt_inf", put("simulation/time_step", math.inf), "simulation.time_step", "got inf"),
    ("end_negative", put("simulation/end_time", -1.0), "simulation.end_time", "x >= 0"),
    ("end_inf", put("simulation/end_time", math.inf), "simulation.end_time", "finite"),
    ("output_neg", put("simulation/output_every", -1), "simulation.output_every", "x >= 0"),
    ("hht_alpha", put("simulation/hht_alpha", -0.5), "simulation.hht_alpha", "-1/3 <= x <= 0"),
    # solver
    ("tol_one", {"solver": {"residual_tolerance": 1.0}}, "solver.residual_tolerance", "0 < x < 1"),
    ("inc_tol", {"solver": {"increment_tolerance": 0}}, "solver.increment_tolerance", "0 < x"),
    ("max_it_0", {"solver": {"max_iterations": 0}}, "solver.max_iterations", "1 <= x <= 1000"),
    ("cuts_21", {"solver": {"max_step_cuts": 21}}, "solver.max_step_cuts", "0 <= x <= 20"),
    ("solver_x", {"solver": {"linear_solver": "mumps"}}, "solver.linear_solver", "'pardiso'"),
    ("solver_tbl", {"solver": 3}, "solver", "expected a table"),
    # meshes
    ("cells_around_0", put(f"{G}/cells_around", 0), "body[0].mesh.cells_around", "x >= 3"),
    ("cells_through_0", put(f"{G}/cells_through", 0), "body[0].mesh.cells_through", "x >= 1"),
    ("inner_eq_outer", put(f"{G}/inner_radius", 10.0), "body[0].mesh.inner_radius", "smaller"),
    ("inner_gt_outer", put(f"{G}/outer_radius", 5.0), "body[0].mesh.inner_radius", "outer_radius"),
    ("inner_zero", put(f"{G}/inner_radius", 0.0), "body[0].mesh.inner_radius", "x > 0"),
    ("center_len", put(f"{G}/center", [0.0]), "body[0].mesh.center", "list of 2 numbers"),
    ("gen_unknown", put(f"{G}/generator", "circle"), "body[0].mesh.generator", "'ring', 'rect"),
    ("gen_near", put(f"{G}/generator", "rnig"), "body[0].mesh.generator", "did you mean 'ring'?"),
    ("gen_missing", drop(f"{G}/generator"), "body[0].mesh.generator", "required key missing"),
    ("gen_type", put(f"{G}/generator", 1), "body[0].mesh.generator", "expected a string"),
    ("mesh_not_tbl", put(G, "ring"), "body[0].mesh", "expected a table"),
    (
        "mesh_key",
        rename(f"{G}/cells_around", "cells_arround"),
        "body[0].mesh.cells_arround",
        "did you mean 'cells_around'?",
    ),
    ("too_many_cells", put(f"{G}/cells_around", 3_000_000), "body[0].mesh", "exceed the limit"),
    (
        "rect_cells",
        as_rectangle(mesh={"generator": "rectangle", "size": [1, 1], "cells": [0, 1]}),
        "body[0].mesh.cells[0]",
        "x >= 1",
    ),
    (
        "box_size_0",
        only_box(mesh={"generator": "box", "size": [4, 0, 1], "cells": [1, 1, 1]}),
        "body[0].mesh.size[1]",
        "x > 0",
    ),
    (
        "box_cells_flt",
        only_box(mesh={"generator": "box", "size": [1, 1, 1], "cells": [1, 1.0, 1]}),
        "body[0].mesh.cells[1]",
        "expected an integer",
    ),
    (
        "box_too_big",
        only_box(mesh={"generator": "box", "size": [1, 1, 1], "cells": [200, 200, 200]}),
        "body[0].mesh.cells",
        "limit",
    ),
    ("torus_wall", only_torus(wall_thickness=24.0), "body[0].mesh.wall_thickness", "smaller"),
    (
        "torus_tube",
        only_torus(tube_outer_radius=80.0),
        "body[0].mesh.tube_outer_radius",
        "major_radius",
    ),
    ("torus_axis", only_torus(axis=[0, 0, 0]), "body[0].mesh.axis", "non-zero"),
    ("torus_minor", only_torus(cells_minor=2), "body[0].mesh.cells_minor", "x >= 3"),
    (
        "file_dim",
        put(G, {"generator": "file", "path": "m.msh", "dim": 2}),
        "body[0].mesh.path",
        "mesh file not found",
    ),
    # enums
    ("model_unknown", put(f"{M}/model", "hookean"), "body[0].material.model", "'neo_hookean'"),
    (
        "integrator",
        put("simulation/integrator", "leapfrog"),
        "simulation.integrator",
        "'energy_momentum', 'midpoint', 'newmark', 'hht', 'static'",
    ),
    (
        "integrator_near",
        put("simulation/integrator", "midpont"),
        "simulation.integrator",
        "did you mean 'midpoint'?",
    ),
    ("mass_kind", put("simulation/mass", "diagonal"), "simulation.mass", "'lumped'"),
    # unknown keys
    (
        "key_material",
        rename(f"{M}/youngs_modulus", "youngs_modul"),
        "body[0].material.youngs_modul",
        "did you mean 'youngs_modulus'?",
    ),
    ("key_top", rename("simulation", "simulaton"), "simulaton", "did you mean 'simulation'?"),
    (
        "key_body",
        rename("body/0/initial_velocity", "initial_velocty"),
        "body[0].initial_velocty",
        "did you mean 'initial_velocity'?",
    ),
    (
        "key_sim",
        put("simulation/timestep", 0.1),
        "simulation.timestep",
        "did you mean 'time_step'?",
    ),
    # wrong types
    (
        "dt_string",
        put("simulation/time_step", "0.01"),
        "simulation.time_step",
        "expected a number (got '0.01')",
    ),
    (
        "cells_float",
        put(f"{G}/cells_around", 32.0),
        "body[0].mesh.cells_around",
        "expected an integer (got 32.0)",
    ),
    (
        "output_bool",
        put("simulation/output_every", True),
        "simulation.output_every",
        "expected an integer (got True)",
    ),
    ("density_bool", put(f"{M}/density", True), "body[0].material.density", "expected a number"),
    ("name_int", put("body/0/name", 3), "body[0].name", "expected a string"),
    ("name_bad", put("body/0/name", "my ring"), "body[0].name", "letters, digits"),
    ("name_empty", put("body/0/name", ""), "body[0].name", "non-empty"),
    (
        "vel_elem",
        put("body/0/initial_velocity", [1.0, "a"]),
        "body[0].initial_velocity[1]",
        "expected a number (got 'a')",
    ),
    ("fixed_str", put("body/0/fixed", "outer"), "body[0].fixed", "list of strings"),
    ("desc_type", put("description", 5), "description", "expected a string"),
    ("body_table", put("body", ring_body()), "body", "array of tables"),
    ("body_empty", put("body", []), "body", "at least one body"),
    ("material_tbl", put(M, 1.0), "body[0].material", "expected a table"),
    # bodies
    ("dup_names", add_body(ring_body()), "body[1].name", "duplicate body name"),
    ("mixed_dims", add_body(box_body()), "body[1].mesh", "same dimension"),
    # required keys
    ("no_time_step", drop("simulation/time_step"), "simulation.time_step", "required key missing"),
    ("no_end_time", drop("simulation/end_time"), "simulation.end_time", "required key missing"),
    ("no_simulation", drop("simulation"), "simulation.time_step", "required key missing"),
    ("no_body", drop("body"), "body", "required key missing"),
    ("no_mesh", drop(G), "body[0].mesh", "required key missing"),
    ("no_material", drop(M), "body[0].material", "required key missing"),
    ("no_E", drop(f"{M}/youngs_modulus"), "body[0].material.youngs_modulus", "required key"),
    ("no_name", drop("body/0/name"), "body[0].name", "required key missing"),
    ("no_radius", drop(f"{G}/outer_radius"), "body[0].mesh.outer_radius", "required key"),
    # vector lengths and dimension-specific keys
    (
        "vel_len",
        put("body/0/initial_velocity", [1.0, 0.0, 0.0]),
        "body[0].initial_velocity",
        "list of 2 numbers",
    ),
    (
        "omega_2d_list",
        put("body/0/initial_angular_velocity", [0.0, 1.0]),
        "body[0].initial_angular_velocity",
        "expected a number",
    ),
    (
        "omega_3d_scalar",
        only_box(initial_angular_velocity=2.0),
        "body[0].initial_angular_velocity",
        "list of 3 numbers",
    ),
    ("thick_3d", only_box(thickness=2.0), "body[0].thickness", "only meaningful for 2D"),
    ("thick_zero", put("body/0/thickness", 0.0), "body[0].thickness", "x > 0"),
    (
        "presc_len",
        put("body/0/prescribed", [{"node_set": "outer", "displacement": [1, 0, 0]}]),
        "body[0].prescribed[0].displacement",
        "list of 2 numbers",
    ),
    (
        "trac_len",
        put("body/0/traction", [{"facet_set": "outer", "traction": [1.0]}]),
        "body[0].traction[0].traction",
        "list of 2 or 3 numbers",
    ),
    # set names
    (
        "fixed_name",
        put("body/0/fixed", ["inner", "outr"]),
        "body[0].fixed[1]",
        "unknown node set 'outr' of generator ring; known: outer, inner, did you mean 'outer'?",
    ),
    ("fixed_twice", put("body/0/fixed", ["inner", "inner"]), "body[0].fixed[1]", "twice"),
    (
        "rect_fixed",
        as_rectangle(fixed=["left", "botom"]),
        "body[0].fixed[1]",
        "unknown node set 'botom' of generator rectangle; known: left, right, bottom, top, "
        "did you mean 'bottom'?",
    ),
    (
        "presc_set",
        put("body/0/prescribed", [{"node_set": "iner", "displacement": [1, 0]}]),
        "body[0].prescribed[0].node_set",
        "did you mean 'inner'?",
    ),
    (
        "presc_fixed",
        lambda d: d["body"][0].update(
            fixed=["inner"], prescribed=[{"node_set": "inner", "displacement": [1, 0]}]
        ),
        "body[0].prescribed[0].node_set",
        "also listed in fixed",
    ),
    (
        "presc_ramp",
        put(
            "body/0/prescribed", [{"node_set": "inner", "displacement": [1, 0], "ramp_time": -1.0}]
        ),
        "body[0].prescribed[0].ramp_time",
        "x >= 0",
    ),
    (
        "presc_key",
        put("body/0/prescribed", [{"node_set": "inner", "displacment": [1, 0]}]),
        "body[0].prescribed[0].displacment",
        "did you mean 'displacement'?",
    ),
    (
        "presc_tbl",
        put("body/0/prescribed", {"node_set": "inner", "displacement": [1, 0]}),
        "body[0].prescribed",
        "array of tables",
    ),
    (
        "trac_set",
        put("body/0/traction", [{"facet_set": "top", "traction": [1.0, 0.0]}]),
        "body[0].traction[0].facet_set",
        "unknown facet set 'top' of generator ring",
    ),
    ("box_set", only_box(fixed=["xmin", "x_max"]), "body[0].fixed[1]", "did you mean 'xmax'?"),
    ("scenario_name", put("name", 1), "name", "expected a string"),
]


def _apply(data: Data, mutation: Callable[[Data], None] | Data) -> None:
    if callable(mutation):
        mutation(data)
    else:
        data.update(copy.deepcopy(mutation))


def test_base_scenario_is_valid(tmp_path: Path) -> None:
    s = scenario_from_dict(base(), base_dir=tmp_path)
    assert s.bodies[0].name == "ring"


def test_table_is_large_and_ids_unique() -> None:
    assert len(CASES) >= 30
    ids = [c[0] for c in CASES]
    assert len(ids) == len(set(ids))


@pytest.mark.parametrize(
    ("mutation", "key", "fragment"),
    [pytest.param(m, k, f, id=i) for i, m, k, f in CASES],
)
def test_malformed_scenario(
    tmp_path: Path, mutation: Callable[[Data], None] | Data, key: str, fragment: str
) -> None:
    data = base()
    _apply(data, mutation)
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data, base_dir=tmp_path)
    err = info.value
    assert err.key == key, str(err)
    message = str(err)
    assert message.startswith(f"{key}: ")
    assert fragment in message


@pytest.mark.parametrize(
    "mutation",
    [
        put("simulation/time_step", "x"),
        put(f"{M}/poisson_ratio", 0.5),
        put(f"{G}/generator", "circle"),
        rename(f"{M}/density", "densty"),
    ],
)
def test_value_errors_show_the_bad_value(tmp_path: Path, mutation: Callable[[Data], None]) -> None:
    data = base()
    mutation(data)
    with pytest.raises(ScenarioError, match=r"\(got .+\)$"):
        scenario_from_dict(data, base_dir=tmp_path)


def test_ints_accepted_for_floats(tmp_path: Path) -> None:
    data = base()
    data["simulation"]["end_time"] = 2
    data["body"][0]["material"]["youngs_modulus"] = 100
    data["body"][0]["initial_velocity"] = [1, 0]
    s = scenario_from_dict(data, base_dir=tmp_path)
    assert isinstance(s.simulation.end_time, float)
    assert isinstance(s.bodies[0].material.youngs_modulus, float)
    assert s.bodies[0].initial_velocity == (1.0, 0.0)
    assert all(isinstance(v, float) for v in s.bodies[0].initial_velocity)


def test_error_is_value_error(tmp_path: Path) -> None:
    data = base()
    data["simulation"]["time_step"] = 0
    with pytest.raises(ValueError):
        scenario_from_dict(data, base_dir=tmp_path)
