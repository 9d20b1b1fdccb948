"""Hostile input through ``emcontact validate`` and ``emcontact run``: a fuzz table.

Two halves: hand-written cases (wrong types, NaN and inf, bad sizes, huge cell counts, missing
tables, misspelt keys, bad names and enums, 2D/3D mixing, hostile mesh files and scenario
files, malformed ``--set``, ``--out`` outside the working folder), and cases made by a seeded
random mutator of the built-in ``rings`` and ``free_flight_3d`` scenarios, which replaces one
leaf (or table, or list) by a value from a pool that no field of that kind accepts, or
misspells one key.

Every case must end with exit status 2 and exactly one ``emcontact: error:`` line on stderr
that starts with the key path, no traceback, nothing written anywhere (``run`` never reaches
the simulation: it is replaced by a function that fails the test), in bounded time and memory.
A few cases also run as ``python -m emcontact`` under an address-space limit.
"""

from __future__ import annotations

import copy
import datetime
import os
import random
import resource
import subprocess
import sys
import time
import traceback
import tracemalloc
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import meshio
import numpy as np
import pytest
import tomli_w

import emcontact.cli.main as cli
from emcontact.scenario.load import read_scenario_dict
from tests.scenario_edits import Data, drop, put, rename

Edit = Callable[[Data], None]

SCENARIO_FILE = "case.toml"
#: Longest error line accepted: long values are shortened, never echoed whole.
MAX_LINE = 2000
#: Seconds one in-process case may take (validation only; nothing is simulated).
MAX_SECONDS = 5.0
#: Growth of the peak resident memory one in-process case may cause.
MAX_ALLOCATED_BYTES = 512 << 20
#: Address-space limit of the subprocess cases.
SUBPROCESS_AS_BYTES = 2 << 30


def builtin(name: str) -> Data:
    data, _ = read_scenario_dict(name)
    return data


BASES: dict[str, Data] = {
    name: builtin(name) for name in ("free_flight_2d", "free_flight_3d", "rings")
}

B = "body/0"
M = f"{B}/material"
G = f"{B}/mesh"


# --------------------------------------------------------------------------------------------
# Files in the working folder that cases point at
# --------------------------------------------------------------------------------------------


def write_quads(path: Path, nodes: np.ndarray, cell_type: str = "quad") -> None:
    """A 2 x 1 strip of counter-clockwise quads (or the triangles of its first quad)."""
    if cell_type == "quad":
        cells = np.array([[0, 1, 4, 3], [1, 2, 5, 4]])
    else:
        cells = np.array([[0, 1, 4], [0, 4, 3]])
    meshio.write(path, meshio.Mesh(nodes, [(cell_type, cells)]))


def make_files(cwd: Path, elsewhere: Path) -> None:
    xs, ys = np.meshgrid([0.0, 1.0, 2.0], [0.0, 1.0])
    nodes = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(6)])
    write_quads(cwd / "plate.vtu", nodes)
    bad = nodes.copy()
    bad[4, 0] = np.nan
    write_quads(cwd / "nan_nodes.vtu", bad)
    write_quads(cwd / "triangles.vtu", nodes, "triangle")
    rng = np.random.default_rng(7)
    garbage = rng.integers(0, 256, 4096, dtype=np.uint8).tobytes()
    (cwd / "garbage.vtu").write_bytes(garbage)
    (cwd / "garbage.msh").write_bytes(garbage)
    (cwd / "words.vtu").write_text("this is not a mesh\n", encoding="utf-8")
    (cwd / "notes.txt").write_text("this is not a mesh either\n", encoding="utf-8")
    (cwd / "empty.vtu").write_bytes(b"")
    (cwd / "huge_count.msh").write_text(
        "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n100000000000\n1 0 0 0\n$EndNodes\n",
        encoding="ascii",
    )
    (cwd / "folder.vtu").mkdir()
    (cwd / "loop.vtu").symlink_to("loop.vtu")
    (cwd / "outloop").symlink_to("outloop")
    (cwd / "link").symlink_to(elsewhere, target_is_directory=True)
    (cwd / "up").symlink_to("..", target_is_directory=True)
    (cwd / "taken").write_text("keep me\n", encoding="utf-8")


