"""Contact pairs in the scenario schema: ``[[contact]]`` tables and the contact solver keys."""

import copy
import dataclasses
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from emcontact.contact.mortar_contact_3d import MortarContact3D
from emcontact.contact.nts_contact_3d import NodeToSegmentContact3D
from emcontact.errors import ScenarioError
from emcontact.scenario.build import build_model
from emcontact.scenario.load import (
    CONTACT_SOLVER_KEYS,
    apply_overrides,
    dump_scenario,
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
)
from emcontact.scenario.schema import (
    BodySpec,
    ContactMethod,
    ContactSpec,
    FileMeshSpec,
    ImpactTreatment,
    MaterialModel,
    MaterialSpec,
    RectangleMeshSpec,
    Scenario,
    SimulationSpec,
    SolverSpec,
)

Data = dict[str, Any]

MAT = MaterialSpec(
    model=MaterialModel.NEO_HOOKEAN, youngs_modulus=100, poisson_ratio=0.3, density=1e-3
)


def ring(name: str, x: float, vx: float) -> Data:
    return {
        "name": name,
        "mesh": {
            "generator": "ring",
            "center": [x, 0.0],
            "inner_radius": 9.0,
            "outer_radius": 10.0,
            "cells_around": 32,
            "cells_through": 2,
        },
        "material": {
            "model": "neo_hookean",
            "youngs_modulus": 100.0,
            "poisson_ratio": 0.3,
            "density": 0.001,
        },
        "initial_velocity": [vx, 0.0],
    }


def two_rings(**contact: Any) -> Data:
    """Two rings flying at each other, with one contact pair (``contact`` overrides keys)."""
    pair: Data = {"nonmortar": "left", "mortar": "right"} | contact
    return {
        "simulation": {"time_step": 0.01, "end_time": 2.0},
        "body": [ring("left", -10.5, 1.0), ring("right", 10.5, -1.0)],
        "contact": [pair],
    }


def box(name: str) -> Data:
    return {
        "name": name,
        "mesh": {"generator": "box", "size": [1.0, 1.0, 1.0], "cells": [1, 1, 1]},
        "material": {
            "model": "neo_hookean",
            "youngs_modulus": 100.0,
            "poisson_ratio": 0.3,
            "density": 0.001,
        },
    }


def rect(name: str, y: float) -> BodySpec:
    return BodySpec(
        name=name, mesh=RectangleMeshSpec(origin=(0, y), size=(2, 1), cells=(2, 1)), material=MAT
    )


# --------------------------------------------------------------------------------------------
# Valid scenarios and defaults
# --------------------------------------------------------------------------------------------


def test_enum_spellings() -> None:
    assert [m.value for m in ContactMethod] == ["mortar", "node_to_segment"]
    assert [m.value for m in ImpactTreatment] == ["energy_consistent", "plain"]


@pytest.mark.parametrize("method", ["mortar", "node_to_segment"])
@pytest.mark.parametrize("impact", ["energy_consistent", "plain"])
def test_two_rings_load(tmp_path: Path, method: str, impact: str) -> None:
    s = scenario_from_dict(
        two_rings(method=method, impact=impact, search_margin=2), base_dir=tmp_path
    )
    assert len(s.contacts) == 1
    c = s.contacts[0]
    assert c.method is ContactMethod(method)
    assert c.impact is ImpactTreatment(impact)
    assert (c.nonmortar, c.mortar) == ("left", "right")
    assert c.search_margin == 2.0
    assert type(c.search_margin) is float


