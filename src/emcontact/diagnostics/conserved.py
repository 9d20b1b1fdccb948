"""Energies and momenta, computed with the integrator's own mass matrix.

With p = M v (dofs, node-major) and p_a the nodal blocks:

* kinetic energy T = 1/2 v^T M v,
* linear momentum L = sum_a p_a,
* angular momentum about the origin J = sum_a x_a x p_a = sum_ab M_ab x_a x v_b
  (a scalar J_z in 2D, a 3-vector in 3D).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from emcontact._typing import FloatArray


@dataclass(frozen=True, slots=True)
class Conserved:
    """Energies and momenta of one state.

    Attributes:
        kinetic_energy: T.
        strain_energy: V.
        linear_momentum: L. *Shape:* ``(dim,)``.
        angular_momentum: J about the origin. *Shape:* ``(1,)`` in 2D (J_z), ``(3,)`` in 3D.
    """

    kinetic_energy: float
    strain_energy: float
    linear_momentum: FloatArray
    angular_momentum: FloatArray

    @property
    def total_energy(self) -> float:
        """T + V."""
        return self.kinetic_energy + self.strain_energy


def momenta(
    mass: sp.csr_matrix, q: FloatArray, v: FloatArray, dim: int
) -> tuple[float, FloatArray, FloatArray]:
    """Kinetic energy, linear and angular momentum.

    Args:
        mass: Dof mass matrix. *Shape:* ``(n_dofs, n_dofs)``.
        q: Positions. *Shape:* ``(n_dofs,)``.
        v: Velocities. *Shape:* ``(n_dofs,)``.
        dim: 2 or 3.

    Returns:
        (T, L *shape* ``(dim,)``, J *shape* ``(1,)`` or ``(3,)``).
    """
    p = mass @ v
    T = 0.5 * float(v @ p)
    P = p.reshape(-1, dim)
    x = q.reshape(-1, dim)
    L = P.sum(axis=0)
    if dim == 2:
        J = np.array([float(np.sum(x[:, 0] * P[:, 1] - x[:, 1] * P[:, 0]))])
    else:
        J = np.cross(x, P).sum(axis=0)
    return T, L, J


__all__ = ["Conserved", "momenta"]
