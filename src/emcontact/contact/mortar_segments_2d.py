r"""2D mortar segmentation with segment normals: overlap of a pair and its mortar integrals.

Everything is written in the invariants :math:`\pi` of :mod:`emcontact.contact.invariants_2d`,
with the nonmortar coordinate :math:`s = (1 + \xi)/2 \in [0, 1]` (so :math:`x(s) = x_1 + s a`,
:math:`N_1 = 1 - s`, :math:`N_2 = s`) and the mortar coordinate :math:`t = (1 + \eta)/2`
(:math:`y(t) = y_1 + t b`, :math:`M_1 = 1 - t`, :math:`M_2 = t`, :math:`b = y_2 - y_1`).

* The mortar nodes project orthogonally onto the nonmortar line at
  :math:`s_k = (y_k - x_1)\cdot a/(a\cdot a) = \pi_k/\pi_0`, i.e.
  :math:`\xi_k = 2 s_k - 1`.
* The segments face each other iff :math:`a\cdot b = \pi_2 - \pi_1 < 0`; then :math:`s_2 < s_1` and
  the overlap is :math:`[s_a, s_b] = [\max(0, s_2), \min(1, s_1)]`. The pair is skipped (no
  overlap) if :math:`a\cdot b \ge 0` or :math:`s_b \le s_a`.
* The mortar point reached from :math:`x(s)` along :math:`n_e` has
  :math:`t = (x(s) - y_1)\cdot a/(b\cdot a) = (s - s_1)/(s_2 - s_1)`, affine in :math:`s`, and
  lies in :math:`[0, 1]` on the overlap.

The mortar integrals over the overlap (:math:`d\gamma = l\,ds = (l/2)\,d\xi`) are

.. math::

    n_{AB} = l \int_{s_a}^{s_b} N_A N_B\, ds, \qquad
    n_{AC} = l \int_{s_a}^{s_b} N_A\, (M_C\circ t)\, ds,

both integrands quadratic, so the 2-point Gauss rule is exact. Since
:math:`\sum_B N_B = \sum_C M_C = 1` on the same overlap, :math:`\sum_B n_{AB} = \sum_C n_{AC}`
holds pair by pair (the sum rule), hence also for a whole interface.

The branch logic (which bound is active) is a function of :math:`\pi` only, so it can be evaluated
at a point of :math:`\pi`-space that is no configuration (the Gonzalez midpoint).
"""

from __future__ import annotations

import numba
import numpy as np

from emcontact._typing import FloatArray
from emcontact.contact.invariants_2d import _invariants

GAUSS_2: float = 0.5773502691896257645
"""The 2-point Gauss abscissa :math:`1/\\sqrt{3}` on :math:`[-1, 1]`."""

BOUND_FIXED: int = 0
"""Overlap bound is a constant (0 or 1)."""
BOUND_S1: int = 1
"""Overlap bound is :math:`s_1` (projection of :math:`y_1`)."""
BOUND_S2: int = 2
"""Overlap bound is :math:`s_2` (projection of :math:`y_2`)."""


@numba.njit(cache=True)
def _overlap(p0: float, p1: float, p2: float) -> tuple[bool, float, float, float, float, int, int]:
    """Overlap of a pair from its invariants.

    Returns ``(active, s1, s2, sa, sb, code_a, code_b)``; ``code_a``/``code_b`` say which quantity
    the lower/upper bound equals (BOUND_FIXED, BOUND_S1, BOUND_S2).
    """
    if not (p0 > 0.0) or not (p2 - p1 < 0.0):
        return False, 0.0, 0.0, 0.0, 0.0, BOUND_FIXED, BOUND_FIXED
    s1 = p1 / p0
    s2 = p2 / p0
    # facing: s2 < s1
    if s2 > 0.0:
        sa = s2
        code_a = BOUND_S2
    else:
        sa = 0.0
        code_a = BOUND_FIXED
    if s1 < 1.0:
        sb = s1
        code_b = BOUND_S1
    else:
        sb = 1.0
        code_b = BOUND_FIXED
    if not (sb > sa):
        return False, s1, s2, 0.0, 0.0, BOUND_FIXED, BOUND_FIXED
    return True, s1, s2, sa, sb, code_a, code_b


