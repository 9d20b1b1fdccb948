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
:math:`-\bar G^T\lambda`, hence :math:`-K`) follows from the chain rule. With
:math:`w = \sum_A \lambda_A \bar\nabla\hat g_A` (*shape* ``(5,)``) and
:math:`H = \partial w/\partial\pi_{n+1}` (*shape* ``(5, 5)``),

.. math::

    K = D\pi(z)^T H\, D\pi(q_{n+1}) + \tfrac12 \sum_k w_k\, D^2\pi_k,

where :math:`D^2\pi_k` are the constant Hessians of the quadratic invariants (closed form in
:func:`_add_invariant_hessians`). With :math:`\hat H = \sum_A \lambda_A \nabla^2\hat g_A(\pi_m)`,
:math:`c = \sum_A \lambda_A [\hat g_A(\pi_{n+1}) - \hat g_A(\pi_n)
- \nabla\hat g_A(\pi_m)\cdot\Delta\pi]/(\Delta\pi\cdot\Delta\pi)` and
:math:`\nabla_\lambda = \sum_A \lambda_A \nabla\hat g_A`, differentiating Gonzalez's formula gives

.. math::

    w = \nabla_\lambda(\pi_m) + c\,\Delta\pi, \qquad
    H = \tfrac12 \hat H + c\, I + \Delta\pi \otimes u, \qquad
    u = \frac{\nabla_\lambda(\pi_{n+1}) - \nabla_\lambda(\pi_m) - \tfrac12 \hat H\Delta\pi
        - 2 c\,\Delta\pi}{\Delta\pi\cdot\Delta\pi}.

