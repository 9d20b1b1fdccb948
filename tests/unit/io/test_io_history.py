from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from emcontact.io import HistoryWriter, history_columns, read_history


def _row(columns: tuple[str, ...], k: int, rng: np.random.Generator) -> dict[str, float | int]:
    row: dict[str, float | int] = {}
    for name in columns:
        if name in ("step", "newton_iterations", "step_cuts"):
            row[name] = int(k + 3 * len(name))
        else:
            row[name] = float(rng.standard_normal() * 10.0 ** rng.integers(-300, 300))
    return row


def test_columns_2d_and_3d() -> None:
    c2 = history_columns(2)
    assert c2 == (
        "step",
        "time",
        "time_step",
        "kinetic_energy",
        "strain_energy",
        "total_energy",
        "external_work",
        "linear_momentum_x",
        "linear_momentum_y",
        "angular_momentum_z",
        "newton_iterations",
        "residual_norm",
        "step_cuts",
    )
    c3 = history_columns(3, extra=("contact_gap_min", "active_nodes"))
    assert c3[7:13] == (
        "linear_momentum_x",
        "linear_momentum_y",
        "linear_momentum_z",
        "angular_momentum_x",
        "angular_momentum_y",
        "angular_momentum_z",
    )
    assert c3[-2:] == ("contact_gap_min", "active_nodes")
    assert c3[13:16] == ("newton_iterations", "residual_norm", "step_cuts")


@pytest.mark.parametrize("dim", [1, 4])
def test_columns_bad_dim(dim: int) -> None:
    with pytest.raises(ValueError, match="dim"):
        history_columns(dim)


@pytest.mark.parametrize("extra", [("time",), ("a,b",), ("",), ("x", "x")])
def test_columns_bad_extra(extra: tuple[str, ...]) -> None:
    with pytest.raises(ValueError):
        history_columns(2, extra)


def test_round_trip_full_precision(tmp_path: Path) -> None:
    cols = history_columns(3, extra=("gap",))
    rng = np.random.default_rng(7)
    rows = [_row(cols, k, rng) for k in range(25)]
    rows[3]["residual_norm"] = math.nan
    rows[4]["residual_norm"] = math.inf
    rows[5]["time"] = 0.1 + 0.2  # not exactly representable in short decimal form
    rows[6]["gap"] = np.float64(-1e-310)  # subnormal
    path = tmp_path / "out" / "history.csv"
    with HistoryWriter(path, cols) as out:
        for r in rows:
            out.write(r)
    assert out.closed
    hist = read_history(path)
    assert tuple(hist) == cols
    for name in cols:
        got = hist[name]
        assert got.dtype == np.float64
        want = np.array([float(r[name]) for r in rows])
        np.testing.assert_array_equal(got, want)  # bit-exact, nan == nan here
    assert hist["time"][5] == 0.1 + 0.2
    # integers are written as integers
    first_data_line = path.read_text().splitlines()[1]
    assert first_data_line.split(",")[0] == str(rows[0]["step"])


def test_rows_are_flushed_before_close(tmp_path: Path) -> None:
    cols = history_columns(2)
    path = tmp_path / "h.csv"
    out = HistoryWriter(path, cols)
    rng = np.random.default_rng(0)
    out.write(_row(cols, 0, rng))
    out.write(_row(cols, 1, rng))
    # still open: a reader (or a killed process) already sees both rows
    assert read_history(path)["step"].size == 2
    out.close()
    out.close()  # idempotent


def test_missing_column_names_it(tmp_path: Path) -> None:
    cols = history_columns(2)
    row = _row(cols, 0, np.random.default_rng(1))
    del row["strain_energy"]
    with (
        HistoryWriter(tmp_path / "h.csv", cols) as out,
        pytest.raises(ValueError, match="strain_energy"),
    ):
        out.write(row)
    # nothing half-written
    assert read_history(tmp_path / "h.csv")["step"].size == 0


def test_unknown_column_and_bad_value(tmp_path: Path) -> None:
    cols = ("step", "time")
    with HistoryWriter(tmp_path / "h.csv", cols) as out:
        with pytest.raises(ValueError, match="tiem"):
            out.write({"step": 0, "time": 0.0, "tiem": 1.0})
        with pytest.raises(ValueError, match="time"):
            out.write({"step": 0, "time": "soon"})  # type: ignore[dict-item]
    with pytest.raises(ValueError, match="closed"):
        out.write({"step": 0, "time": 0.0})


def test_numpy_scalars_and_bools(tmp_path: Path) -> None:
    path = tmp_path / "h.csv"
    with HistoryWriter(path, ("step", "flag", "x")) as out:
        out.write({"step": np.int64(4), "flag": True, "x": np.float32(0.5)})
    assert path.read_text().splitlines()[1] == "4,1,0.5"


@pytest.mark.parametrize(
    "tail",
    [
        "3,0.30000000000000004",  # too few fields
        "3,0.3,1.0,7",  # too many fields
        "3,0.3,1.2e",  # number cut inside its exponent
        "3,",
    ],
)
def test_truncated_last_line_dropped(tmp_path: Path, tail: str) -> None:
    path = tmp_path / "h.csv"
    with HistoryWriter(path, ("step", "time", "energy")) as out:
        out.write({"step": 1, "time": 0.1, "energy": 2.5})
        out.write({"step": 2, "time": 0.2, "energy": 2.25})
    with open(path, "a") as fh:
        fh.write(tail)
    hist = read_history(path)
    np.testing.assert_array_equal(hist["step"], [1.0, 2.0])
    np.testing.assert_array_equal(hist["energy"], [2.5, 2.25])


def test_malformed_inner_line_raises(tmp_path: Path) -> None:
    path = tmp_path / "h.csv"
    path.write_text("step,time\n1,0.1\n2\n3,0.3\n")
    with pytest.raises(ValueError, match=":3"):
        read_history(path)


def test_header_only_and_empty(tmp_path: Path) -> None:
    path = tmp_path / "h.csv"
    HistoryWriter(path, history_columns(2)).close()
    hist = read_history(path)
    assert set(hist) == set(history_columns(2))
    assert all(v.shape == (0,) for v in hist.values())
    empty = tmp_path / "e.csv"
    empty.write_text("")
    with pytest.raises(ValueError, match="header"):
        read_history(empty)
