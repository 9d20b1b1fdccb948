r"""Quadratic SE(2) invariants of a 2D mortar segment pair and their Jacobian.

A pair has the local coordinates :math:`q = [x_1, x_2, y_1, y_2]` (*shape* ``(8,)``): the
nonmortar segment :math:`x_1 \to x_2` and the mortar segment :math:`y_1 \to y_2`, each oriented
with its body on the left. With the relative vectors

.. math:: a = x_2 - x_1, \qquad c_1 = y_1 - x_1, \qquad c_2 = y_2 - x_1

and the 2D cross product :math:`u \times v = u_x v_y - u_y v_x`, the invariants are

.. math::

    (\pi_0, \pi_1, \pi_2, \pi_3, \pi_4)
        = \bigl(a\cdot a,\; c_1\cdot a,\; c_2\cdot a,\; c_1\times a,\; c_2\times a\bigr).

They are quadratic in :math:`q` and invariant under :math:`q \mapsto Rq + c` for every rotation
:math:`R` and translation :math:`c`; five is the dimension of the quotient (8 coordinates less
the 3 rigid motions). :math:`c_k\times a = c_k\cdot(a_y, -a_x) = l\,(c_k\cdot n_e)` with the outward
unit normal :math:`n_e = (a_y, -a_x)/l` of the nonmortar segment, :math:`l = |a|`.

Because :math:`\pi` is quadratic, :math:`D\pi(z)(q_{n+1} - q_n) = \pi(q_{n+1}) - \pi(q_n)` exactly
for :math:`z = (q_n + q_{n+1})/2`, and every row of :math:`D\pi(z)` is the gradient of an invariant,
so it has zero net force and zero net torque about :math:`z`.
"""

from __future__ import annotations

import numba
import numpy as np

from emcontact._typing import FloatArray

N_INVARIANTS: int = 5
"""Number of invariants of a 2D mortar pair."""


@numba.njit(cache=True)
def _invariants(q: FloatArray) -> FloatArray:
    """Invariants pi(q) of one pair; q has shape (8,)."""
    ax = q[2] - q[0]
    ay = q[3] - q[1]
    c1x = q[4] - q[0]
    c1y = q[5] - q[1]
    c2x = q[6] - q[0]
    c2y = q[7] - q[1]
    out = np.empty(5)
    out[0] = ax * ax + ay * ay
    out[1] = c1x * ax + c1y * ay
    out[2] = c2x * ax + c2y * ay
    out[3] = c1x * ay - c1y * ax
    out[4] = c2x * ay - c2y * ax
    return out


@numba.njit(cache=True)
def _invariants_jacobian(q: FloatArray) -> FloatArray:
    """Jacobian D pi(q) of one pair, shape (5, 8); columns x1, x2, y1, y2 (x, y each)."""
    ax = q[2] - q[0]
    ay = q[3] - q[1]
    c1x = q[4] - q[0]
    c1y = q[5] - q[1]
    c2x = q[6] - q[0]
    c2y = q[7] - q[1]
    d = np.zeros((5, 8))
    # pi_0 = a.a
    d[0, 2] = 2.0 * ax
    d[0, 3] = 2.0 * ay
    # pi_1 = c1.a: d/dy1 = a, d/dx2 = c1
    d[1, 4] = ax
    d[1, 5] = ay
    d[1, 2] = c1x
    d[1, 3] = c1y
    # pi_2 = c2.a: d/dy2 = a, d/dx2 = c2
    d[2, 6] = ax
    d[2, 7] = ay
    d[2, 2] = c2x
    d[2, 3] = c2y
    # pi_3 = c1 x a: d/dc1 = (a_y, -a_x), d/da = (-c1_y, c1_x)
    d[3, 4] = ay
    d[3, 5] = -ax
    d[3, 2] = -c1y
    d[3, 3] = c1x
    # pi_4 = c2 x a
    d[4, 6] = ay
    d[4, 7] = -ax
    d[4, 2] = -c2y
    d[4, 3] = c2x
    # x1 enters every relative vector with a minus sign: translation invariance.
    for r in range(5):
        d[r, 0] = -(d[r, 2] + d[r, 4] + d[r, 6])
        d[r, 1] = -(d[r, 3] + d[r, 5] + d[r, 7])
    return d


def _as_pair(q: FloatArray) -> FloatArray:
    arr = np.ascontiguousarray(q, dtype=np.float64).reshape(-1)
    if arr.shape != (8,):
        raise ValueError(f"pair coordinates must have shape (8,), got {np.shape(q)}")
    return arr


def mortar_invariants_2d(q: FloatArray) -> FloatArray:
    r"""Quadratic SE(2) invariants :math:`\pi(q)` of one mortar pair.

    Args:
        q: Pair coordinates :math:`[x_1, x_2, y_1, y_2]`. *Shape:* ``(8,)`` or ``(4, 2)``.

    Returns:
        :math:`(a\cdot a, c_1\cdot a, c_2\cdot a, c_1\times a, c_2\times a)`. *Shape:* ``(5,)``.
    """
    out: FloatArray = _invariants(_as_pair(q))
    return out


def mortar_invariants_jacobian_2d(q: FloatArray) -> FloatArray:
    r"""Jacobian :math:`D\pi(q)` of the invariants of one mortar pair.

    Args:
        q: Pair coordinates :math:`[x_1, x_2, y_1, y_2]`. *Shape:* ``(8,)`` or ``(4, 2)``.

    Returns:
        :math:`\partial\pi_r/\partial q_j`. *Shape:* ``(5, 8)``.
    """
    out: FloatArray = _invariants_jacobian(_as_pair(q))
    return out


__all__ = ["N_INVARIANTS", "mortar_invariants_2d", "mortar_invariants_jacobian_2d"]
