r"""Energy-momentum discrete gradient of the 2D mortar weighted gap, and its Newton tangent.

For one pair (local coordinates :math:`q = [x_1, x_2, y_1, y_2]`) and a step
:math:`q_n \to q_{n+1}`, with :math:`z = (q_n + q_{n+1})/2`,
:math:`\pi_n = \pi(q_n)`, :math:`\pi_{n+1} = \pi(q_{n+1})`, :math:`\Delta\pi = \pi_{n+1} - \pi_n`,
:math:`\pi_m = (\pi_n + \pi_{n+1})/2`:

.. math::

    \bar G_A(q_n, q_{n+1}) = D\pi(z)^T \bar\nabla\hat g_A, \qquad
    \bar\nabla\hat g_A = \nabla\hat g_A(\pi_m)
        + \frac{\hat g_A(\pi_{n+1}) - \hat g_A(\pi_n) - \nabla\hat g_A(\pi_m)\cdot\Delta\pi}
               {\Delta\pi\cdot\Delta\pi}\,\Delta\pi.

* Directionality: :math:`D\pi(z)\,\Delta q = \Delta\pi` exactly (:math:`\pi` is quadratic), so
  :math:`\bar G_A\cdot\Delta q = \hat g_A(\pi_{n+1}) - \hat g_A(\pi_n) = \tilde g_A(q_{n+1})
  - \tilde g_A(q_n)`; only the true end values enter, so it holds whatever the overlap topology
  does during the step.
* Momentum: every row of :math:`D\pi(z)` is the gradient of an invariant at :math:`z`, so
  :math:`\bar G_A` has zero net force and zero net torque about the midpoint configuration.
* :math:`\pi_m` need not be the invariants of any configuration; :math:`\hat g` is evaluated
  there as a formula, with the same branch logic
  (:mod:`emcontact.contact.mortar_gap_2d`).
* Below :math:`|\Delta\pi| \le \mathrm{rtol}\,(|\pi_n| + |\pi_{n+1}|)` the correction is dropped
  (:mod:`emcontact.contact.discrete_gradient`).

The *pair tangent* :math:`K_{ij} = \partial(\sum_A \lambda_A \bar G_{A,i})/\partial q_{n+1,j}`
(the contact force's contribution to the Newton matrix; the residual carries
:math:`-\bar G^T\lambda`, hence :math:`-K`) is obtained by central finite differences of
:math:`\bar G` with the step :math:`h = 10^{-6} \max(|a|, |b|)` at :math:`q_{n+1}`. The Gonzalez
correction is a quotient whose round-off grows like :math:`1/|\Delta\pi|`, so for
:math:`|\Delta\pi| \le 10^{-5}(|\pi_n| + |\pi_{n+1}|)` only the midpoint term
:math:`D\pi(z)^T\nabla\hat g(\pi_m)` is differentiated (the neglected part is
:math:`O(|\Delta\pi|)`). Measured against a 60-digit reference on smooth configurations, the
error is :math:`\lesssim 4\cdot10^{-7}` relative, up to about :math:`10^{-5}` near that switch,
and larger where a stencil straddles a kink of the overlap. The tangent only feeds Newton's
matrix, never the residual: it affects the convergence rate, not the converged solution or the
conservation properties.
"""

from __future__ import annotations

import numba
import numpy as np

from emcontact._typing import FloatArray
from emcontact.contact.discrete_gradient import DELTA_PI_RTOL, _gonzalez_rows
from emcontact.contact.invariants_2d import _invariants, _invariants_jacobian
from emcontact.contact.mortar_gap_2d import _gap_pi, _pairs_arg

TANGENT_REL_STEP: float = 1.0e-6
"""Finite-difference step of the pair tangent, relative to the longer segment of the pair."""

TANGENT_SWITCH_RTOL: float = 1.0e-5
"""Below this :math:`|\\Delta\\pi|/(|\\pi_n| + |\\pi_{n+1}|)` the tangent differentiates only the
midpoint term of the discrete gradient."""


