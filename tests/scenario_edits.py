"""Edits of raw scenario dicts for the bad-input tests: put, drop or rename one key.

A path is ``/``-separated, with list indices as numbers (``body/0/material/density``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

Data = dict[str, Any]


def _walk(d: Any, path: str) -> tuple[Any, Any]:
    parts: list[Any] = [int(p) if p.isdigit() else p for p in path.split("/")]
    node = d
    for p in parts[:-1]:
        node = node[p]
    return node, parts[-1]


def put(path: str, value: Any) -> Callable[[Data], None]:
    """Set the key at ``path`` to ``value``."""

    def mutate(d: Data) -> None:
        node, last = _walk(d, path)
        node[last] = value

    return mutate


def drop(path: str) -> Callable[[Data], None]:
    """Remove the key at ``path``."""

    def mutate(d: Data) -> None:
        node, last = _walk(d, path)
        del node[last]

    return mutate


def rename(path: str, new: str) -> Callable[[Data], None]:
    """Rename the key at ``path`` to ``new``."""

    def mutate(d: Data) -> None:
        node, last = _walk(d, path)
        node[new] = node.pop(last)

    return mutate
