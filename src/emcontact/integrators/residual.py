r"""The Newton residual of a step and the sizes its stopping rule compares, in one pass.

For the increment ``d = q_{n+1} - q_n`` the residual of the momentum balance is

.. math::

    R = c_M\,M (d - \hat d) + w \,(f_{int} - f_{ext} - f_b - f_k) + w_{old}\, r_{old},

(the last term only for schemes that weight the previous step's forces, HHT). The stopping rule
(:mod:`emcontact.integrators.stepper`) compares ``|R|`` with the size of its terms and with the
rounding floor of its evaluation, so besides ``R`` it needs ``|c_M M (d - d_hat)|``,
``|f_int|``, ``|f_ext|``, ``|f_b + f_k|``, ``|m_abs * (|d| + |d_hat|)|`` (``m_abs`` the row sums of
``|M|``) and ``max |u_{n+1}|``. NumPy forms them in about 25 passes over the vectors with as
many temporaries; :func:`newton_residual` does it in one compiled pass. ``R`` is the NumPy
expression bit for bit (the same operations per entry); the norms are sums in another order than
NumPy's, equal to round-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from emcontact._typing import FloatArray

_NONE = np.zeros(0)
"""Stand-in for an absent vector (no mass term, no previous-step forces)."""


@njit(cache=True)
def _residual(  # type: ignore[no-untyped-def]
    c_mass, w_new, w_old, has_mass, Md, f_int, f_ext, f_b, f_k, has_old, r_old, mass_rows, d,
    d_hat, u_b,
):  # fmt: skip
    n = f_int.shape[0]
    R = np.empty(n)
    finite = True
    s_r = 0.0
    s_in = 0.0
    s_int = 0.0
    s_ext = 0.0
    s_c = 0.0
    s_m = 0.0
    u_max = 0.0
    for i in range(n):
        inertia = c_mass * Md[i] if has_mass else 0.0
        r = inertia + w_new * (f_int[i] - f_ext[i] - f_b[i] - f_k[i])
        if has_old:
            r = r + w_old * r_old[i]
        R[i] = r
        if not math.isfinite(r):
            finite = False
        s_r += r * r
        s_in += inertia * inertia
        s_int += f_int[i] * f_int[i]
        s_ext += f_ext[i] * f_ext[i]
        fc = f_b[i] + f_k[i]
        s_c += fc * fc
        if has_mass:
            mr = mass_rows[i] * (abs(d[i]) + abs(d_hat[i]))
            s_m += mr * mr
        a = abs(u_b[i])
        if a > u_max:
            u_max = a
    return R, finite, s_r, s_in, s_int, s_ext, s_c, s_m, u_max


@dataclass(frozen=True)
class Residual:
    """The residual and the norms of the stopping rule.

    Attributes:
        R: The residual. *Shape:* ``(n_dofs,)``.
        finite: Whether every entry of ``R`` is finite.
        norm: ``|R|``.
        inertia: ``|c_M M (d - d_hat)|`` (0 without a mass term).
        internal: ``|f_int|``.
        external: ``|f_ext|``.
        constraint: ``|f_b + f_k|``.
        mass_scale: ``|m_abs * (|d| + |d_hat|)|`` (0 without a mass term).
        u_max: ``max |u_{n+1}|``.
    """

    R: FloatArray
    finite: bool
    norm: float
    inertia: float
    internal: float
    external: float
    constraint: float
    mass_scale: float
    u_max: float


def newton_residual(
    c_mass: float, w_new: float, w_old: float, Md: FloatArray | None, f_int: FloatArray,
    f_ext: FloatArray, f_b: FloatArray, f_k: FloatArray, r_old: FloatArray | None,
    mass_rows: FloatArray, d: FloatArray, d_hat: FloatArray, u_b: FloatArray,
) -> Residual:  # fmt: skip
    """The residual of the module docstring and its norms, in one pass.

    Args:
        c_mass: Mass coefficient ``c_M``.
        w_new: Weight ``w`` of the forces at the new state.
        w_old: Weight of ``r_old``.
        Md: ``M (d - d_hat)``, or None when ``c_M = 0``. *Shape:* ``(n_dofs,)``.
        f_int: Internal force. *Shape:* ``(n_dofs,)``.
        f_ext: External force. *Shape:* ``(n_dofs,)``.
        f_b: Forces of the bilateral constraints. *Shape:* ``(n_dofs,)``.
        f_k: Contact forces. *Shape:* ``(n_dofs,)``.
        r_old: Forces of the previous step, or None. *Shape:* ``(n_dofs,)``.
        mass_rows: Row sums of ``|M|``. *Shape:* ``(n_dofs,)``.
        d: The increment. *Shape:* ``(n_dofs,)``.
        d_hat: The scheme's reference increment. *Shape:* ``(n_dofs,)``.
        u_b: Displacements at t_{n+1}. *Shape:* ``(n_dofs,)``.
    """
    n = f_int.shape[0]
    vectors = {"Md": Md, "f_ext": f_ext, "f_b": f_b, "f_k": f_k, "r_old": r_old}
    vectors.update(mass_rows=mass_rows, d=d, d_hat=d_hat, u_b=u_b)
    for name, v in vectors.items():
        if v is not None and v.shape != (n,):
            raise ValueError(f"{name} has shape {v.shape}, expected ({n},)")
    out = _residual(
        float(c_mass), float(w_new), float(w_old), Md is not None, _NONE if Md is None else Md,
        f_int, f_ext, f_b, f_k, r_old is not None, _NONE if r_old is None else r_old, mass_rows,
        d, d_hat, u_b,
    )  # fmt: skip
    R, finite, s_r, s_in, s_int, s_ext, s_c, s_m, u_max = out
    return Residual(
        R, bool(finite), math.sqrt(s_r), math.sqrt(s_in), math.sqrt(s_int), math.sqrt(s_ext),
        math.sqrt(s_c), math.sqrt(s_m), float(u_max),
    )  # fmt: skip


__all__ = ["Residual", "newton_residual"]
