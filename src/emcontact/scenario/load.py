"""Reading, overriding and writing TOML scenarios.

Layout of a scenario file::

    name = "demo"                    # optional; defaults to the file's stem
    description = "one line"         # optional; stored as simulation.description

    [simulation]                     # SimulationSpec
    time_step = 0.01
    end_time = 2.0

    [solver]                         # SolverSpec, optional

    [[body]]                         # BodySpec, one or more
    name = "ring"
    mesh = { generator = "ring", inner_radius = 9.0, outer_radius = 10.0,
             cells_around = 32, cells_through = 2 }
    material = { model = "neo_hookean", youngs_modulus = 100.0, poisson_ratio = 0.3,
                 density = 0.001 }

    [[body.prescribed]]              # PrescribedMotionSpec, optional, repeatable
    [[body.traction]]                # TractionSpec, optional, repeatable

    [[contact]]                      # ContactSpec, optional, repeatable (2D or 3D)
    nonmortar = "ring"               # a body name, or "body.facet_set"
    mortar = "floor.top"

Validation is strict: unknown keys, wrong types and values out of range raise
:class:`~emcontact.errors.ScenarioError` naming the full key path.
"""

from __future__ import annotations

import copy
import dataclasses
import re
import tomllib
from collections.abc import Mapping, Sequence
from enum import StrEnum
from pathlib import Path
from typing import Any, TypeVar

import tomli_w

from emcontact.errors import ScenarioError
from emcontact.scenario import builtin
from emcontact.scenario.schema import (
    MESH_SPEC_TYPES,
    BodySpec,
    ContactSpec,
    FileMeshSpec,
    MaterialSpec,
    MeshGenerator,
    MeshSpec,
    PrescribedMotionSpec,
    Scenario,
    SimulationSpec,
    SolverSpec,
    TractionSpec,
    bad_value,
    check_enum,
    did_you_mean,
    join_key,
    short_repr,
)

_TOP_KEYS = ("name", "description", "simulation", "solver", "body", "contact")

#: Largest scenario file read (scenario files are hand-written; meshes live in their own files).
MAX_SCENARIO_BYTES = 1 << 20
#: Deepest nesting of tables and arrays accepted in a scenario (the schema needs 5 levels).
MAX_NESTING = 16

_PLAIN_KEY_RE = re.compile(r"[A-Za-z0-9_-]{1,64}")

_C = TypeVar("_C")


# --------------------------------------------------------------------------------------------
# dict -> Scenario
# --------------------------------------------------------------------------------------------


def _check_keys(table: Mapping[str, Any], path: str, known: Sequence[str]) -> None:
    for key, value in table.items():
        if key not in known:
            k = str(key)
            shown = k if _PLAIN_KEY_RE.fullmatch(k) else short_repr(k, 64)
            raise ScenarioError(
                join_key(path, shown),
                f"unknown key; allowed: {', '.join(known)}{did_you_mean(k, known)}"
                f" (got {short_repr(value)})",
            )


