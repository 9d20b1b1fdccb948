"""Unilateral constraints Phi_A(q) >= 0 (contact), decided row by row by an active set.

A unilateral block extends :class:`~emcontact.constraints.base.Constraint` with what the active
set needs. Its constraint *function* is fixed for a whole step by :meth:`begin_step` (candidate
segment pairs, or the master segment of each slave node), so that Phi is the same function at
t_n and at t_{n+1}: that is what makes its discrete gradient directional.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

import numpy as np
import scipy.sparse as sp

from emcontact._typing import BoolArray, FloatArray, IntArray
from emcontact.assembly.internal_force import ForceMode
from emcontact.assembly.triplets import Triplets
from emcontact.constraints.base import Constraint


class UnilateralConstraint(Constraint, Protocol):
    """A block of contact constraints, one row per nonmortar (slave) node."""

    @property
    def row_nodes(self) -> IntArray:
        """Global node of each row. *Shape:* ``(n_rows,)``."""
        ...

    def jacobian(
        self, q: FloatArray, t: float = 0.0, *, rows: BoolArray | None = None
    ) -> sp.spmatrix:
        """G(q); with ``rows`` only those rows need to be complete (others may be left out)."""
        ...

    def force_matrix(
        self, q_n: FloatArray, q_1: FloatArray, mode: ForceMode, *, rows: BoolArray | None = None
    ) -> sp.spmatrix:
        """Force direction matrix; ``rows`` restricts it as in :meth:`jacobian`."""
        ...

    def jacobian_rows(self, q: FloatArray, *, rows: BoolArray | None = None) -> Triplets:
        """:meth:`jacobian` as triplets (the step's path: no scipy matrix is built)."""
        ...

    def force_rows(
        self, q_n: FloatArray, q_1: FloatArray, mode: ForceMode, *, rows: BoolArray | None = None
    ) -> Triplets:
        """:meth:`force_matrix` as triplets."""
        ...

    def tangent_rows(
        self,
        q_n: FloatArray,
        q_1: FloatArray,
        lam: FloatArray,
        mode: ForceMode,
        *,
        rows: BoolArray | None = None,
    ) -> Triplets | None:
        """:meth:`force_tangent` as triplets."""
        ...

    def force_tangent(
        self,
        q_n: FloatArray,
        q_1: FloatArray,
        lam: FloatArray,
        mode: ForceMode,
        *,
        rows: BoolArray | None = None,
    ) -> sp.spmatrix | None:
        """d(F^T lam)/dq_{n+1} (None where there is none).

        With ``rows``, the blocks of those rows' pairs are present (zero where the multipliers
        vanish), so that the pattern depends on ``rows`` only.
        """
        ...

    def begin_step(self, q_n: FloatArray, q_guess: FloatArray) -> None:
        """Fix the constraint function for the step t_n -> t_{n+1}."""
        ...

    def step_memory(self) -> dict[str, IntArray]:
        """Arrays the block carries from one step to the next (saved in checkpoints)."""
        ...

    def restore_step_memory(self, memory: Mapping[str, np.ndarray]) -> None:
        """Restore what :meth:`step_memory` returned (a resumed run continues identically)."""
        ...

    def covers(self, q_1: FloatArray) -> bool:
        """Whether the step's constraint function still describes the contact at q_1."""
        ...

    def evaluable(self, q: FloatArray) -> BoolArray:
        """Rows that face the other surface at q (only these may become active)."""
        ...

    def tolerance(self, q: FloatArray, relative: float) -> FloatArray:
        """Admissibility tolerance per row: Phi_A >= -tolerance_A counts as no penetration."""
        ...

    def values_and_tolerances(
        self, q: FloatArray, relative: float, *, rows: BoolArray | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """:meth:`values` and :meth:`tolerance`, exact on the rows ``rows`` (None: all).

        The other rows may be incomplete. *Shapes:* ``(n_rows,)`` each.
        """
        ...

    def gaps(self, q: FloatArray) -> FloatArray:
        """Physical normal gap per row (NaN where not evaluable). *Shape:* ``(n_rows,)``."""
        ...

    def pressures(self, q: FloatArray, lam: FloatArray) -> FloatArray:
        """Contact pressure per row from the multipliers. *Shape:* ``(n_rows,)``."""
        ...


__all__ = ["UnilateralConstraint"]
