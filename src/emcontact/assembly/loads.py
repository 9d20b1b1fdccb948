"""Dead surface tractions on facet sets.

A traction t (force per unit reference area; per unit length and thickness in 2D) on a facet
set gives the nodal forces f_a = int_{Gamma_0} N_a t dA. The loads are dead (fixed direction and
reference area), so they derive from the linear potential V_ext = -f . q, whose midpoint
gradient is exact: the energy-momentum step balances H against the work f(t_{n+1/2}) . dq
(the history's ``external_work``), and conserves H + V_ext once the load no longer changes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from emcontact._typing import FloatArray, IntArray
from emcontact.elements.reference import facet_rule
from emcontact.mesh.mesh import CellType


def facet_load_vector(
    nodes: FloatArray, facets: IntArray, cell_type: CellType, traction: FloatArray, thickness: float
) -> FloatArray:
    """Consistent nodal forces of a uniform traction over facets.

    Args:
        nodes: Reference coordinates of the body. *Shape:* ``(n_nodes, dim)``.
        facets: Facets in local node ids. *Shape:* ``(n_facets, n_facet_nodes)``.
        cell_type: Cell type of the body (fixes the facet type).
        traction: Traction vector. *Shape:* ``(dim,)``.
        thickness: Out-of-plane thickness (2D); 1 in 3D.

    Returns:
        Nodal forces. *Shape:* ``(n_nodes, dim)``.
    """
    rule = facet_rule(cell_type)
    X = nodes[facets]  # (n_f, n_fn, dim)
    dX = np.einsum("fai,qaj->fqij", X, rule.gradients)  # (n_f, n_qp, dim, dim-1)
    if cell_type.dim == 2:
        dA = np.linalg.norm(dX[:, :, :, 0], axis=2) * thickness
    else:
        dA = np.linalg.norm(np.cross(dX[:, :, :, 0], dX[:, :, :, 1]), axis=2)
    w = dA * rule.weights[None, :]  # (n_f, n_qp)
    fa = np.einsum("fq,qa->fa", w, rule.values)  # (n_f, n_fn)
    out = np.zeros_like(nodes)
    np.add.at(out, facets.ravel(), fa.ravel()[:, None] * np.asarray(traction)[None, :])
    return out


def ramp_factor(t: float, ramp_time: float) -> float:
    """Linear ramp from 0 at t = 0 to 1 at t = ramp_time, then held; a step when ramp_time = 0."""
    if ramp_time <= 0.0:
        return 1.0
    return float(min(max(t / ramp_time, 0.0), 1.0))


@dataclass(frozen=True)
class DeadLoad:
    """A ramped dead load f(t) = ramp(t) f_full on the global dof vector.

    Attributes:
        vector: Full nodal force vector. *Shape:* ``(n_dofs,)``.
        ramp_time: Time to reach the full load.
        label: Where it comes from (``body.facet_set``).
    """

    vector: FloatArray
    ramp_time: float
    label: str

    def at(self, t: float) -> FloatArray:
        """Load vector at time t."""
        return ramp_factor(t, self.ramp_time) * self.vector


__all__ = ["DeadLoad", "facet_load_vector", "ramp_factor"]
