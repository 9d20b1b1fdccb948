"""Per-step history of global diagnostics, stored as CSV.

The file has one header line with the column names, then one line per completed step. Floats
are written with :func:`repr`, the shortest text that reads back to the same ``float64``, so
a round trip through the file loses nothing. Every row is flushed as soon as it is written:
a run that is killed keeps every row it finished, and :func:`read_history` drops a last line
that was cut off half-way.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import TextIO

import numpy as np

from emcontact._typing import FloatArray

_BASE_HEAD = (
    "step",
    "time",
    "time_step",
    "kinetic_energy",
    "strain_energy",
    "total_energy",
    "external_work",
)
_BASE_TAIL = ("newton_iterations", "residual_norm", "step_cuts")
_FORBIDDEN_IN_NAMES = frozenset(',"\r\n')


def history_columns(dim: int, extra: Sequence[str] = ()) -> tuple[str, ...]:
    """Return the standard history columns for a ``dim``-dimensional run.

    The columns are ``step, time, time_step, kinetic_energy, strain_energy, total_energy,
    external_work``, the linear momentum components (``linear_momentum_x, _y`` and in 3D
    ``_z``), the angular momentum (``angular_momentum_z`` in 2D; ``_x, _y, _z`` in 3D), then
    ``newton_iterations, residual_norm, step_cuts`` and finally the ``extra`` columns.

    Args:
        dim: Spatial dimension, 2 or 3.
        extra: Further column names appended at the end, in order.

    Raises:
        ValueError: ``dim`` is not 2 or 3, or a column name is empty, contains a comma, a
            quote or a line break, or appears twice.
    """
    if dim == 2:
        momenta: tuple[str, ...] = (
            "linear_momentum_x",
            "linear_momentum_y",
            "angular_momentum_z",
        )
    elif dim == 3:
        momenta = (
            "linear_momentum_x",
            "linear_momentum_y",
            "linear_momentum_z",
            "angular_momentum_x",
            "angular_momentum_y",
            "angular_momentum_z",
        )
    else:
        raise ValueError(f"dim must be 2 or 3, got {dim}")
    columns = (*_BASE_HEAD, *momenta, *_BASE_TAIL, *extra)
    _check_columns(columns)
    return columns


def _check_columns(columns: Sequence[str]) -> None:
    seen: set[str] = set()
    for name in columns:
        if not isinstance(name, str) or not name or name != name.strip():
            raise ValueError(f"invalid history column name {name!r}")
        if _FORBIDDEN_IN_NAMES.intersection(name):
            raise ValueError(
                f"history column name {name!r} must not contain a comma, quote or line break"
            )
        if name in seen:
            raise ValueError(f"history column {name!r} appears twice")
        seen.add(name)


def _format_value(column: str, value: object) -> str:
    """Text of one value: integers as integers, anything else as a round-trip float."""
    if isinstance(value, bool | np.bool_):
        return str(int(value))
    if isinstance(value, int | np.integer):
        return str(int(value))
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"history column {column!r}: {value!r} is not a number") from exc
    return repr(x)


class HistoryWriter:
    """Writes the history CSV one row at a time; usable as a context manager.

    The file is created (truncated if it exists) and the header written on construction.
    Each :meth:`write` appends one complete line and flushes it to the operating system.

    Example:
        >>> with HistoryWriter(path, history_columns(2)) as out:  # doctest: +SKIP
        ...     out.write({"step": 0, "time": 0.0, ...})
    """

    def __init__(
        self, path: str | os.PathLike[str], columns: Sequence[str], keep_rows: int | None = None
    ) -> None:
        """Open ``path`` for writing and write the header line.

        Args:
            path: The CSV file; its parent directory is created when missing.
            columns: Column names in file order (see :func:`history_columns`).
            keep_rows: Continue an existing file instead: its header must list ``columns``;
                its first ``keep_rows`` data lines are kept byte for byte, anything after them
                (rows of a run that went on past its checkpoint, a cut-off line) is removed,
                and new rows are appended.

        Raises:
            ValueError: No columns, or an invalid or repeated column name; with ``keep_rows``,
                a file whose header differs or that has fewer complete rows.
        """
        cols = tuple(columns)
        if not cols:
            raise ValueError("a history needs at least one column")
        _check_columns(cols)
        self.path = Path(path)
        self.columns: tuple[str, ...] = cols
        self._column_set = frozenset(cols)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        header = ",".join(cols)
        if keep_rows is None:
            self._file: TextIO | None = open(self.path, "w", encoding="utf-8", newline="\n")
            self._emit(header)
            return
        if keep_rows < 0:
            raise ValueError(f"keep_rows must be >= 0, got {keep_rows}")
        data = self.path.read_bytes()
        lines = data.split(b"\n")
        if lines[0].decode("utf-8", "replace") != header:
            raise ValueError(f"{self.path}: header differs from the run's columns")
        complete = len(lines) - 1  # the text after the last newline is not a complete line
        if complete < 1 + keep_rows:
            raise ValueError(
                f"{self.path}: has {complete - 1} complete rows, the checkpoint needs {keep_rows}"
            )
        offset = sum(len(line) + 1 for line in lines[: 1 + keep_rows])
        os.truncate(self.path, offset)
        self._file = open(self.path, "a", encoding="utf-8", newline="\n")

    def _emit(self, line: str) -> None:
        assert self._file is not None
        # One write call per complete line, then flush: a killed process leaves at most a
        # partial last line, which read_history drops.
        self._file.write(line + "\n")
        self._file.flush()

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has been called."""
        return self._file is None

    def write(self, row: Mapping[str, float | int]) -> None:
        """Append one row and flush it.

        Args:
            row: Column name -> value for every column of the writer. Integers (Python or
                numpy, and booleans) are written as integers, everything else as floats with
                full precision; ``nan`` and ``inf`` are allowed.

        Raises:
            ValueError: A column is missing from ``row``, ``row`` has a key that is not a
                column, a value is not a number, or the writer is closed.
        """
        if self._file is None:
            raise ValueError(f"history writer for {self.path} is closed")
        for name in self.columns:
            if name not in row:
                raise ValueError(f"history row is missing column {name!r}")
        unknown = [key for key in row if key not in self._column_set]
        if unknown:
            raise ValueError(
                f"history row has unknown column(s) {', '.join(map(repr, unknown))}; "
                f"columns are {', '.join(self.columns)}"
            )
        self._emit(",".join(_format_value(name, row[name]) for name in self.columns))

    def sync(self) -> None:
        """Force the rows written so far onto the disk (fsync)."""
        if self._file is not None:
            self._file.flush()
            os.fsync(self._file.fileno())

    def close(self) -> None:
        """Close the file (idempotent)."""
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> HistoryWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def _parse_fields(fields: list[str]) -> list[float] | None:
    try:
        return [float(f) for f in fields]
    except ValueError:
        return None