@numba.njit(cache=True)
def _discrete_gradient(q_n: FloatArray, q_np1: FloatArray, rtol: float) -> FloatArray:
    """Discrete gradient (2, 8) of one pair."""
    pi_n = _invariants(q_n)
    pi_np1 = _invariants(q_np1)
    g_n = _gap_pi(pi_n)[0]
    g_np1 = _gap_pi(pi_np1)[0]
    _, grad_mid = _gap_pi(0.5 * (pi_n + pi_np1))
    gbar = _gonzalez_rows(g_n, g_np1, grad_mid, pi_n, pi_np1, rtol)
    return gbar @ _invariants_jacobian(0.5 * (q_n + q_np1))


@numba.njit(cache=True)
def _midpoint_part(q_n: FloatArray, q_np1: FloatArray) -> FloatArray:
    """The first term D pi(z)^T grad g(pi_m) of the discrete gradient, (2, 8)."""
    _, grad_mid = _gap_pi(0.5 * (_invariants(q_n) + _invariants(q_np1)))
    return grad_mid @ _invariants_jacobian(0.5 * (q_n + q_np1))


@numba.njit(cache=True)
def _relative_dpi(q_n: FloatArray, q_np1: FloatArray) -> float:
    pi_n = _invariants(q_n)
    pi_np1 = _invariants(q_np1)
    den = np.sqrt(np.sum(pi_n * pi_n)) + np.sqrt(np.sum(pi_np1 * pi_np1))
    if not (den > 0.0):
        return 0.0
    r: float = np.sqrt(np.sum((pi_np1 - pi_n) ** 2)) / den
    return r


@numba.njit(cache=True)
def _pair_tangent(
    q_n: FloatArray,
    q_np1: FloatArray,
    lam: FloatArray,
    rtol: float,
    rel_step: float,
    switch: float,
) -> FloatArray:
    """Central-difference tangent (8, 8) of lam . Gbar with respect to q_np1."""
    aa = (q_np1[2] - q_np1[0]) ** 2 + (q_np1[3] - q_np1[1]) ** 2
    bb = (q_np1[6] - q_np1[4]) ** 2 + (q_np1[7] - q_np1[5]) ** 2
    h = rel_step * np.sqrt(max(aa, bb))
    k = np.zeros((8, 8))
    if not (h > 0.0):
        return k
    full = _relative_dpi(q_n, q_np1) > switch
    qp = q_np1.copy()
    for j in range(8):
        qp[j] = q_np1[j] + h
        hp = qp[j] - q_np1[j]
        gp = _discrete_gradient(q_n, qp, rtol) if full else _midpoint_part(q_n, qp)
        qp[j] = q_np1[j] - h
        hm = q_np1[j] - qp[j]
        gm = _discrete_gradient(q_n, qp, rtol) if full else _midpoint_part(q_n, qp)
        qp[j] = q_np1[j]
        for i in range(8):
            k[i, j] = (lam[0] * (gp[0, i] - gm[0, i]) + lam[1] * (gp[1, i] - gm[1, i])) / (hp + hm)
    return k


@numba.njit(cache=True)
def _discrete_gradient_batch(q_n: FloatArray, q_np1: FloatArray, rtol: float) -> FloatArray:
    n = q_n.shape[0]
    out = np.empty((n, 2, 8))
    for p in range(n):
        out[p] = _discrete_gradient(q_n[p], q_np1[p], rtol)
    return out


@numba.njit(cache=True)
def _pair_tangent_batch(
    q_n: FloatArray,
    q_np1: FloatArray,
    lam: FloatArray,
    rtol: float,
    rel_step: float,
    switch: float,
) -> FloatArray:
    n = q_n.shape[0]
    out = np.empty((n, 8, 8))
    for p in range(n):
        out[p] = _pair_tangent(q_n[p], q_np1[p], lam[p], rtol, rel_step, switch)
    return out


