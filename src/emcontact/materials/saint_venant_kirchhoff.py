"""Saint Venant-Kirchhoff material: numba kernels and the parameter dataclass.

Strain energy per unit reference volume, with the Green-Lagrange strain ``E = (C - I)/2``:

    W(C) = lam/2 (tr E)^2 + mu E:E,
    S(C) = 2 dW/dC = lam (tr E) I + 2 mu E,
    D(C) = dS/dC = 1/2 (lam I (x) I + 2 mu Isym),

with ``Isym_IJKL = (delta_IK delta_JL + delta_IL delta_JK)/2``. ``D`` is one half of the usual
elasticity tensor ``dS/dE``. In plane strain (``dim = 2``) ``C`` and ``E`` are the 2x2 in-plane
blocks and ``E33 = 0``, so the same formulas hold with 2x2 tensors.

The energy-momentum (Simo-Tarnow) stress for the step ``C_a = C_n -> C_b = C_{n+1}`` is

    S_algo = S(E_avg),   E_avg = (E_a + E_b)/2,

which satisfies ``1/2 S_algo:(C_b - C_a) = W(C_b) - W(C_a)`` exactly because ``W`` is quadratic
in ``E``; its derivative with respect to ``C_b`` is ``D/2``.

The kernels take ``lam`` (Lame's first parameter) and ``mu`` (shear modulus) as scalars, read
``C`` of shape ``(dim, dim)`` (``dim`` in {2, 3}, symmetric) and write into preallocated
``float64`` output arrays. They return an ``int`` status, which is always 0 for this model.
"""

from __future__ import annotations

from dataclasses import dataclass

from numba.misc.special import literally

from emcontact._typing import FloatArray
from emcontact.materials.wrapper import HyperelasticWrapper, jit, jit_inline


@jit
def svk_energy_density(lam: float, mu: float, C: FloatArray) -> float:
    """Strain energy ``W = lam/2 (tr E)^2 + mu E:E`` with ``E = (C - I)/2``; ``C``: (dim, dim)."""
    dim = C.shape[0]
    tr_E = 0.0
    E_dot_E = 0.0
    for i in range(dim):
        for j in range(dim):
            e = 0.5 * (C[i, j] - 1.0) if i == j else 0.5 * C[i, j]
            E_dot_E += e * e
        tr_E += 0.5 * (C[i, i] - 1.0)
    return 0.5 * lam * tr_E * tr_E + mu * E_dot_E


@jit_inline
def _fill_tangent(dim: int, lam: float, mu: float, scale: float, D_out: FloatArray) -> None:
    """``D_out = scale (lam I (x) I + 2 mu Isym)/2``."""
    for i in range(dim):
        for j in range(dim):
            for k in range(dim):
                for l in range(dim):
                    value = 0.0
                    if i == j and k == l:
                        value += 0.5 * lam
                    if i == k and j == l:
                        value += 0.5 * mu
                    if i == l and j == k:
                        value += 0.5 * mu
                    D_out[i, j, k, l] = scale * value


@jit_inline
def _stress_of_strain(dim: int, lam: float, mu: float, E: FloatArray, S_out: FloatArray) -> None:
    """``S = lam (tr E) I + 2 mu E``, ``E`` and ``S_out`` (dim, dim) (may be the same array)."""
    tr_E = 0.0
    for i in range(dim):
        tr_E += E[i, i]
    for i in range(dim):
        for j in range(dim):
            S_out[i, j] = 2.0 * mu * E[i, j]
        S_out[i, i] += lam * tr_E


@jit
def svk_pk2_stress(lam: float, mu: float, C: FloatArray, S_out: FloatArray) -> int:
    """Write ``S = lam (tr E) I + 2 mu E`` into ``S_out`` (dim, dim); return 0."""
    dim = C.shape[0]
    for i in range(dim):
        for j in range(dim):
            S_out[i, j] = 0.5 * (C[i, j] - 1.0) if i == j else 0.5 * C[i, j]
    _stress_of_strain(dim, lam, mu, S_out, S_out)
    return 0


@jit
def svk_out_of_plane_stress(lam: float, mu: float, C: FloatArray) -> float:
    """``S_33 = lam tr E + 2 mu E_33``; in plane strain (dim 2, ``E_33 = 0``) ``lam tr E``."""
    dim = C.shape[0]
    tr_E = 0.0
    for i in range(dim):
        tr_E += 0.5 * (C[i, i] - 1.0)
    if dim == 2:
        return lam * tr_E
    S33: float = lam * tr_E + mu * (C[2, 2] - 1.0)
    return S33


