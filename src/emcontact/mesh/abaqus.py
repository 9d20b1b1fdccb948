"""Abaqus input files: the text checks and renames done before meshio reads them.

meshio reads the ``*NODE``, ``*ELEMENT``, ``*NSET`` and ``*ELSET`` keywords of an input file;
node sets arrive as ``point_sets`` and element sets as ``cell_sets``. Its reader has gaps that
would silently give wrong meshes or refuse common files, so the text is prepared first:

* element types are matched case-insensitively, and the 4-node plane-strain quads (``CPE4``
  and its variants) and the surface and membrane quads (``SFM3D4``, ``M3D4``, ``R3D4``) are
  renamed to a type of the same node layout that meshio knows;
* comment lines (``**``) are dropped; meshio ends a set's id list at a comment line;
* a set defined by naming other sets is rejected (meshio keeps only the first name of each
  line and ignores named node sets);
* a file with more than one ``*PART`` is rejected (node ids repeat between parts).
"""

from __future__ import annotations

from emcontact.errors import MeshError

#: Abaqus element types meshio does not know, and a type of the same node layout it does.
ELEMENT_ALIASES = {
    **dict.fromkeys(["CPE4", "CPE4H", "CPE4I", "CPE4IH", "CPE4R", "CPE4RH", "CPS4I"], "CPS4"),
    **dict.fromkeys(["SFM3D4", "SFM3D4R", "M3D4", "M3D4R", "R3D4"], "S4"),
    "R2D2": "T2D2",
}


def _keyword(line: str) -> str | None:
    """The upper-case keyword of a keyword line, None for data lines."""
    if not line.startswith("*") or line.startswith("**"):
        return None
    return line.partition(",")[0].strip().lstrip("*").strip().upper()


def _rename_type(line: str) -> str:
    params = line.split(",")
    for i, param in enumerate(params):
        key, eq, value = param.partition("=")
        if eq and key.strip().upper() == "TYPE":
            name = value.strip().upper()
            params[i] = f"{key}={ELEMENT_ALIASES.get(name, name)}"
    return ",".join(params)


def _set_name(line: str) -> str:
    for param in line.split(",")[1:]:
        key, _, value = param.partition("=")
        if key.strip().upper() in ("NSET", "ELSET"):
            return value.strip()
    return "?"


def has_include(text: str) -> bool:
    """True if the input text has an ``*INCLUDE`` keyword (then it is read unchanged)."""
    return any(_keyword(line) == "INCLUDE" for line in text.splitlines())


def prepare_abaqus(text: str, file_name: str) -> str:
    """The input text ready for meshio's Abaqus reader (see the module docstring).

    Args:
        text: Content of the input file.
        file_name: Its name, for the messages.

    Returns:
        The text without comment lines and with element types meshio knows.

    Raises:
        MeshError: For a set defined by naming other sets, or a file with several parts.
    """
    out: list[str] = []
    current: str | None = None
    set_line = ""
    n_parts = 0
    for line in text.splitlines():
        if line.startswith("**"):
            continue
        keyword = _keyword(line)
        if keyword is not None:
            current = keyword
            if keyword == "ELEMENT":
                line = _rename_type(line)
            elif keyword == "PART":
                n_parts += 1
                if n_parts > 1:
                    raise MeshError(
                        f"{file_name} holds several *PART definitions; emcontact reads input "
                        "files with a single part (or none)"
                    )
            elif keyword in ("NSET", "ELSET"):
                set_line = line
        elif current in ("NSET", "ELSET"):
            for token in line.split(","):
                tok = token.strip()
                if tok and not tok.lstrip("-").isdigit():
                    raise MeshError(
                        f"*{current} {_set_name(set_line)!r} in {file_name} names other sets "
                        f"({tok!r}); list the {'node' if current == 'NSET' else 'element'} "
                        "ids instead (or use GENERATE)"
                    )
        out.append(line)
    return "\n".join(out) + "\n"


__all__ = ["ELEMENT_ALIASES", "has_include", "prepare_abaqus"]
