r"""2D mortar weighted gap of a segment pair (segment normals, standard multipliers).

For a nonmortar segment :math:`x_1 \to x_2` and a mortar segment :math:`y_1 \to y_2` (local
coordinates :math:`q = [x_1, x_2, y_1, y_2]`, *shape* ``(8,)``) the contribution of the pair to
the weighted gap of nonmortar node :math:`A \in \{1, 2\}` is

.. math:: \tilde g_A = \int_{\xi_a}^{\xi_b} \Psi_A(\xi)\, g(\xi)\, \tfrac{l}{2}\, d\xi,
    \qquad g(\xi) = (y(\eta(\xi)) - x(\xi))\cdot n_e, \qquad \Psi_A = N_A,

with the overlap and projections of :mod:`emcontact.contact.mortar_segments_2d`. The nodal
constraint :math:`\Phi_A \ge 0` is the sum of :math:`\tilde g_A` over all pairs of node :math:`A`
(see :func:`emcontact.contact.pairs.nodal_weighted_gaps_2d`).

**Invariant form** :math:`\tilde g_A = \hat g_A(\pi)`. With :math:`s = (1 + \xi)/2`,
:math:`x(s) - x_1 = s a`, and :math:`y - x \parallel n_e` (so :math:`a\cdot n_e = 0`),

.. math::

    l\, g(s) = l\,(c_1 + t\, b)\cdot n_e = (1 - t)\,\pi_3 + t\,\pi_4 =: f(s),
    \qquad t(s) = \frac{s - s_1}{s_2 - s_1}, \qquad s_k = \frac{\pi_k}{\pi_0},

where :math:`\pi_3 = c_1\times a`, :math:`\pi_4 = c_2\times a` are :math:`l` times the signed
distances of the mortar nodes from the nonmortar line. Since :math:`d\gamma = l\, ds`, the length
cancels:

.. math:: \hat g_A(\pi) = \int_{s_a(\pi)}^{s_b(\pi)} N_A(s)\, f(s;\pi)\, ds,
    \qquad N_1 = 1 - s,\; N_2 = s,

evaluated with the 2-point Gauss rule (exact: the integrand is quadratic in :math:`s`). The
bounds :math:`s_a = \max(0, s_2)`, :math:`s_b = \min(1, s_1)` and the facing test
:math:`\pi_2 - \pi_1 < 0` make :math:`\hat g` continuous and piecewise rational in :math:`\pi`,
smooth away from :math:`s_k \in \{0, 1\}`. The formula, branches included, is evaluated the same
way at any :math:`\pi`, including averages of invariants that are no configuration.
:math:`\hat g` is positive when the mortar segment lies on the outward side of the nonmortar one.

Its :math:`\pi`-gradient is computed analytically through the same branches (one-sided at the
kinks), and the exact :math:`q`-gradient is :math:`D\pi(q)^T\nabla\hat g(\pi(q))`.
"""

from __future__ import annotations

import numba
import numpy as np

from emcontact._typing import FloatArray
from emcontact.contact.invariants_2d import _invariants, _invariants_jacobian
from emcontact.contact.mortar_segments_2d import BOUND_S1, BOUND_S2, GAUSS_2, _overlap


@numba.njit(cache=True)
def _gap_pi(pi: FloatArray) -> tuple[FloatArray, FloatArray]:
    r"""Values :math:`\hat g(\pi)` (2,) and :math:`\pi`-gradients (2, 5) of one pair."""
    val = np.zeros(2)
    grad = np.zeros((2, 5))
    active, s1, s2, sa, sb, code_a, code_b = _overlap(pi[0], pi[1], pi[2])
    if not active:
        return val, grad
    p0 = pi[0]
    ds1 = np.zeros(5)
    ds1[0] = -s1 / p0
    ds1[1] = 1.0 / p0
    ds2 = np.zeros(5)
    ds2[0] = -s2 / p0
    ds2[2] = 1.0 / p0
    dsa = ds2 if code_a == BOUND_S2 else np.zeros(5)
    dsb = ds1 if code_b == BOUND_S1 else np.zeros(5)
    m = 0.5 * (sa + sb)
    h = 0.5 * (sb - sa)
    dm = 0.5 * (dsa + dsb)
    dh = 0.5 * (dsb - dsa)
    den = s2 - s1
    dden = ds2 - ds1
    k1 = pi[3]
    k2 = pi[4]
    dk = k2 - k1
    for sign in (-1.0, 1.0):
        s = m + sign * GAUSS_2 * h
        ds = dm + sign * GAUSS_2 * dh
        t = (s - s1) / den
        dt = (ds - ds1 - t * dden) / den
        f = k1 + dk * t
        df = dk * dt
        df[3] += 1.0 - t
        df[4] += t
        for a_ in range(2):
            if a_ == 0:
                n_a = 1.0 - s
                dn_a = -ds
            else:
                n_a = s
                dn_a = ds
            val[a_] += h * n_a * f
            grad[a_] += (n_a * f) * dh + (h * f) * dn_a + (h * n_a) * df
    return val, grad


