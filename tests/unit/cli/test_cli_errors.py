"""Bad input through the command line: ``emcontact validate`` and ``emcontact run --out DIR``.

Every malformed scenario must end with exit status 2, exactly one ``emcontact: error:`` line
on stderr that names the key path and the offending value, no traceback, and no output
folder (or an untouched, empty one when it existed before).
"""

from __future__ import annotations

import copy
import os
import subprocess
import sys
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import meshio
import numpy as np
import pytest
import tomli_w

from emcontact.cli.main import main
from tests.scenario_edits import Data, drop, put, rename

SCENARIO_FILE = "case.toml"
MESH_FILE = "plate.vtu"


# --------------------------------------------------------------------------------------------
# A valid scenario and a small quad mesh file, the starting points of every case
# --------------------------------------------------------------------------------------------


def base() -> Data:
    return {
        "name": "case",
        "simulation": {"time_step": 0.01, "end_time": 0.05, "output_every": 1},
        "body": [
            {
                "name": "bar",
                "mesh": {
                    "generator": "rectangle",
                    "origin": [0.0, 0.0],
                    "size": [4.0, 1.0],
                    "cells": [4, 1],
                },
                "material": {
                    "model": "neo_hookean",
                    "youngs_modulus": 100.0,
                    "poisson_ratio": 0.3,
                    "density": 0.001,
                },
                "fixed": ["left"],
            }
        ],
    }


def ring_mesh() -> Data:
    return {
        "generator": "ring",
        "inner_radius": 9.0,
        "outer_radius": 10.0,
        "cells_around": 16,
        "cells_through": 1,
    }


def write_plate_mesh(path: Path) -> None:
    """A 4 x 1 strip of counter-clockwise quads whose left edge is a named set ``left``."""
    nx = 4
    xs, ys = np.meshgrid(np.arange(nx + 1, dtype=float), [0.0, 1.0])
    points = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])
    quads = np.array([[i, i + 1, i + nx + 2, i + nx + 1] for i in range(nx)])
    left = np.array([[nx + 1, 0]])
    mesh = meshio.Mesh(
        points,
        [("quad", quads), ("line", left)],
        cell_data={"set:left": [np.zeros(nx, dtype=np.int64), np.ones(1, dtype=np.int64)]},
    )
    meshio.write(path, mesh)


def both(*edits: Callable[[Data], None]) -> Callable[[Data], None]:
    def mutate(d: Data) -> None:
        for e in edits:
            e(d)

    return mutate


def second_bar(name: str = "bar") -> Callable[[Data], None]:
    def mutate(d: Data) -> None:
        other = copy.deepcopy(d["body"][0])
        other["name"] = name
        other["mesh"]["origin"] = [0.0, 5.0]
        d["body"].append(other)

    return mutate


def file_mesh(dim: int = 2, path: str = MESH_FILE) -> Callable[[Data], None]:
    return put(f"{B}/mesh", {"generator": "file", "path": path, "dim": dim})


B = "body/0"
M = f"{B}/material"
G = f"{B}/mesh"


# --------------------------------------------------------------------------------------------
# The table
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Bad:
    """One malformed input.

    Attributes:
        id: Test id.
        edit: Applied to :func:`base` before it is written as ``case.toml``.
        text: Raw file content instead (for TOML syntax errors).
        source: Scenario argument instead of the written file (built-in names).
        overrides: ``--set`` arguments.
        key: The key path the message must start with (``{scenario}``: the scenario argument).
        shows: Further text the message must contain: the bad value, a suggestion.
    """

    id: str
    key: str
    shows: tuple[str, ...]
    edit: Callable[[Data], None] | None = None
    text: str | None = None
    source: str | None = None
    overrides: tuple[str, ...] = ()


