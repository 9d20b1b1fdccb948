"""Exception hierarchy of emcontact.

Every error raised on purpose by the library derives from :class:`EmcontactError`, so that the
command line can turn it into one clear message without a traceback.
"""

from __future__ import annotations


class EmcontactError(Exception):
    """Base class of all errors raised on purpose by emcontact."""


class ScenarioError(EmcontactError, ValueError):
    """Bad or inconsistent input. Carries the key path (``body[0].material.poisson_ratio``)."""

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        self.message = message
        super().__init__(f"{key}: {message}" if key else message)


class MeshError(EmcontactError, ValueError):
    """Bad connectivity, unsupported cell type or an inverted reference cell."""


class InvertedElementError(EmcontactError):
    """det F <= 0 (or det J <= 0) met in a cell during the solve."""

    def __init__(self, body: str, cell: int, detail: str = "") -> None:
        self.body = body
        self.cell = cell
        super().__init__(
            f"inverted element in body {body!r}, cell {cell}" + (f": {detail}" if detail else "")
        )


class ConvergenceError(EmcontactError):
    """Newton iteration (or active-set loop) did not converge."""


class CheckpointError(EmcontactError):
    """A checkpoint is missing, damaged, or does not belong to the run being resumed."""


class SolverError(EmcontactError):
    """The linear solver failed (singular matrix, missing backend)."""


__all__ = [
    "CheckpointError",
    "ConvergenceError",
    "EmcontactError",
    "InvertedElementError",
    "MeshError",
    "ScenarioError",
    "SolverError",
]