# --------------------------------------------------------------------------------------------
# The case table
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Hostile:
    """One hostile input.

    Attributes:
        id: Test id.
        key: What the error line must start with after ``emcontact: error: ``: the key path,
            ``--out``, ``scenario`` or the scenario file (``{elsewhere}`` stands for the
            folder outside the working folder).
        shows: Further text the line must contain: the bad value, a suggestion.
        base: The built-in scenario that ``edit`` changes.
        edit: Applied to a copy of the base before it is written as ``case.toml``.
        text: Raw file content instead (str or bytes).
        source: Scenario argument instead of ``case.toml``.
        overrides: ``--set`` arguments.
        out: ``--out`` of the run (default: a fresh folder inside the working folder; ``""``:
            no ``--out``, so the default ``results/NAME``).
        commands: Which commands to try.
    """

    id: str
    key: str
    shows: tuple[str, ...] = ()
    base: str = "free_flight_2d"
    edit: Edit | None = None
    text: str | bytes | None = None
    source: str | None = None
    overrides: tuple[str, ...] = ()
    out: str | None = None
    commands: tuple[str, ...] = ("validate", "run")


def both(*edits: Edit) -> Edit:
    def mutate(d: Data) -> None:
        for e in edits:
            e(d)

    return mutate


def file_mesh(path: Any, dim: int = 2) -> Edit:
    return put(G, {"generator": "file", "path": path, "dim": dim})


def ring_mesh(**changes: Any) -> dict[str, Any]:
    mesh = {"generator": "ring", "inner_radius": 9.0, "outer_radius": 10.0}
    return mesh | {"cells_around": 16, "cells_through": 1} | changes


BOX = {"generator": "box", "origin": [0.0, 0.0, 0.0], "size": [1.0, 1.0, 1.0], "cells": [1, 1, 1]}
TORUS = {
    "generator": "hollow_torus",
    "major_radius": 3.0,
    "tube_outer_radius": 1.0,
    "wall_thickness": 0.2,
    "cells_major": 1_000_000,
    "cells_minor": 1_000_000,
    "cells_wall": 1,
}
NEST = 40
DEEP_LIST: Any = 1.0
for _ in range(NEST):
    DEEP_LIST = [DEEP_LIST]
RUN_ONLY = ("run",)
R0 = "body[0].mesh"