CASES: list[Bad] = [
    # unknown keys, with a near-miss suggestion
    Bad("key_top", "simulaton", ("did you mean 'simulation'?",), rename("simulation", "simulaton")),
    Bad(
        "key_simulation",
        "simulation.time_stpe",
        ("did you mean 'time_step'?", "0.01"),
        rename("simulation/time_step", "time_stpe"),
    ),
    Bad(
        "key_material",
        "body[0].material.youngs_modulu",
        ("did you mean 'youngs_modulus'?", "100.0"),
        rename(f"{M}/youngs_modulus", "youngs_modulu"),
    ),
    Bad(
        "key_body",
        "body[0].fixd",
        ("did you mean 'fixed'?", "['left']"),
        rename(f"{B}/fixed", "fixd"),
    ),
    # wrong types
    Bad(
        "type_time_step_str",
        "simulation.time_step",
        ("expected a number", "'0.01'"),
        put("simulation/time_step", "0.01"),
    ),
    Bad(
        "type_output_every_bool",
        "simulation.output_every",
        ("expected an integer", "True"),
        put("simulation/output_every", True),
    ),
    Bad(
        "type_cells_float",
        "body[0].mesh.cells[0]",
        ("expected an integer", "4.5"),
        put(f"{G}/cells", [4.5, 1]),
    ),
    Bad(
        "type_fixed_str", "body[0].fixed", ("list of strings", "'left'"), put(f"{B}/fixed", "left")
    ),
    Bad("type_material_str", "body[0].material", ("table", "'steel'"), put(M, "steel")),
    Bad(
        "type_velocity_len",
        "body[0].initial_velocity",
        ("list of 2 numbers", "[1.0, 0.0, 0.0]"),
        put(f"{B}/initial_velocity", [1.0, 0.0, 0.0]),
    ),
    Bad("type_body_table", "body", ("array of tables",), put("body", {"name": "bar"})),
    Bad(
        "missing_density",
        "body[0].material.density",
        ("required key missing",),
        drop(f"{M}/density"),
    ),
    # out-of-range values
    Bad(
        "nu_half", "body[0].material.poisson_ratio", ("(got 0.5)",), put(f"{M}/poisson_ratio", 0.5)
    ),
    Bad(
        "nu_above", "body[0].material.poisson_ratio", ("(got 0.7)",), put(f"{M}/poisson_ratio", 0.7)
    ),
    Bad(
        "nu_minus_one",
        "body[0].material.poisson_ratio",
        ("(got -1.0)",),
        put(f"{M}/poisson_ratio", -1.0),
    ),
    Bad("density_zero", "body[0].material.density", ("(got 0.0)",), put(f"{M}/density", 0.0)),
    Bad("density_negative", "body[0].material.density", ("(got -0.5)",), put(f"{M}/density", -0.5)),
    Bad("E_zero", "body[0].material.youngs_modulus", ("(got 0)",), put(f"{M}/youngs_modulus", 0)),
    Bad(
        "E_negative",
        "body[0].material.youngs_modulus",
        ("(got -100.0)",),
        put(f"{M}/youngs_modulus", -100.0),
    ),
    Bad("dt_zero", "simulation.time_step", ("(got 0.0)",), put("simulation/time_step", 0.0)),
    Bad(
        "dt_negative", "simulation.time_step", ("(got -0.01)",), put("simulation/time_step", -0.01)
    ),
    Bad("end_negative", "simulation.end_time", ("(got -1.0)",), put("simulation/end_time", -1.0)),
    Bad("cells_zero", "body[0].mesh.cells[1]", ("(got 0)",), put(f"{G}/cells", [4, 0])),
    Bad(
        "ring_cells_through_zero",
        "body[0].mesh.cells_through",
        ("(got 0)",),
        put(G, ring_mesh() | {"cells_through": 0}),
    ),
    Bad(
        "ring_inner_above_outer",
        "body[0].mesh.inner_radius",
        ("outer_radius = 9.0", "(got 10.0)"),
        put(G, ring_mesh() | {"inner_radius": 10.0, "outer_radius": 9.0}),
    ),
    Bad(
        "ring_inner_equals_outer",
        "body[0].mesh.inner_radius",
        ("outer_radius = 10.0", "(got 10.0)"),
        put(G, ring_mesh() | {"inner_radius": 10.0}),
    ),
    Bad(
        "solver_max_iterations_zero",
        "solver.max_iterations",
        ("(got 0)",),
        put("solver", {"max_iterations": 0}),
    ),
    # unknown names
    Bad(
        "unknown_generator",
        "body[0].mesh.generator",
        ("did you mean 'rectangle'?", "'rectangel'"),
        put(f"{G}/generator", "rectangel"),
    ),
    Bad(
        "unknown_material",
        "body[0].material.model",
        ("did you mean 'neo_hookean'?", "'neo_hooke'"),
        put(f"{M}/model", "neo_hooke"),
    ),
    Bad(
        "unknown_integrator",
        "simulation.integrator",
        ("did you mean 'energy_momentum'?", "'energy_momentun'"),
        put("simulation/integrator", "energy_momentun"),
    ),
    Bad("duplicate_body", "body[1].name", ("duplicate body name", "'bar'"), second_bar("bar")),
    Bad(
        "mixed_dimensions",
        "body[1].mesh",
        ("same dimension", "'box'"),
        both(
            second_bar("block"),
            put(
                "body/1/mesh",
                {
                    "generator": "box",
                    "origin": [0.0, 5.0, 0.0],
                    "size": [1, 1, 1],
                    "cells": [1, 1, 1],
                },
            ),
            put("body/1/fixed", []),
        ),
    ),
    # node and facet sets
    Bad(
        "generator_fixed_set",
        "body[0].fixed[0]",
        ("'lef'", "did you mean 'left'?"),
        put(f"{B}/fixed", ["lef"]),
    ),
    Bad(
        "generator_traction_set",
        "body[0].traction[0].facet_set",
        ("'rigth'", "did you mean 'right'?"),
        put(f"{B}/traction", [{"facet_set": "rigth", "traction": [1.0, 0.0]}]),
    ),
    Bad(
        "file_fixed_set",
        "body[0].fixed[0]",
        ("'right'", "known: left"),
        both(file_mesh(), put(f"{B}/fixed", ["right"])),
    ),
    Bad(
        "file_traction_set",
        "body[0].traction[0].facet_set",
        ("'top'", "known: left"),
        both(file_mesh(), put(f"{B}/traction", [{"facet_set": "top", "traction": [0.0, 1.0]}])),
    ),
    Bad(
        "file_dim_mismatch",
        "body[0].mesh",
        ("3",),
        both(file_mesh(dim=3), put(f"{B}/fixed", [])),
    ),
    # mesh files
    Bad(
        "mesh_file_missing",
        "body[0].mesh.path",
        ("mesh file not found", "'missing.vtu'"),
        file_mesh(path="missing.vtu"),
    ),
    Bad(
        "mesh_file_garbage",
        "body[0].mesh",
        ("cannot read mesh file", "junk.vtu"),
        file_mesh(path="junk.vtu"),
    ),
    # --set
    Bad(
        "set_no_equals",
        "--set simulation.time_step",
        ("KEY=VALUE", "'simulation.time_step'"),
        overrides=("simulation.time_step",),
    ),
    Bad("set_empty_key", "--set", ("empty KEY", "'=0.1'"), overrides=("=0.1",)),
    Bad(
        "set_bad_segment",
        "--set simulation..time_step",
        ("bad key segment", "''"),
        overrides=("simulation..time_step=0.1",),
    ),
    Bad(
        "set_index_out_of_range",
        "--set body[3].thickness",
        ("no item [3]",),
        overrides=("body[3].thickness=2.0",),
    ),
    Bad(
        "set_body_name",
        "--set body.barr.thickness",
        ("'barr'", "did you mean 'bar'?"),
        overrides=("body.barr.thickness=2.0",),
    ),
    Bad(
        "set_value_not_number",
        "simulation.end_time",
        ("expected a number", "'soon'"),
        overrides=("simulation.end_time=soon",),
    ),
    Bad(
        "set_value_out_of_range",
        "body[0].material.poisson_ratio",
        ("(got 0.5)",),
        overrides=("body.bar.material.poisson_ratio=0.5",),
    ),
    Bad(
        "set_unknown_key",
        "simulation.end_tme",
        ("did you mean 'end_time'?", "(got 1.0)"),
        overrides=("simulation.end_tme=1.0",),
    ),
    # the scenario itself
    Bad(
        "unknown_builtin",
        "scenario",
        ("'free_flight_2'", "did you mean 'free_flight_2d'?"),
        source="free_flight_2",
    ),
    Bad("missing_scenario_file", "scenario", ("'nowhere.toml'",), source="nowhere.toml"),
    Bad(
        "toml_syntax",
        "{scenario}",
        ("invalid TOML", "line 2"),
        text="[simulation]\ntime_step = \nend_time = 1.0\n",
    ),
]