def _table(value: object, path: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise bad_value(path, "expected a table", value)
    return value


#: Most [[body]] and [[contact]] tables a scenario may have (pair checks grow quadratically).
MAX_TABLES = 256


def _table_list(value: object, path: str) -> list[Mapping[str, Any]]:
    if not isinstance(value, list | tuple):
        raise bad_value(path, f"expected an array of tables [[{path}]]", value)
    if len(value) > MAX_TABLES:
        raise ScenarioError(
            path, f"at most {MAX_TABLES} [[{path}]] tables are allowed (got {len(value)})"
        )
    return [_table(item, f"{path}[{i}]") for i, item in enumerate(value)]


def _construct(cls: type[_C], path: str, kwargs: Mapping[str, Any]) -> _C:
    """``cls(**kwargs)``, with the key of a raised ScenarioError prefixed by ``path``."""
    try:
        return cls(**kwargs)
    except ScenarioError as err:
        raise ScenarioError(join_key(path, err.key), err.message) from None


def _build(
    cls: type[_C],
    table: Mapping[str, Any],
    path: str,
    extra: Mapping[str, Any] | None = None,
) -> _C:
    """Check ``table`` against the fields of dataclass ``cls`` and construct it."""
    fields = [f for f in dataclasses.fields(cls) if f.init]  # type: ignore[arg-type]
    names = [f.name for f in fields]
    _check_keys(table, path, names)
    extra = extra or {}
    for f in fields:
        required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        if required and f.name not in table and f.name not in extra:
            raise ScenarioError(join_key(path, f.name), "required key missing")
    kwargs = {name: table[name] for name in names if name in table}
    kwargs.update(extra)
    return _construct(cls, path, kwargs)


def _required(table: Mapping[str, Any], key: str, path: str) -> Any:
    if key not in table:
        raise ScenarioError(join_key(path, key), "required key missing")
    return table[key]


def _build_mesh(value: object, path: str, base_dir: Path | None) -> MeshSpec:
    table = dict(_table(value, path))
    for k, v in table.items():  # a misspelt generator key is unknown rather than missing
        if "generator" not in table and did_you_mean(str(k), ["generator"]):
            hint = did_you_mean(str(k), ["generator"])
            raise ScenarioError(join_key(path, str(k)), f"unknown key{hint} (got {short_repr(v)})")
    generator = check_enum(
        MeshGenerator, _required(table, "generator", path), join_key(path, "generator")
    )
    del table["generator"]
    cls = MESH_SPEC_TYPES[generator]
    extra: dict[str, Any] = {}
    if cls is FileMeshSpec and "path" in table:
        extra["path"] = _resolve_mesh_path(table["path"], join_key(path, "path"), base_dir)
    return _build(cls, table, path, extra)


def _resolve_mesh_path(value: object, key: str, base_dir: Path | None) -> Path:
    if not isinstance(value, str | Path) or not str(value):
        raise bad_value(key, "expected a non-empty path string", value)
    if "\x00" in str(value):
        raise bad_value(key, "a path must not contain a NUL character", value)
    try:
        p = Path(value).expanduser()
        if not p.is_absolute():
            p = (base_dir if base_dir is not None else Path.cwd()) / p
        p = p.resolve()
        is_file, is_dir, exists = p.is_file(), p.is_dir(), p.exists()
    except (OSError, RuntimeError) as err:  # too long, symlink loop, unknown ~user
        reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        raise bad_value(key, f"cannot resolve the mesh path: {reason}", value) from None
    if is_dir:
        raise bad_value(key, f"is a folder, not a mesh file: {p}", value)
    if exists and not is_file:
        raise bad_value(key, f"is not a regular file: {p}", value)
    if not is_file:
        raise bad_value(key, f"mesh file not found: {p}", value)
    return p


def _build_body(value: object, path: str, base_dir: Path | None) -> BodySpec:
    table = _table(value, path)
    _check_keys(table, path, [f.name for f in dataclasses.fields(BodySpec)])
    mesh = _build_mesh(_required(table, "mesh", path), join_key(path, "mesh"), base_dir)
    mpath = join_key(path, "material")
    material = _build(MaterialSpec, _table(_required(table, "material", path), mpath), mpath)
    extra: dict[str, Any] = {"mesh": mesh, "material": material}
    entry_types: tuple[tuple[str, type[Any]], ...] = (
        ("prescribed", PrescribedMotionSpec),
        ("traction", TractionSpec),
    )
    for key, cls in entry_types:
        if key in table:
            kpath = join_key(path, key)
            extra[key] = tuple(
                _build(cls, t, f"{kpath}[{i}]")
                for i, t in enumerate(_table_list(table[key], kpath))
            )
    return _build(BodySpec, table, path, extra)


def scenario_from_dict(
    data: Mapping[str, Any], base_dir: Path | None = None, name: str = ""
) -> Scenario:
    """Validate a raw (TOML-shaped) mapping and build a :class:`Scenario`.

    Args:
        data: Top-level table with ``simulation``, optional ``solver``, ``body`` (a list of
            tables), optional ``contact`` (a list of tables) and optional ``name`` and
            ``description``.
        base_dir: Folder that relative mesh file paths are resolved against (the current
            working directory when ``None``); stored as ``Scenario.base_dir``.
        name: Scenario name used when ``data`` has no top-level ``name``.

    Raises:
        ScenarioError: With the full key path of the first problem found.
    """
    data = _table(data, "scenario")
    _check_keys(data, "", _TOP_KEYS)

    sim = dict(_table(data.get("simulation", {}), "simulation"))
    if "description" in data:
        if "description" in sim:
            raise bad_value(
                "description",
                "given both at the top level and in [simulation]; keep one",
                data["description"],
            )
        sim["description"] = data["description"]
        if not isinstance(sim["description"], str):
            raise bad_value("description", "expected a string", data["description"])
    simulation = _build(SimulationSpec, sim, "simulation")
    solver = _build(SolverSpec, _table(data.get("solver", {}), "solver"), "solver")

    if "body" not in data:
        raise ScenarioError("body", "required key missing: give at least one [[body]] table")
    bodies = tuple(
        _build_body(t, f"body[{i}]", base_dir)
        for i, t in enumerate(_table_list(data["body"], "body"))
    )
    contacts = tuple(
        _build(ContactSpec, t, f"contact[{i}]")
        for i, t in enumerate(_table_list(data.get("contact", []), "contact"))
    )
    scenario_name = data.get("name", name)
    if not isinstance(scenario_name, str):
        raise bad_value("name", "expected a string", scenario_name)
    return _construct(
        Scenario,
        "",
        {
            "simulation": simulation,
            "solver": solver,
            "bodies": bodies,
            "contacts": contacts,
            "base_dir": base_dir,
            "name": scenario_name,
        },
    )


# --------------------------------------------------------------------------------------------
# Overrides ("--set KEY=VALUE")
# --------------------------------------------------------------------------------------------

_SEGMENT_RE = re.compile(r"([A-Za-z0-9_-]+)((?:\[\d+\])*)")
_INDEX_RE = re.compile(r"\[(\d+)\]")


def _parse_override_key(key: str, err_key: str) -> list[str | int]:
    steps: list[str | int] = []
    for segment in key.split("."):
        m = _SEGMENT_RE.fullmatch(segment)
        if m is None:
            raise ScenarioError(
                err_key,
                f"bad key segment {segment!r}: expected name, name[index] or a body name"
                " (e.g. simulation.time_step, body[0].material.density, body.ring.thickness)",
            )
        steps.append(m.group(1))
        steps.extend(int(i) for i in _INDEX_RE.findall(m.group(2)))
    return steps


def parse_override_value(text: str) -> Any:
    """A TOML value (``1e-3``, ``[1.0, 0.0]``, ``"x"``, ``true``), else ``text`` as a string."""
    try:
        parsed = tomllib.loads("v = " + text)
    except (tomllib.TOMLDecodeError, RecursionError, ValueError):  # ValueError: > 4300 digits
        return text
    return parsed["v"] if list(parsed) == ["v"] else text


def _step_name(steps: Sequence[str | int], upto: int) -> str:
    out = ""
    for s in steps[:upto]:
        out = f"{out}[{s}]" if isinstance(s, int) else join_key(out, s)
    return out or "(top level)"


def apply_override(data: dict[str, Any], override: str) -> None:
    """Apply one ``KEY=VALUE`` override to a raw scenario mapping, in place.

    KEY is a dotted path with list indices (``body[0].material.density``) or body names
    (``body.ring.initial_velocity``); missing tables on the way are created, missing list items
    are an error. VALUE is parsed as a TOML value, falling back to a plain string.

    Raises:
        ScenarioError: With key ``"--set KEY"`` for bad syntax or a path that does not exist.
    """
    if "=" not in override:
        raise bad_value(
            f"--set {override.strip()}",
            "expected KEY=VALUE, e.g. simulation.time_step=0.005",
            override,
        )
    raw_key, raw_value = override.split("=", 1)
    key = raw_key.strip()
    err_key = f"--set {key}"
    if not key:
        raise bad_value(err_key, "empty KEY in KEY=VALUE", override)
    steps = _parse_override_key(key, err_key)
    value = parse_override_value(raw_value.strip())

    node: Any = data
    for i, step in enumerate(steps):
        last = i == len(steps) - 1
        where = _step_name(steps, i)
        if isinstance(step, int):
            if not isinstance(node, list):
                raise ScenarioError(
                    err_key, f"{where} is not a list, cannot index it with [{step}]"
                )
            if step >= len(node):
                raise ScenarioError(
                    err_key, f"{where} has {len(node)} item(s), there is no item [{step}]"
                )
            if last:
                node[step] = value
            else:
                node = node[step]
        elif isinstance(node, dict):
            if last:
                node[step] = value
            else:
                if step not in node:
                    if isinstance(steps[i + 1], int):
                        raise ScenarioError(
                            err_key, f"{_step_name(steps, i + 1)} does not exist, cannot index it"
                        )
                    node[step] = {}
                node = node[step]
        elif isinstance(node, list):
            matches = [t for t in node if isinstance(t, dict) and t.get("name") == step]
            if not matches:
                names = [str(t["name"]) for t in node if isinstance(t, dict) and "name" in t]
                raise ScenarioError(
                    err_key,
                    f"{where} has no item named {step!r}{did_you_mean(step, names)}"
                    f" (names: {', '.join(names) or 'none'})",
                )
            if last:
                raise ScenarioError(
                    err_key, f"{where}.{step} selects a whole table; set one of its keys instead"
                )
            node = matches[0]
        else:
            raise ScenarioError(
                err_key, f"{where} is a value ({short_repr(node)}), not a table or a list"
            )


def apply_overrides(data: Mapping[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """A deep copy of ``data`` with the ``KEY=VALUE`` overrides applied in order."""
    out: dict[str, Any] = copy.deepcopy(dict(data))
    if isinstance(overrides, str):
        overrides = (overrides,)
    for override in overrides:
        apply_override(out, override)
    return out


# --------------------------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------------------------


def _resolve_source(source: str | Path) -> Path:
    text = str(source)
    try:
        path = Path(source).expanduser()
        is_file, exists = path.is_file(), path.exists()
    except (OSError, RuntimeError) as err:  # too long, unknown ~user
        reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        raise ScenarioError(
            "scenario", f"cannot use {short_repr(text)} as a path: {reason}"
        ) from None
    if is_file:
        return path
    names = builtin.builtin_names()
    if text in names:
        return builtin.builtin_path(text)
    if exists:
        raise ScenarioError("scenario", f"{short_repr(text)} is not a file")
    raise ScenarioError(
        "scenario",
        f"no scenario file {short_repr(text)} and no built-in scenario of that name"
        f"{did_you_mean(text, names)}; built-ins: {', '.join(names)}",
    )


def read_scenario_dict(source: str | Path) -> tuple[dict[str, Any], Path]:
    """The raw mapping of a scenario file or built-in name, and the file it came from."""
    path = _resolve_source(source)
    try:
        with path.open("rb") as fh:
            raw = fh.read(MAX_SCENARIO_BYTES + 1)
        if len(raw) > MAX_SCENARIO_BYTES:
            raise ScenarioError(
                "scenario",
                f"{path} is larger than the limit of {MAX_SCENARIO_BYTES} bytes for a scenario"
                f" file (got {path.stat().st_size} bytes)",
            )
        text = raw.decode("utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ScenarioError("scenario", f"cannot read {path}: {err}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(str(path), f"invalid TOML: {err}") from None
    except RecursionError:
        raise ScenarioError(str(path), "invalid TOML: arrays or tables nested too deeply") from None
    except ValueError as err:  # an integer literal beyond Python's digit limit
        raise ScenarioError(str(path), f"invalid TOML: {str(err).split(';')[0]}") from None
    _check_nesting(data)
    return data, path


def _check_nesting(data: Mapping[str, Any]) -> None:
    """Reject tables and arrays nested deeper than :data:`MAX_NESTING` (key: the deep path)."""
    stack: list[tuple[object, str, int]] = [(data, "", 0)]
    while stack:
        node, path, depth = stack.pop()
        if isinstance(node, Mapping):
            children = [(v, join_key(path, str(k)), depth + 1) for k, v in node.items()]
        elif isinstance(node, list):
            children = [(v, f"{path}[{i}]", depth + 1) for i, v in enumerate(node)]
        else:
            continue
        if depth >= MAX_NESTING and children:
            raise ScenarioError(
                path if len(path) <= 120 else path[:117] + "...",
                f"nested more than {MAX_NESTING} levels deep; no scenario key needs that",
            )
        stack.extend(children)


def load_scenario(source: str | Path, overrides: Sequence[str] = ()) -> Scenario:
    """Load and validate a scenario.

    Args:
        source: Path of a TOML file, or the name of a built-in scenario (used when no such
            file exists).
        overrides: ``KEY=VALUE`` strings applied to the raw data before validation, e.g.
            ``"simulation.time_step=0.005"``, ``"body[0].material.density=1e-3"``,
            ``"body.ring.initial_velocity=[1.0, 0.0]"``.

    Returns:
        The scenario, with ``base_dir`` the file's folder and ``name`` the top-level ``name``
        key or else the file's stem.

    Raises:
        ScenarioError: Missing file (key ``"scenario"``), TOML syntax error (key: the file,
            message with the line), bad override (key ``"--set KEY"``) or invalid content.
    """
    data, path = read_scenario_dict(source)
    data = apply_overrides(data, overrides)
    return scenario_from_dict(data, base_dir=path.parent.resolve(), name=path.stem)


# --------------------------------------------------------------------------------------------
# Scenario -> dict / TOML
# --------------------------------------------------------------------------------------------


def _plain(value: object) -> Any:
    if isinstance(value, StrEnum):
        return value.value
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    return value


#: ``[solver]`` keys that only matter for scenarios with contact pairs.
CONTACT_SOLVER_KEYS = ("max_active_set_iterations", "contact_tolerance")

_SOLVER_DEFAULTS: dict[str, Any] = _plain(SolverSpec())


def scenario_to_dict(s: Scenario) -> dict[str, Any]:
    """A TOML-shaped mapping with every default written out (enums as values, paths as strings).

    Exceptions: a scenario without contact pairs gets no ``contact`` key, and its contact-only
    solver keys (:data:`CONTACT_SOLVER_KEYS`) are written only where they differ from their
    defaults. ``scenario_from_dict(scenario_to_dict(s))`` equals ``s``.
    """
    sim = _plain(s.simulation)
    description = sim.pop("description")
    bodies = []
    for b in s.bodies:
        body = _plain(b)
        body["mesh"] = {"generator": b.mesh.generator.value, **body["mesh"]}
        if b.dim == 2:
            body["initial_angular_velocity"] = b.initial_angular_velocity[0]
        bodies.append(body)
    solver = _plain(s.solver)
    if not s.contacts:
        for key in CONTACT_SOLVER_KEYS:
            if solver[key] == _SOLVER_DEFAULTS[key]:
                del solver[key]
    out: dict[str, Any] = {
        "name": s.name,
        "description": description,
        "simulation": sim,
        "solver": solver,
        "body": bodies,
    }
    if s.contacts:
        out["contact"] = [_plain(c) for c in s.contacts]
    return out


def dump_scenario(s: Scenario, path: str | Path) -> None:
    """Write ``s`` as TOML; ``load_scenario(path)`` gives back an equal scenario."""
    with Path(path).open("wb") as fh:
        tomli_w.dump(scenario_to_dict(s), fh)


__all__ = [
    "CONTACT_SOLVER_KEYS",
    "apply_override",
    "apply_overrides",
    "dump_scenario",
    "load_scenario",
    "parse_override_value",
    "read_scenario_dict",
    "scenario_from_dict",
    "scenario_to_dict",
]