@numba.njit(cache=True)
def _mortar_integrals(q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """n_AB (2, 2) and n_AC (2, 2) of one pair (zeros without overlap)."""
    pi = _invariants(q)
    n_ab = np.zeros((2, 2))
    n_ac = np.zeros((2, 2))
    active, s1, s2, sa, sb, _, _ = _overlap(pi[0], pi[1], pi[2])
    if not active:
        return n_ab, n_ac
    length = np.sqrt(pi[0])
    m = 0.5 * (sa + sb)
    h = 0.5 * (sb - sa)
    for sign in (-1.0, 1.0):
        s = m + sign * GAUSS_2 * h
        t = (s - s1) / (s2 - s1)
        nn = (1.0 - s, s)
        mm = (1.0 - t, t)
        w = length * h
        for a_ in range(2):
            for b_ in range(2):
                n_ab[a_, b_] += w * nn[a_] * nn[b_]
                n_ac[a_, b_] += w * nn[a_] * mm[b_]
    return n_ab, n_ac


@numba.njit(cache=True)
def _mortar_integrals_batch(q: FloatArray) -> tuple[FloatArray, FloatArray]:
    n = q.shape[0]
    n_ab = np.empty((n, 2, 2))
    n_ac = np.empty((n, 2, 2))
    for p in range(n):
        ab, ac = _mortar_integrals(q[p])
        n_ab[p] = ab
        n_ac[p] = ac
    return n_ab, n_ac


def _as_pairs(q: FloatArray) -> FloatArray:
    arr = np.ascontiguousarray(q, dtype=np.float64)
    arr = arr.reshape(arr.shape[0], -1) if arr.ndim == 3 else arr
    if arr.ndim != 2 or arr.shape[1] != 8:
        raise ValueError(f"pair coordinates must have shape (n_pairs, 8), got {np.shape(q)}")
    return arr


def mortar_overlap_2d(q: FloatArray) -> tuple[float, float] | None:
    r"""Overlap :math:`[\xi_a, \xi_b]` of a mortar pair in the nonmortar coordinate.

    .. math:: \xi_k = 2\,(y_k - x_1)\cdot a/(a\cdot a) - 1, \quad
        [\xi_a, \xi_b] = [\max(-1, \min_k \xi_k), \min(1, \max_k \xi_k)].

    Args:
        q: Pair coordinates :math:`[x_1, x_2, y_1, y_2]`. *Shape:* ``(8,)`` or ``(4, 2)``.

    Returns:
        ``(xi_a, xi_b)``, or ``None`` when the segments do not face each other
        (:math:`a\cdot b \ge 0`) or the overlap is empty (:math:`\xi_b \le \xi_a`).
    """
    qq = _as_pairs(np.reshape(q, (1, 8)))[0]
    pi = _invariants(qq)
    active, _, _, sa, sb, _, _ = _overlap(float(pi[0]), float(pi[1]), float(pi[2]))
    if not active:
        return None
    return 2.0 * float(sa) - 1.0, 2.0 * float(sb) - 1.0


def mortar_integrals_2d(q: FloatArray) -> tuple[FloatArray, FloatArray]:
    r"""Mortar integrals of a pair, or of many pairs.

    .. math:: n_{AB} = \int \Psi_A N_B \tfrac{l}{2} d\xi, \qquad
        n_{AC} = \int \Psi_A (N_C\circ\eta) \tfrac{l}{2} d\xi

    over the overlap, with standard multipliers :math:`\Psi_A = N_A`; row index :math:`A` is the
    nonmortar node, column :math:`B` the nonmortar node, :math:`C` the mortar node.

    Args:
        q: Pair coordinates :math:`[x_1, x_2, y_1, y_2]`. *Shape:* ``(8,)`` for one pair or
            ``(n_pairs, 8)``.

    Returns:
        ``(n_AB, n_AC)``. *Shape:* ``(2, 2)`` each, or ``(n_pairs, 2, 2)`` each.
    """
    arr = np.asarray(q, dtype=np.float64)
    single = arr.shape in ((8,), (4, 2))
    ab, ac = _mortar_integrals_batch(_as_pairs(arr.reshape(1, 8) if single else arr))
    if single:
        return np.asarray(ab[0]), np.asarray(ac[0])
    return np.asarray(ab), np.asarray(ac)


__all__ = [
    "BOUND_FIXED",
    "BOUND_S1",
    "BOUND_S2",
    "GAUSS_2",
    "mortar_integrals_2d",
    "mortar_overlap_2d",
]