def test_two_rings_from_toml_file(tmp_path: Path) -> None:
    path = tmp_path / "rings.toml"
    path.write_text(
        """
[simulation]
time_step = 0.01
end_time = 1.0

[solver]
max_active_set_iterations = 40
contact_tolerance = 1e-8

[[body]]
name = "left"
material = { model = "neo_hookean", youngs_modulus = 100.0, poisson_ratio = 0.3, density = 0.001 }

[body.mesh]
generator = "ring"
center = [-10.5, 0.0]
inner_radius = 9.0
outer_radius = 10.0
cells_around = 32
cells_through = 2

[[body]]
name = "right"
material = { model = "neo_hookean", youngs_modulus = 100.0, poisson_ratio = 0.3, density = 0.001 }

[body.mesh]
generator = "ring"
center = [10.5, 0.0]
inner_radius = 9.0
outer_radius = 10.0
cells_around = 32
cells_through = 2

[[contact]]
nonmortar = "left.outer"
mortar = "right.outer"
method = "mortar"
impact = "energy_consistent"

[[contact]]
nonmortar = "left.inner"
mortar = "right.inner"
method = "node_to_segment"
impact = "plain"
""",
        encoding="utf-8",
    )
    s = load_scenario(path)
    assert [c.method for c in s.contacts] == [
        ContactMethod.MORTAR,
        ContactMethod.NODE_TO_SEGMENT,
    ]
    assert [c.impact for c in s.contacts] == [
        ImpactTreatment.ENERGY_CONSISTENT,
        ImpactTreatment.PLAIN,
    ]
    assert s.solver.max_active_set_iterations == 40
    assert s.solver.contact_tolerance == 1e-8


def test_contact_defaults() -> None:
    c = ContactSpec(nonmortar="a", mortar="b")
    assert c.method is ContactMethod.MORTAR
    assert c.impact is ImpactTreatment.ENERGY_CONSISTENT
    assert c.search_margin == 1.0
    solver = SolverSpec()
    assert solver.max_active_set_iterations == 25
    assert solver.contact_tolerance == 1e-10
    s = Scenario(simulation=SimulationSpec(time_step=0.1, end_time=1), bodies=(rect("a", 0),))
    assert s.contacts == ()


def test_surface_properties() -> None:
    c = ContactSpec(nonmortar="left", mortar="right.outer")
    assert (c.nonmortar_body, c.nonmortar_set) == ("left", None)
    assert (c.mortar_body, c.mortar_set) == ("right", "outer")
    d = ContactSpec(nonmortar="a-1.my_set.2", mortar="b_2")
    assert (d.nonmortar_body, d.nonmortar_set) == ("a-1", "my_set.2")
    assert (d.mortar_body, d.mortar_set) == ("b_2", None)


def test_strings_become_enum_members_and_hashable() -> None:
    c = ContactSpec(nonmortar="a", mortar="b", method="node_to_segment", impact="plain")  # type: ignore[arg-type]
    assert c.method is ContactMethod.NODE_TO_SEGMENT
    assert c.impact is ImpactTreatment.PLAIN
    assert c == ContactSpec(
        nonmortar="a",
        mortar="b",
        method=ContactMethod.NODE_TO_SEGMENT,
        impact=ImpactTreatment.PLAIN,
    )
    assert hash(c) == hash(dataclasses.replace(c))
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.mortar = "c"  # type: ignore[misc]


def test_scenario_built_in_code_is_checked() -> None:
    sim = SimulationSpec(time_step=0.1, end_time=1)
    bodies = (rect("floor", 0), rect("block", 2))
    s = Scenario(
        simulation=sim,
        bodies=bodies,
        contacts=[ContactSpec(nonmortar="block.bottom", mortar="floor.top")],  # type: ignore[arg-type]
    )
    assert isinstance(s.contacts, tuple)
    assert s.contacts[0].mortar_set == "top"
    with pytest.raises(ScenarioError) as info:
        Scenario(
            simulation=sim, bodies=bodies, contacts=(ContactSpec(nonmortar="blok", mortar="floor"),)
        )
    assert info.value.key == "contact[0].nonmortar"
    with pytest.raises(ScenarioError) as info:
        Scenario(simulation=sim, bodies=bodies, contacts=("block/floor",))  # type: ignore[arg-type]
    assert info.value.key == "contact[0]"


