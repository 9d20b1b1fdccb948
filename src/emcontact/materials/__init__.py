"""Hyperelastic materials: parameter dataclasses and numba kernels (energy, stress, tangent).

The dispatching kernels in :mod:`emcontact.materials.base` take an integer model id
(:data:`MODEL_SVK`, :data:`MODEL_NEO_HOOKE`) and scalar Lame parameters; the per-model maths
lives in :mod:`emcontact.materials.saint_venant_kirchhoff` and
:mod:`emcontact.materials.neo_hookean`.
"""

from __future__ import annotations

from emcontact.materials.base import (
    MODEL_NEO_HOOKE,
    MODEL_SVK,
    STATUS_NONPOSITIVE_DET,
    STATUS_OK,
    STATUS_UNKNOWN_MODEL,
    HyperelasticMaterial,
    Material,
    algorithmic_stress,
    energy_density,
    lame_parameters,
    material_tangent,
    out_of_plane_pk2,
    pk2_stress,
)
from emcontact.materials.neo_hookean import NeoHookean
from emcontact.materials.saint_venant_kirchhoff import SaintVenantKirchhoff

__all__ = [
    "MODEL_NEO_HOOKE",
    "MODEL_SVK",
    "STATUS_NONPOSITIVE_DET",
    "STATUS_OK",
    "STATUS_UNKNOWN_MODEL",
    "HyperelasticMaterial",
    "Material",
    "NeoHookean",
    "SaintVenantKirchhoff",
    "algorithmic_stress",
    "energy_density",
    "lame_parameters",
    "material_tangent",
    "out_of_plane_pk2",
    "pk2_stress",
]