CASES_BY_ID = {c.id: c for c in CASES}


@pytest.fixture
def workdir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A folder with the plate mesh and a junk file; it is also the working directory."""
    write_plate_mesh(tmp_path / MESH_FILE)
    (tmp_path / "junk.vtu").write_text("this is not a mesh\n", encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def prepare(case: Bad, folder: Path) -> tuple[str, list[str]]:
    """Write the case's scenario file; return the scenario argument and the --set arguments."""
    if case.source is not None:
        source = case.source
    else:
        path = folder / SCENARIO_FILE
        if case.text is not None:
            path.write_text(case.text, encoding="utf-8")
        else:
            data = base()
            if case.edit is not None:
                case.edit(data)
            path.write_bytes(tomli_w.dumps(data).encode("utf-8"))
        source = str(path)
    sets = [arg for o in case.overrides for arg in ("--set", o)]
    return source, sets


def check_error(case: Bad, source: str, status: int, stderr: str) -> None:
    assert "Traceback" not in stderr, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, f"expected exactly one error line on stderr, got:\n{stderr}"
    line = lines[0]
    key = case.key.format(scenario=source)
    assert line.startswith(f"emcontact: error: {key}"), line
    for text in case.shows:
        assert text in line, f"{text!r} not in {line!r}"
    assert status == 2, f"exit status {status}, stderr:\n{stderr}"


