"""Typed Python wrappers around the per-model material kernels, shared by every model.

A model class (a frozen dataclass with ``lame_lambda``, ``shear_modulus`` and ``density``) lists
its four kernels as static methods; :class:`HyperelasticWrapper` validates the parameters and
the tensor arguments, allocates the outputs and turns a kernel's non-zero status into a
``ValueError`` naming the determinants.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar, Self, TypeVar, cast

import numpy as np
from numba import njit

from emcontact._typing import FloatArray
from emcontact.errors import ScenarioError

KernelT = TypeVar("KernelT", bound=Callable[..., Any])


def jit(func: KernelT) -> KernelT:
    """Compile ``func`` with ``numba.njit(cache=True)``, keeping its static signature.

    ``fastmath=False`` is explicit: numba compiles a kernel called from a fast-math caller (the
    element loops) with the caller's flags unless its own are set, and the material kernels
    must keep strict IEEE arithmetic whatever calls them first (the Gonzalez correction divides
    a difference of energies by ``|C_b - C_a|^2``; bit-for-bit resumes need one result).
    """
    return cast(KernelT, njit(cache=True, fastmath=False)(func))


def jit_inline(func: KernelT) -> KernelT:
    """As :func:`jit`, for the small kernels that the element loops call per Gauss point."""
    return cast(KernelT, njit(cache=True, fastmath=False)(func))


def as_tensor(C: FloatArray, name: str) -> FloatArray:
    """Return ``C`` as a C-contiguous float64 (dim, dim) array with dim in {2, 3}, or raise."""
    array = np.ascontiguousarray(C, dtype=np.float64)
    if array.ndim != 2 or array.shape[0] != array.shape[1] or array.shape[0] not in (2, 3):
        raise ValueError(f"{name} must have shape (2, 2) or (3, 3), got {array.shape}")
    return array


def check_positive_det(status: int, *tensors: FloatArray) -> None:
    """Raise ``ValueError`` naming the determinants when a kernel reported ``status != 0``."""
    if status != 0:
        dets = ", ".join(f"{float(np.linalg.det(T)):.6g}" for T in tensors)
        raise ValueError(f"det C must be > 0, got det C = {dets}")


class HyperelasticWrapper:
    """Methods every material class shares; the subclass sets the four kernels."""

    __slots__ = ()
    lame_lambda: float
    shear_modulus: float
    density: float
    _energy_kernel: ClassVar[Callable[..., float]]
    _stress_kernel: ClassVar[Callable[..., int]]
    _tangent_kernel: ClassVar[Callable[..., int]]
    _algorithmic_kernel: ClassVar[Callable[..., int]]

    def __post_init__(self) -> None:
        if not self.shear_modulus > 0.0:
            raise ScenarioError("shear_modulus", f"must be > 0, got {self.shear_modulus!r}")
        if not self.density > 0.0:
            raise ScenarioError("density", f"must be > 0, got {self.density!r}")

    @classmethod
    def from_youngs(cls, youngs_modulus: float, poisson_ratio: float, density: float) -> Self:
        """Build the material from Young's modulus and Poisson's ratio (3D Lame relations).

        Args:
            youngs_modulus: Young's modulus ``E`` [Pa], > 0.
            poisson_ratio: Poisson's ratio ``nu``, in (-1, 1/2).
            density: Mass density [kg/m^3], > 0.

        Returns:
            The material with ``lam = E nu/((1 + nu)(1 - 2 nu))`` and ``mu = E/(2(1 + nu))``.
        """
        # base imports the model modules for its dispatch kernels, hence the local import.
        from emcontact.materials.base import lame_parameters

        lam, mu = lame_parameters(youngs_modulus, poisson_ratio)
        return cls(lame_lambda=lam, shear_modulus=mu, density=density)  # type: ignore[call-arg]

    def energy_density(self, C: FloatArray) -> float:
        """Strain energy ``W(C)`` per reference volume, ``C``: (dim, dim); NaN if inadmissible."""
        return float(
            type(self)._energy_kernel(self.lame_lambda, self.shear_modulus, as_tensor(C, "C"))
        )

    def pk2_stress(self, C: FloatArray) -> FloatArray:
        """Second Piola-Kirchhoff stress ``S(C)``, shape (dim, dim); ValueError if det C <= 0."""
        C = as_tensor(C, "C")
        S = np.empty_like(C)
        check_positive_det(type(self)._stress_kernel(self.lame_lambda, self.shear_modulus, C, S), C)
        return S

    def material_tangent(self, C: FloatArray) -> FloatArray:
        """Tangent ``D = dS/dC``, shape (dim, dim, dim, dim); ValueError if det C <= 0."""
        C = as_tensor(C, "C")
        dim = C.shape[0]
        D = np.empty((dim, dim, dim, dim))
        status = type(self)._tangent_kernel(self.lame_lambda, self.shear_modulus, C, D)
        check_positive_det(status, C)
        return D

    def algorithmic_stress(
        self, C_n: FloatArray, C_next: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Algorithmic stress for the step ``C_n -> C_next`` and its derivative in ``C_next``.

        Args:
            C_n: Right Cauchy-Green tensor at the start of the step, shape (dim, dim).
            C_next: Right Cauchy-Green tensor at the end of the step, shape (dim, dim).

        Returns:
            ``(S_algo, D_algo)`` of shapes (dim, dim) and (dim, dim, dim, dim).

        Raises:
            ValueError: On a shape mismatch or when ``det C_n`` or ``det C_next`` is not positive.
        """
        C_n = as_tensor(C_n, "C_n")
        C_next = as_tensor(C_next, "C_next")
        if C_n.shape != C_next.shape:
            raise ValueError(f"C_n {C_n.shape} and C_next {C_next.shape} differ in shape")
        dim = C_n.shape[0]
        S = np.empty((dim, dim))
        D = np.empty((dim, dim, dim, dim))
        status = type(self)._algorithmic_kernel(
            self.lame_lambda, self.shear_modulus, C_n, C_next, S, D
        )
        check_positive_det(status, C_n, C_next)
        return S, D


__all__ = ["HyperelasticWrapper", "as_tensor", "check_positive_det", "jit", "jit_inline"]
