"""Output writers: the per-step history CSV and the VTK (``.vtu`` + ``.pvd``) field series."""

from __future__ import annotations

from emcontact.io.history import HistoryWriter, history_columns, read_history
from emcontact.io.vtk import VtkSeriesWriter, pad_tensor_3d, von_mises

__all__ = [
    "HistoryWriter",
    "VtkSeriesWriter",
    "history_columns",
    "pad_tensor_3d",
    "read_history",
    "von_mises",
]