HAND: list[Hostile] = [
    # wrong types
    Hostile("str_for_float", "simulation.time_step", ("expected a number", "'0.01'"),
            edit=put("simulation/time_step", "0.01")),
    Hostile("list_for_table", "body[0].material", ("expected a table", "[1, 2]"),
            edit=put(M, [1, 2])),
    Hostile("table_for_list", "body[0].initial_velocity", ("list of 2 numbers", "{'x': 1.0}"),
            edit=put(f"{B}/initial_velocity", {"x": 1.0})),
    Hostile("bool_for_int", "body[0].mesh.cells[0]", ("expected an integer", "True"),
            edit=put(f"{G}/cells", [True, 2])),
    Hostile("bool_for_float", "body[0].material.density", ("expected a number", "True"),
            edit=put(f"{M}/density", True)),
    Hostile("float_for_int", "simulation.output_every", ("expected an integer", "10.0"),
            edit=put("simulation/output_every", 10.0)),
    Hostile("int_for_str", "body[0].name", ("expected a string", "7"),
            edit=put(f"{B}/name", 7)),
    Hostile("date_for_float", "simulation.end_time", ("expected a number", "1979, 5, 27"),
            edit=put("simulation/end_time", datetime.date(1979, 5, 27))),
    Hostile("list_for_simulation", "simulation", ("expected a table", "[1.0]"),
            edit=put("simulation", [1.0])),
    Hostile("table_for_body_array", "body", ("array of tables",),
            edit=put("body", {"name": "bar"})),
    Hostile("array_of_tables_for_solver", "solver", ("expected a table",),
            edit=put("solver", [{"max_iterations": 3}])),
    Hostile("table_for_prescribed_array", "body[0].prescribed", ("array of tables",),
            edit=put(f"{B}/prescribed", {"node_set": "left", "displacement": [0.0, 0.0]})),
    Hostile("int_for_set_name", "body[0].fixed[0]", ("expected a string", "(got 1)"),
            edit=put(f"{B}/fixed", [1])),
    Hostile("int_for_generator", "body[0].mesh.generator", ("expected a string", "(got 3)"),
            edit=put(f"{G}/generator", 3)),
    # NaN and infinities
    Hostile("nan_time_step", "simulation.time_step", ("(got nan)",),
            edit=put("simulation/time_step", float("nan"))),
    Hostile("inf_end_time", "simulation.end_time", ("(got inf)",),
            edit=put("simulation/end_time", float("inf"))),
    Hostile("minus_inf_origin", "body[0].mesh.origin[0]", ("(got -inf)",),
            edit=put(f"{G}/origin", [float("-inf"), 0.0])),
    Hostile("nan_poisson_ratio", "body[0].material.poisson_ratio", ("(got nan)",),
            edit=put(f"{M}/poisson_ratio", float("nan"))),
    Hostile("nan_velocity", "body[0].initial_velocity[1]", ("(got nan)",),
            edit=put(f"{B}/initial_velocity", [0.0, float("nan")])),
    Hostile("inf_spin", "body[0].initial_angular_velocity", ("(got inf)",),
            edit=put(f"{B}/initial_angular_velocity", float("inf"))),
    Hostile("nan_cell_count", "body[0].mesh.cells[0]", ("expected an integer", "nan"),
            edit=put(f"{G}/cells", [float("nan"), 2])),
    Hostile("overflow_literal", "simulation.time_step", ("(got inf)",),
            text='[simulation]\ntime_step = 1e400\nend_time = 1.0\n'),
    # zero and negative sizes
    Hostile("size_zero", "body[0].mesh.size[0]", ("(got 0.0)",),
            edit=put(f"{G}/size", [0.0, 2.0])),
    Hostile("size_negative", "body[0].mesh.size[1]", ("(got -2.0)",),
            edit=put(f"{G}/size", [10.0, -2.0])),
    Hostile("cells_negative", "body[0].mesh.cells[0]", ("(got -1)",),
            edit=put(f"{G}/cells", [-1, 2])),
    Hostile("ring_radius_negative", "body[0].mesh.inner_radius", ("(got -1.0)",),
            edit=put(G, ring_mesh(inner_radius=-1.0))),
    Hostile("box_size_zero", "body[0].mesh.size[2]", ("(got 0)",), base="free_flight_3d",
            edit=put(f"{G}/size", [4.0, 1.0, 0])),
    Hostile("thickness_zero", "body[0].thickness", ("(got 0.0)",),
            edit=put(f"{B}/thickness", 0.0)),
    # huge cell counts, rejected before any mesh is made
    Hostile("ring_cells_around_1e9", R0, ("1000000000 cells exceed",), base="rings",
            edit=put(f"{G}/cells_around", 10**9)),
    Hostile("ring_cells_through_1e7", R0, ("640000000 cells exceed",), base="rings",
            edit=put(f"{G}/cells_through", 10**7)),
    Hostile("box_cells_1e5_cubed", "body[0].mesh.cells", ("1000000000000000 cells",),
            base="free_flight_3d", edit=put(f"{G}/cells", [100000, 100000, 100000])),
    Hostile("rectangle_cells_1e9_squared", "body[0].mesh.cells", ("exceed the limit",),
            edit=put(f"{G}/cells", [10**9, 10**9])),
    Hostile("box_cells_int64_max", "body[0].mesh.cells", ("exceed the limit",),
            base="free_flight_3d", edit=put(f"{G}/cells", [2**63 - 1] * 3)),
    Hostile("torus_cells_1e12", R0, ("exceed the limit",), base="free_flight_3d",
            edit=put(G, TORUS)),
    Hostile("set_box_cells_1e5_cubed", "body[0].mesh.cells", ("exceed the limit",),
            source="free_flight_3d", overrides=("body.block.mesh.cells=[100000,100000,100000]",)),
    Hostile("box_cells_125_cubed", "body[0].mesh.cells", ("1953125 cells exceed",),
            base="free_flight_3d", edit=put(f"{G}/cells", [125, 125, 125])),
    Hostile("total_cells_two_rings", "body", ("300000 cells together", "(got '2 bodies')"),
            base="rings",
            edit=lambda d: [b["mesh"].update(cells_around=150000) for b in d["body"]] and None),
    Hostile("bodies_300", "body", ("at most 256 [[body]] tables", "(got 300)"),
            edit=lambda d: d.__setitem__("body", [d["body"][0]] * 300)),
    Hostile("contacts_300", "contact", ("at most 256 [[contact]] tables", "(got 300)"),
            base="rings", edit=lambda d: d.__setitem__("contact", [d["contact"][0]] * 300)),
    # missing tables and keys
    Hostile("empty_file", "simulation.time_step", ("required key missing",), text=""),
    Hostile("comments_only", "simulation.time_step", ("required key missing",),
            text="# nothing here\n\n"),
    Hostile("missing_simulation", "simulation.time_step", ("required key missing",),
            edit=drop("simulation")),
    Hostile("missing_end_time", "simulation.end_time", ("required key missing",),
            edit=drop("simulation/end_time")),
    Hostile("missing_body", "body", ("required key missing",), edit=drop("body")),
    Hostile("empty_body_list", "body", ("at least one body",), edit=put("body", [])),
    Hostile("missing_mesh", "body[0].mesh", ("required key missing",), edit=drop(G)),
    Hostile("missing_material", "body[0].material", ("required key missing",), edit=drop(M)),
    Hostile("missing_generator", "body[0].mesh.generator", ("required key missing",),
            edit=drop(f"{G}/generator")),
    Hostile("missing_body_name", "body[0].name", ("required key missing",),
            edit=drop(f"{B}/name")),
    Hostile("missing_mortar", "contact[0].mortar", ("required key missing",), base="rings",
            edit=drop("contact/0/mortar")),
    # unknown keys, with a near-miss suggestion
    Hostile("misspelt_top", "simulaton", ("did you mean 'simulation'?",),
            edit=rename("simulation", "simulaton")),
    Hostile("misspelt_density", "body[0].material.densty", ("did you mean 'density'?",),
            edit=rename(f"{M}/density", "densty")),
    Hostile("misspelt_generator", "body[0].mesh.generatr", ("did you mean 'generator'?",),
            edit=rename(f"{G}/generator", "generatr")),
    Hostile("misspelt_mortar", "contact[0].mortr", ("did you mean 'mortar'?",), base="rings",
            edit=rename("contact/0/mortar", "mortr")),
    Hostile("misspelt_solver_key", "solver.max_iteration", ("did you mean 'max_iterations'?",),
            edit=put("solver", {"max_iteration": 10})),
    Hostile("misspelt_velocity", "body[0].initial_velocty", ("did you mean 'initial_velocity'?",),
            edit=rename(f"{B}/initial_velocity", "initial_velocty")),
    Hostile("key_with_line_break", "simulation.'time\\nstep'", ("unknown key",),
            edit=put("simulation/time\nstep", 0.1)),
    Hostile("key_100k_long", "'" + "x" * 40, ("unknown key",),
            edit=put("x" * 100_000, 1)),
    # names: duplicates, unknown bodies and sets
    Hostile("duplicate_body_name", "body[1].name", ("duplicate body name", "'left'"),
            base="rings", edit=put("body/1/name", "left")),
    Hostile("contact_unknown_body", "contact[0].nonmortar", ("'lfet'", "did you mean 'left'?"),
            base="rings", edit=put("contact/0/nonmortar", "lfet.outer")),
    Hostile("contact_unknown_set", "contact[0].mortar", ("'outr'", "did you mean 'outer'?"),
            base="rings", edit=put("contact/0/mortar", "right.outr")),
    Hostile("contact_self", "contact[0].mortar", ("self-contact",), base="rings",
            edit=put("contact/0/mortar", "left.inner")),
    Hostile("contact_twice", "contact[1]", ("declared twice",), base="rings",
            edit=lambda d: d["contact"].append(copy.deepcopy(d["contact"][0]))),
    Hostile("contact_surface_syntax", "contact[0].nonmortar", ("'left. outer'",),
            base="rings", edit=put("contact/0/nonmortar", "left. outer")),
    Hostile("body_name_100k_long", "body[0].name", ("letters, digits",),
            edit=put(f"{B}/name", "a" * 100_000 + "!")),
    # 2D / 3D mixing
    Hostile("mixed_dimensions", "body[1].mesh", ("same dimension",), base="rings",
            edit=both(put("body/1/mesh", BOX), put("body/1/initial_velocity", [0.0, 0.0, 0.0]))),
    Hostile("velocity_3d_in_2d", "body[0].initial_velocity", ("list of 2 numbers",),
            edit=put(f"{B}/initial_velocity", [1.0, 0.0, 0.0])),
    Hostile("scalar_spin_in_3d", "body[0].initial_angular_velocity", ("list of 3 numbers",),
            base="free_flight_3d", edit=put(f"{B}/initial_angular_velocity", 2.0)),
    Hostile("thickness_in_3d", "body[0].thickness", ("only meaningful for 2D",),
            base="free_flight_3d", edit=put(f"{B}/thickness", 2.0)),
    Hostile("three_cells_for_rectangle", "body[0].mesh.cells", ("list of 2 integers",),
            edit=put(f"{G}/cells", [10, 2, 1])),
    Hostile("displacement_3d_in_2d", "body[0].prescribed[0].displacement", ("list of 2",),
            edit=put(f"{B}/prescribed", [{"node_set": "left", "displacement": [0, 0, 1.0]}])),
    Hostile("file_mesh_dim_3_of_2d_file", R0, ("3",),
            edit=both(file_mesh("plate.vtu", dim=3), drop(f"{B}/initial_velocity"),
                      drop(f"{B}/initial_angular_velocity"))),
    # bad enums
    Hostile("integrator_rk4", "simulation.integrator", ("'rk4'", "expected one of"),
            edit=put("simulation/integrator", "rk4")),
    Hostile("material_mooney", "body[0].material.model", ("'mooney_rivlin'",),
            edit=put(f"{M}/model", "mooney_rivlin")),
    Hostile("method_typo", "contact[0].method", ("did you mean 'mortar'?",), base="rings",
            edit=put("contact/0/method", "mortr")),
    Hostile("mass_diagonal", "simulation.mass", ("'diagonal'",),
            edit=put("simulation/mass", "diagonal")),
    Hostile("linear_solver_mumps", "solver.linear_solver", ("'mumps'",),
            edit=put("solver", {"linear_solver": "mumps"})),
    Hostile("impact_elastic", "contact[0].impact", ("'elastic'",), base="rings",
            edit=put("contact/0/impact", "elastic")),
    # mesh files
    Hostile("mesh_missing", "body[0].mesh.path", ("mesh file not found", "'missing.vtu'"),
            edit=file_mesh("missing.vtu")),
    Hostile("mesh_is_folder", "body[0].mesh.path", ("is a folder", "'folder.vtu'"),
            edit=file_mesh("folder.vtu")),
    Hostile("mesh_is_device", "body[0].mesh.path", ("not a regular file",),
            edit=file_mesh(os.devnull)),
    Hostile("mesh_words", R0, ("cannot read mesh file", "words.vtu"),
            edit=file_mesh("words.vtu")),
    Hostile("mesh_binary_vtu", R0, ("cannot read mesh file", "garbage.vtu"),
            edit=file_mesh("garbage.vtu")),
    Hostile("mesh_binary_msh", R0, ("cannot read mesh file", "garbage.msh"),
            edit=file_mesh("garbage.msh")),
    Hostile("mesh_unknown_format", R0, ("notes.txt",), edit=file_mesh("notes.txt")),
    Hostile("mesh_empty_file", R0, ("empty.vtu",), edit=file_mesh("empty.vtu")),
    Hostile("mesh_scenario_itself", R0, (SCENARIO_FILE,), edit=file_mesh(SCENARIO_FILE)),
    Hostile("mesh_symlink_loop", "body[0].mesh.path", ("cannot resolve", "'loop.vtu'"),
            edit=file_mesh("loop.vtu")),
    Hostile("mesh_nul_in_path", "body[0].mesh.path", ("NUL",), edit=file_mesh("a\x00b.vtu")),
    Hostile("mesh_path_too_long", "body[0].mesh.path", ("cannot resolve",),
            edit=file_mesh("m" * 5000 + ".vtu")),
    Hostile("mesh_path_int", "body[0].mesh.path", ("path string", "(got 5)"),
            edit=file_mesh(5)),
    Hostile("mesh_nan_nodes", R0, ("non-finite coordinates",), edit=file_mesh("nan_nodes.vtu")),
    Hostile("mesh_triangles", R0, ("unsupported cell type 'triangle'",),
            edit=file_mesh("triangles.vtu")),
    # scenario files
    Hostile("toml_syntax", SCENARIO_FILE, ("invalid TOML", "line 2"),
            text="[simulation]\ntime_step = \nend_time = 1.0\n"),
    Hostile("toml_duplicate_key", SCENARIO_FILE, ("invalid TOML",),
            text="[simulation]\ntime_step = 0.1\ntime_step = 0.2\n"),
    Hostile("toml_nul_byte", SCENARIO_FILE, ("invalid TOML",), text="name = 'a'\x00\n"),
    Hostile("not_utf8", "scenario", ("utf-8",), text=b"name = '\xff\xfe'\n"),
    Hostile("utf16_file", "scenario", ("utf-8",),
            text="[simulation]\ntime_step = 0.1\n".encode("utf-16")),
    Hostile("huge_file", "scenario", ("larger than the limit",),
            text="# padding padding padding padding padding padding padding padding\n" * 40_000),
    Hostile("nested_arrays_5000", SCENARIO_FILE, ("nested too deeply",),
            text="x = " + "[" * 5000 + "]" * 5000 + "\n"),
    Hostile("nested_inline_3000", SCENARIO_FILE, ("nested too deeply",),
            text="x = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n"),
    Hostile("nested_tables_200", "a.a.a.a", ("nested more than",),
            text="[" + ".".join(["a"] * 200) + "]\nx = 1\n"),
    Hostile("nested_list_40", "simulation.time_step[0][0]", ("nested more than",),
            edit=put("simulation/time_step", DEEP_LIST)),
    Hostile("integer_5000_digits", SCENARIO_FILE, ("invalid TOML", "digits"),
            text="[simulation]\ntime_step = " + "7" * 5000 + "\n"),
    Hostile("string_200k_for_float", "simulation.time_step", ("expected a number", "..."),
            edit=put("simulation/time_step", "x" * 200_000)),
    Hostile("source_is_folder", "scenario", ("is not a file",), source="folder.vtu"),
    Hostile("source_missing", "scenario", ("'nowhere.toml'",), source="nowhere.toml"),
    Hostile("source_name_too_long", "scenario", ("too long",), source="s" * 5000 + ".toml"),
    # --set
    Hostile("set_foo", "--set foo", ("KEY=VALUE", "'foo'"), overrides=("foo",)),
    Hostile("set_time_step_abc", "simulation.time_step", ("expected a number", "'abc'"),
            overrides=("simulation.time_step=abc",)),
    Hostile("set_nonexistent_key", "nonexistent", ("unknown key", "{'key': 1}"),
            overrides=("nonexistent.key=1",)),
    Hostile("set_below_a_value", "--set simulation.time_step.x", ("is a value",),
            overrides=("simulation.time_step.x=1",)),
    Hostile("set_index_past_end", "--set body[5].name", ("no item [5]",),
            overrides=("body[5].name=x",)),
    Hostile("set_unknown_body", "--set body.nobody.thickness", ("'nobody'",),
            overrides=("body.nobody.thickness=1.0",)),
    Hostile("set_line_break_in_key", "--set simu\\nlation", ("bad key segment",),
            overrides=("simu\nlation=1",)),
    Hostile("set_empty_key", "--set", ("empty KEY",), overrides=("=1",)),
    Hostile("set_body_to_number", "body[0]", ("expected a table", "(got 1)"),
            overrides=("body[0]=1",)),
    Hostile("set_unclosed_5000", "simulation.time_step", ("expected a number",),
            overrides=("simulation.time_step=" + "[" * 5000,)),
    Hostile("set_integer_5000_digits", "simulation.time_step", ("expected a number",),
            overrides=("simulation.time_step=" + "9" * 5000,)),
    Hostile("set_end_time_1e999", "simulation.end_time", ("(got inf)",),
            overrides=("simulation.end_time=1e999",)),
    Hostile("set_nan_density", "body[0].material.density", ("(got nan)",),
            overrides=("body.bar.material.density=nan",)),
    # --out must lie inside the working folder
    Hostile("out_absolute_elsewhere", "--out", ("inside the working folder", "{elsewhere}/x'"),
            out="{elsewhere}/x", commands=RUN_ONLY),
    Hostile("out_dotdot", "--out", ("inside the working folder", "'../escape'"),
            out="../escape", commands=RUN_ONLY),
    Hostile("out_symlink_outside", "--out", ("'link'", "resolves to '{elsewhere}'"),
            out="link", commands=RUN_ONLY),
    Hostile("out_below_symlink_outside", "--out", ("'link/run'", "resolves to"),
            out="link/run", commands=RUN_ONLY),
    Hostile("out_via_parent_link", "--out", ("'up/x'", "resolves to"),
            out="up/x", commands=RUN_ONLY),
    Hostile("out_root", "--out", ("inside the working folder", "'/'"),
            out="/", commands=RUN_ONLY),
    Hostile("out_is_a_file", "--out", ("exists and is not a folder", "'taken'"),
            out="taken", commands=RUN_ONLY),
    Hostile("out_symlink_loop", "--out", ("cannot use this output folder", "'outloop/x'"),
            out="outloop/x", commands=RUN_ONLY),
    Hostile("out_name_too_long", "--out", ("too long",), out="o" * 300, commands=RUN_ONLY),
    Hostile("default_out_escapes", "name", ("inside the working folder", "'results/../../x'"),
            edit=put("name", "../../x"), out="", commands=RUN_ONLY),
    Hostile("default_out_absolute", "name", ("inside the working folder", "'{elsewhere}'"),
            edit=put("name", "{elsewhere}"), out="", commands=RUN_ONLY),
]  # fmt: skip