:math:`\nabla^2\hat g(\pi)` is computed analytically through the same branches as
:math:`\nabla\hat g` (one-sided at the kinks; :func:`_gap_pi_hessian`). No finite differences
are involved; what is left is the round-off of the quotient :math:`c`, which enters :math:`H`
directly and is about :math:`10^{-16}(|\pi|/|\Delta\pi|)^2` relative. Hence for
:math:`|\Delta\pi| \le 10^{-5}(|\pi_n| + |\pi_{n+1}|)` only the midpoint term
:math:`D\pi(z)^T\nabla\hat g(\pi_m)` is differentiated (:math:`w = \nabla_\lambda(\pi_m)`,
:math:`H = \tfrac12\hat H`; the neglected part is :math:`O(|\Delta\pi|)`). Measured against a
60-digit reference on smooth configurations, the error is about :math:`10^{-15}` relative for
large steps and below the switch, :math:`10^{-11}` at :math:`|\Delta\pi|/|\pi| = 10^{-3}`, and
up to a few :math:`10^{-7}` just above the switch; the derivative is one-sided where
:math:`\pi_{n+1}` or :math:`\pi_m` sits on a kink of the overlap. The tangent only feeds
Newton's matrix, never the residual: it affects the convergence rate, not the converged solution
or the conservation properties.
"""

from __future__ import annotations

import numba
import numpy as np

from emcontact._typing import FloatArray
from emcontact.contact.discrete_gradient import DELTA_PI_RTOL, _gonzalez_rows
from emcontact.contact.invariants_2d import _invariants, _invariants_jacobian
from emcontact.contact.mortar_gap_2d import _gap_pi, _pairs_arg
from emcontact.contact.mortar_segments_2d import BOUND_S1, BOUND_S2, GAUSS_2, _overlap

TANGENT_REL_STEP: float = 1.0e-6
"""Former finite-difference step of the pair tangent (relative to the longer segment). The
tangent is now analytic; the value is kept, and accepted by :func:`mortar_pair_tangent_2d`, for
callers that pass it."""

TANGENT_SWITCH_RTOL: float = 1.0e-5
"""Below this :math:`|\\Delta\\pi|/(|\\pi_n| + |\\pi_{n+1}|)` the tangent differentiates only the
midpoint term of the discrete gradient."""

# The relative vectors a = x2 - x1, c1 = y1 - x1, c2 = y2 - x1 as combinations of the nodes
# (x1, x2, y1, y2) of a pair.
_NODE_COEFFICIENTS = ((-1.0, 1.0, 0.0, 0.0), (-1.0, 0.0, 1.0, 0.0), (-1.0, 0.0, 0.0, 1.0))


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
def _add_invariant_hessians(w: FloatArray, scale: float, k: FloatArray) -> None:
    r"""Add ``scale`` :math:`\sum_r w_r D^2\pi_r` (constant, (8, 8)) to ``k`` in place.

    :math:`\sum_r w_r \pi_r = w_0\, a\cdot a + a^T B_1 c_1 + a^T B_2 c_2` with
    :math:`B_k = w_k I + w_{k+2} R`, :math:`R = [[0, -1], [1, 0]]` (:math:`c\times a = a^T R c`),
    so its Hessian in :math:`(a, c_1, c_2)` has the 2x2 blocks :math:`(a, a) = 2 w_0 I`,
    :math:`(a, c_k) = B_k`, :math:`(c_k, a) = B_k^T` and zero otherwise; the node blocks follow
    from :data:`_NODE_COEFFICIENTS`.
    """
    # blocks[r, s] of the Hessian in (a, c1, c2), each [[xx, xy], [yx, yy]]
    blocks = np.zeros((3, 3, 2, 2))
    blocks[0, 0, 0, 0] = 2.0 * w[0]
    blocks[0, 0, 1, 1] = 2.0 * w[0]
    for c in range(1, 3):
        wd = w[c]  # dot-product part (identity)
        wc = w[c + 2]  # cross-product part (R)
        blocks[0, c, 0, 0] = wd
        blocks[0, c, 1, 1] = wd
        blocks[0, c, 0, 1] = -wc
        blocks[0, c, 1, 0] = wc
        blocks[c, 0, 0, 0] = wd
        blocks[c, 0, 1, 1] = wd
        blocks[c, 0, 0, 1] = wc
        blocks[c, 0, 1, 0] = -wc
    for u in range(4):
        for v in range(4):
            for r in range(3):
                cu = _NODE_COEFFICIENTS[r][u]
                if cu == 0.0:
                    continue
                for s_ in range(3):
                    cv = _NODE_COEFFICIENTS[s_][v]
                    if cv == 0.0:
                        continue
                    f = scale * cu * cv
                    for i in range(2):
                        for j in range(2):
                            k[2 * u + i, 2 * v + j] += f * blocks[r, s_, i, j]


@numba.njit(cache=True)
def _invariants_hessians() -> FloatArray:
    r"""The constant Hessians :math:`D^2\pi_r`, shape (5, 8, 8)."""
    out = np.zeros((5, 8, 8))
    for r in range(5):
        w = np.zeros(5)
        w[r] = 1.0
        _add_invariant_hessians(w, 1.0, out[r])
    return out


@numba.njit(cache=True)
def _gap_pi_hessian(pi: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    r"""Values (2,), :math:`\pi`-gradients (2, 5) and :math:`\pi`-Hessians (2, 5, 5) of g-hat.

    Forward-mode second derivatives through the same branches and the same 2-point Gauss rule as
    :func:`emcontact.contact.mortar_gap_2d._gap_pi` (one-sided at the kinks). Only
    :math:`s_k = \pi_k/\pi_0` (:math:`k = 1, 2`) depend nonlinearly on :math:`\pi`; the integrand
    is linear in :math:`\pi_3, \pi_4`, so that block of the Hessian is zero.
    """
    val = np.zeros(2)
    grad = np.zeros((2, 5))
    hess = np.zeros((2, 5, 5))
    active, s1, s2, sa, sb, code_a, code_b = _overlap(pi[0], pi[1], pi[2])
    if not active:
        return val, grad, hess
    p0 = pi[0]
    # s1 = pi_1/pi_0, s2 = pi_2/pi_0 and their derivatives
    ds1 = np.zeros(5)
    ds1[0] = -s1 / p0
    ds1[1] = 1.0 / p0
    ds2 = np.zeros(5)
    ds2[0] = -s2 / p0
    ds2[2] = 1.0 / p0
    hs1 = np.zeros((5, 5))
    hs1[0, 0] = 2.0 * s1 / (p0 * p0)
    hs1[0, 1] = -1.0 / (p0 * p0)
    hs1[1, 0] = hs1[0, 1]
    hs2 = np.zeros((5, 5))
    hs2[0, 0] = 2.0 * s2 / (p0 * p0)
    hs2[0, 2] = -1.0 / (p0 * p0)
    hs2[2, 0] = hs2[0, 2]
    wa = 1.0 if code_a == BOUND_S2 else 0.0  # d sa = wa d s2
    wb = 1.0 if code_b == BOUND_S1 else 0.0  # d sb = wb d s1
    h = 0.5 * (sb - sa)
    den = s2 - s1
    k1 = pi[3]
    k2 = pi[4]
    dk = k2 - k1
    ds = np.empty(5)
    dh = np.empty(5)
    dden = np.empty(5)
    dt = np.empty(5)
    df = np.empty(5)
    hs = np.empty((5, 5))
    hh = np.empty((5, 5))
    hden = np.empty((5, 5))
    ht = np.empty((5, 5))
    for i in range(5):
        dh[i] = 0.5 * (wb * ds1[i] - wa * ds2[i])
        dden[i] = ds2[i] - ds1[i]
        for j in range(5):
            hh[i, j] = 0.5 * (wb * hs1[i, j] - wa * hs2[i, j])
            hden[i, j] = hs2[i, j] - hs1[i, j]
    for sign in (-1.0, 1.0):
        # s = m + sign G h = ca sa + cb sb
        ca = 0.5 * (1.0 - sign * GAUSS_2)
        cb = 0.5 * (1.0 + sign * GAUSS_2)
        s = ca * sa + cb * sb
        t = (s - s1) / den
        f = k1 + dk * t
        for i in range(5):
            ds[i] = ca * wa * ds2[i] + cb * wb * ds1[i]
            dt[i] = (ds[i] - ds1[i] - t * dden[i]) / den
        for i in range(5):
            df[i] = dk * dt[i]
            for j in range(5):
                hs[i, j] = ca * wa * hs2[i, j] + cb * wb * hs1[i, j]
                ht[i, j] = (
                    hs[i, j] - hs1[i, j] - t * hden[i, j] - dt[i] * dden[j] - dden[i] * dt[j]
                ) / den
        df[3] += 1.0 - t
        df[4] += t
        for a_ in range(2):
            sg = -1.0 if a_ == 0 else 1.0  # n = 1 - s or s: dn = sg ds
            n_a = 1.0 - s if a_ == 0 else s
            val[a_] += h * n_a * f
            for i in range(5):
                dn_i = sg * ds[i]
                grad[a_, i] += n_a * f * dh[i] + h * f * dn_i + h * n_a * df[i]
                for j in range(5):
                    dn_j = sg * ds[j]
                    # f = k1 + (k2 - k1) t: d2f = dk d2t + (e4 - e3) x dt + dt x (e4 - e3)
                    hf = dk * ht[i, j]
                    if i == 3:
                        hf -= dt[j]
                    elif i == 4:
                        hf += dt[j]
                    if j == 3:
                        hf -= dt[i]
                    elif j == 4:
                        hf += dt[i]
                    hess[a_, i, j] += (
                        h * n_a * hf
                        + h * f * sg * hs[i, j]
                        + n_a * f * hh[i, j]
                        + h * (dn_i * df[j] + df[i] * dn_j)
                        + n_a * (dh[i] * df[j] + df[i] * dh[j])
                        + f * (dh[i] * dn_j + dn_i * dh[j])
                    )
    return val, grad, hess


@numba.njit(cache=True)
def _pair_tangent(
    q_n: FloatArray,
    q_np1: FloatArray,
    lam: FloatArray,
    rtol: float,
    switch: float,
) -> FloatArray:
    """Chain-rule tangent (8, 8) of lam . Gbar with respect to q_np1."""
    k = np.zeros((8, 8))
    aa = (q_np1[2] - q_np1[0]) ** 2 + (q_np1[3] - q_np1[1]) ** 2
    bb = (q_np1[6] - q_np1[4]) ** 2 + (q_np1[7] - q_np1[5]) ** 2
    if not (max(aa, bb) > 0.0):  # both segments degenerate (or not finite)
        return k
    pi_n = _invariants(q_n)
    pi_np1 = _invariants(q_np1)
    pi_m = 0.5 * (pi_n + pi_np1)
    _, grad_m, hess_m = _gap_pi_hessian(pi_m)
    # lam-weighted midpoint gradient and Hessian
    w = np.empty(5)
    hmat = np.empty((5, 5))
    for i in range(5):
        w[i] = lam[0] * grad_m[0, i] + lam[1] * grad_m[1, i]
        for j in range(5):
            hmat[i, j] = 0.5 * (lam[0] * hess_m[0, i, j] + lam[1] * hess_m[1, i, j])
    dpi = pi_np1 - pi_n
    vv = 0.0
    sn = 0.0
    snp1 = 0.0
    for i in range(5):
        vv += dpi[i] * dpi[i]
        sn += pi_n[i] * pi_n[i]
        snp1 += pi_np1[i] * pi_np1[i]
    den = np.sqrt(sn) + np.sqrt(snp1)
    # the Gonzalez correction is differentiated above the switch, where it is also active
    if den > 0.0 and vv > (switch * den) ** 2 and vv > (rtol * den) ** 2:
        g_n = _gap_pi(pi_n)[0]
        g_np1, grad_np1 = _gap_pi(pi_np1)
        c = 0.0
        for a_ in range(2):
            r = g_np1[a_] - g_n[a_]
            for i in range(5):
                r -= grad_m[a_, i] * dpi[i]
            c += lam[a_] * r
        c /= vv
        u = np.empty(5)
        for i in range(5):
            ui = lam[0] * grad_np1[0, i] + lam[1] * grad_np1[1, i] - w[i] - 2.0 * c * dpi[i]
            for j in range(5):
                ui -= hmat[i, j] * dpi[j]  # hmat is (1/2) lam . Hess
            u[i] = ui / vv
        for i in range(5):
            w[i] += c * dpi[i]
            hmat[i, i] += c
            for j in range(5):
                hmat[i, j] += dpi[i] * u[j]
    j_mid = _invariants_jacobian(0.5 * (q_n + q_np1))
    j_np1 = _invariants_jacobian(q_np1)
    # K = D pi(z)^T H D pi(q_np1) + (1/2) sum_r w_r D2 pi_r
    hj = np.zeros((5, 8))
    for r in range(5):
        for s_ in range(5):
            hrs = hmat[r, s_]
            if hrs != 0.0:
                for j in range(8):
                    hj[r, j] += hrs * j_np1[s_, j]
    for r in range(5):
        for i in range(8):
            zri = j_mid[r, i]
            if zri != 0.0:
                for j in range(8):
                    k[i, j] += zri * hj[r, j]
    _add_invariant_hessians(w, 0.5, k)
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
    switch: float,
) -> FloatArray:
    n = q_n.shape[0]
    out = np.empty((n, 8, 8))
    for p in range(n):
        out[p] = _pair_tangent(q_n[p], q_np1[p], lam[p], rtol, switch)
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
    r"""Tangent :math:`\partial(\lambda\cdot\bar G)/\partial q_{n+1}` of a pair, by the chain rule.

    .. math:: K = D\pi(z)^T H\, D\pi(q_{n+1}) + \tfrac12 \sum_k w_k\, D^2\pi_k,

    with :math:`w = \sum_A \lambda_A \bar\nabla\hat g_A` and
    :math:`H = \partial w/\partial\pi_{n+1}` from Gonzalez's formula and the analytic
    :math:`\pi`-Hessian of :math:`\hat g` (see the module docstring). Where
    :math:`|\Delta\pi| \le \mathrm{switch}\,(|\pi_n| + |\pi_{n+1}|)` only the midpoint term of
    :math:`\bar G` is differentiated. Exact up to the round-off of Gonzalez's quotient (about
    :math:`10^{-15}` relative for large steps, up to a few :math:`10^{-7}` just above the switch);
    one-sided on a kink of the overlap; it feeds Newton's matrix only (never the residual).

    Args:
        q_n: Pair coordinates at :math:`t_n`. *Shape:* ``(8,)`` or ``(n_pairs, 8)``.
        q_np1: Pair coordinates at :math:`t_{n+1}`, same shape.
        lam: Multipliers of the two nonmortar nodes. *Shape:* ``(2,)`` or ``(n_pairs, 2)``.
        rtol: Relative threshold on :math:`|\Delta\pi|` (as in the discrete gradient).
        rel_step: Unused (the tangent no longer takes finite differences); accepted so that
            callers passing the former step keep working.
        switch: Relative :math:`|\Delta\pi|` below which the Gonzalez correction is not
            differentiated.

    Returns:
        :math:`K`. *Shape:* ``(8, 8)`` or ``(n_pairs, 8, 8)``.
    """
    qn, qnp1, single = _step_args(q_n, q_np1)
    lm = np.ascontiguousarray(lam, dtype=np.float64).reshape(qn.shape[0], -1)
    if lm.shape != (qn.shape[0], 2):
        raise ValueError(f"lam must have shape (2,) or (n_pairs, 2), got {np.shape(lam)}")
    out: FloatArray = _pair_tangent_batch(qn, qnp1, lm, float(rtol), float(switch))
    return out[0] if single else out


__all__ = [
    "TANGENT_REL_STEP",
    "TANGENT_SWITCH_RTOL",
    "mortar_pair_tangent_2d",
    "mortar_weighted_gap_discrete_gradient_2d",
]
