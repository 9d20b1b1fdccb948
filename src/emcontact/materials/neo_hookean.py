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
from numba.misc.special import literally

from emcontact._typing import FloatArray
from emcontact.materials.wrapper import HyperelasticWrapper, jit, jit_inline

_FALLBACK_RTOL = 1.0e-8


@jit_inline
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


@jit_inline
def _cofactor_entry(dim: int, A: FloatArray, i: int, j: int) -> float:
    """Entry (i, j) of the cofactor matrix of the (dim, dim) matrix ``A``."""
    if dim == 2:
        return float(A[1 - i, 1 - j] if i == j else -A[1 - i, 1 - j])
    i1 = (i + 1) % 3
    i2 = (i + 2) % 3
    j1 = (j + 1) % 3
    j2 = (j + 2) % 3
    return float(A[i1, j1] * A[i2, j2] - A[i1, j2] * A[i2, j1])


@jit_inline
def _inverse(dim: int, A: FloatArray, det: float, inv_out: FloatArray) -> None:
    """Inverse ``A^-1 = cof(A)^T / det`` of a (dim, dim) matrix with ``det = det A``."""
    r = 1.0 / det
    for i in range(dim):
        for j in range(dim):
            inv_out[i, j] = _cofactor_entry(dim, A, j, i) * r


@jit_inline
def _det_jump(dim: int, Cbar: FloatArray, M: FloatArray) -> float:
    """``det(Cbar + M/2) - det(Cbar - M/2) = cof(Cbar):M (+ det(M)/4 if dim = 3)``, exactly."""
    jump = 0.0
    for i in range(dim):
        for j in range(dim):
            jump += _cofactor_entry(dim, Cbar, i, j) * M[i, j]
    if dim == 3:
        jump += 0.25 * _det(M)
    return jump


@jit_inline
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
    _inverse(dim, C, det_C, S_out)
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


@jit_inline
def _tangent_from_inverse(dim: int, lam: float, mu: float, ln_J: float, Ci: FloatArray,
                          scale: float, D_out: FloatArray) -> None:  # fmt: skip
    """``D_out = scale (lam/2 Ci (x) Ci + (mu - lam ln J) Ci_sym)`` from ``Ci = C^-1``."""
    half_lam = 0.5 * lam * scale
    half_c = 0.5 * (mu - lam * ln_J) * scale
    for i in range(dim):
        for j in range(dim):
            for k in range(dim):
                for l in range(dim):
                    D_out[i, j, k, l] = half_lam * Ci[i, j] * Ci[k, l] + half_c * (
                        Ci[i, k] * Ci[j, l] + Ci[i, l] * Ci[j, k]
                    )


@jit
def neo_hookean_material_tangent(lam: float, mu: float, C: FloatArray, D_out: FloatArray) -> int:
    """Write ``D = lam/2 Ci (x) Ci + (mu - lam ln J) Ci_sym`` into ``D_out`` (dim,)*4."""
    work = np.empty((1, C.shape[0], C.shape[0]))
    if C.shape[0] == 2:
        return neo_hookean_stress_tangent_work(2, lam, mu, C, True, work[0], D_out, work)
    return neo_hookean_stress_tangent_work(3, lam, mu, C, True, work[0], D_out, work)


@jit
def neo_hookean_stress_tangent_work(
    dim: int, lam: float, mu: float, C: FloatArray, want_tangent: bool, S_out: FloatArray,
    D_out: FloatArray, work: FloatArray,
) -> int:  # fmt: skip
    """``S(C)`` into ``S_out`` and, if ``want_tangent``, ``D(C)`` into ``D_out``; no allocation.

    ``dim`` (2 or 3) must equal ``C.shape[0]``; each value compiles its own specialisation
    (fixed-size loops). ``work``: scratch of *shape* ``(>= 1, dim, dim)``; ``S_out`` may be
    ``work[0]``.
    """
    literally(dim)
    det_C = _det(C)
    if not det_C > 0.0:
        _fill_nan(S_out)
        if want_tangent:
            _fill_nan(D_out)
        return 1
    ln_J = 0.5 * math.log(det_C)
    Ci = work[0]
    _inverse(dim, C, det_C, Ci)
    if want_tangent:
        _tangent_from_inverse(dim, lam, mu, ln_J, Ci, 1.0, D_out)
    factor = lam * ln_J - mu
    for i in range(dim):
        for j in range(dim):
            S_out[i, j] = factor * Ci[i, j]
        S_out[i, i] += mu
    return 0


@jit
def neo_hookean_algorithmic_stress(
    lam: float, mu: float, Ca: FloatArray, Cb: FloatArray, S_out: FloatArray, D_out: FloatArray
) -> int:
    """Gonzalez stress ``Sbar + alpha M`` into ``S_out`` and ``dS_algo/dCb`` into ``D_out``."""
    work = np.empty((4, Ca.shape[0], Ca.shape[0]))
    if Ca.shape[0] == 2:
        return neo_hookean_algorithmic_stress_work(2, lam, mu, Ca, Cb, True, S_out, D_out, work)
    return neo_hookean_algorithmic_stress_work(3, lam, mu, Ca, Cb, True, S_out, D_out, work)