@jit
def svk_material_tangent(lam: float, mu: float, C: FloatArray, D_out: FloatArray) -> int:
    """Write ``D = dS/dC = (lam I (x) I + 2 mu Isym)/2`` into ``D_out`` (dim,)*4; return 0."""
    _fill_tangent(C.shape[0], lam, mu, 1.0, D_out)
    return 0


@jit
def svk_algorithmic_stress(
    lam: float, mu: float, Ca: FloatArray, Cb: FloatArray, S_out: FloatArray, D_out: FloatArray
) -> int:
    """Simo-Tarnow stress ``S(E_avg)`` into ``S_out`` and ``dS_algo/dCb = D/2`` into ``D_out``."""
    dim = Ca.shape[0]
    for i in range(dim):
        for j in range(dim):
            if i == j:
                S_out[i, j] = 0.25 * ((Ca[i, j] - 1.0) + (Cb[i, j] - 1.0))
            else:
                S_out[i, j] = 0.25 * (Ca[i, j] + Cb[i, j])
    _stress_of_strain(dim, lam, mu, S_out, S_out)
    _fill_tangent(dim, lam, mu, 0.5, D_out)
    return 0


@jit
def svk_stress_tangent_work(
    dim: int, lam: float, mu: float, C: FloatArray, want_tangent: bool, S_out: FloatArray,
    D_out: FloatArray, work: FloatArray,
) -> int:  # fmt: skip
    """``S(C)`` into ``S_out`` and, if ``want_tangent``, ``D`` into ``D_out``.

    ``dim`` (2 or 3) must equal ``C.shape[0]`` (one specialisation per value); ``work`` is
    unused.
    """
    literally(dim)
    for i in range(dim):
        for j in range(dim):
            S_out[i, j] = 0.5 * (C[i, j] - 1.0) if i == j else 0.5 * C[i, j]
    _stress_of_strain(dim, lam, mu, S_out, S_out)
    if want_tangent:
        _fill_tangent(dim, lam, mu, 1.0, D_out)
    return 0


@jit
def svk_algorithmic_stress_work(
    dim: int, lam: float, mu: float, Ca: FloatArray, Cb: FloatArray, want_tangent: bool,
    S_out: FloatArray, D_out: FloatArray, work: FloatArray,
) -> int:  # fmt: skip
    """:func:`svk_algorithmic_stress`, ``D_out`` only if ``want_tangent``; ``dim`` as above."""
    literally(dim)
    for i in range(dim):
        for j in range(dim):
            if i == j:
                S_out[i, j] = 0.25 * ((Ca[i, j] - 1.0) + (Cb[i, j] - 1.0))
            else:
                S_out[i, j] = 0.25 * (Ca[i, j] + Cb[i, j])
    _stress_of_strain(dim, lam, mu, S_out, S_out)
    if want_tangent:
        _fill_tangent(dim, lam, mu, 0.5, D_out)
    return 0


@dataclass(frozen=True, slots=True)
class SaintVenantKirchhoff(HyperelasticWrapper):
    """Saint Venant-Kirchhoff material ``W = lam/2 (tr E)^2 + mu E:E``. SI units.

    Attributes:
        lame_lambda: Lame's first parameter ``lam`` [Pa].
        shear_modulus: Shear modulus ``mu`` [Pa], > 0.
        density: Mass density in the reference configuration [kg/m^3], > 0.

    Raises:
        ScenarioError: If ``shear_modulus <= 0`` or ``density <= 0``.
    """

    lame_lambda: float
    shear_modulus: float
    density: float

    _energy_kernel = staticmethod(svk_energy_density)
    _stress_kernel = staticmethod(svk_pk2_stress)
    _tangent_kernel = staticmethod(svk_material_tangent)
    _algorithmic_kernel = staticmethod(svk_algorithmic_stress)

    @property
    def model_id(self) -> int:
        """The kernel model id, :data:`emcontact.materials.base.MODEL_SVK`."""
        from emcontact.materials.base import MODEL_SVK

        return MODEL_SVK


__all__ = [
    "SaintVenantKirchhoff",
    "svk_algorithmic_stress",
    "svk_algorithmic_stress_work",
    "svk_energy_density",
    "svk_material_tangent",
    "svk_out_of_plane_stress",
    "svk_pk2_stress",
    "svk_stress_tangent_work",
]
