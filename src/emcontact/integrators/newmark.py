"""Newmark's trapezoidal rule and the dissipative HHT-alpha scheme.

HHT-alpha (Hilber, Hughes & Taylor 1977) with alpha in [-1/3, 0]:

    M a_{n+1} + (1 + alpha) r_{n+1} - alpha r_n = 0,   r = f_int(q) - f_ext(t) - G(q)^T lambda,
    q_{n+1} = q_n + dt v_n + dt^2 [ (1/2 - beta) a_n + beta a_{n+1} ],
    v_{n+1} = v_n + dt [ (1 - gamma) a_n + gamma a_{n+1} ],

with beta = (1 - alpha)^2 / 4 and gamma = 1/2 - alpha. alpha = 0 is the trapezoidal rule
(beta = 1/4, gamma = 1/2), which conserves energy only for linear problems. alpha < 0 damps
high frequencies (second-order accurate, unconditionally stable for linear problems).
"""

from __future__ import annotations

from dataclasses import dataclass

from emcontact._typing import FloatArray
from emcontact.assembly.internal_force import ForceMode
from emcontact.integrators.base import State, StepCoefficients


@dataclass(frozen=True)
class NewmarkHHT:
    """Newmark trapezoidal rule (alpha = 0) and HHT-alpha (alpha < 0).

    Attributes:
        alpha: HHT parameter in [-1/3, 0].
    """

    alpha: float = 0.0

    def __post_init__(self) -> None:
        if not -1.0 / 3.0 - 1e-15 <= self.alpha <= 0.0:
            raise ValueError(f"hht alpha must lie in [-1/3, 0], got {self.alpha}")

    @property
    def beta(self) -> float:
        """Newmark beta = (1 - alpha)^2 / 4."""
        return (1.0 - self.alpha) ** 2 / 4.0

    @property
    def gamma(self) -> float:
        """Newmark gamma = 1/2 - alpha."""
        return 0.5 - self.alpha

    @property
    def name(self) -> str:
        """Scenario name."""
        return "newmark" if self.alpha == 0.0 else "hht"

    @property
    def force_mode(self) -> ForceMode:
        """Forces at t_{n+1}."""
        return ForceMode.ENDPOINT

    @property
    def is_dynamic(self) -> bool:
        """Dynamic scheme."""
        return True

    @property
    def needs_acceleration(self) -> bool:
        """The state carries accelerations."""
        return True

    def _d_hat(self, state: State, dt: float) -> FloatArray:
        assert state.a is not None
        return dt * state.v + dt**2 * (0.5 - self.beta) * state.a

    def coefficients(self, state: State, dt: float) -> StepCoefficients:
        """c_M = 1/(beta dt^2) so that c_M M (d - d_hat) = M a_{n+1}."""
        return StepCoefficients(
            1.0 / (self.beta * dt**2),
            self._d_hat(state, dt),
            1.0 + self.alpha,
            -self.alpha,
            state.t + dt,
        )

    def predictor(self, state: State, dt: float) -> FloatArray:
        """Constant-acceleration predictor d = dt v_n + dt^2/2 a_n."""
        assert state.a is not None
        return dt * state.v + 0.5 * dt**2 * state.a

    def finish(
        self, state: State, d: FloatArray, lam: FloatArray, dt: float, r1: FloatArray
    ) -> State:
        """Newmark updates of a and v."""
        assert state.a is not None
        a1 = (d - self._d_hat(state, dt)) / (self.beta * dt**2)
        v1 = state.v + dt * ((1.0 - self.gamma) * state.a + self.gamma * a1)
        return State(state.step + 1, state.t + dt, state.q + d, v1, lam, a1, r1)


__all__ = ["NewmarkHHT"]
