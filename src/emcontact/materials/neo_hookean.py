"""Compressible neo-Hookean material: numba kernels and the parameter dataclass.

Strain energy per unit reference volume, with ``J = sqrt(det C)``:

    W(C) = mu/2 (tr C - 3) - mu ln J + lam/2 (ln J)^2,
    S(C) = 2 dW/dC = mu (I - C^-1) + lam ln J C^-1,
    D(C) = dS/dC = lam/2 C^-1 (x) C^-1 + (mu - lam ln J) Cinv_sym,

with ``Cinv_sym_IJKL = (Cinv_IK Cinv_JL + Cinv_IL Cinv_JK)/2``. In plane strain (``dim = 2``)
``C`` is the 2x2 in-plane block and ``C33 = 1``, so ``tr C - 3 = tr C2 - 2`` and
``J = sqrt(det C2)``; in general ``tr C - 3`` reads ``tr C - dim`` below.

The energy-momentum stress for the step ``C_a = C_n -> C_b = C_{n+1}`` is Gonzalez's discrete
gradient: with ``Cbar = (C_a + C_b)/2``, ``M = C_b - C_a``, ``Sbar = S(Cbar)`` and
``dW = W(C_b) - W(C_a)``,

    alpha = (2 dW - Sbar:M)/(M:M),   S_algo = Sbar + alpha M,

so that ``1/2 S_algo:M = dW``. Its derivative with respect to ``C_b`` is

    dS_algo/dC_b = Dbar/2 + alpha Isym + M (x) [S(C_b) - Sbar - Dbar:M/2 - 2 alpha M]/(M:M),

with ``Dbar = D(Cbar)``. ``dW`` is evaluated from differences of invariants,
``tr C_b - tr C_a = tr M`` and ``ln J_b - ln J_a = log1p((det C_b - det C_a)/det C_a)/2``, where
``det C_b - det C_a = cof(Cbar):M (+ det(M)/4 in 3D)`` exactly. For
``||M|| <= 1e-8 (1 + ||Cbar||)`` (Frobenius norms) the midpoint limit ``S_algo = Sbar``,
``dS_algo/dC_b = Dbar/2`` is used; the neglected correction is ``O(||M||^2)``.

The kernels take ``lam`` and ``mu`` as scalars, read symmetric ``C`` of shape ``(dim, dim)``
(``dim`` in {2, 3}) and write into preallocated ``float64`` arrays. They return an ``int``
status: 0 on success, 1 when a determinant is not positive (the outputs are then NaN).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from emcontact._typing import FloatArray
from emcontact.materials.wrapper import HyperelasticWrapper, jit

_FALLBACK_RTOL = 1.0e-8


@jit
def _det(A: FloatArray) -> float:
    """Determinant of a (2, 2) or (3, 3) matrix."""
    if A.shape[0] == 2:
        det2: float = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
        return det2
    det3: float = (
        A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
        - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
        + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0])
    )
    return det3


@jit
def _cofactor_entry(A: FloatArray, i: int, j: int) -> float:
    """Entry (i, j) of ``cof(A)`` (as :func:`_cofactor`), without a work array."""
    if A.shape[0] == 2:
        return float(A[1 - i, 1 - j] if i == j else -A[1 - i, 1 - j])
    i1 = (i + 1) % 3
    i2 = (i + 2) % 3
    j1 = (j + 1) % 3
    j2 = (j + 2) % 3
    return float(A[i1, j1] * A[i2, j2] - A[i1, j2] * A[i2, j1])


@jit
def _inverse(A: FloatArray, det: float, inv_out: FloatArray) -> None:
    """Inverse ``A^-1 = cof(A)^T / det`` of a (2, 2) or (3, 3) matrix with ``det = det A``."""
    dim = A.shape[0]
    for i in range(dim):
        for j in range(dim):
            inv_out[i, j] = _cofactor_entry(A, j, i) / det


@jit
def _det_jump(Cbar: FloatArray, M: FloatArray) -> float:
    """``det(Cbar + M/2) - det(Cbar - M/2) = cof(Cbar):M (+ det(M)/4 if dim = 3)``, exactly."""
    dim = Cbar.shape[0]
    jump = 0.0
    for i in range(dim):
        for j in range(dim):
            jump += _cofactor_entry(Cbar, i, j) * M[i, j]
    if dim == 3:
        jump += 0.25 * _det(M)
    return jump


@jit
def _fill_nan(A: FloatArray) -> None:
    """Set every entry of ``A`` (any shape) to NaN."""
    A[:] = np.nan


@jit
def neo_hookean_energy_density(lam: float, mu: float, C: FloatArray) -> float:
    """``W = mu/2 (tr C - 3) - mu ln J + lam/2 (ln J)^2``; NaN if ``det C <= 0``; C: (dim, dim)."""
    dim = C.shape[0]
    det_C = _det(C)
    if not det_C > 0.0:
        return np.nan
    ln_J = 0.5 * math.log(det_C)
    tr_C = 0.0
    for i in range(dim):
        tr_C += C[i, i] - 1.0
    return 0.5 * mu * tr_C - mu * ln_J + 0.5 * lam * ln_J * ln_J


@jit
def neo_hookean_pk2_stress(lam: float, mu: float, C: FloatArray, S_out: FloatArray) -> int:
    """Write ``S = mu (I - C^-1) + lam ln J C^-1`` into ``S_out`` (dim, dim); return status."""
    dim = C.shape[0]
    det_C = _det(C)
    if not det_C > 0.0:
        _fill_nan(S_out)
        return 1
    ln_J = 0.5 * math.log(det_C)
    _inverse(C, det_C, S_out)
    factor = lam * ln_J - mu
    for i in range(dim):
        for j in range(dim):
            S_out[i, j] *= factor
        S_out[i, i] += mu
    return 0


@jit
def neo_hookean_out_of_plane_stress(lam: float, mu: float, C: FloatArray) -> float:
    """``S_33 = mu (1 - Cinv_33) + lam ln J Cinv_33`` (``lam ln J`` in plane strain) or NaN."""
    det_C = _det(C)
    if not det_C > 0.0:
        return np.nan
    ln_J = 0.5 * math.log(det_C)
    if C.shape[0] == 2:
        return lam * ln_J
    Ci33: float = (C[0, 0] * C[1, 1] - C[0, 1] * C[1, 0]) / det_C
    return mu * (1.0 - Ci33) + lam * ln_J * Ci33


@jit
def neo_hookean_material_tangent(lam: float, mu: float, C: FloatArray, D_out: FloatArray) -> int:
    """Write ``D = lam/2 Ci (x) Ci + (mu - lam ln J) Ci_sym`` into ``D_out`` (dim,)*4."""
    dim = C.shape[0]
    det_C = _det(C)
    if not det_C > 0.0:
        _fill_nan(D_out)
        return 1
    ln_J = 0.5 * math.log(det_C)
    Ci = np.empty((dim, dim))
    _inverse(C, det_C, Ci)
    half_lam = 0.5 * lam
    half_c = 0.5 * (mu - lam * ln_J)
    for i in range(dim):
        for j in range(dim):
            for k in range(dim):
                for l in range(dim):
                    D_out[i, j, k, l] = half_lam * Ci[i, j] * Ci[k, l] + half_c * (
                        Ci[i, k] * Ci[j, l] + Ci[i, l] * Ci[j, k]
                    )
    return 0


@jit
def neo_hookean_algorithmic_stress(
    lam: float, mu: float, Ca: FloatArray, Cb: FloatArray, S_out: FloatArray, D_out: FloatArray
) -> int:
    """Gonzalez stress ``Sbar + alpha M`` into ``S_out`` and ``dS_algo/dCb`` into ``D_out``."""
    dim = Ca.shape[0]
    det_a = _det(Ca)
    det_b = _det(Cb)
    Cbar = np.empty((dim, dim))
    M = np.empty((dim, dim))
    M_dot_M = 0.0
    Cbar_dot_Cbar = 0.0
    for i in range(dim):
        for j in range(dim):
            Cbar[i, j] = 0.5 * (Ca[i, j] + Cb[i, j])
            M[i, j] = Cb[i, j] - Ca[i, j]
            M_dot_M += M[i, j] * M[i, j]
            Cbar_dot_Cbar += Cbar[i, j] * Cbar[i, j]
    if not (det_a > 0.0 and det_b > 0.0 and _det(Cbar) > 0.0):
        _fill_nan(S_out)
        _fill_nan(D_out)
        return 1
    neo_hookean_pk2_stress(lam, mu, Cbar, S_out)
    neo_hookean_material_tangent(lam, mu, Cbar, D_out)

    if math.sqrt(M_dot_M) <= _FALLBACK_RTOL * (1.0 + math.sqrt(Cbar_dot_Cbar)):
        for i in range(dim):
            for j in range(dim):
                for k in range(dim):
                    for l in range(dim):
                        D_out[i, j, k, l] *= 0.5
        return 0

    tr_M = 0.0
    for i in range(dim):
        tr_M += M[i, i]
    d_ln_J = 0.5 * math.log1p(_det_jump(Cbar, M) / det_a)
    sum_ln_J = 0.5 * (math.log(det_a) + math.log(det_b))
    dW = 0.5 * mu * tr_M - mu * d_ln_J + 0.5 * lam * d_ln_J * sum_ln_J

    Sbar_dot_M = 0.0
    for i in range(dim):
        for j in range(dim):
            Sbar_dot_M += S_out[i, j] * M[i, j]
    alpha = (2.0 * dW - Sbar_dot_M) / M_dot_M

    Sb = np.empty((dim, dim))
    neo_hookean_pk2_stress(lam, mu, Cb, Sb)
    bracket = np.empty((dim, dim))
    for i in range(dim):
        for j in range(dim):
            Dbar_M = 0.0
            for k in range(dim):
                for l in range(dim):
                    Dbar_M += D_out[i, j, k, l] * M[k, l]
            bracket[i, j] = (
                Sb[i, j] - S_out[i, j] - 0.5 * Dbar_M - 2.0 * alpha * M[i, j]
            ) / M_dot_M

    for i in range(dim):
        for j in range(dim):
            for k in range(dim):
                for l in range(dim):
                    value = 0.5 * D_out[i, j, k, l] + M[i, j] * bracket[k, l]
                    if i == k and j == l:
                        value += 0.5 * alpha
                    if i == l and j == k:
                        value += 0.5 * alpha
                    D_out[i, j, k, l] = value
        for j in range(dim):
            S_out[i, j] += alpha * M[i, j]
    return 0


@dataclass(frozen=True, slots=True)
class NeoHookean(HyperelasticWrapper):
    """Compressible Neo-Hooke ``W = mu/2 (tr C - 3) - mu ln J + lam/2 (ln J)^2``. SI units.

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

    _energy_kernel = staticmethod(neo_hookean_energy_density)
    _stress_kernel = staticmethod(neo_hookean_pk2_stress)
    _tangent_kernel = staticmethod(neo_hookean_material_tangent)
    _algorithmic_kernel = staticmethod(neo_hookean_algorithmic_stress)

    @property
    def model_id(self) -> int:
        """The kernel model id, :data:`emcontact.materials.base.MODEL_NEO_HOOKE`."""
        from emcontact.materials.base import MODEL_NEO_HOOKE

        return MODEL_NEO_HOOKE


__all__ = [
    "NeoHookean",
    "neo_hookean_algorithmic_stress",
    "neo_hookean_energy_density",
    "neo_hookean_material_tangent",
    "neo_hookean_out_of_plane_stress",
    "neo_hookean_pk2_stress",
]