# --------------------------------------------------------------------------------------------
# The mutator: one hostile change of a valid built-in scenario
# --------------------------------------------------------------------------------------------

KeyPath = tuple[str | int, ...]

#: Values that no field of each kind accepts (a 2D spin takes a number or a list of one).
POOLS: dict[str, list[Any]] = {
    "float": [float("nan"), float("inf"), float("-inf"), "0.5", True, False,
              [1.0, 2.0, 3.0, 4.0], {"v": 1.0}, "y" * 5000, datetime.date(2000, 1, 1)],
    "int": [float("nan"), 2.5, "64", True, [1, 2, 3, 4], {"v": 1}],
    "str": [5, 2.5, True, ["a"], {"v": "a"}, float("nan")],
    "list": [{"v": 1.0}, "abc", True, float("nan"), 7],
    "table": [[1, 2], "table", 3.0, True],
    "tables": ["x", 1, {"name": "x"}],
}  # fmt: skip

ENUM_KEYS = {"integrator", "mass", "generator", "model", "method", "impact", "linear_solver"}


def kind_of(value: Any) -> str:
    if isinstance(value, bool):
        raise AssertionError("the built-in scenarios hold no booleans")
    if isinstance(value, int):
        return "int"
    if isinstance(value, float):
        return "float"
    if isinstance(value, str):
        return "str"
    if isinstance(value, dict):
        return "table"
    if value and all(isinstance(v, dict) for v in value):
        return "tables"
    return "list"


