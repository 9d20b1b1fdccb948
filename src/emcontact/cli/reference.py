"""The command-line reference, generated from the argparse parser of :mod:`emcontact.cli.main`.

The page walks the parser's sub-commands and their arguments (usage, kind, default, help text),
then adds the ``--set KEY=VALUE`` rules from :func:`~emcontact.scenario.load.apply_override` and
the list of built-in scenarios. ``python docs/generate.py`` writes
:func:`cli_reference_markdown` to ``docs/reference/cli.md``.
"""

from __future__ import annotations

import argparse
import inspect

from emcontact.cli.main import _parser
from emcontact.scenario.builtin import list_builtin
from emcontact.scenario.load import apply_override
from emcontact.scenario.reference import rst_to_markdown


def _subcommands(parser: argparse.ArgumentParser) -> list[tuple[str, str, argparse.ArgumentParser]]:
    """``(name, help, parser)`` of every sub-command, in declaration order."""
    out: list[tuple[str, str, argparse.ArgumentParser]] = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help or "" for a in action._choices_actions}
            out += [(name, helps.get(name, ""), sub) for name, sub in action.choices.items()]
    return out


def _arguments(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    return [a for a in parser._actions if not isinstance(a, argparse._HelpAction)]


def _metavar(action: argparse.Action) -> str:
    metavar = action.metavar if isinstance(action.metavar, str) else None
    if not action.option_strings:
        return metavar or action.dest
    return metavar or action.dest.upper()


def _spelling(action: argparse.Action) -> str:
    """``scenario``, ``--out OUT``, ``--quiet``."""
    if not action.option_strings:
        return _metavar(action)
    names = ", ".join(action.option_strings)
    return names if action.nargs == 0 else f"{names} {_metavar(action)}"


def usage(parser: argparse.ArgumentParser) -> str:
    """A one-line usage: ``emcontact run [--out OUT] [--set KEY=VALUE ...] scenario``."""
    parts = [parser.prog]
    for action in _arguments(parser):
        if isinstance(action, argparse._SubParsersAction):
            parts.append("{" + ",".join(action.choices) + "} ...")
            continue
        text = _spelling(action)
        if isinstance(action, argparse._AppendAction):
            text += " ..."
        parts.append(text if action.required or not action.option_strings else f"[{text}]")
    return " ".join(parts)


def _kind(action: argparse.Action) -> str:
    if not action.option_strings:
        return "positional, required"
    if action.nargs == 0:
        return "flag"
    if isinstance(action, argparse._AppendAction):
        return "option, repeatable"
    return "option, required" if action.required else "option"


def _default(action: argparse.Action) -> str:
    if not action.option_strings or action.nargs == 0 or action.default in (None, [], ()):
        return "—"
    return f"`{action.default}`"


def _help(action: argparse.Action, prog: str) -> str:
    text = action.help or ""
    if "%(" in text:
        text = text % {**vars(action), "prog": prog}
    return text[:1].upper() + text[1:]


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|") or "—"


def _subcommand_markdown(name: str, summary: str, parser: argparse.ArgumentParser) -> list[str]:
    lines = [f"## `{parser.prog}`", "", f"{summary[:1].upper()}{summary[1:]}.", ""]
    lines += ["```", usage(parser), "```", ""]
    args = _arguments(parser)
    if not args:
        return [*lines, "No arguments.", ""]
    lines += ["| argument | kind | default | meaning |", "|---|---|---|---|"]
    for a in args:
        cells = (f"`{_spelling(a)}`", _kind(a), _default(a), _help(a, parser.prog))
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return [*lines, ""]


def _override_rules() -> list[str]:
    """The ``--set`` rules: the description part of ``apply_override``'s docstring."""
    doc = inspect.getdoc(apply_override) or ""
    body = doc.split("\n\n")
    text = [rst_to_markdown(" ".join(p.split())) for p in body[1:] if not p.startswith("Raises:")]
    return ["## `--set KEY=VALUE` overrides", "", *[line for p in text for line in (p, "")]]


def cli_reference_markdown(parser: argparse.ArgumentParser | None = None) -> str:
    """The complete command-line reference as a Markdown page (``docs/reference/cli.md``).

    Args:
        parser: The parser to document; ``emcontact.cli.main._parser()`` when ``None``.
    """
    parser = parser if parser is not None else _parser()
    intro = (parser.description or "").split("\n\n")
    lines = [
        "# Command-line reference",
        "",
        "<!-- Generated from src/emcontact/cli/main.py by `python docs/generate.py`;"
        " do not edit by hand. -->",
        "",
        *[line for p in intro for line in (rst_to_markdown(" ".join(p.split())), "")],
        "```",
        usage(parser),
        "```",
        "",
    ]
    for name, summary, sub in _subcommands(parser):
        lines += _subcommand_markdown(name, summary, sub)
    lines += _override_rules()
    lines += [
        "## Built-in scenarios",
        "",
        "Wherever a scenario file is expected, the name of a built-in scenario may be given"
        " instead (used when no file of that name exists).",
        "",
        "| name | description |",
        "|---|---|",
        *(f"| `{name}` | {_cell(desc)} |" for name, desc in list_builtin()),
    ]
    return "\n".join(lines).rstrip("\n") + "\n"


__all__ = ["cli_reference_markdown", "usage"]
