"""The assembled semi-discrete model: bodies, dofs, mass, constraints and loads."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from emcontact._typing import FloatArray, IntArray
from emcontact.assembly.loads import DeadLoad
from emcontact.constraints.base import Constraint
from emcontact.constraints.unilateral import UnilateralConstraint
from emcontact.elements.geometry import CellGeometry
from emcontact.mesh.mesh import Mesh


@dataclass(frozen=True)
class BodyModel:
    """One elastic body inside a :class:`Model`.

    Attributes:
        name: Body name.
        mesh: Its mesh (local node numbering).
        node_offset: Global id of its first node; global node = local + offset.
        material_model: Material kernel id (see ``emcontact.materials.base``).
        lame_lambda: Lame's first parameter.
        shear_modulus: Shear modulus mu.
        density: Mass density.
        thickness: Out-of-plane thickness (2D), 1 in 3D.
        geometry: Reference geometry of its cells.
        cells: Connectivity in global node ids. *Shape:* ``(n_cells, n_en)``.
        cell_dofs: Global dofs per cell. *Shape:* ``(n_cells, n_en * dim)``.
    """

    name: str
    mesh: Mesh
    node_offset: int
    material_model: int
    lame_lambda: float
    shear_modulus: float
    density: float
    thickness: float
    geometry: CellGeometry
    cells: IntArray
    cell_dofs: IntArray

    @property
    def node_slice(self) -> slice:
        """Global node range of the body."""
        return slice(self.node_offset, self.node_offset + self.mesh.n_nodes)


@dataclass(frozen=True)
class ContactBlock:
    """One declared contact pair.

    Attributes:
        constraint: Its unilateral constraint block (holds the per-step pair definition).
        energy_consistent: Restore the impact energy loss by a velocity update.
    """

    constraint: UnilateralConstraint
    energy_consistent: bool = True


@dataclass(frozen=True)
class Model:
    """Everything the time stepper needs, as arrays.

    Attributes:
        dim: Spatial dimension.
        bodies: The bodies.
        reference: Reference nodal coordinates X. *Shape:* ``(n_nodes, dim)``.
        mass: Dof mass matrix. *Shape:* ``(n_dofs, n_dofs)``.
        constraints: Bilateral constraint blocks.
        loads: Dead loads.
        q0: Initial positions (flattened). *Shape:* ``(n_dofs,)``.
        v0: Initial velocities (flattened). *Shape:* ``(n_dofs,)``.
        contacts: Contact pairs (unilateral constraints).
    """

    dim: int
    bodies: tuple[BodyModel, ...]
    reference: FloatArray
    mass: sp.csr_matrix
    constraints: tuple[Constraint, ...]
    loads: tuple[DeadLoad, ...]
    q0: FloatArray
    v0: FloatArray
    contacts: tuple[ContactBlock, ...] = ()

    @property
    def n_nodes(self) -> int:
        """Total number of nodes."""
        return int(self.reference.shape[0])

    @property
    def n_dofs(self) -> int:
        """Total number of dofs."""
        return self.n_nodes * self.dim

    @property
    def n_constraint_rows(self) -> int:
        """Total number of bilateral constraint rows."""
        return sum(c.n_rows for c in self.constraints)

    @property
    def n_contact_rows(self) -> int:
        """Total number of contact rows (active or not)."""
        return sum(c.constraint.n_rows for c in self.contacts)

    def external_force(self, t: float) -> FloatArray:
        """Sum of the dead loads at time t. *Shape:* ``(n_dofs,)``."""
        f = np.zeros(self.n_dofs)
        for load in self.loads:
            f += load.at(t)
        return f

    def length_scale(self) -> float:
        """Diagonal of the bounding box of the reference configuration."""
        return float(np.linalg.norm(self.reference.max(axis=0) - self.reference.min(axis=0)))


__all__ = ["BodyModel", "ContactBlock", "Model"]
