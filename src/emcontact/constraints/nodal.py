"""Dirichlet-type constraints on nodal positions: held node sets and prescribed motion.

Phi_r(q, t) = q_{d_r} - X_{d_r} - s(t) u_r for the constrained dofs d_r, with the reference
position X, the prescribed displacement u_r (zero for a held set) and the linear ramp s(t).
Phi is linear in q, so its gradient is constant and is an exact discrete gradient for every
scheme. A held set (u = 0) does no work, so the energy stays conserved; its reaction is an
external force, so linear (and, in general, angular) momentum is not conserved.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from emcontact._typing import FloatArray, IntArray
from emcontact.assembly.internal_force import ForceMode
from emcontact.assembly.loads import ramp_factor


@dataclass(frozen=True)
class NodalConstraint:
    """Constraints on single dofs, each with a prescribed (possibly zero) ramped displacement.

    Attributes:
        dofs: Constrained global dofs, unique. *Shape:* ``(n_rows,)``.
        reference: Reference positions X at those dofs. *Shape:* ``(n_rows,)``.
        displacement: Full prescribed displacement per dof. *Shape:* ``(n_rows,)``.
        ramp_time: Ramp time per dof. *Shape:* ``(n_rows,)``.
        n_dofs: Size of the global dof vector.
        label: Origin, for messages.
    """

    dofs: IntArray
    reference: FloatArray
    displacement: FloatArray
    ramp_time: FloatArray
    n_dofs: int
    label: str = "nodal constraints"
    _G: sp.csr_matrix = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = self.dofs.shape[0]
        if np.unique(self.dofs).shape[0] != n:
            raise ValueError("NodalConstraint dofs must be unique")
        g = sp.csr_matrix((np.ones(n), (np.arange(n), self.dofs)), shape=(n, self.n_dofs))
        object.__setattr__(self, "_G", g)

    @property
    def n_rows(self) -> int:
        """Number of constrained dofs."""
        return int(self.dofs.shape[0])

    @property
    def is_time_dependent(self) -> bool:
        """True if any prescribed displacement is non-zero."""
        return bool(np.any(self.displacement != 0.0))

    def target(self, t: float) -> FloatArray:
        """Prescribed positions X + s(t) u at time t. *Shape:* ``(n_rows,)``."""
        s = np.array([ramp_factor(t, float(r)) for r in self.ramp_time]) if self.n_rows else 0.0
        return self.reference + s * self.displacement

    def rate(self, t: float) -> FloatArray:
        """Prescribed velocity ds/dt u at time t (the ramp's slope before its end, then 0).

        *Shape:* ``(n_rows,)``.
        """
        ramping = (self.ramp_time > 0.0) & (t < self.ramp_time * (1.0 - 1e-12))
        slope = np.divide(1.0, self.ramp_time, out=np.zeros_like(self.ramp_time), where=ramping)
        return slope * self.displacement

    def values(self, q: FloatArray, t: float = 0.0) -> FloatArray:
        """Phi(q, t) = q[dofs] - target(t)."""
        return q[self.dofs] - self.target(t)

    def jacobian(self, q: FloatArray, t: float = 0.0) -> sp.csr_matrix:
        """Constant selection matrix."""
        return self._G

    def force_matrix(self, q_n: FloatArray, q_1: FloatArray, mode: ForceMode) -> sp.csr_matrix:
        """Constant selection matrix (exact discrete gradient of a linear constraint)."""
        return self._G

    def force_tangent(
        self, q_n: FloatArray, q_1: FloatArray, lam: FloatArray, mode: ForceMode
    ) -> sp.csr_matrix | None:
        """None: the force matrix is constant."""
        return None


__all__ = ["NodalConstraint"]
