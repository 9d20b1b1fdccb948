"""The scenario file reference, generated from the schema itself.

The tables of a scenario file are found by walking the fields of
:class:`~emcontact.scenario.schema.Scenario`: a field whose type is a spec dataclass is a table,
a tuple of spec dataclasses an array of tables, and the mesh union one table per generator (from
:data:`~emcontact.scenario.schema.MESH_SPEC_TYPES`). A field added to the schema therefore appears
without any change here. For every key the reference gives

- the type and the default, from :func:`dataclasses.fields` and the type hints;
- the allowed values: the enum spellings, and the ranges that the class's ``__post_init__``
  checks, read from its ``check_*`` calls by :mod:`emcontact.scenario.ranges` (so the reference
  states what the validator enforces);
- the meaning, from the ``Attributes:`` section of the class docstring.

``python docs/generate.py`` writes :func:`scenario_reference_markdown` to
``docs/reference/scenario.md``.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
import types
from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Any, Union, get_args, get_origin, get_type_hints

from emcontact.scenario.ranges import validated_ranges
from emcontact.scenario.schema import (
    GENERATOR_SETS,
    MESH_SPEC_TYPES,
    MeshGenerator,
    Scenario,
    SimulationSpec,
)

#: Scenario fields whose TOML key differs from the field name (as in ``load.scenario_from_dict``).
_TOML_KEYS: Mapping[str, str] = {"bodies": "body", "contacts": "contact"}
#: Scenario fields that are not TOML keys (set by the loader).
_NOT_TOML = frozenset({"base_dir"})
#: The key that selects the spec class of a union-typed table, and the classes it selects.
_VARIANT_KEY = "generator"
_VARIANTS: Mapping[type[Any], str] = {cls: gen.value for gen, cls in MESH_SPEC_TYPES.items()}

_INTRO = """\
Every table and key of a scenario file. Conventions:

- **type** is the TOML type. A `float` key also accepts an integer; an `integer` key rejects
  floats (even `10.0`); booleans are not numbers. Numbers must be finite.
- **default**: *required* keys have none; a key left out takes the default.
- **allowed**: the accepted spellings of a choice, or the range that is checked, with `x` for
  the value (*each*: for every element of an array).
- `dim` is the spatial dimension of the body's mesh (2 or 3).
- Unknown keys are errors; every error names the key path (`body[0].material.density`).
"""


@dataclass(frozen=True, slots=True)
class KeyDoc:
    """One row of a table's reference: a TOML key."""

    key: str
    type: str
    default: str
    allowed: str
    meaning: str


@dataclass(frozen=True, slots=True)
class TableDoc:
    """The reference of one TOML table.

    Attributes:
        path: Dotted TOML path without indices: ``""`` (top level), ``"simulation"``,
            ``"body.mesh"``, ``"body.prescribed"``.
        variant: For a union-typed table (``body.mesh``), the ``generator`` value that selects
            this spec; ``None`` otherwise.
        array: Whether the table is an array of tables (``[[body]]``).
        spec: The spec dataclass.
        summary: The class docstring without its ``Attributes:`` section, as Markdown.
        notes: Further generated remarks (named sets, checks that involve several keys).
        keys: One entry per key, in field order.
    """

    path: str
    variant: str | None
    array: bool
    spec: type[Any]
    summary: str
    notes: tuple[str, ...]
    keys: tuple[KeyDoc, ...]

    @property
    def anchor(self) -> str:
        """Link target of the table's section: ``"simulation"``, ``"body-mesh-ring"``."""
        if not self.path:
            return "top-level"
        base = self.path.replace(".", "-")
        return f"{base}-{self.variant}" if self.variant else base

    @property
    def heading(self) -> str:
        """``"Top level"``, ``"`[simulation]`"``, ``"`[[body]]`"``, ``"`[body.mesh]` ..."``."""
        if not self.path:
            return "Top level"
        header = f"`[[{self.path}]]`" if self.array else f"`[{self.path}]`"
        if self.variant:
            header += f' with `{_VARIANT_KEY} = "{self.variant}"`'
        return header


# --------------------------------------------------------------------------------------------
# Docstrings
# --------------------------------------------------------------------------------------------

_ROLE_RE = re.compile(r":[a-z]+:`~?(?:[\w.]+\.)?([\w]+)`")
_ENTRY_RE = re.compile(r"(\w+)(?: \([^)]*\))?:\s*(.*)")


