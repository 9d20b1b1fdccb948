"""The algebraic constraint interface Phi(q, t) = 0 (bilateral) or >= 0 (unilateral).

A constraint block contributes rows Phi(q_{n+1}, t_{n+1}) to the Newton system, with the
Jacobian G(q_{n+1}) in those rows, and the force -F^T lambda to the momentum balance. The force
matrix F depends on the scheme, chosen by :class:`~emcontact.assembly.internal_force.ForceMode`:

* ``DISCRETE_GRADIENT``: a discrete gradient Gbar(q_n, q_{n+1}) with
  Gbar (q_{n+1} - q_n) = Phi(q_{n+1}) - Phi(q_n) (exact energy balance); for constraints that
  are invariant under rigid motions (contact) it also has zero net force and zero torque about
  q_{n+1/2} (exact momenta). Supports are not invariant: their reactions change the momenta;
* ``MIDPOINT``: G(q_{n+1/2});
* ``ENDPOINT``: G(q_{n+1}).

Every constraint block keeps its own multiplier vector; the integrator stacks the blocks.
"""

from __future__ import annotations

from typing import Protocol

import scipy.sparse as sp

from emcontact._typing import FloatArray
from emcontact.assembly.internal_force import ForceMode


class Constraint(Protocol):
    """A block of scalar constraints on the global dof vector q (*shape* ``(n_dofs,)``)."""

    @property
    def label(self) -> str:
        """Human-readable origin of the block (for messages)."""
        ...

    @property
    def n_rows(self) -> int:
        """Number of scalar constraints in the block."""
        ...

    @property
    def is_time_dependent(self) -> bool:
        """Whether Phi depends on t explicitly (prescribed motion does work)."""
        ...

    def values(self, q: FloatArray, t: float = 0.0) -> FloatArray:
        """Phi(q, t). *Shape:* ``(n_rows,)``."""
        ...

    def jacobian(self, q: FloatArray, t: float = 0.0) -> sp.spmatrix:
        """G(q) = dPhi/dq. *Shape:* ``(n_rows, n_dofs)``."""
        ...

    def force_matrix(self, q_n: FloatArray, q_1: FloatArray, mode: ForceMode) -> sp.spmatrix:
        """The matrix F whose transpose maps multipliers to forces.

        *Shape:* ``(n_rows, n_dofs)``.
        """
        ...

    def force_tangent(
        self, q_n: FloatArray, q_1: FloatArray, lam: FloatArray, mode: ForceMode
    ) -> sp.spmatrix | None:
        """d(F^T lam)/dq_{n+1}, *shape* ``(n_dofs, n_dofs)``; None where F is constant."""
        ...


__all__ = ["Constraint"]
