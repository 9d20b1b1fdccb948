r"""Gonzalez's midpoint discrete gradient, and the momentum check of a set of nodal forces.

A discrete gradient :math:`\bar\nabla f(x, y)` of a function :math:`f` satisfies the
directionality condition :math:`\bar\nabla f(x, y)\cdot(y - x) = f(y) - f(x)` exactly and is a
second-order approximation of :math:`\nabla f` at :math:`z = (x + y)/2`. Gonzalez's formula is

.. math::

    \bar\nabla f(x, y) = \nabla f(z)
        + \frac{f(y) - f(x) - \nabla f(z)\cdot v}{v\cdot v}\, v,
    \qquad v = y - x.

The contact kernels apply it in the space of the quadratic invariants :math:`\pi` of a contact
pair (``x`` and ``y`` are then :math:`\pi_n` and :math:`\pi_{n+1}`, and ``z`` is their average,
which need not be the invariants of any configuration). Pulled back with the invariant Jacobian
at the midpoint configuration, the result stays directional and carries no net force or torque.

When :math:`|v|` is tiny the correction is a quotient of round-off, so it is dropped below the
relative threshold :math:`|v| \le \mathrm{rtol}\,(|x| + |y|)` (default
:data:`DELTA_PI_RTOL`). Below it, the directionality error is
:math:`|f(y) - f(x) - \nabla f(z)\cdot v|`, which is :math:`O(|v|^3)` where :math:`f` is smooth.
"""

from __future__ import annotations

import numba
import numpy as np

from emcontact._typing import FloatArray

DELTA_PI_RTOL: float = 1.0e-9
"""Default relative threshold on :math:`|\\Delta\\pi|` below which the correction is dropped."""


@numba.njit(cache=True)
def _gonzalez_row(
    f_n: float,
    f_np1: float,
    grad_mid: FloatArray,
    x_n: FloatArray,
    x_np1: FloatArray,
    rtol: float,
    out: FloatArray,
) -> None:
    """Gonzalez's formula for one scalar function; writes into ``out`` (same shape as x_n)."""
    k = x_n.shape[0]
    vv = 0.0
    gv = 0.0
    sn = 0.0
    snp1 = 0.0
    for i in range(k):
        v = x_np1[i] - x_n[i]
        vv += v * v
        gv += grad_mid[i] * v
        sn += x_n[i] * x_n[i]
        snp1 += x_np1[i] * x_np1[i]
    scale = rtol * (np.sqrt(sn) + np.sqrt(snp1))
    for i in range(k):
        out[i] = grad_mid[i]
    if vv > scale * scale and vv > 0.0:
        c = (f_np1 - f_n - gv) / vv
        for i in range(k):
            out[i] += c * (x_np1[i] - x_n[i])


@numba.njit(cache=True)
def _gonzalez_rows(
    f_n: FloatArray,
    f_np1: FloatArray,
    grad_mid: FloatArray,
    x_n: FloatArray,
    x_np1: FloatArray,
    rtol: float,
) -> FloatArray:
    """Gonzalez's formula for ``m`` scalar functions of the same arguments, shape (m, k)."""
    m = grad_mid.shape[0]
    out = np.empty_like(grad_mid)
    for r in range(m):
        _gonzalez_row(f_n[r], f_np1[r], grad_mid[r], x_n, x_np1, rtol, out[r])
    return out


def gonzalez_discrete_gradient(
    f_n: FloatArray,
    f_np1: FloatArray,
    grad_mid: FloatArray,
    x_n: FloatArray,
    x_np1: FloatArray,
    rtol: float = DELTA_PI_RTOL,
) -> FloatArray:
    r"""Gonzalez's midpoint discrete gradient of ``m`` functions of the same ``k`` arguments.

    .. math::

        \bar\nabla f_r = \nabla f_r(z) + \frac{f_r(x_{n+1}) - f_r(x_n) - \nabla f_r(z)\cdot v}
        {v\cdot v}\, v, \qquad v = x_{n+1} - x_n,

    with the correction dropped when :math:`|v| \le \mathrm{rtol}\,(|x_n| + |x_{n+1}|)`.

    Args:
        f_n: Function values at ``x_n``. *Shape:* ``(m,)``.
        f_np1: Function values at ``x_np1``. *Shape:* ``(m,)``.
        grad_mid: Gradients at the average point ``z = (x_n + x_np1)/2``. *Shape:* ``(m, k)``.
        x_n: First argument. *Shape:* ``(k,)``.
        x_np1: Second argument. *Shape:* ``(k,)``.
        rtol: Relative threshold on ``|v|`` for the fallback to ``grad_mid``.

    Returns:
        The discrete gradients, one row per function. *Shape:* ``(m, k)``.

    Raises:
        ValueError: If the shapes do not match.
    """
    fn = np.ascontiguousarray(f_n, dtype=np.float64).reshape(-1)
    fnp1 = np.ascontiguousarray(f_np1, dtype=np.float64).reshape(-1)
    g = np.ascontiguousarray(grad_mid, dtype=np.float64)
    xn = np.ascontiguousarray(x_n, dtype=np.float64).reshape(-1)
    xnp1 = np.ascontiguousarray(x_np1, dtype=np.float64).reshape(-1)
    if g.ndim != 2 or g.shape != (fn.shape[0], xn.shape[0]):
        raise ValueError(f"grad_mid must have shape (m, k) = {(fn.shape[0], xn.shape[0])}")
    if fnp1.shape != fn.shape or xnp1.shape != xn.shape:
        raise ValueError("f_n/f_np1 and x_n/x_np1 must have matching shapes")
    out: FloatArray = _gonzalez_rows(fn, fnp1, g, xn, xnp1, float(rtol))
    return out


def net_force_and_torque_2d(z: FloatArray, forces: FloatArray) -> tuple[FloatArray, float]:
    r"""Net force and net torque of nodal forces in 2D.

    .. math:: F = \sum_a f_a, \qquad T = \sum_a z_a \times f_a = \sum_a (z_{a,x} f_{a,y}
        - z_{a,y} f_{a,x}).

    For a contact force :math:`\lambda\,\bar G` to conserve linear and angular momentum both must
    vanish with ``z`` the midpoint configuration :math:`(q_n + q_{n+1})/2`.

    Args:
        z: Node positions (flat or per node). *Shape:* ``(2 k,)`` or ``(k, 2)``.
        forces: Nodal forces in the same layout. *Shape:* ``(2 k,)`` or ``(k, 2)``.

    Returns:
        ``(F, T)``: the net force (*shape* ``(2,)``) and the net torque about the origin.
    """
    zz = np.asarray(z, dtype=np.float64).reshape(-1, 2)
    ff = np.asarray(forces, dtype=np.float64).reshape(-1, 2)
    if zz.shape != ff.shape:
        raise ValueError("z and forces must have the same shape")
    net = ff.sum(axis=0)
    torque = float(np.sum(zz[:, 0] * ff[:, 1] - zz[:, 1] * ff[:, 0]))
    return net, torque


__all__ = ["DELTA_PI_RTOL", "gonzalez_discrete_gradient", "net_force_and_torque_2d"]