@jit
def neo_hookean_algorithmic_stress_work(
    dim: int, lam: float, mu: float, Ca: FloatArray, Cb: FloatArray, want_tangent: bool,
    S_out: FloatArray, D_out: FloatArray, work: FloatArray,
) -> int:  # fmt: skip
    """:func:`neo_hookean_algorithmic_stress` without allocation; ``D_out`` only if asked.

    ``dim`` as for :func:`neo_hookean_stress_tangent_work`. ``work``: scratch of *shape*
    ``(>= 4, dim, dim)``. The inverse of ``Cbar`` serves both ``Sbar`` and ``Dbar``, and
    ``Dbar:M = lam/2 (Ci:M) Ci + (mu - lam ln Jbar) Ci M Ci`` is formed without ``Dbar``.
    """
    literally(dim)
    Cbar = work[0]
    M = work[1]
    Ci = work[2]
    tmp = work[3]
    det_a = _det(Ca)
    det_b = _det(Cb)
    M_dot_M = 0.0
    Cbar_dot_Cbar = 0.0
    for i in range(dim):
        for j in range(dim):
            Cbar[i, j] = 0.5 * (Ca[i, j] + Cb[i, j])
            M[i, j] = Cb[i, j] - Ca[i, j]
            M_dot_M += M[i, j] * M[i, j]
            Cbar_dot_Cbar += Cbar[i, j] * Cbar[i, j]
    det_bar = _det(Cbar)
    if not (det_a > 0.0 and det_b > 0.0 and det_bar > 0.0):
        _fill_nan(S_out)
        if want_tangent:
            _fill_nan(D_out)
        return 1
    ln_J_bar = 0.5 * math.log(det_bar)
    _inverse(dim, Cbar, det_bar, Ci)
    factor = lam * ln_J_bar - mu
    for i in range(dim):
        for j in range(dim):
            S_out[i, j] = factor * Ci[i, j]
        S_out[i, i] += mu

    if math.sqrt(M_dot_M) <= _FALLBACK_RTOL * (1.0 + math.sqrt(Cbar_dot_Cbar)):
        if want_tangent:
            _tangent_from_inverse(dim, lam, mu, ln_J_bar, Ci, 0.5, D_out)
        return 0

    tr_M = 0.0
    for i in range(dim):
        tr_M += M[i, i]
    d_ln_J = 0.5 * math.log1p(_det_jump(dim, Cbar, M) / det_a)
    ln_J_b = 0.5 * math.log(det_b)
    sum_ln_J = 0.5 * math.log(det_a) + ln_J_b
    dW = 0.5 * mu * tr_M - mu * d_ln_J + 0.5 * lam * d_ln_J * sum_ln_J

    Sbar_dot_M = 0.0
    for i in range(dim):
        for j in range(dim):
            Sbar_dot_M += S_out[i, j] * M[i, j]
    alpha = (2.0 * dW - Sbar_dot_M) / M_dot_M
    if not want_tangent:
        for i in range(dim):
            for j in range(dim):
                S_out[i, j] += alpha * M[i, j]
        return 0

    # tmp = Ci M, then Cbar is free for the bracket
    Ci_dot_M = 0.0
    for i in range(dim):
        for j in range(dim):
            s = 0.0
            for k in range(dim):
                s += Ci[i, k] * M[k, j]
            tmp[i, j] = s
            Ci_dot_M += Ci[i, j] * M[i, j]
    # bracket = (S(Cb) - Sbar - Dbar:M/2 - 2 alpha M)/(M:M), with S(Cb) via the inverse of Cb
    bracket = Cbar
    c_b = (lam * ln_J_b - mu) / det_b
    inv_MM = 1.0 / M_dot_M
    c_lam = 0.25 * lam * Ci_dot_M
    c_sym = 0.5 * (mu - lam * ln_J_bar)
    for i in range(dim):
        for j in range(dim):
            CiMCi = 0.0
            for k in range(dim):
                CiMCi += tmp[i, k] * Ci[k, j]
            Sb_ij = c_b * _cofactor_entry(dim, Cb, j, i)
            if i == j:
                Sb_ij += mu
            bracket[i, j] = (
                Sb_ij - S_out[i, j] - c_lam * Ci[i, j] - c_sym * CiMCi - 2.0 * alpha * M[i, j]
            ) * inv_MM
    _tangent_from_inverse(dim, lam, mu, ln_J_bar, Ci, 0.5, D_out)
    half_alpha = 0.5 * alpha
    for i in range(dim):
        for j in range(dim):
            Mij = M[i, j]
            for k in range(dim):
                for l in range(dim):
                    D_out[i, j, k, l] += Mij * bracket[k, l]
            D_out[i, j, i, j] += half_alpha
            D_out[i, j, j, i] += half_alpha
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
    "neo_hookean_algorithmic_stress_work",
    "neo_hookean_energy_density",
    "neo_hookean_material_tangent",
    "neo_hookean_out_of_plane_stress",
    "neo_hookean_pk2_stress",
    "neo_hookean_stress_tangent_work",
]