def test_file_mesh_defers_facet_set_check() -> None:
    plate = BodySpec(name="plate", mesh=FileMeshSpec(path=Path("plate.msh"), dim=2), material=MAT)
    s = Scenario(
        simulation=SimulationSpec(time_step=0.1, end_time=1),
        bodies=(plate, rect("floor", -2)),
        contacts=(ContactSpec(nonmortar="plate.contact_zone", mortar="floor.top"),),
    )
    assert s.contacts[0].nonmortar_set == "contact_zone"


def test_pairs_on_distinct_sets_of_the_same_bodies() -> None:
    sim = SimulationSpec(time_step=0.1, end_time=1)
    s = Scenario(
        simulation=sim,
        bodies=(rect("a", 0), rect("b", 2)),
        contacts=(
            ContactSpec(nonmortar="a", mortar="b.bottom"),
            ContactSpec(nonmortar="a", mortar="b.left"),
            ContactSpec(nonmortar="a.top", mortar="b.right"),
        ),
    )
    assert len(s.contacts) == 3


def test_contact_overrides(tmp_path: Path) -> None:
    data = apply_overrides(
        two_rings(), ["contact[0].method=node_to_segment", "solver.contact_tolerance=1e-6"]
    )
    s = scenario_from_dict(data, base_dir=tmp_path)
    assert s.contacts[0].method is ContactMethod.NODE_TO_SEGMENT
    assert s.solver.contact_tolerance == 1e-6


# --------------------------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------------------------


def put_pair(**changes: Any) -> Callable[[Data], None]:
    return lambda d: d["contact"][0].update(changes)


def add_pair(**pair: Any) -> Callable[[Data], None]:
    return lambda d: d["contact"].append(pair)


def solver(**keys: Any) -> Callable[[Data], None]:
    return lambda d: d.setdefault("solver", {}).update(keys)


def only_boxes(d: Data) -> None:
    d["body"] = [box("left"), box("right")]


def left_as_rectangle(d: Data) -> None:
    d["body"][0]["mesh"] = {"generator": "rectangle", "size": [2.0, 1.0], "cells": [2, 1]}


def rectangle_pair_set(set_name: str) -> Callable[[Data], None]:
    def mutate(d: Data) -> None:
        left_as_rectangle(d)
        d["contact"][0]["nonmortar"] = f"left.{set_name}"

    return mutate


def left_as_file(tmp: Path) -> Callable[[Data], None]:
    def mutate(d: Data) -> None:
        (tmp / "left.msh").write_text("dummy")
        d["body"][0]["mesh"] = {"generator": "file", "path": "left.msh", "dim": 2}

    return mutate


