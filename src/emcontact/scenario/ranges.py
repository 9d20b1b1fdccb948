"""The ranges a spec's ``__post_init__`` checks, read from the source of its ``check_*`` calls.

The scenario reference (:mod:`emcontact.scenario.reference`) takes the allowed range of every key
from here, so it states exactly what the validator enforces, without a second declaration of the
ranges. Recognised, in ``__post_init__`` of a spec class:

- ``check_float`` / ``check_int`` with ``gt``, ``ge``, ``lt``, ``le`` (numbers or arithmetic on
  numbers) or ``range_text`` (a literal; in an f-string the ``" = {value}"`` parts are dropped);
- ``check_vector`` / ``check_int_vector`` with bounds: a range of each element;
- ``check_str(..., allow_empty=False)``: ``non-empty``;
- the key argument as a literal (``"time_step"``), an element key (``f"times[{i}]"``: a range of
  each element) or a loop variable over a tuple of literal names;
- ``_check_cell_count(n, key, "formula")``: a note on the cell limit.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import operator
import re
import textwrap
from collections.abc import Callable, Mapping
from typing import Any

from emcontact.scenario.schema import MAX_CELLS_PER_BODY

_BOUNDS = (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="))
_SCALAR_CHECKS = frozenset({"check_float", "check_int"})
_VECTOR_CHECKS = frozenset({"check_vector", "check_int_vector"})
_BINOPS: Mapping[type[ast.operator], Callable[[float, float], float]] = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
}


def _number(node: ast.expr) -> float:
    if isinstance(node, ast.Constant) and isinstance(node.value, int | float):
        return float(node.value)
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        return -_number(node.operand)
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        return _BINOPS[type(node.op)](_number(node.left), _number(node.right))
    raise ValueError(ast.unparse(node))


def _bound_text(node: ast.expr) -> str:
    try:
        x = _number(node)
    except ValueError:
        return ast.unparse(node)
    return str(int(x)) if x.is_integer() else repr(x)


def _range_text(bounds: Mapping[str, ast.expr]) -> str:
    """``x > 0``, ``0 < x < 1``, ``1 <= x <= 1000`` (the wording of the error messages)."""
    text = {k: _bound_text(v) for k, v in bounds.items()}
    low = next(((k, op) for k, op in _BOUNDS[:2] if k in text), None)
    high = next(((k, op) for k, op in _BOUNDS[2:] if k in text), None)
    if low and high:
        return f"{text[low[0]]} {low[1].replace('>', '<')} x {high[1]} {text[high[0]]}"
    bound = low or high
    return f"x {bound[1]} {text[bound[0]]}" if bound else ""


def _literal_text(node: ast.expr) -> str:
    """A string literal, or the literal parts of an f-string with ``" = {value}"`` dropped."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.JoinedStr):
        text = "".join(str(v.value) if isinstance(v, ast.Constant) else "\0" for v in node.values)
        return re.sub(r"\s*=\s*\0|\0", "", text).strip()
    return ast.unparse(node)


class _Checks(ast.NodeVisitor):
    """Collects, per field, the ranges checked by the ``check_*`` calls of ``__post_init__``."""

    def __init__(self, names: set[str]) -> None:
        self.names = names
        self.ranges: dict[str, list[str]] = {name: [] for name in names}
        self.notes: list[str] = []
        self._loops: dict[str, tuple[str, ...]] = {}

    def visit_For(self, node: ast.For) -> None:
        items = node.iter.elts if isinstance(node.iter, ast.Tuple | ast.List) else []
        strings = [e.value for e in items if isinstance(e, ast.Constant)]
        if isinstance(node.target, ast.Name) and items and all(isinstance(s, str) for s in strings):
            self._loops[node.target.id] = tuple(str(s) for s in strings)
            self.generic_visit(node)
            del self._loops[node.target.id]
        else:
            self.generic_visit(node)

    def visit_Call(self, node: ast.Call) -> None:
        func = node.func
        name = func.id if isinstance(func, ast.Name) else getattr(func, "attr", "")
        kwargs = {k.arg: k.value for k in node.keywords if k.arg}
        key = node.args[1] if len(node.args) > 1 else kwargs.get("key")
        if name == "_check_cell_count" and len(node.args) > 2:
            formula = _literal_text(node.args[2])
            self.notes.append(f"`{formula}` may not exceed {MAX_CELLS_PER_BODY} cells.")
        elif key is not None and name in _SCALAR_CHECKS | _VECTOR_CHECKS | {"check_str"}:
            fields, each = self._fields_of(key)
            text = self._text(name, kwargs)
            if text and (each or name in _VECTOR_CHECKS) and name != "check_str":
                text = f"each {text}"
            for field in fields:
                if text and text not in self.ranges[field]:
                    self.ranges[field].append(text)
        self.generic_visit(node)

    def _fields_of(self, key: ast.expr) -> tuple[list[str], bool]:
        """The fields a check's key names, and whether it checks their elements."""
        if isinstance(key, ast.Constant) and isinstance(key.value, str):
            names, each = [key.value], False
        elif isinstance(key, ast.JoinedStr) and isinstance(key.values[0], ast.Constant):
            names, each = [str(key.values[0].value).split("[", 1)[0]], True
        elif isinstance(key, ast.Name) and key.id in self._loops:
            names, each = list(self._loops[key.id]), False
        else:
            return [], False
        return [n for n in names if n in self.names], each

    @staticmethod
    def _text(name: str, kwargs: Mapping[str, ast.expr]) -> str:
        if name == "check_str":
            empty = kwargs.get("allow_empty")
            return "non-empty" if isinstance(empty, ast.Constant) and not empty.value else ""
        if "range_text" in kwargs:
            return _literal_text(kwargs["range_text"])
        return _range_text({k: kwargs[k] for k, _ in _BOUNDS if k in kwargs})


def validated_ranges(spec: type[Any]) -> tuple[dict[str, list[str]], list[str]]:
    """Per field, the ranges that ``spec.__post_init__`` checks; and the checks on several keys."""
    checks = _Checks({f.name for f in dataclasses.fields(spec)})
    post_init = spec.__dict__.get("__post_init__")
    if post_init is not None:
        checks.visit(ast.parse(textwrap.dedent(inspect.getsource(post_init))))
    return checks.ranges, checks.notes


__all__ = ["validated_ranges"]