def rst_to_markdown(text: str) -> str:
    """Docstring markup to Markdown: ``x`` to `x`, :class:`~a.B` to `B`."""
    return _ROLE_RE.sub(r"`\1`", text).replace("``", "`")


def _split_docstring(spec: type[Any]) -> tuple[list[str], list[str]]:
    """The docstring lines before the ``Attributes:`` section, and the section's lines."""
    lines = (inspect.getdoc(spec) or "").splitlines()
    if "Attributes:" not in lines:
        return lines, []
    start = lines.index("Attributes:")
    end = start + 1
    while end < len(lines) and (not lines[end].strip() or lines[end].startswith(" ")):
        end += 1
    return lines[:start] + lines[end:], lines[start + 1 : end]


def attribute_docs(spec: type[Any]) -> dict[str, str]:
    """Field name -> description, from the ``Attributes:`` section of the class docstring."""
    out: dict[str, str] = {}
    current = ""
    for line in _split_docstring(spec)[1]:
        body = line.strip()
        if not body:
            continue
        entry = _ENTRY_RE.fullmatch(body)
        if entry and len(line) - len(line.lstrip()) <= 4:
            current = entry.group(1)
            out[current] = entry.group(2)
        elif current:
            out[current] += " " + body
    return {name: rst_to_markdown(text) for name, text in out.items()}


def _summary(spec: type[Any]) -> str:
    paragraphs = "\n".join(_split_docstring(spec)[0]).strip().split("\n\n")
    return "\n\n".join(rst_to_markdown(" ".join(p.split())) for p in paragraphs if p.strip())


# --------------------------------------------------------------------------------------------
# Types, defaults, the walk over the schema
# --------------------------------------------------------------------------------------------

_SCALAR_NAMES: Mapping[type[Any], tuple[str, str]] = {
    bool: ("boolean", "booleans"),
    int: ("integer", "integers"),
    float: ("float", "floats"),
    str: ("string", "strings"),
    Path: ("string (path)", "paths"),
}


def _is_spec(hint: object) -> bool:
    return isinstance(hint, type) and dataclasses.is_dataclass(hint)


def _union_members(hint: object) -> tuple[Any, ...]:
    if get_origin(hint) in (Union, types.UnionType):
        return tuple(a for a in get_args(hint) if a is not type(None))
    return ()


def _nested(hint: object) -> tuple[list[tuple[type[Any], str | None]], bool] | None:
    """The spec classes (with their variant) of a table-valued field, and whether it is an array."""
    if _is_spec(hint):
        return [(hint, None)], False  # type: ignore[list-item]
    args = get_args(hint)
    if get_origin(hint) is tuple and len(args) == 2 and args[1] is Ellipsis and _is_spec(args[0]):
        return [(args[0], None)], True
    members = _union_members(hint)
    if members and all(_is_spec(m) for m in members):
        order = list(_VARIANTS)
        unknown = [m.__name__ for m in members if m not in _VARIANTS]
        if unknown:
            raise TypeError(f"union members without a {_VARIANT_KEY} value: {unknown}")
        return [(m, _VARIANTS[m]) for m in sorted(members, key=order.index)], False
    return None


def _type_text(hint: object, plural: bool = False) -> str:
    if isinstance(hint, type) and issubclass(hint, StrEnum):
        return "strings" if plural else "string"
    if isinstance(hint, type) and hint in _SCALAR_NAMES:
        return _SCALAR_NAMES[hint][plural]
    members = _union_members(hint)
    if _is_spec(hint) or (members and all(_is_spec(m) for m in members)):
        return "tables" if plural else "table"
    args = get_args(hint)
    if get_origin(hint) is tuple and args:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"array of {_type_text(args[0], True)}"
        if len(set(args)) == 1:
            return f"array of {len(args)} {_type_text(args[0], True)}"
        return "array"
    if members:
        return " or ".join(_type_text(m, plural) for m in members)
    return getattr(hint, "__name__", str(hint))


def _toml_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, StrEnum):
        return f'"{value.value}"'
    if isinstance(value, str | Path):
        return '"' + str(value).replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(value)


def _default_text(f: dataclasses.Field[Any]) -> str:
    if f.default is not dataclasses.MISSING:
        return f"`{_toml_value(f.default)}`"
    if f.default_factory is not dataclasses.MISSING:
        value = f.default_factory()
        return "all defaults" if dataclasses.is_dataclass(value) else f"`{_toml_value(value)}`"
    return "required"


