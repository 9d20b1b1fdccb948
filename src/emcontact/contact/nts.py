r"""2D node-to-segment (NTS) contact constraint in invariant, quadratic form.

A slave node :math:`x_s` and a master segment :math:`x_1 \to x_2` (oriented with the master body
on its left, outward normal :math:`n = (a_y, -a_x)/|a|`) have the local coordinates
:math:`q = [x_s, x_1, x_2]` (*shape* ``(6,)``). With :math:`a = x_2 - x_1`, :math:`d = x_s - x_1`
and the quadratic SE(2) invariants

.. math:: \pi_1 = a\cdot a, \qquad \pi_2 = d\cdot a, \qquad
    \pi_3 = d\cdot(a_y, -a_x) = d_x a_y - d_y a_x,

the convective coordinate is :math:`\xi = \pi_2/\pi_1` (:math:`\xi \in [0, 1]` on the segment)
and the physical gap is :math:`g = \pi_3/\sqrt{\pi_1} = d\cdot n`, positive when the slave node
is outside the master body (on the outward-normal side).

The constraint is :math:`\Phi = \pi_3 = |a|\, g \ge 0` (same zero set and sign as :math:`g`; a
multiplier :math:`\hat\lambda` of :math:`\Phi` is the normal force :math:`\hat\lambda |a|`).
:math:`\Phi` is quadratic in :math:`q`, so its gradient at the midpoint
:math:`z = (q_n + q_{n+1})/2` is an exact discrete gradient: :math:`\nabla\Phi(z)\cdot\Delta q =
\Phi(q_{n+1}) - \Phi(q_n)`, with zero net force and zero net torque about :math:`z` (it is the
gradient of an invariant). Its tangent with respect to :math:`q_{n+1}` is the constant
:math:`\tfrac12\lambda\nabla^2\Phi`.

**Same function at both ends of the step.** The master segment of a slave node is chosen once
per step, at one configuration (:func:`closest_segments`), and the *same* segment (its extended
line) defines :math:`\Phi` at :math:`t_n` and at :math:`t_{n+1}`. Reselecting the segment at
:math:`t_{n+1}` would change the function between the two ends, and directionality (the energy
balance) would fail. See :mod:`emcontact.contact.nts_selection`.
"""

from __future__ import annotations

import numba
import numpy as np

from emcontact._typing import FloatArray


@numba.njit(cache=True)
def _phi(q: FloatArray) -> float:
    ax = q[4] - q[2]
    ay = q[5] - q[3]
    dx = q[0] - q[2]
    dy = q[1] - q[3]
    phi: float = dx * ay - dy * ax
    return phi


@numba.njit(cache=True)
def _xi(q: FloatArray) -> float:
    ax = q[4] - q[2]
    ay = q[5] - q[3]
    dx = q[0] - q[2]
    dy = q[1] - q[3]
    xi: float = (dx * ax + dy * ay) / (ax * ax + ay * ay)
    return xi


@numba.njit(cache=True)
def _gap(q: FloatArray) -> float:
    ax = q[4] - q[2]
    ay = q[5] - q[3]
    g: float = _phi(q) / np.sqrt(ax * ax + ay * ay)
    return g


@numba.njit(cache=True)
def _grad(q: FloatArray, out: FloatArray) -> None:
    """Gradient of Phi = d x a (linear and homogeneous in q); writes (6,) into out."""
    ax = q[4] - q[2]
    ay = q[5] - q[3]
    dx = q[0] - q[2]
    dy = q[1] - q[3]
    # dPhi/dd = (a_y, -a_x), dPhi/da = (-d_y, d_x)
    out[0] = ay
    out[1] = -ax
    out[4] = -dy
    out[5] = dx
    out[2] = -(out[0] + out[4])
    out[3] = -(out[1] + out[5])


@numba.njit(cache=True)
def _phi_batch(q: FloatArray) -> FloatArray:
    n = q.shape[0]
    out = np.empty(n)
    for p in range(n):
        out[p] = _phi(q[p])
    return out


@numba.njit(cache=True)
def _xi_batch(q: FloatArray) -> FloatArray:
    n = q.shape[0]
    out = np.empty(n)
    for p in range(n):
        out[p] = _xi(q[p])
    return out


@numba.njit(cache=True)
def _gap_batch(q: FloatArray) -> FloatArray:
    n = q.shape[0]
    out = np.empty(n)
    for p in range(n):
        out[p] = _gap(q[p])
    return out


