r"""Projected Gonzalez discrete gradient of invariant functions of a few nodes.

For a function :math:`f` of the positions of :math:`k` nodes that is invariant under rigid
motions (a contact pair's weighted gap, an NTS gap), with :math:`\Delta q = q_{n+1} - q_n` and
the midpoint configuration :math:`z = (q_n + q_{n+1})/2`,

.. math::

    \bar\nabla f = \nabla f(z) + \beta\, w, \qquad w = P_z\,\Delta q, \qquad
    \beta = \frac{f(q_{n+1}) - f(q_n) - \nabla f(z)\cdot\Delta q}{w\cdot\Delta q},

where :math:`P_z` is the Euclidean orthogonal projector that removes the rigid fields at
:math:`z`: the translations :math:`e_i` and the rotations :math:`e_i\times(z_a - \bar z)`
(3 + 3 in 3D, 2 + 1 in 2D).

* Directionality :math:`\bar\nabla f\cdot\Delta q = f(q_{n+1}) - f(q_n)` holds by construction,
  whatever the internal structure of :math:`f` (a segmentation that changes topology inside the
  step included): only the two end values enter.
* :math:`\nabla f(z)` has no net force or torque about :math:`z` because :math:`f` is invariant;
  :math:`w` has none because it is orthogonal to the rigid fields. So forces
  :math:`\lambda\bar\nabla f` conserve linear and angular momentum exactly.
* When :math:`|w|^2 \le` :data:`RIGID_RTOL` :math:`|\Delta q|^2` (:math:`|w| \le 10^{-7}
  |\Delta q|`: the local motion is rigid up to a deformation of that relative size) the
  correction is dropped, because its quotient would be dominated by round-off. For a finite
  rigid motion :math:`\Delta q` lies in the span of the rigid fields at :math:`z` and the
  numerator vanishes as well; for a nearly rigid one the directionality error left is the
  numerator, which is then of the order :math:`|w|\,|\Delta q|^2` times the second
  derivatives of :math:`f`.
"""

from __future__ import annotations

from collections.abc import Callable

import numba
import numpy as np

from emcontact._typing import FloatArray
from emcontact.assembly.internal_force import ForceMode

RIGID_RTOL = 1e-14
"""Threshold on :math:`|P_z\\Delta q|^2/|\\Delta q|^2` below which the correction is dropped."""


@numba.njit(cache=True)
def _rigid_basis(z, dim):  # type: ignore[no-untyped-def]
    """Orthonormal basis (rows) of the rigid fields at z (k x dim, flattened); returns (B, rank)."""
    c = z.shape[0]
    k = c // dim
    n_rot = 3 if dim == 3 else 1
    nf = dim + n_rot
    fields = np.zeros((nf, c))
    zbar = np.zeros(dim)
    for a in range(k):
        for i in range(dim):
            zbar[i] += z[a * dim + i] / k
    for i in range(dim):
        for a in range(k):
            fields[i, a * dim + i] = 1.0
    for a in range(k):
        r = np.empty(dim)
        for i in range(dim):
            r[i] = z[a * dim + i] - zbar[i]
        if dim == 2:
            fields[2, a * 2] = -r[1]
            fields[2, a * 2 + 1] = r[0]
        else:
            # e_i x r for i = x, y, z
            fields[3, a * 3 + 1] = -r[2]
            fields[3, a * 3 + 2] = r[1]
            fields[4, a * 3 + 0] = r[2]
            fields[4, a * 3 + 2] = -r[0]
            fields[5, a * 3 + 0] = -r[1]
            fields[5, a * 3 + 1] = r[0]
    basis = np.zeros((nf, c))
    rank = 0
    for f in range(nf):
        v = fields[f].copy()
        n0 = np.sqrt(np.sum(v * v))
        for _ in range(2):  # twice is enough (Gram-Schmidt with re-orthogonalisation)
            for b in range(rank):
                v -= np.sum(basis[b] * v) * basis[b]
        nv = np.sqrt(np.sum(v * v))
        if nv > 1e-10 * n0 and nv > 0.0:
            basis[rank] = v / nv
            rank += 1
    return basis, rank


@numba.njit(cache=True)
def _contributes(f_n, f_1, grad):  # type: ignore[no-untyped-def]
    """Whether a pair has a nonzero value at either end or a nonzero midpoint gradient."""
    for a in range(f_n.shape[0]):
        if f_n[a] != 0.0 or f_1[a] != 0.0:
            return True
        for j in range(grad.shape[1]):
            if grad[a, j] != 0.0:
                return True
    return False


