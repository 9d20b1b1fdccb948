"""Built-in scenarios: TOML files shipped in the package folder ``scenario/builtin``.

``load_scenario("free_flight_2d")`` loads one by name.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

from emcontact.errors import ScenarioError
from emcontact.scenario.schema import did_you_mean


def _folder() -> Traversable:
    return resources.files("emcontact.scenario").joinpath("builtin")


def _as_path(item: Traversable) -> Path:
    return item if isinstance(item, Path) else Path(str(item))


def builtin_names() -> list[str]:
    """Names of the built-in scenarios, sorted."""
    folder = _folder()
    if not folder.is_dir():
        return []
    return sorted(
        item.name.removesuffix(".toml")
        for item in folder.iterdir()
        if item.is_file() and item.name.endswith(".toml")
    )


def builtin_path(name: str) -> Path:
    """The TOML file of the built-in scenario ``name``.

    Raises:
        ScenarioError: Key ``"scenario"``, when there is no such built-in.
    """
    names = builtin_names()
    if name not in names:
        raise ScenarioError(
            "scenario",
            f"no built-in scenario {name!r}{did_you_mean(name, names)};"
            f" built-ins: {', '.join(names)}",
        )
    return _as_path(_folder().joinpath(f"{name}.toml"))


def _description(path: Path) -> str:
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return ""
    text = data.get("description")
    if not isinstance(text, str):
        sim = data.get("simulation")
        text = sim.get("description") if isinstance(sim, dict) else None
    return text.strip().splitlines()[0] if isinstance(text, str) and text.strip() else ""


def list_builtin() -> list[tuple[str, str]]:
    """``(name, one-line description)`` of every built-in scenario, sorted by name."""
    return [(name, _description(builtin_path(name))) for name in builtin_names()]


__all__ = ["builtin_names", "builtin_path", "list_builtin"]
