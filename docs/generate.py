"""Regenerate the reference pages in docs/reference from the code.

Usage::

    python docs/generate.py          # write docs/reference/scenario.md and cli.md
    python docs/generate.py --check  # exit status 1 if a committed page is out of date

The scenario reference is generated from the schema (``emcontact.scenario.reference``), the
command-line reference from the argparse parser (``emcontact.cli.reference``).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping
from pathlib import Path

from emcontact.cli.reference import cli_reference_markdown
from emcontact.scenario.reference import scenario_reference_markdown

DOCS = Path(__file__).resolve().parent

#: Each generated page, relative to docs/, and the function that renders it.
PAGES: Mapping[str, Callable[[], str]] = {
    "reference/scenario.md": scenario_reference_markdown,
    "reference/cli.md": cli_reference_markdown,
}


def stale_pages() -> list[str]:
    """The generated pages whose committed text differs from a fresh rendering."""
    out = []
    for name, render in PAGES.items():
        path = DOCS / name
        if not path.is_file() or path.read_text(encoding="utf-8") != render():
            out.append(name)
    return out


def write_pages() -> None:
    """Render every page and write it under docs/."""
    for name, render in PAGES.items():
        path = DOCS / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(render(), encoding="utf-8")
        print(f"wrote docs/{name}")


def main(argv: list[str]) -> int:
    """Write the pages, or with ``--check`` only report the stale ones."""
    if argv == ["--check"]:
        stale = stale_pages()
        for name in stale:
            print(f"docs/{name} is out of date: run python docs/generate.py", file=sys.stderr)
        return 1 if stale else 0
    if argv:
        print(__doc__, file=sys.stderr)
        return 2
    write_pages()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
