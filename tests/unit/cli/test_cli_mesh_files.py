"""Mesh files from elsewhere through the command line.

A hand-written Abaqus file with *NSET / *ELSET sets drives `fixed` and a contact surface; bad
files (collapsed, degenerate, bow-tie cells; unsupported set definitions; junk) end with exit
status 2 and one `emcontact: error: body[0].mesh.path: ...` line that names the file and the
offending cell ids, and nothing is written.
"""

from __future__ import annotations

import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import meshio
import numpy as np
import pytest
import tomli_w

from emcontact.cli.main import main

NX, NY = 6, 2  # plate cells


def plate_inp(edit_cell: Callable[[list[int]], list[int]] | None = None, extra: str = "") -> str:
    """A 6 x 1 plate of NX x NY CPE4 quads (node ids from 101, element ids from 1001), with the
    line elements of its top as ELSET "top" and its bottom nodes as NSET "bottom"."""
    lines = ["*HEADING", "plate written by hand", "*NODE"]
    nid = {}
    for j in range(NY + 1):
        for i in range(NX + 1):
            nid[i, j] = 101 + i + (NX + 1) * j
            lines.append(f"{nid[i, j]}, {i * 1.0 / NX * 6.0}, {j * 0.5}")
    lines.append("*ELEMENT, TYPE=CPE4")
    for j in range(NY):
        for i in range(NX):
            conn = [nid[i, j], nid[i + 1, j], nid[i + 1, j + 1], nid[i, j + 1]]
            if edit_cell is not None and (i, j) == (3, 1):
                conn = edit_cell(conn)
            lines.append(f"{1001 + i + NX * j}, " + ", ".join(map(str, conn)))
    lines.append("*ELEMENT, TYPE=T2D2")
    for i in range(NX):
        lines.append(f"{2001 + i}, {nid[i, NY]}, {nid[i + 1, NY]}")
    lines += ["*ELSET, ELSET=top, GENERATE", f"2001, {2000 + NX}, 1"]
    lines += ["*NSET, NSET=bottom", ", ".join(str(nid[i, 0]) for i in range(NX + 1))]
    return "\n".join(lines) + "\n" + extra


def scenario(mesh_file: str) -> dict[str, Any]:
    mat = {"model": "neo_hookean", "youngs_modulus": 100.0, "poisson_ratio": 0.3,
           "density": 0.001}  # fmt: skip
    return {
        "name": "mesh_files",
        "simulation": {"time_step": 0.01, "end_time": 0.03, "output_every": 1},
        "body": [
            {"name": "plate", "material": mat, "fixed": ["bottom"],
             "mesh": {"generator": "file", "path": mesh_file, "dim": 2}},
            {"name": "ball", "material": mat, "initial_velocity": [0.0, -1.0],
             "mesh": {"generator": "ring", "center": [3.0, 1.6], "inner_radius": 0.3,
                      "outer_radius": 0.5, "cells_around": 16, "cells_through": 1}},
        ],
        "contact": [{"nonmortar": "ball.outer", "mortar": "plate.top", "method": "mortar"}],
    }  # fmt: skip