def nodes(d: Any, path: KeyPath = ()) -> Iterator[tuple[KeyPath, Any]]:
    """Every value below the root, with its path."""
    items = d.items() if isinstance(d, dict) else enumerate(d)
    for k, v in items:
        yield (*path, k), v
        if isinstance(v, dict | list):
            yield from nodes(v, (*path, k))


def key_text(path: KeyPath) -> str:
    out = ""
    for p in path:
        out = f"{out}[{p}]" if isinstance(p, int) else (f"{out}.{p}" if out else p)
    return out


def set_at(d: Any, path: KeyPath, value: Any) -> None:
    for p in path[:-1]:
        d = d[p]
    d[path[-1]] = value


def renamed(path: KeyPath, new: str) -> Edit:
    def mutate(d: Data) -> None:
        parent: Any = d
        for p in path[:-1]:
            parent = parent[p]
        parent[new] = parent.pop(path[-1])

    return mutate


def replaced(path: KeyPath, value: Any) -> Edit:
    def mutate(d: Data) -> None:
        set_at(d, path, copy.deepcopy(value))

    return mutate


def misspell(word: str, rng: random.Random) -> str:
    i = rng.randrange(1, len(word) - 1)
    return word[:i] + word[i + 1 :]


def mutated_cases(base: str, n: int, seed: int) -> list[Hostile]:
    rng = random.Random(seed)
    data = BASES[base]
    everything = list(nodes(data))
    keyed = [(p, v) for p, v in everything if isinstance(p[-1], str) and len(p[-1]) > 3]
    cases = []
    for i in range(n):
        roll = rng.random()
        path, value = rng.choice(keyed if roll < 0.2 else everything)
        if roll < 0.2:  # a misspelt key
            new = misspell(str(path[-1]), rng)
            new_path = (*path[:-1], new)
            cases.append(
                Hostile(f"{base}_{i:02d}_key_{key_text(new_path)}", key_text(new_path),
                        (f"did you mean {path[-1]!r}?",), base=base, edit=renamed(path, new))
            )  # fmt: skip
            continue
        if roll < 0.35 and path[-1] in ENUM_KEYS:  # a misspelt choice
            bad: Any = value[:-1]
            shows: tuple[str, ...] = (repr(bad), f"did you mean {value!r}?")
        else:
            bad = rng.choice(POOLS[kind_of(value)])
            shows = (f"(got {bad!r}"[:45],)
        tag = type(bad).__name__
        cases.append(
            Hostile(f"{base}_{i:02d}_{tag}_{key_text(path)}", key_text(path), shows, base=base,
                    edit=replaced(path, bad))
        )  # fmt: skip
    return cases