def _enum_of(hint: object) -> type[StrEnum] | None:
    args = get_args(hint)
    inner = args[0] if get_origin(hint) is tuple and args else hint
    return inner if isinstance(inner, type) and issubclass(inner, StrEnum) else None


def _link(table: TableDoc) -> str:
    return f"[{table.heading}](#{table.anchor})"


def _key_doc(
    key: str, f: dataclasses.Field[Any], hint: object, meaning: str, ranges: list[str]
) -> KeyDoc:
    enum = _enum_of(hint)
    allowed = [", ".join(f'`"{m.value}"`' for m in enum)] if enum is not None else []
    return KeyDoc(key, _type_text(hint), _default_text(f), "; ".join(allowed + ranges), meaning)


def _walk(spec: type[Any], path: str, variant: str | None, array: bool) -> list[TableDoc]:
    hints = get_type_hints(spec)
    docs = attribute_docs(spec)
    ranges, notes = validated_ranges(spec)
    keys: list[KeyDoc] = []
    children: list[TableDoc] = []
    if variant is not None:
        keys.append(
            KeyDoc(_VARIANT_KEY, "string", "required", f'`"{variant}"`', "Selects this table.")
        )
    for f in dataclasses.fields(spec):
        if not f.init or (spec is Scenario and f.name in _NOT_TOML):
            continue
        key = _TOML_KEYS.get(f.name, f.name) if spec is Scenario else f.name
        row = _key_doc(key, f, hints[f.name], docs.get(f.name, ""), ranges[f.name])
        nested = _nested(hints[f.name])
        if nested is not None:
            sub = f"{path}.{key}" if path else key
            tables = [t for cls, var in nested[0] for t in _walk(cls, sub, var, nested[1])]
            heads = [t for t in tables if t.path == sub]
            row = dataclasses.replace(row, allowed=", ".join(_link(t) for t in heads))
            children.extend(tables)
        keys.append(row)
        if spec is Scenario and f.name == "simulation":
            keys.append(_description_alias())
    if variant is not None and MeshGenerator(variant) in GENERATOR_SETS:
        names = ", ".join(f"`{n}`" for n in GENERATOR_SETS[MeshGenerator(variant)])
        notes = [f"Named node and facet sets: {names}.", *notes]
    table = TableDoc(path, variant, array, spec, _summary(spec), tuple(notes), tuple(keys))
    return [table, *children]


def _description_alias() -> KeyDoc:
    """The top-level ``description``, which the loader stores as ``simulation.description``."""
    f = next(f for f in dataclasses.fields(SimulationSpec) if f.name == "description")
    meaning = "Stored as `simulation.description` (give it in one place only). " + (
        attribute_docs(SimulationSpec).get("description", "")
    )
    return _key_doc("description", f, str, meaning, [])


def scenario_tables() -> tuple[TableDoc, ...]:
    """The reference of every table of a scenario file, top level first, in schema order."""
    return tuple(_walk(Scenario, "", None, False))


# --------------------------------------------------------------------------------------------
# Markdown
# --------------------------------------------------------------------------------------------


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|") or "—"


def _table_markdown(table: TableDoc) -> list[str]:
    lines = [f'<a id="{table.anchor}"></a>', "", f"## {table.heading}", ""]
    if table.summary:
        lines += [table.summary, ""]
    lines += [*(f"- {note}" for note in table.notes), *([""] if table.notes else [])]
    lines += ["| key | type | default | allowed | meaning |", "|---|---|---|---|---|"]
    for k in table.keys:
        cells = (f"`{k.key}`", k.type, k.default, k.allowed, k.meaning)
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return [*lines, ""]


def scenario_reference_markdown() -> str:
    """The complete scenario reference as a Markdown page (``docs/reference/scenario.md``)."""
    tables = scenario_tables()
    lines = [
        "# Scenario file reference",
        "",
        "<!-- Generated from src/emcontact/scenario/schema.py by `python docs/generate.py`;"
        " do not edit by hand. -->",
        "",
        _INTRO,
        "Tables:",
        "",
        *(f"- {_link(t)}" for t in tables),
        "",
    ]
    for table in tables:
        lines += _table_markdown(table)
    return "\n".join(lines).rstrip("\n") + "\n"


__all__ = [
    "KeyDoc",
    "TableDoc",
    "attribute_docs",
    "rst_to_markdown",
    "scenario_reference_markdown",
    "scenario_tables",
]