@numba.njit(cache=True, parallel=True)
def _projected(f_n, f_1, grad_mid, q_n, q_1, dim, rtol):  # type: ignore[no-untyped-def]
    n_p, r, c = grad_mid.shape
    out = grad_mid.copy()
    for p in numba.prange(n_p):
        if not _contributes(f_n[p], f_1[p], grad_mid[p]):
            continue  # beta = 0: the discrete gradient is the (zero) midpoint gradient
        dq = q_1[p] - q_n[p]
        dd = np.sum(dq * dq)
        if dd == 0.0:
            continue
        z = 0.5 * (q_n[p] + q_1[p])
        basis, rank = _rigid_basis(z, dim)
        w = dq.copy()
        for _ in range(2):
            for b in range(rank):
                w -= np.sum(basis[b] * w) * basis[b]
        wd = np.sum(w * dq)
        if np.sum(w * w) <= rtol * dd or wd <= 0.0:
            continue
        for a in range(r):
            beta = (f_1[p, a] - f_n[p, a] - np.sum(grad_mid[p, a] * dq)) / wd
            for j in range(c):
                out[p, a, j] += beta * w[j]
    return out


def projected_discrete_gradient(
    f_n: FloatArray,
    f_1: FloatArray,
    grad_mid: FloatArray,
    q_n: FloatArray,
    q_1: FloatArray,
    dim: int,
    rtol: float = RIGID_RTOL,
) -> FloatArray:
    r"""Projected Gonzalez discrete gradients of ``r`` invariant functions per pair.

    Args:
        f_n: Function values at q_n. *Shape:* ``(n_pairs, r)``.
        f_1: Function values at q_{n+1}. *Shape:* ``(n_pairs, r)``.
        grad_mid: Exact gradients at the midpoint. *Shape:* ``(n_pairs, r, c)``, ``c = k dim``.
        q_n: Pair coordinates at t_n (node-major). *Shape:* ``(n_pairs, c)``.
        q_1: Pair coordinates at t_{n+1}. *Shape:* ``(n_pairs, c)``.
        dim: 2 or 3.
        rtol: Threshold of the rigid-motion fallback.

    Returns:
        The discrete gradients. *Shape:* ``(n_pairs, r, c)``.
    """
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim}")
    g = np.ascontiguousarray(grad_mid, dtype=np.float64)
    n_p, r, c = g.shape
    fn = np.ascontiguousarray(f_n, dtype=np.float64).reshape(n_p, r)
    f1 = np.ascontiguousarray(f_1, dtype=np.float64).reshape(n_p, r)
    qn = np.ascontiguousarray(q_n, dtype=np.float64).reshape(n_p, c)
    q1 = np.ascontiguousarray(q_1, dtype=np.float64).reshape(n_p, c)
    if c % dim:
        raise ValueError(f"the pair coordinates ({c}) are not a multiple of dim = {dim}")
    out: FloatArray = _projected(fn, f1, g, qn, q1, int(dim), float(rtol))
    return out


def force_rows(
    mode: ForceMode,
    q_n: FloatArray,
    q_1: FloatArray,
    values: Callable[[FloatArray], FloatArray],
    gradients: Callable[[FloatArray], FloatArray],
    dim: int,
    end_values: tuple[FloatArray, FloatArray] | None = None,
) -> FloatArray:
    """Per-pair force directions of a contact block in one of the three force modes.

    The projected discrete gradient (energy-momentum), the gradient at the midpoint, or the
    gradient at q_{n+1}.

    Args:
        mode: Force mode of the scheme.
        q_n: Pair coordinates at t_n. *Shape:* ``(n_pairs, c)``.
        q_1: Pair coordinates at t_{n+1}. *Shape:* ``(n_pairs, c)``.
        values: Pair coordinates -> the pairs' ``r`` function values, *shape* ``(n_pairs, r)``.
        gradients: Pair coordinates -> their exact gradients, *shape* ``(n_pairs, r, c)``.
        dim: 2 or 3.
        end_values: The values at q_n and q_1 where the caller has them already (then
            ``values`` is not called), each *shape* ``(n_pairs, r)``.

    Returns:
        *Shape:* ``(n_pairs, r, c)``.
    """
    if mode is ForceMode.DISCRETE_GRADIENT:
        grad = gradients(0.5 * (q_n + q_1))
        f_n, f_1 = end_values if end_values is not None else (values(q_n), values(q_1))
        return projected_discrete_gradient(f_n, f_1, grad, q_n, q_1, dim)
    if mode is ForceMode.MIDPOINT:
        return gradients(0.5 * (q_n + q_1))
    return gradients(q_1)


def net_force_and_torque_3d(z: FloatArray, forces: FloatArray) -> tuple[FloatArray, FloatArray]:
    r"""Net force :math:`\sum_a f_a` and torque :math:`\sum_a z_a\times f_a` of nodal forces.

    Args:
        z: Node positions. *Shape:* ``(3 k,)`` or ``(k, 3)``.
        forces: Nodal forces, same layout.

    Returns:
        ``(F, T)``, each *shape* ``(3,)``.
    """
    zz = np.asarray(z, dtype=np.float64).reshape(-1, 3)
    ff = np.asarray(forces, dtype=np.float64).reshape(-1, 3)
    if zz.shape != ff.shape:
        raise ValueError("z and forces must have the same shape")
    return ff.sum(axis=0), np.cross(zz, ff).sum(axis=0)


__all__ = ["RIGID_RTOL", "force_rows", "net_force_and_torque_3d", "projected_discrete_gradient"]