@numba.njit(cache=True)
def _grad_batch(q: FloatArray) -> FloatArray:
    n = q.shape[0]
    out = np.empty((n, 6))
    for p in range(n):
        _grad(q[p], out[p])
    return out


@numba.njit(cache=True)
def _discrete_grad_batch(q_n: FloatArray, q_np1: FloatArray) -> FloatArray:
    n = q_n.shape[0]
    out = np.empty((n, 6))
    for p in range(n):
        _grad(0.5 * (q_n[p] + q_np1[p]), out[p])
    return out


@numba.njit(cache=True)
def _hessian() -> FloatArray:
    """Constant Hessian of Phi (6, 6): column j is grad(e_j), grad being linear in q."""
    h = np.empty((6, 6))
    e = np.zeros(6)
    col = np.empty(6)
    for j in range(6):
        e[j] = 1.0
        _grad(e, col)
        h[:, j] = col
        e[j] = 0.0
    return h


def _local(xs: FloatArray, x1: FloatArray, x2: FloatArray) -> FloatArray:
    q = np.concatenate([np.asarray(v, dtype=np.float64).reshape(-1) for v in (xs, x1, x2)])
    if q.shape != (6,):
        raise ValueError("xs, x1 and x2 must each have shape (2,)")
    return q


def _batch(q: FloatArray, name: str = "q") -> FloatArray:
    arr = np.asarray(q, dtype=np.float64)
    if arr.ndim == 3 and arr.shape[1:] == (3, 2):
        arr = arr.reshape(arr.shape[0], 6)
    if arr.ndim != 2 or arr.shape[1] != 6:
        raise ValueError(f"{name} must have shape (n_pairs, 6), got {np.shape(q)}")
    return np.ascontiguousarray(arr)


def nts_constraint(xs: FloatArray, x1: FloatArray, x2: FloatArray) -> float:
    r"""NTS constraint :math:`\Phi = d\cdot(a_y, -a_x) = |a|\, g` (positive outside the master).

    Args:
        xs: Slave node. *Shape:* ``(2,)``.
        x1: First node of the master segment. *Shape:* ``(2,)``.
        x2: Second node of the master segment. *Shape:* ``(2,)``.

    Returns:
        :math:`\Phi`.
    """
    return float(_phi(_local(xs, x1, x2)))


def nts_gradient(xs: FloatArray, x1: FloatArray, x2: FloatArray) -> FloatArray:
    r"""Gradient of :math:`\Phi` with respect to :math:`q = [x_s, x_1, x_2]`.

    .. math:: \partial_{x_s}\Phi = (a_y, -a_x), \quad \partial_{x_2}\Phi = (-d_y, d_x), \quad
        \partial_{x_1}\Phi = -\partial_{x_s}\Phi - \partial_{x_2}\Phi.

    Args:
        xs: Slave node. *Shape:* ``(2,)``.
        x1: First node of the master segment. *Shape:* ``(2,)``.
        x2: Second node of the master segment. *Shape:* ``(2,)``.

    Returns:
        :math:`\nabla\Phi`. *Shape:* ``(6,)``.
    """
    out = np.empty(6)
    _grad(_local(xs, x1, x2), out)
    return out


def nts_discrete_gradient(q_n: FloatArray, q_np1: FloatArray) -> FloatArray:
    r"""Exact discrete gradient :math:`\bar G = \nabla\Phi((q_n + q_{n+1})/2)` of the constraint.

    Args:
        q_n: :math:`[x_s, x_1, x_2]` at :math:`t_n`. *Shape:* ``(6,)``.
        q_np1: The same nodes at :math:`t_{n+1}`. *Shape:* ``(6,)``.

    Returns:
        :math:`\bar G`, with :math:`\bar G\cdot\Delta q = \Delta\Phi`. *Shape:* ``(6,)``.
    """
    qn = _batch(np.reshape(q_n, (1, 6)), "q_n")
    qnp1 = _batch(np.reshape(q_np1, (1, 6)), "q_np1")
    out: FloatArray = _discrete_grad_batch(qn, qnp1)[0]
    return out


