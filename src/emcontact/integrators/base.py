"""State of the semi-discrete system and the time-integration scheme interface.

Every scheme in emcontact leads to the same shape of nonlinear step problem in the unknowns
(q_{n+1}, lambda_{n+1}):

    R = c_M M (d - d_hat) + w_1 [ f_int - f_ext(t_load) - F^T lambda ] + w_0 r_n = 0,
    Phi(q_{n+1}, t_{n+1}) = 0,

where ``f_int`` and the constraint force matrix ``F`` are evaluated in the scheme's
:class:`~emcontact.assembly.internal_force.ForceMode`, and ``r_n`` collects the terms of the
previous state that HHT-alpha weights in. The Newton unknown is the increment
d = q_{n+1} - q_n, never the absolute position: with c_M ~ 1/dt^2, forming q_{n+1} - q_hat from
positions of size |q| would leave a round-off floor c_M |M| eps |q| in R that small steps cannot
get under. The scheme provides c_M, d_hat = q_hat - q_n, the weights, the load time, and the
update of velocities (and accelerations) once d is known.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from emcontact._typing import BoolArray, FloatArray
from emcontact.assembly.internal_force import ForceMode


@dataclass(frozen=True)
class State:
    """The discrete state at t_n.

    Attributes:
        step: Step index n.
        t: Time t_n.
        q: Nodal positions (flattened, node-major). *Shape:* ``(n_dofs,)``.
        v: Nodal velocities. *Shape:* ``(n_dofs,)``.
        lam: Stacked multipliers of the constraint blocks (of the step that ended at t_n).
            *Shape:* ``(n_rows,)``.
        a: Accelerations (Newmark family only). *Shape:* ``(n_dofs,)``.
        r: The scheme's carried force term at t_n (HHT-alpha: f_int - f_ext - F^T lambda).
        contact_lam: Multipliers of all contact rows (zero where inactive).
            *Shape:* ``(n_contact_rows,)``.
        contact_active: Active set at t_n. *Shape:* ``(n_contact_rows,)``.
        v_mean: Mean velocity (q_n - q_{n-1}) / dt of the step that ended at t_n (midpoint-type
            schemes; only Newton's starting guess uses it). *Shape:* ``(n_dofs,)``.
    """

    step: int
    t: float
    q: FloatArray
    v: FloatArray
    lam: FloatArray
    a: FloatArray | None = None
    r: FloatArray | None = None
    contact_lam: FloatArray | None = None
    contact_active: BoolArray | None = None
    v_mean: FloatArray | None = None


@dataclass(frozen=True)
class StepCoefficients:
    """The scheme-dependent coefficients of one step's residual (see the module docstring)."""

    c_mass: float
    d_hat: FloatArray
    w_new: float
    w_old: float
    load_time: float


class Scheme(Protocol):
    """A time-integration scheme."""

    @property
    def name(self) -> str:
        """Name as used in scenario files."""
        ...

    @property
    def force_mode(self) -> ForceMode:
        """Where internal and constraint forces are evaluated."""
        ...

    @property
    def is_dynamic(self) -> bool:
        """False for the quasi-static solve."""
        ...

    @property
    def needs_acceleration(self) -> bool:
        """Whether the state must carry an initial acceleration (Newmark family)."""
        ...

    def coefficients(self, state: State, dt: float) -> StepCoefficients:
        """Residual coefficients for the step t_n -> t_n + dt."""
        ...

    def predictor(self, state: State, dt: float) -> FloatArray:
        """Initial Newton guess for the increment d = q_{n+1} - q_n."""
        ...

    def finish(
        self, state: State, d: FloatArray, lam: FloatArray, dt: float, r1: FloatArray
    ) -> State:
        """The state at t_{n+1} from the converged increment d and lambda.

        ``r1`` is the force term f_int(q_{n+1}) - f_ext(t_{n+1}) - G^T lambda (HHT-alpha).
        """
        ...


__all__ = ["Scheme", "State", "StepCoefficients"]