def run_main(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    capsys.readouterr()
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse
        status = int(exc.code or 0)
    except Exception:  # what the process would print before dying with status 1
        out, err = capsys.readouterr()
        return 1, out, err + traceback.format_exc()
    out, err = capsys.readouterr()
    return status, out, err


# --------------------------------------------------------------------------------------------
# Tests
# --------------------------------------------------------------------------------------------


def test_base_scenarios_are_valid(workdir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The starting points are valid, so each failure below comes from its own edit."""
    for edit in (None, file_mesh(), put(G, ring_mesh())):
        data = base()
        if edit is not None:
            edit(data)
        if data["body"][0]["mesh"]["generator"] == "ring":
            data["body"][0]["fixed"] = ["inner"]
        (workdir / SCENARIO_FILE).write_bytes(tomli_w.dumps(data).encode("utf-8"))
        status, out, err = run_main(["validate", str(workdir / SCENARIO_FILE)], capsys)
        assert status == 0, err
        assert "valid" in out
        assert err == ""


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input_validate(case: Bad, workdir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    source, sets = prepare(case, workdir)
    status, out, err = run_main(["validate", source, *sets], capsys)
    check_error(case, source, status, err)
    assert "valid" not in out


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input_run(case: Bad, workdir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    source, sets = prepare(case, workdir)
    fresh = workdir / "out_fresh"
    status, _, err = run_main(["run", source, "--out", str(fresh), "--quiet", *sets], capsys)
    check_error(case, source, status, err)
    assert not fresh.exists(), sorted(p.name for p in fresh.iterdir())

    existing = workdir / "out_existing"
    existing.mkdir()
    status, _, err = run_main(["run", source, "--out", str(existing), *sets], capsys)
    check_error(case, source, status, err)
    assert sorted(existing.iterdir()) == []
    assert not (workdir / "results").exists()


SUBPROCESS_CASES = ["key_simulation", "file_fixed_set", "set_no_equals", "unknown_builtin"]


@pytest.mark.parametrize("case_id", SUBPROCESS_CASES)
def test_bad_input_subprocess(case_id: str, workdir: Path) -> None:
    """The same checks on the real exit status of ``python -m emcontact``."""
    case = CASES_BY_ID[case_id]
    source, sets = prepare(case, workdir)
    out = workdir / "out"
    commands = {
        "validate": ["validate", source, *sets],
        "run": ["run", source, "--out", str(out), *sets],
    }
    procs = {
        name: subprocess.Popen(
            [sys.executable, "-m", "emcontact", *args],
            cwd=workdir,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=os.environ.copy(),
        )
        for name, args in commands.items()
    }
    for proc in procs.values():
        _, err = proc.communicate(timeout=120)
        check_error(case, source, proc.returncode, err)
    assert not out.exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["run"],
        ["run", "free_flight_2d", "--set"],
        ["validate"],
        ["frobnicate"],
        ["run", "free_flight_2d", "--bogus"],
    ],
    ids=["run_no_scenario", "set_no_value", "validate_no_scenario", "no_command", "bad_flag"],
)
def test_bad_command_line(
    argv: list[str], workdir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status, _, err = run_main(argv, capsys)
    assert status == 2
    assert "Traceback" not in err
    assert "emcontact: error:" in err
    assert not (workdir / "results").exists()


def test_out_is_an_existing_file(workdir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``--out`` naming a file is bad input too: one message, status 2, the file untouched."""
    target = workdir / "taken"
    target.write_text("keep me\n", encoding="utf-8")
    argv = ["run", "free_flight_2d", "--set", "simulation.end_time=0", "--out", str(target)]
    status, _, err = run_main(argv, capsys)
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("emcontact: error: --out"), lines[0]
    assert "taken" in lines[0]
    assert status == 2
    assert target.read_text(encoding="utf-8") == "keep me\n"
