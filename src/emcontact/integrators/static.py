"""Quasi-static solve: f_int(q_{n+1}) = f_ext(t_{n+1}) + G^T lambda, Phi(q_{n+1}, t_{n+1}) = 0.

Time is a load parameter (load steps of size dt); there is no inertia, so each body must be
held against rigid motion by its constraints, or the Newton matrix is singular.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from emcontact._typing import FloatArray
from emcontact.assembly.internal_force import ForceMode
from emcontact.integrators.base import State, StepCoefficients


@dataclass(frozen=True)
class QuasiStatic:
    """Load-stepped static equilibrium with the same Newton and constraints."""

    @property
    def name(self) -> str:
        """Scenario name."""
        return "static"

    @property
    def force_mode(self) -> ForceMode:
        """Forces at the new configuration."""
        return ForceMode.ENDPOINT

    @property
    def is_dynamic(self) -> bool:
        """No inertia."""
        return False

    @property
    def needs_acceleration(self) -> bool:
        """No acceleration."""
        return False

    def coefficients(self, state: State, dt: float) -> StepCoefficients:
        """No mass term; loads at t_{n+1}."""
        return StepCoefficients(0.0, np.zeros_like(state.q), 1.0, 0.0, state.t + dt)

    def predictor(self, state: State, dt: float) -> FloatArray:
        """The previous equilibrium (d = 0)."""
        return np.zeros_like(state.q)

    def finish(
        self, state: State, d: FloatArray, lam: FloatArray, dt: float, r1: FloatArray
    ) -> State:
        """Zero velocity."""
        return State(state.step + 1, state.t + dt, state.q + d, np.zeros_like(d), lam)


__all__ = ["QuasiStatic"]