CASES: list[tuple[str, Callable[[Data], None], str, str]] = [
    (
        "unknown_mortar",
        put_pair(mortar="rigth"),
        "contact[0].mortar",
        "contact[0].mortar: unknown body 'rigth'; did you mean 'right'?",
    ),
    (
        "unknown_nonmortar",
        put_pair(nonmortar="lft.outer"),
        "contact[0].nonmortar",
        "unknown body 'lft'; did you mean 'left'?",
    ),
    ("unknown_far", put_pair(mortar="zzz"), "contact[0].mortar", "known: left, right"),
    ("self_contact", put_pair(mortar="left"), "contact[0].mortar", "self-contact is not supported"),
    (
        "self_contact_sets",
        put_pair(nonmortar="left.outer", mortar="left.inner"),
        "contact[0].mortar",
        "both on body 'left'",
    ),
    (
        "facet_set",
        put_pair(mortar="right.outr"),
        "contact[0].mortar",
        "unknown facet set 'outr' of generator ring; known: outer, inner, did you mean 'outer'?",
    ),
    (
        "facet_set_rect",
        rectangle_pair_set("rigth"),
        "contact[0].nonmortar",
        "known: left, right, bottom, top, did you mean 'right'?",
    ),
    ("empty_set", put_pair(mortar="right."), "contact[0].mortar", "'body.facet_set'"),
    ("bad_body_name", put_pair(nonmortar="my left"), "contact[0].nonmortar", "letters, digits"),
    ("empty_surface", put_pair(mortar=""), "contact[0].mortar", "must not be empty"),
    ("surface_type", put_pair(mortar=3), "contact[0].mortar", "expected a string"),
    ("duplicate", add_pair(nonmortar="left", mortar="right"), "contact[1]", "declared twice"),
    (
        "duplicate_swapped",
        add_pair(nonmortar="right", mortar="left", method="node_to_segment"),
        "contact[1]",
        "repeats contact[0] ('left' / 'right') with nonmortar and mortar swapped",
    ),
    (
        "duplicate_overlap",
        add_pair(nonmortar="left.outer", mortar="right"),
        "contact[1]",
        "overlaps contact[0]",
    ),
    ("method", put_pair(method="mortr"), "contact[0].method", "did you mean 'mortar'?"),
    ("impact", put_pair(impact="elastic"), "contact[0].impact", "'energy_consistent', 'plain'"),
    ("margin_neg", put_pair(search_margin=-0.5), "contact[0].search_margin", "x >= 0"),
    ("margin_type", put_pair(search_margin="1"), "contact[0].search_margin", "expected a number"),
    (
        "key_typo",
        lambda d: d["contact"][0].update(mortar_=d["contact"][0].pop("mortar")),
        "contact[0].mortar_",
        "did you mean 'mortar'?",
    ),
    ("no_mortar", lambda d: d["contact"][0].pop("mortar"), "contact[0].mortar", "required key"),
    ("contact_table", lambda d: d.update(contact={"nonmortar": "left"}), "contact", "[[contact]]"),
    ("contact_item", lambda d: d.update(contact=[1]), "contact[0]", "expected a table"),
    (
        "as_iter_0",
        solver(max_active_set_iterations=0),
        "solver.max_active_set_iterations",
        "1 <= x <= 1000",
    ),
    (
        "as_iter_flt",
        solver(max_active_set_iterations=25.0),
        "solver.max_active_set_iterations",
        "expected an integer",
    ),
    ("ctol_zero", solver(contact_tolerance=0.0), "solver.contact_tolerance", "0 < x < 1"),
    ("ctol_one", solver(contact_tolerance=1.0), "solver.contact_tolerance", "0 < x < 1"),
    ("ctol_key", solver(contact_tol=1e-6), "solver.contact_tol", "'contact_tolerance'"),
]


@pytest.mark.parametrize(
    ("mutation", "key", "fragment"),
    [pytest.param(m, k, f, id=i) for i, m, k, f in CASES],
)
def test_malformed_contact(
    tmp_path: Path, mutation: Callable[[Data], None], key: str, fragment: str
) -> None:
    data = two_rings()
    mutation(data)
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data, base_dir=tmp_path)
    err = info.value
    assert err.key == key, str(err)
    assert str(err).startswith(f"{key}: ")
    assert fragment in str(err)


def test_unknown_body_message_exactly(tmp_path: Path) -> None:
    data = two_rings(mortar="rigth")
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data, base_dir=tmp_path)
    assert str(info.value) == "contact[0].mortar: unknown body 'rigth'; did you mean 'right'?"


def test_3d_unknown_body_is_reported(tmp_path: Path) -> None:
    data = two_rings(mortar="nobody")
    only_boxes(data)
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data, base_dir=tmp_path)
    assert info.value.key == "contact[0].mortar"
    assert "unknown body 'nobody'" in info.value.message


@pytest.mark.parametrize(
    ("method", "block"), [("mortar", MortarContact3D), ("node_to_segment", NodeToSegmentContact3D)]
)
def test_3d_contact_builds_3d_blocks(tmp_path: Path, method: str, block: type) -> None:
    data = two_rings(nonmortar="left.xmax", mortar="right.xmin", method=method)
    only_boxes(data)
    model = build_model(scenario_from_dict(data, base_dir=tmp_path))
    (c,) = model.contacts
    assert isinstance(c.constraint, block)
    assert c.constraint.n_rows == len(np.unique(model.bodies[0].mesh.facet_sets["xmax"]))