@numba.njit(cache=True)
def _gap_q(q: FloatArray) -> FloatArray:
    return _gap_pi(_invariants(q))[0]


@numba.njit(cache=True)
def _gap_gradient_q(q: FloatArray) -> FloatArray:
    _, gpi = _gap_pi(_invariants(q))
    return gpi @ _invariants_jacobian(q)


@numba.njit(cache=True)
def _gap_batch(q: FloatArray) -> FloatArray:
    n = q.shape[0]
    out = np.empty((n, 2))
    for p in range(n):
        out[p] = _gap_q(q[p])
    return out


@numba.njit(cache=True)
def _gap_gradient_batch(q: FloatArray) -> FloatArray:
    n = q.shape[0]
    out = np.empty((n, 2, 8))
    for p in range(n):
        out[p] = _gap_gradient_q(q[p])
    return out


def _pairs_arg(q: FloatArray, name: str = "q") -> tuple[FloatArray, bool]:
    """Return ``(array (n, 8), single)`` for one pair (8,)/(4, 2) or a batch (n, 8)/(n, 4, 2)."""
    arr = np.asarray(q, dtype=np.float64)
    single = arr.shape in ((8,), (4, 2))
    if single:
        arr = arr.reshape(1, 8)
    elif arr.ndim == 3 and arr.shape[1:] == (4, 2):
        arr = arr.reshape(arr.shape[0], 8)
    if arr.ndim != 2 or arr.shape[1] != 8:
        raise ValueError(f"{name} must have shape (8,) or (n_pairs, 8), got {np.shape(q)}")
    return np.ascontiguousarray(arr), single


def mortar_gap_from_invariants_2d(pi: FloatArray) -> tuple[FloatArray, FloatArray]:
    r"""The invariant form :math:`\hat g(\pi)` of the weighted gap of one pair and its gradient.

    Evaluable at any :math:`\pi` with :math:`\pi_0 > 0` (else zero), in particular at the average
    :math:`(\pi_n + \pi_{n+1})/2`.

    Args:
        pi: Invariants :math:`(a\cdot a, c_1\cdot a, c_2\cdot a, c_1\times a, c_2\times a)`.
            *Shape:* ``(5,)``.

    Returns:
        ``(g, dg)``: :math:`\hat g_A` (*shape* ``(2,)``) and
        :math:`\partial\hat g_A/\partial\pi_r` (*shape* ``(2, 5)``).
    """
    p = np.ascontiguousarray(pi, dtype=np.float64).reshape(-1)
    if p.shape != (5,):
        raise ValueError(f"pi must have shape (5,), got {np.shape(pi)}")
    val, grad = _gap_pi(p)
    return np.asarray(val), np.asarray(grad)


def mortar_weighted_gap_2d(q: FloatArray) -> FloatArray:
    r"""Weighted-gap contributions :math:`\tilde g_A` of one pair or of many pairs.

    Args:
        q: Pair coordinates :math:`[x_1, x_2, y_1, y_2]`. *Shape:* ``(8,)`` or
            ``(n_pairs, 8)``.

    Returns:
        :math:`\tilde g_A`, :math:`A = 1, 2`. *Shape:* ``(2,)`` or ``(n_pairs, 2)``.
    """
    arr, single = _pairs_arg(q)
    out: FloatArray = _gap_batch(arr)
    return out[0] if single else out


def mortar_weighted_gap_gradient_2d(q: FloatArray) -> FloatArray:
    r"""Exact gradient :math:`\partial\tilde g_A/\partial q = D\pi(q)^T\nabla\hat g_A(\pi(q))`.

    One-sided at the kinks of the overlap (a mortar node projecting onto a nonmortar node).

    Args:
        q: Pair coordinates :math:`[x_1, x_2, y_1, y_2]`. *Shape:* ``(8,)`` or
            ``(n_pairs, 8)``.

    Returns:
        Gradients, row :math:`A` per nonmortar node. *Shape:* ``(2, 8)`` or ``(n_pairs, 2, 8)``.
    """
    arr, single = _pairs_arg(q)
    out: FloatArray = _gap_gradient_batch(arr)
    return out[0] if single else out


__all__ = [
    "mortar_gap_from_invariants_2d",
    "mortar_weighted_gap_2d",
    "mortar_weighted_gap_gradient_2d",
]