def _step_args(q_n: FloatArray, q_np1: FloatArray) -> tuple[FloatArray, FloatArray, bool]:
    qn, single = _pairs_arg(q_n, "q_n")
    qnp1, single1 = _pairs_arg(q_np1, "q_np1")
    if qn.shape != qnp1.shape or single != single1:
        raise ValueError("q_n and q_np1 must have the same shape")
    return qn, qnp1, single


def mortar_weighted_gap_discrete_gradient_2d(
    q_n: FloatArray, q_np1: FloatArray, rtol: float = DELTA_PI_RTOL
) -> FloatArray:
    r"""Discrete gradient :math:`\bar G_A(q_n, q_{n+1})` of the weighted-gap contributions.

    Directional (:math:`\bar G_A\cdot\Delta q = \Delta\tilde g_A`), free of net force and of net
    torque about :math:`z = (q_n + q_{n+1})/2`; see the module docstring for the formula.

    Args:
        q_n: Pair coordinates at :math:`t_n`. *Shape:* ``(8,)`` or ``(n_pairs, 8)``.
        q_np1: Pair coordinates at :math:`t_{n+1}`, same shape.
        rtol: Relative threshold on :math:`|\Delta\pi|` for dropping the Gonzalez correction.

    Returns:
        :math:`\bar G_A`, one row per nonmortar node. *Shape:* ``(2, 8)`` or
        ``(n_pairs, 2, 8)``.
    """
    qn, qnp1, single = _step_args(q_n, q_np1)
    out: FloatArray = _discrete_gradient_batch(qn, qnp1, float(rtol))
    return out[0] if single else out


def mortar_pair_tangent_2d(
    q_n: FloatArray,
    q_np1: FloatArray,
    lam: FloatArray,
    rtol: float = DELTA_PI_RTOL,
    rel_step: float = TANGENT_REL_STEP,
    switch: float = TANGENT_SWITCH_RTOL,
) -> FloatArray:
    r"""Finite-difference tangent :math:`\partial(\lambda\cdot\bar G)/\partial q_{n+1}` of a pair.

    .. math:: K_{ij} = \sum_A \lambda_A \frac{\bar G_{A,i}(q_n, q_{n+1} + h e_j)
        - \bar G_{A,i}(q_n, q_{n+1} - h e_j)}{2h}, \qquad h = \mathrm{rel\_step}\,\max(|a|, |b|).

    Where :math:`|\Delta\pi| \le \mathrm{switch}\,(|\pi_n| + |\pi_{n+1}|)` only the midpoint term
    of :math:`\bar G` is differentiated. Accurate to about :math:`10^{-7}` relative (up to
    :math:`10^{-5}` near the switch), enough for Newton's matrix (it never enters the residual).

    Args:
        q_n: Pair coordinates at :math:`t_n`. *Shape:* ``(8,)`` or ``(n_pairs, 8)``.
        q_np1: Pair coordinates at :math:`t_{n+1}`, same shape.
        lam: Multipliers of the two nonmortar nodes. *Shape:* ``(2,)`` or ``(n_pairs, 2)``.
        rtol: Relative threshold on :math:`|\Delta\pi|` (as in the discrete gradient).
        rel_step: Finite-difference step relative to the longer segment.
        switch: Relative :math:`|\Delta\pi|` below which the Gonzalez correction is not
            differentiated.

    Returns:
        :math:`K`. *Shape:* ``(8, 8)`` or ``(n_pairs, 8, 8)``.
    """
    qn, qnp1, single = _step_args(q_n, q_np1)
    lm = np.ascontiguousarray(lam, dtype=np.float64).reshape(qn.shape[0], -1)
    if lm.shape != (qn.shape[0], 2):
        raise ValueError(f"lam must have shape (2,) or (n_pairs, 2), got {np.shape(lam)}")
    out: FloatArray = _pair_tangent_batch(qn, qnp1, lm, float(rtol), float(rel_step), float(switch))
    return out[0] if single else out


__all__ = [
    "TANGENT_REL_STEP",
    "TANGENT_SWITCH_RTOL",
    "mortar_pair_tangent_2d",
    "mortar_weighted_gap_discrete_gradient_2d",
]