def test_3d_without_contact_is_fine(tmp_path: Path) -> None:
    data = two_rings()
    only_boxes(data)
    del data["contact"]
    assert scenario_from_dict(data, base_dir=tmp_path).contacts == ()


def test_file_mesh_set_check_deferred_in_loader(tmp_path: Path) -> None:
    data = two_rings(nonmortar="left.whatever")
    left_as_file(tmp_path)(data)
    s = scenario_from_dict(data, base_dir=tmp_path)
    assert s.contacts[0].nonmortar_set == "whatever"
    bad = copy.deepcopy(data)
    bad["contact"][0]["mortar"] = "right.whatever"
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(bad, base_dir=tmp_path)
    assert info.value.key == "contact[0].mortar"


def test_contact_spec_errors_use_relative_keys() -> None:
    with pytest.raises(ScenarioError) as info:
        ContactSpec(nonmortar="a", mortar="a.top")
    assert info.value.key == "mortar"
    with pytest.raises(ScenarioError) as info:
        ContactSpec(nonmortar="a", mortar="b", search_margin=-1)
    assert info.value.key == "search_margin"
    with pytest.raises(ScenarioError) as info:
        SolverSpec(contact_tolerance=2.0)
    assert info.value.key == "contact_tolerance"


# --------------------------------------------------------------------------------------------
# Round trip
# --------------------------------------------------------------------------------------------


def contact_scenario(tmp_path: Path) -> Scenario:
    data = two_rings(method="node_to_segment", impact="plain", search_margin=0.5)
    data["body"].append(ring("top", 0.0, 0.0) | {"name": "top"})
    data["body"][2]["mesh"]["center"] = [0.0, 25.0]
    data["contact"].append({"nonmortar": "top.outer", "mortar": "right"})
    data["solver"] = {"max_active_set_iterations": 7, "contact_tolerance": 1e-7}
    data["name"] = "rings"
    return scenario_from_dict(data, base_dir=tmp_path)


def test_round_trip_with_contact(tmp_path: Path) -> None:
    s = contact_scenario(tmp_path)
    path = tmp_path / "out.toml"
    dump_scenario(s, path)
    back = load_scenario(path)
    assert back == s
    assert back.contacts == s.contacts
    assert scenario_from_dict(scenario_to_dict(s)) == s
    raw = tomllib.loads(path.read_text(encoding="utf-8"))
    assert raw["contact"][0] == {
        "nonmortar": "left",
        "mortar": "right",
        "method": "node_to_segment",
        "impact": "plain",
        "search_margin": 0.5,
    }
    assert raw["contact"][1]["method"] == "mortar"
    assert raw["solver"]["max_active_set_iterations"] == 7
    assert raw["solver"]["contact_tolerance"] == 1e-7


def test_contact_scenario_writes_contact_solver_defaults(tmp_path: Path) -> None:
    d = scenario_to_dict(scenario_from_dict(two_rings(), base_dir=tmp_path))
    assert d["solver"]["max_active_set_iterations"] == 25
    assert d["solver"]["contact_tolerance"] == 1e-10
    assert set(d["contact"][0]) == {"nonmortar", "mortar", "method", "impact", "search_margin"}


def test_round_trip_without_contact(tmp_path: Path) -> None:
    data = two_rings()
    del data["contact"]
    s = scenario_from_dict(data, base_dir=tmp_path)
    d = scenario_to_dict(s)
    assert "contact" not in d
    assert not set(CONTACT_SOLVER_KEYS) & set(d["solver"])
    assert scenario_from_dict(d) == s
    # Non-default contact solver keys survive even without contact pairs.
    data["solver"] = {"max_active_set_iterations": 3}
    s2 = scenario_from_dict(data, base_dir=tmp_path)
    d2 = scenario_to_dict(s2)
    assert d2["solver"]["max_active_set_iterations"] == 3
    assert "contact_tolerance" not in d2["solver"]
    path = tmp_path / "s2.toml"
    dump_scenario(s2, path)
    assert load_scenario(path) == s2