def nts_convective_coordinate(xs: FloatArray, x1: FloatArray, x2: FloatArray) -> float:
    r"""Convective coordinate :math:`\xi = (d\cdot a)/(a\cdot a)` (:math:`[0, 1]` on the segment).

    Args:
        xs: Slave node. *Shape:* ``(2,)``.
        x1: First node of the master segment. *Shape:* ``(2,)``.
        x2: Second node of the master segment. *Shape:* ``(2,)``.

    Returns:
        :math:`\xi`.
    """
    return float(_xi(_local(xs, x1, x2)))


def nts_gap(xs: FloatArray, x1: FloatArray, x2: FloatArray) -> float:
    r"""Physical gap :math:`g = d\cdot n = \Phi/|a|`, signed (negative: penetration).

    Args:
        xs: Slave node. *Shape:* ``(2,)``.
        x1: First node of the master segment. *Shape:* ``(2,)``.
        x2: Second node of the master segment. *Shape:* ``(2,)``.

    Returns:
        :math:`g`.
    """
    return float(_gap(_local(xs, x1, x2)))


def nts_constraints(q: FloatArray) -> FloatArray:
    r"""Batched :math:`\Phi` over NTS pairs.

    Args:
        q: Pair coordinates :math:`[x_s, x_1, x_2]`. *Shape:* ``(n_pairs, 6)``.

    Returns:
        :math:`\Phi`. *Shape:* ``(n_pairs,)``.
    """
    out: FloatArray = _phi_batch(_batch(q))
    return out


def nts_gradients(q: FloatArray) -> FloatArray:
    r"""Batched :math:`\nabla\Phi` over NTS pairs.

    Args:
        q: Pair coordinates :math:`[x_s, x_1, x_2]`. *Shape:* ``(n_pairs, 6)``.

    Returns:
        :math:`\nabla\Phi`. *Shape:* ``(n_pairs, 6)``.
    """
    out: FloatArray = _grad_batch(_batch(q))
    return out


def nts_discrete_gradients(q_n: FloatArray, q_np1: FloatArray) -> FloatArray:
    r"""Batched exact discrete gradients :math:`\nabla\Phi(z)`, :math:`z = (q_n + q_{n+1})/2`.

    Args:
        q_n: Pair coordinates at :math:`t_n`. *Shape:* ``(n_pairs, 6)``.
        q_np1: Pair coordinates at :math:`t_{n+1}`. *Shape:* ``(n_pairs, 6)``.

    Returns:
        :math:`\bar G`. *Shape:* ``(n_pairs, 6)``.
    """
    qn = _batch(q_n, "q_n")
    qnp1 = _batch(q_np1, "q_np1")
    if qn.shape != qnp1.shape:
        raise ValueError("q_n and q_np1 must have the same shape")
    out: FloatArray = _discrete_grad_batch(qn, qnp1)
    return out


def nts_convective_coordinates(q: FloatArray) -> FloatArray:
    r"""Batched :math:`\xi = (d\cdot a)/(a\cdot a)`.

    Args:
        q: Pair coordinates :math:`[x_s, x_1, x_2]`. *Shape:* ``(n_pairs, 6)``.

    Returns:
        :math:`\xi`. *Shape:* ``(n_pairs,)``.
    """
    out: FloatArray = _xi_batch(_batch(q))
    return out


def nts_gaps(q: FloatArray) -> FloatArray:
    r"""Batched physical gaps :math:`g = \Phi/|a|`.

    Args:
        q: Pair coordinates :math:`[x_s, x_1, x_2]`. *Shape:* ``(n_pairs, 6)``.

    Returns:
        :math:`g`. *Shape:* ``(n_pairs,)``.
    """
    out: FloatArray = _gap_batch(_batch(q))
    return out


def nts_discrete_gradient_tangent(lam: float) -> FloatArray:
    r"""Exact tangent :math:`\partial(\lambda\bar G)/\partial q_{n+1} = \lambda\nabla^2\Phi/2`.

    :math:`\nabla^2\Phi` is constant (:math:`\Phi` is quadratic), so the tangent does not depend
    on the configuration.

    Args:
        lam: Multiplier of the constraint.

    Returns:
        The tangent. *Shape:* ``(6, 6)``.
    """
    out: FloatArray = 0.5 * float(lam) * _hessian()
    return out


__all__ = [
    "nts_constraint",
    "nts_constraints",
    "nts_convective_coordinate",
    "nts_convective_coordinates",
    "nts_discrete_gradient",
    "nts_discrete_gradient_tangent",
    "nts_discrete_gradients",
    "nts_gap",
    "nts_gaps",
    "nts_gradient",
    "nts_gradients",
]
