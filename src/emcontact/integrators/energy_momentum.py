"""The energy-momentum scheme (mG(1) with discrete gradients) and the implicit midpoint rule.

Both schemes read, with v = velocities and q_{n+1/2} = (q_n + q_{n+1})/2,

    q_{n+1} - q_n = (dt/2) (v_n + v_{n+1}),
    M (v_{n+1} - v_n) = dt [ -f_int(q_n, q_{n+1}) + f_ext(t_{n+1/2}) + F^T lambda_{n+1} ],
    Phi(q_{n+1}, t_{n+1}) = 0,

i.e. R = (2/dt^2) M (q_{n+1} - q_n - dt v_n) + f_int - f_ext - F^T lambda = 0 and
v_{n+1} = (2/dt)(q_{n+1} - q_n) - v_n.

* Energy-momentum: f_int is the discrete gradient int B(q_{n+1/2})^T S_algo dV (Simo-Tarnow for
  SVK, Gonzalez for general W) and F = Gbar, a discrete gradient of Phi. Energy, linear and
  angular momentum are conserved exactly (to the Newton tolerance) for any dt when there are no
  loads, supports or prescribed motions and every active constraint holds at t_n and t_{n+1}
  (otherwise the history's external_work and impact_energy_loss account for the difference).
* Implicit midpoint: f_int = f(q_{n+1/2}) and F = G(q_{n+1/2}). Momenta are conserved, the
  energy is not (for non-quadratic energies).
"""

from __future__ import annotations

from dataclasses import dataclass

from emcontact._typing import FloatArray
from emcontact.assembly.internal_force import ForceMode
from emcontact.integrators.base import State, StepCoefficients


@dataclass(frozen=True)
class EnergyMomentum:
    """mG(1) / discrete-gradient energy-momentum scheme (the default)."""

    @property
    def name(self) -> str:
        """Scenario name."""
        return "energy_momentum"

    @property
    def force_mode(self) -> ForceMode:
        """Discrete-gradient forces."""
        return ForceMode.DISCRETE_GRADIENT

    @property
    def is_dynamic(self) -> bool:
        """Dynamic scheme."""
        return True

    @property
    def needs_acceleration(self) -> bool:
        """No acceleration in the state."""
        return False

    def coefficients(self, state: State, dt: float) -> StepCoefficients:
        """c_M = 2/dt^2, d_hat = dt v_n, loads at t_{n+1/2}."""
        return StepCoefficients(2.0 / dt**2, dt * state.v, 1.0, 0.0, state.t + 0.5 * dt)

    def predictor(self, state: State, dt: float) -> FloatArray:
        """Newton's start: the last step's increment rescaled, dt (q_n - q_{n-1}) / dt_prev.

        For the vibrating bodies after an impact it starts Newton closer than dt v_n does
        (measured on `rings`: 20 % fewer iterations); the first step uses dt v_n. The converged
        step does not depend on it.
        """
        if state.v_mean is None:
            return dt * state.v
        return dt * state.v_mean

    def finish(
        self, state: State, d: FloatArray, lam: FloatArray, dt: float, r1: FloatArray
    ) -> State:
        """v_{n+1} = (2/dt) d - v_n."""
        v1 = (2.0 / dt) * d - state.v
        return State(state.step + 1, state.t + dt, state.q + d, v1, lam, v_mean=d / dt)


@dataclass(frozen=True)
class ImplicitMidpoint(EnergyMomentum):
    """Implicit midpoint rule: the same step with forces at q_{n+1/2} (for comparison)."""

    @property
    def name(self) -> str:
        """Scenario name."""
        return "midpoint"

    @property
    def force_mode(self) -> ForceMode:
        """Forces at the midpoint configuration."""
        return ForceMode.MIDPOINT


__all__ = ["EnergyMomentum", "ImplicitMidpoint"]