MUTATED = mutated_cases("rings", 60, seed=1) + mutated_cases("free_flight_3d", 60, seed=2)
CASES = HAND + MUTATED
CASES_BY_ID = {c.id: c for c in CASES}


# --------------------------------------------------------------------------------------------
# Running a case
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Folders:
    cwd: Path
    elsewhere: Path


@pytest.fixture
def folders(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Folders:
    """The working folder (with the files cases point at) and an empty folder outside it."""
    cwd, elsewhere = tmp_path / "cwd", tmp_path / "elsewhere"
    cwd.mkdir()
    elsewhere.mkdir()
    make_files(cwd, elsewhere)
    monkeypatch.chdir(cwd)
    return Folders(cwd, elsewhere)


@pytest.fixture
def no_simulation(monkeypatch: pytest.MonkeyPatch) -> None:
    """Bad input must stop before the simulation starts."""

    def refuse(*args: Any, **kwargs: Any) -> Any:
        pytest.fail("the simulation started on bad input")

    monkeypatch.setattr(cli, "simulate", refuse)


def fill(text: str, f: Folders) -> str:
    return text.replace("{elsewhere}", str(f.elsewhere))


def prepare(case: Hostile, f: Folders) -> tuple[str, list[str]]:
    """Write the case's scenario file; return the scenario argument and the --set arguments."""
    if case.source is not None:
        source = case.source
    else:
        path = f.cwd / SCENARIO_FILE
        if isinstance(case.text, bytes):
            path.write_bytes(case.text)
        elif case.text is not None:
            path.write_text(case.text, encoding="utf-8")
        else:
            data = copy.deepcopy(BASES[case.base])
            if case.edit is not None:
                case.edit(data)
            if isinstance(data.get("name"), str):
                data["name"] = fill(data["name"], f)
            path.write_bytes(tomli_w.dumps(data).encode("utf-8"))
        source = SCENARIO_FILE
    return source, [arg for o in case.overrides for arg in ("--set", o)]


def argv_of(case: Hostile, command: str, f: Folders) -> list[str]:
    source, sets = prepare(case, f)
    if command == "validate":
        return ["validate", source, *sets]
    if case.out is None:
        out = ["--out", "fresh_out"]
    else:
        out = ["--out", fill(case.out, f)] if case.out else []
    return ["run", source, *out, "--quiet", *sets]


def check_error(case: Hostile, f: Folders, status: int, stderr: str) -> None:
    assert "Traceback" not in stderr, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, f"expected exactly one error line on stderr, got:\n{stderr[:3000]}"
    line = lines[0]
    assert line.startswith(f"emcontact: error: {fill(case.key, f)}"), line[:MAX_LINE]
    for text in case.shows:
        assert fill(text, f) in line, f"{text!r} not in {line[:MAX_LINE]!r}"
    assert len(line) < MAX_LINE, f"error line of {len(line)} characters"
    assert status == 2, f"exit status {status}, stderr:\n{stderr[:3000]}"


def snapshot(*roots: Path) -> set[tuple[str, int]]:
    """Every path below ``roots`` (not following links), with the file size."""
    out = set()
    for root in roots:
        for dirpath, dirnames, filenames in os.walk(root):
            for name in dirnames + filenames:
                p = Path(dirpath) / name
                out.add((str(p), p.lstat().st_size))
    return out


def run_main(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    capsys.readouterr()
    try:
        status = cli.main(argv)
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


def test_the_table_is_big_enough() -> None:
    assert len(HAND) >= 60
    assert len(MUTATED) >= 100
    assert len(CASES_BY_ID) == len(CASES), "duplicate case ids"


@pytest.mark.parametrize("name", sorted(BASES))
def test_bases_are_valid(name: str, folders: Folders, capsys: pytest.CaptureFixture[str]) -> None:
    """The starting points are valid, so each failure comes from its own change."""
    (folders.cwd / SCENARIO_FILE).write_bytes(tomli_w.dumps(BASES[name]).encode("utf-8"))
    status, out, err = run_main(["validate", SCENARIO_FILE], capsys)
    assert (status, err) == (0, "")
    assert "valid" in out


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
@pytest.mark.usefixtures("no_simulation")
def test_hostile_input(case: Hostile, folders: Folders, capsys: pytest.CaptureFixture[str]) -> None:
    for command in case.commands:
        argv = argv_of(case, command, folders)
        before = snapshot(folders.cwd, folders.elsewhere)
        # tracemalloc sees every Python and NumPy allocation of this case alone (the process's
        # peak resident size would be a high-water mark of all earlier tests)
        tracemalloc.start()
        t0 = time.perf_counter()
        try:
            status, out, err = run_main(argv, capsys)
            elapsed = time.perf_counter() - t0
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        check_error(case, folders, status, err)
        assert "valid" not in out
        assert snapshot(folders.cwd, folders.elsewhere) == before, "something was written"
        assert elapsed < MAX_SECONDS, f"{command} took {elapsed:.1f} s"
        assert peak < MAX_ALLOCATED_BYTES, f"{command} allocated {peak / 2**20:.0f} MiB"


def limit_address_space() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (SUBPROCESS_AS_BYTES, SUBPROCESS_AS_BYTES))


SUBPROCESS_CASES = [
    "ring_cells_around_1e9",
    "box_cells_1e5_cubed",
    "set_box_cells_1e5_cubed",
    "torus_cells_1e12",
    "huge_file",
    "nested_arrays_5000",
    "out_symlink_outside",
]


#: Subprocess only: meshio allocates for the node count the file claims before reading them.
HUGE_COUNT_MESH = Hostile(
    "mesh_huge_node_count", R0, ("huge_count.msh",), edit=file_mesh("huge_count.msh")
)


@pytest.mark.parametrize("case_id", [*SUBPROCESS_CASES, HUGE_COUNT_MESH.id])
def test_hostile_input_subprocess(case_id: str, folders: Folders) -> None:
    """``python -m emcontact`` under a 2 GiB address-space limit: status 2 within the timeout."""
    case = CASES_BY_ID.get(case_id, HUGE_COUNT_MESH)
    env = os.environ | {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    env["NUMBA_NUM_THREADS"] = "1"
    argvs = [argv_of(case, command, folders) for command in case.commands]
    before = snapshot(folders.cwd, folders.elsewhere)
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "emcontact", *argv],
            cwd=folders.cwd,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            preexec_fn=limit_address_space,
        )
        for argv in argvs
    ]
    for proc in procs:
        _, err = proc.communicate(timeout=60)
        check_error(case, folders, proc.returncode, err)
    assert snapshot(folders.cwd, folders.elsewhere) == before, "something was written"
