import dataclasses
import importlib.util
import tomllib
from pathlib import Path
from types import ModuleType
from typing import Any, get_args

import pytest

from emcontact.scenario import load, schema
from emcontact.scenario.builtin import builtin_names, builtin_path
from emcontact.scenario.reference import TableDoc, attribute_docs, scenario_tables

ROOT = Path(__file__).resolve().parents[2]


def _generator() -> ModuleType:
    spec = importlib.util.spec_from_file_location("docs_generate", ROOT / "docs" / "generate.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("page", list(_generator().PAGES))
def test_committed_reference_matches_code(page: str) -> None:
    render = _generator().PAGES[page]
    path = ROOT / "docs" / page
    assert path.is_file(), f"docs/{page} is missing: run python docs/generate.py"
    assert path.read_text(encoding="utf-8") == render(), (
        f"docs/{page} is out of date: run python docs/generate.py"
    )


def _tables() -> dict[tuple[str, str | None], TableDoc]:
    return {(t.path, t.variant): t for t in scenario_tables()}


def test_every_schema_field_has_a_description() -> None:
    tables = scenario_tables()
    specs = {t.spec for t in tables}
    assert specs >= {
        schema.Scenario, schema.SimulationSpec, schema.SolverSpec, schema.BodySpec,
        schema.MaterialSpec, schema.PrescribedMotionSpec, schema.TractionSpec,
        schema.ContactSpec, *schema.MESH_SPEC_TYPES.values(),
    }  # fmt: skip
    for spec in specs:
        names = {f.name for f in dataclasses.fields(spec)}
        docs = attribute_docs(spec)
        missing = sorted(n for n in names if not docs.get(n, "").strip())
        assert not missing, f"{spec.__name__}: no description in 'Attributes:' for {missing}"
        stale = sorted(set(docs) - names)
        assert not stale, f"{spec.__name__}: 'Attributes:' documents unknown fields {stale}"
    for table in tables:
        for key in table.keys:
            assert key.meaning.strip(), f"{table.heading}: key {key.key} has no meaning"


def test_mesh_tables_cover_every_generator() -> None:
    assert set(get_args(schema.MeshSpec)) == set(schema.MESH_SPEC_TYPES.values())
    variants = {t.variant for t in scenario_tables() if t.path == "body.mesh"}
    assert variants == {g.value for g in schema.MESH_SPEC_TYPES}


def test_top_level_keys_match_the_loader() -> None:
    top = _tables()[("", None)]
    assert {k.key for k in top.keys} == set(load._TOP_KEYS)


def test_ranges_come_from_the_validators() -> None:
    keys = {k.key: k for k in _tables()[("solver", None)].keys}
    assert keys["residual_tolerance"].allowed == "0 < x < 1"
    assert keys["max_iterations"].allowed == "1 <= x <= 1000"
    sim = {k.key: k for k in _tables()[("simulation", None)].keys}
    assert sim["time_step"].allowed == "x > 0"
    assert sim["hht_alpha"].allowed == "-1/3 <= x <= 0"
    assert sim["segmentation_times"].allowed == "each x >= 0"
    assert sim["integrator"].allowed.startswith('`"energy_momentum"`, `"midpoint"`')
    rect = {k.key: k for k in _tables()[("body.mesh", "rectangle")].keys}
    assert rect["cells"].allowed == "each x >= 1"
    assert rect["generator"].allowed == '`"rectangle"`'


def _check_keys(
    data: dict[str, Any], path: str, tables: dict[tuple[str, str | None], TableDoc], where: str
) -> None:
    variant = data.get("generator") if path == "body.mesh" else None
    table = tables.get((path, variant))
    assert table is not None, f"{where}: no reference table for [{path}] {variant or ''}"
    known = {k.key for k in table.keys}
    for key, value in data.items():
        assert key in known, f"{where}: key {path + '.' if path else ''}{key} not in the reference"
        sub = f"{path}.{key}" if path else key
        if isinstance(value, dict):
            _check_keys(value, sub, tables, where)
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for item in value:
                _check_keys(item, sub, tables, where)


@pytest.mark.parametrize("name", builtin_names())
def test_builtin_scenario_keys_appear_in_the_reference(name: str) -> None:
    data = tomllib.loads(builtin_path(name).read_text(encoding="utf-8"))
    _check_keys(data, "", _tables(), name)
