"""Material interface: model ids, Lame parameters and the numba kernels that dispatch on the model.

Conventions shared by all hyperelastic models:

* ``C`` is the right Cauchy-Green tensor, a symmetric ``float64`` array of shape ``(dim, dim)``.
  ``dim = 3`` is 3D; ``dim = 2`` is plane strain: ``C`` is the in-plane block, ``C33 = 1`` is
  implied, so ``J = sqrt(det C)`` and ``tr C(3D) = tr C + 1``.
* ``W(C)`` is the strain energy per unit reference volume, ``S = 2 dW/dC`` the second
  Piola-Kirchhoff stress, shape ``(dim, dim)``, and ``D = dS/dC`` the material tangent, shape
  ``(dim, dim, dim, dim)``, with the minor symmetries ``D_IJKL = D_JIKL = D_IJLK`` (the
  derivative along symmetric perturbations, ``dS = D:dC``; one half of ``dS/dE``) and the major
  symmetry ``D_IJKL = D_KLIJ``.
* ``algorithmic_stress`` gives the energy-momentum stress ``S_algo`` for the step
  ``C_a = C_n -> C_b = C_{n+1}``. It is directional, ``1/2 S_algo:(C_b - C_a) = W(C_b) - W(C_a)``,
  and consistent, ``S_algo -> S((C_a + C_b)/2)`` with an ``O(|C_b - C_a|^2)`` error. Its
  derivative ``dS_algo/dC_b`` is minor-symmetric, not major-symmetric in general.
* Models: :data:`MODEL_SVK` (see :mod:`emcontact.materials.saint_venant_kirchhoff`) and
  :data:`MODEL_NEO_HOOKE` (see :mod:`emcontact.materials.neo_hookean`).
* Status codes returned by the kernels: :data:`STATUS_OK`, :data:`STATUS_NONPOSITIVE_DET`
  (a ``det C <= 0`` met by Neo-Hooke) and :data:`STATUS_UNKNOWN_MODEL`. On a non-zero status
  the outputs are NaN.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Final, Protocol, TypeAlias, TypeVar, cast

import numpy as np
from numba import njit
from numba.misc.special import literally

from emcontact._typing import FloatArray
from emcontact.errors import ScenarioError
from emcontact.materials.neo_hookean import (
    NeoHookean,
    neo_hookean_algorithmic_stress,
    neo_hookean_algorithmic_stress_work,
    neo_hookean_energy_density,
    neo_hookean_material_tangent,
    neo_hookean_out_of_plane_stress,
    neo_hookean_pk2_stress,
    neo_hookean_stress_tangent_work,
)
from emcontact.materials.saint_venant_kirchhoff import (
    SaintVenantKirchhoff,
    svk_algorithmic_stress,
    svk_algorithmic_stress_work,
    svk_energy_density,
    svk_material_tangent,
    svk_out_of_plane_stress,
    svk_pk2_stress,
    svk_stress_tangent_work,
)

MODEL_SVK: Final[int] = 0
"""Model id of Saint Venant-Kirchhoff, ``W = lam/2 (tr E)^2 + mu E:E``."""
MODEL_NEO_HOOKE: Final[int] = 1
"""Model id of compressible Neo-Hooke, ``W = mu/2 (tr C - 3) - mu ln J + lam/2 (ln J)^2``."""

STATUS_OK: Final[int] = 0
"""Kernel status: success."""
STATUS_NONPOSITIVE_DET: Final[int] = 1
"""Kernel status: ``det C <= 0`` in one of the input tensors (Neo-Hooke only)."""
STATUS_UNKNOWN_MODEL: Final[int] = 2
"""Kernel status: the model id is neither :data:`MODEL_SVK` nor :data:`MODEL_NEO_HOOKE`."""

_KernelT = TypeVar("_KernelT", bound=Callable[..., Any])


def _jit(func: _KernelT) -> _KernelT:
    """Compile ``func`` with ``numba.njit(cache=True)``, keeping its static signature.

    Strict IEEE arithmetic explicitly (``fastmath=False``), see
    :func:`emcontact.materials.wrapper.jit`: the element loops are compiled with fast-math
    flags, which numba would otherwise pass on to these kernels.
    """
    return cast(_KernelT, njit(cache=True, fastmath=False)(func))


class HyperelasticMaterial(Protocol):
    """What the assembly and the integrators need from a hyperelastic material."""

    @property
    def lame_lambda(self) -> float:
        """Lame's first parameter ``lam`` [Pa]."""
        ...

    @property
    def shear_modulus(self) -> float:
        """Shear modulus ``mu`` [Pa]."""
        ...

    @property
    def density(self) -> float:
        """Reference mass density [kg/m^3]."""
        ...

    @property
    def model_id(self) -> int:
        """Model id passed to the kernels of this module."""
        ...

    def energy_density(self, C: FloatArray) -> float:
        """Strain energy ``W(C)``; ``C``: (dim, dim)."""
        ...

    def pk2_stress(self, C: FloatArray) -> FloatArray:
        """Second Piola-Kirchhoff stress ``S = 2 dW/dC``, shape (dim, dim)."""
        ...

    def material_tangent(self, C: FloatArray) -> FloatArray:
        """Tangent ``D = dS/dC``, shape (dim, dim, dim, dim)."""
        ...

    def algorithmic_stress(
        self, C_n: FloatArray, C_next: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Energy-momentum stress and its derivative in ``C_next``."""
        ...


Material: TypeAlias = SaintVenantKirchhoff | NeoHookean
"""The concrete material parameter types."""


def lame_parameters(youngs_modulus: float, poisson_ratio: float) -> tuple[float, float]:
    """Lame parameters from Young's modulus and Poisson's ratio (3D relations).

    Plane strain uses the same ``lam`` and ``mu``:

        lam = E nu / ((1 + nu)(1 - 2 nu)),   mu = E / (2 (1 + nu)).

    Args:
        youngs_modulus: Young's modulus ``E`` [Pa], > 0.
        poisson_ratio: Poisson's ratio ``nu``, in (-1, 1/2).

    Returns:
        ``(lam, mu)`` in the units of ``youngs_modulus``.

    Raises:
        ScenarioError: If ``E <= 0`` or ``nu`` is outside (-1, 1/2).
    """
    if not youngs_modulus > 0.0:
        raise ScenarioError("youngs_modulus", f"must be > 0, got {youngs_modulus!r}")
    if not -1.0 < poisson_ratio < 0.5:
        raise ScenarioError("poisson_ratio", f"must lie in (-1, 0.5), got {poisson_ratio!r}")
    E = float(youngs_modulus)
    nu = float(poisson_ratio)
    lam = E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
    mu = E / (2.0 * (1.0 + nu))
    return lam, mu


@_jit
def energy_density(model: int, lam: float, mu: float, C: FloatArray) -> float:
    """Strain energy density ``W(C)`` of the model ``model``.

    Args:
        model: :data:`MODEL_SVK` or :data:`MODEL_NEO_HOOKE`.
        lam: Lame's first parameter.
        mu: Shear modulus.
        C: Right Cauchy-Green tensor. *Shape:* ``(dim, dim)``.

    Returns:
        ``W(C)``; NaN for Neo-Hooke when ``det C <= 0`` and for an unknown model.
    """
    if model == MODEL_SVK:
        return svk_energy_density(lam, mu, C)
    if model == MODEL_NEO_HOOKE:
        return neo_hookean_energy_density(lam, mu, C)
    return np.nan


@_jit
def pk2_stress(model: int, lam: float, mu: float, C: FloatArray, S_out: FloatArray) -> int:
    """Second Piola-Kirchhoff stress ``S = 2 dW/dC``.

    SVK: ``S = lam tr(E) I + 2 mu E``; Neo-Hooke: ``S = mu (I - C^-1) + lam ln J C^-1``.

    Args:
        model: :data:`MODEL_SVK` or :data:`MODEL_NEO_HOOKE`.
        lam: Lame's first parameter.
        mu: Shear modulus.
        C: Right Cauchy-Green tensor. *Shape:* ``(dim, dim)``.
        S_out: Output stress, written. *Shape:* ``(dim, dim)``.

    Returns:
        :data:`STATUS_OK`, :data:`STATUS_NONPOSITIVE_DET` or :data:`STATUS_UNKNOWN_MODEL`.
    """
    if model == MODEL_SVK:
        return svk_pk2_stress(lam, mu, C, S_out)
    if model == MODEL_NEO_HOOKE:
        return neo_hookean_pk2_stress(lam, mu, C, S_out)
    S_out[:] = np.nan
    return STATUS_UNKNOWN_MODEL


@_jit
def out_of_plane_pk2(model: int, lam: float, mu: float, C: FloatArray) -> float:
    """The component ``S_33`` of the second Piola-Kirchhoff stress.

    In plane strain (``dim = 2``, ``C_33 = 1``) this is the out-of-plane stress that keeps
    ``E_33 = 0``: ``lam tr E`` for SVK and ``lam ln J`` for Neo-Hooke. For ``dim = 3`` it is
    ``S[2, 2]``.

    Args:
        model: :data:`MODEL_SVK` or :data:`MODEL_NEO_HOOKE`.
        lam: Lame's first parameter.
        mu: Shear modulus.
        C: Right Cauchy-Green tensor. *Shape:* ``(dim, dim)``.

    Returns:
        ``S_33``; NaN for Neo-Hooke when ``det C <= 0`` and for an unknown model.
    """
    if model == MODEL_SVK:
        return svk_out_of_plane_stress(lam, mu, C)
    if model == MODEL_NEO_HOOKE:
        return neo_hookean_out_of_plane_stress(lam, mu, C)
    return np.nan


@_jit
def material_tangent(model: int, lam: float, mu: float, C: FloatArray, D_out: FloatArray) -> int:
    """Material tangent ``D = dS/dC`` (symmetrized; one half of ``dS/dE``).

    SVK: ``D = (lam I (x) I + 2 mu Isym)/2``; Neo-Hooke:
    ``D = lam/2 C^-1 (x) C^-1 + (mu - lam ln J) Cinv_sym`` with
    ``Cinv_sym_IJKL = (Cinv_IK Cinv_JL + Cinv_IL Cinv_JK)/2``. ``D`` has minor and major symmetry.

    Args:
        model: :data:`MODEL_SVK` or :data:`MODEL_NEO_HOOKE`.
        lam: Lame's first parameter.
        mu: Shear modulus.
        C: Right Cauchy-Green tensor. *Shape:* ``(dim, dim)``.
        D_out: Output tangent, written. *Shape:* ``(dim, dim, dim, dim)``.

    Returns:
        :data:`STATUS_OK`, :data:`STATUS_NONPOSITIVE_DET` or :data:`STATUS_UNKNOWN_MODEL`.
    """
    if model == MODEL_SVK:
        return svk_material_tangent(lam, mu, C, D_out)
    if model == MODEL_NEO_HOOKE:
        return neo_hookean_material_tangent(lam, mu, C, D_out)
    D_out[:] = np.nan
    return STATUS_UNKNOWN_MODEL


@_jit
def algorithmic_stress(
    model: int,
    lam: float,
    mu: float,
    Ca: FloatArray,
    Cb: FloatArray,
    S_out: FloatArray,
    D_out: FloatArray,
) -> int:
    """Energy-momentum (discrete-gradient) stress for the step ``Ca = C_n -> Cb = C_{n+1}``.

    SVK (Simo-Tarnow): ``S_algo = S(E_avg)``, ``E_avg = (E_a + E_b)/2``, and
    ``dS_algo/dCb = D/2``.

    Neo-Hooke (Gonzalez): with ``Cbar = (Ca + Cb)/2``, ``M = Cb - Ca``, ``Sbar = S(Cbar)``,
    ``Dbar = D(Cbar)`` and ``dW = W(Cb) - W(Ca)`` (from differences of invariants),

        alpha = (2 dW - Sbar:M)/(M:M),   S_algo = Sbar + alpha M,
        dS_algo/dCb = Dbar/2 + alpha Isym + M (x) [S(Cb) - Sbar - Dbar:M/2 - 2 alpha M]/(M:M),

    and the midpoint limit ``S_algo = Sbar``, ``dS_algo/dCb = Dbar/2`` when
    ``||M|| <= 1e-8 (1 + ||Cbar||)``.

    Both satisfy ``1/2 S_algo:(Cb - Ca) = W(Cb) - W(Ca)`` to round-off.

    Args:
        model: :data:`MODEL_SVK` or :data:`MODEL_NEO_HOOKE`.
        lam: Lame's first parameter.
        mu: Shear modulus.
        Ca: ``C`` at the start of the step. *Shape:* ``(dim, dim)``.
        Cb: ``C`` at the end of the step. *Shape:* ``(dim, dim)``.
        S_out: Output ``S_algo``, written. *Shape:* ``(dim, dim)``.
        D_out: Output ``dS_algo/dCb`` (``dS_algo = D_out:dCb`` for symmetric ``dCb``), written.
            *Shape:* ``(dim, dim, dim, dim)``.

    Returns:
        :data:`STATUS_OK`, :data:`STATUS_NONPOSITIVE_DET` or :data:`STATUS_UNKNOWN_MODEL`.
    """
    if model == MODEL_SVK:
        return svk_algorithmic_stress(lam, mu, Ca, Cb, S_out, D_out)
    if model == MODEL_NEO_HOOKE:
        return neo_hookean_algorithmic_stress(lam, mu, Ca, Cb, S_out, D_out)
    S_out[:] = np.nan
    D_out[:] = np.nan
    return STATUS_UNKNOWN_MODEL


WORK_SLOTS: Final[int] = 4
"""Scratch tensors ``(WORK_SLOTS, dim, dim)`` the ``*_work`` kernels need."""


@_jit
def stress_tangent_work(
    dim: int, model: int, lam: float, mu: float, C: FloatArray, want_tangent: bool,
    S_out: FloatArray, D_out: FloatArray, work: FloatArray,
) -> int:  # fmt: skip
    """:func:`pk2_stress` and, if ``want_tangent``, :func:`material_tangent` in one call.

    For the element kernels: ``dim`` (2 or 3, equal to ``C.shape[0]``) is a compile-time
    constant of each specialisation, nothing is allocated (``work``: scratch of *shape*
    ``(WORK_SLOTS, dim, dim)``) and one inverse of ``C`` serves both outputs. ``D_out`` is
    left untouched when ``want_tangent`` is false.
    """
    literally(dim)
    if model == MODEL_SVK:
        return svk_stress_tangent_work(dim, lam, mu, C, want_tangent, S_out, D_out, work)
    if model == MODEL_NEO_HOOKE:
        return neo_hookean_stress_tangent_work(dim, lam, mu, C, want_tangent, S_out, D_out, work)
    S_out[:] = np.nan
    D_out[:] = np.nan
    return STATUS_UNKNOWN_MODEL


@_jit
def algorithmic_stress_work(
    dim: int, model: int, lam: float, mu: float, Ca: FloatArray, Cb: FloatArray,
    want_tangent: bool, S_out: FloatArray, D_out: FloatArray, work: FloatArray,
) -> int:  # fmt: skip
    """:func:`algorithmic_stress` without allocation, ``D_out`` only if ``want_tangent``.

    ``dim`` and ``work`` as for :func:`stress_tangent_work`. Same values as
    :func:`algorithmic_stress` up to round-off.
    """
    literally(dim)
    if model == MODEL_SVK:
        return svk_algorithmic_stress_work(dim, lam, mu, Ca, Cb, want_tangent, S_out, D_out, work)
    if model == MODEL_NEO_HOOKE:
        return neo_hookean_algorithmic_stress_work(
            dim, lam, mu, Ca, Cb, want_tangent, S_out, D_out, work
        )
    S_out[:] = np.nan
    D_out[:] = np.nan
    return STATUS_UNKNOWN_MODEL


__all__ = [
    "MODEL_NEO_HOOKE",
    "MODEL_SVK",
    "STATUS_NONPOSITIVE_DET",
    "STATUS_OK",
    "STATUS_UNKNOWN_MODEL",
    "WORK_SLOTS",
    "HyperelasticMaterial",
    "Material",
    "algorithmic_stress",
    "algorithmic_stress_work",
    "energy_density",
    "lame_parameters",
    "material_tangent",
    "out_of_plane_pk2",
    "pk2_stress",
    "stress_tangent_work",
]