def run_main(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    capsys.readouterr()
    try:
        status = main(argv)
    except SystemExit as exc:
        status = int(exc.code or 0)
    except Exception:  # what the process would print before dying with status 1
        out, err = capsys.readouterr()
        return 1, out, err + traceback.format_exc()
    out, err = capsys.readouterr()
    return status, out, err


@pytest.fixture
def workdir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _write_case(folder: Path, mesh_file: str) -> str:
    path = folder / "case.toml"
    path.write_bytes(tomli_w.dumps(scenario(mesh_file)).encode("utf-8"))
    return str(path)


def test_abaqus_sets_drive_fixed_and_contact(
    workdir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (workdir / "plate.inp").write_text(plate_inp())
    case = _write_case(workdir, "plate.inp")
    status, out, err = run_main(["validate", case], capsys)
    assert (status, err) == (0, ""), err
    n_nodes = (NX + 1) * (NY + 1) + 2 * 16
    assert f"2 bodies, {n_nodes} nodes, {NX * NY + 16} cells" in out
    status, out, err = run_main(["run", case, "--out", "out", "--quiet"], capsys)
    assert status == 0, err
    assert "3 steps to t = 0.03" in out
    assert (workdir / "out" / "history.csv").is_file()


def _bow_tie_msh(path: Path) -> None:
    x, y = np.meshgrid(np.arange(4.0), [0.0, 1.0])
    pts = np.column_stack([x.ravel(), y.ravel(), np.zeros(8)])
    cells = np.array([[0, 1, 5, 4], [1, 2, 5, 6], [2, 3, 7, 6]])  # cell 1 crossed
    meshio.write(path, meshio.Mesh(pts, [("quad", cells)]), file_format="gmsh22")


def _flat_vtu(path: Path) -> None:
    x, y = np.meshgrid(np.arange(3.0), [0.0, 1e-14])
    pts = np.column_stack([x.ravel(), y.ravel(), np.zeros(6)])
    meshio.write(path, meshio.Mesh(pts, [("quad", np.array([[0, 1, 4, 3], [1, 2, 5, 4]]))]))


def _text(content: str) -> Callable[[Path], None]:
    def write(path: Path) -> None:
        path.write_text(content)

    return write


BAD_FILES = [
    (
        "collapsed.inp",
        _text(plate_inp(lambda c: [c[0], c[1], c[2], c[2]])),
        ("collapsed.inp: 1 of 12 cells list a node more than once", "cells [9]"),
    ),
    (
        "reversed_pair.inp",
        _text(plate_inp(lambda c: [c[0], c[1], c[3], c[2]])),
        ("reversed_pair.inp: 1 of 12 cells are degenerate", "changes sign", "cells [9]"),
    ),
    ("bowtie.msh", _bow_tie_msh, ("bowtie.msh: 1 of 3 cells are degenerate", "cells [1]")),
    ("flat.vtu", _flat_vtu, ("flat.vtu: 2 of 2 cells are degenerate", "cells [0, 1]")),
    (
        "byname.inp",
        _text(plate_inp(extra="*NSET, NSET=all\nbottom\n")),
        ("*NSET 'all' in byname.inp names other sets",),
    ),
    ("junk.inp", _text("*NODE\n1, 0, 0\n*ELEMENT, TYPE=CPS4\n1, 1, 2\n"), ("cannot read",)),
]


@pytest.mark.parametrize("command", ["validate", "run"])
@pytest.mark.parametrize(("name", "write", "shows"), BAD_FILES, ids=[b[0] for b in BAD_FILES])
def test_bad_mesh_file_is_exit_2_naming_path_and_cells(
    workdir: Path, capsys: pytest.CaptureFixture[str], command, name, write, shows
) -> None:
    write(workdir / name)
    case = _write_case(workdir, name)
    argv = [command, case] + (["--out", "out"] if command == "run" else [])
    status, _, err = run_main(argv, capsys)
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("emcontact: error: body[0].mesh.path: "), lines[0]
    for text in shows:
        assert text in lines[0], (text, lines[0])
    assert status == 2
    assert not (workdir / "out").exists()


def test_unknown_facet_set_of_a_mesh_file(
    workdir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (workdir / "plate.inp").write_text(plate_inp())
    data = scenario("plate.inp")
    data["contact"][0]["mortar"] = "plate.bottm"
    (workdir / "case.toml").write_bytes(tomli_w.dumps(data).encode("utf-8"))
    status, _, err = run_main(["validate", str(workdir / "case.toml")], capsys)
    assert status == 2
    assert err.startswith("emcontact: error: contact[0].mortar"), err
    assert "'bottm'" in err and "bottom" in err