def read_history(path: str | os.PathLike[str]) -> dict[str, FloatArray]:
    """Read a history CSV into one ``float64`` array per column.

    Blank lines are ignored. A last line with the wrong number of fields, or one that does not
    parse as numbers, is taken to be a row cut off by a killed run and is dropped.

    Args:
        path: A file written by :class:`HistoryWriter` (or any CSV of numbers with one
            header line).

    Returns:
        Column name -> values, in file column order. *Shape:* ``(n_rows,)`` each.

    Raises:
        ValueError: The file has no header, or a line before the last one is malformed.
    """
    path = Path(path)
    with open(path, encoding="utf-8", newline="") as fh:
        text = fh.read()
    lines = [(i + 1, line) for i, line in enumerate(text.splitlines())]
    lines = [(n, line) for n, line in lines if line.strip()]
    if not lines:
        raise ValueError(f"{path}: empty history file (no header)")
    columns = [c.strip() for c in lines[0][1].split(",")]
    if not all(columns) or len(set(columns)) != len(columns):
        raise ValueError(f"{path}: malformed history header {lines[0][1]!r}")
    body = lines[1:]
    rows: list[list[float]] = []
    for k, (lineno, line) in enumerate(body):
        fields = line.split(",")
        values = _parse_fields(fields) if len(fields) == len(columns) else None
        if values is None:
            if k == len(body) - 1:
                break  # truncated last row of an interrupted run
            raise ValueError(
                f"{path}:{lineno}: expected {len(columns)} numeric fields, got {line!r}"
            )
        rows.append(values)
    data = np.array(rows, dtype=np.float64).reshape(len(rows), len(columns))
    return {name: np.ascontiguousarray(data[:, j]) for j, name in enumerate(columns)}


__all__ = ["HistoryWriter", "history_columns", "read_history"]
