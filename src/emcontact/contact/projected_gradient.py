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


@numba.njit(cache=True, inline="always")
def _dot(a, b, n):  # type: ignore[no-untyped-def]
    """sum_i a_i b_i in index order (as ``np.sum(a * b)``, without the temporary)."""
    acc = 0.0
    for i in range(n):
        acc += a[i] * b[i]
    return acc


@numba.njit(cache=True, inline="always")
def _remove(v, basis, rank, n):  # type: ignore[no-untyped-def]
    """One Gram-Schmidt pass in place: v <- v - sum_b (basis_b . v) basis_b."""
    for b in range(rank):
        coef = _dot(basis[b], v, n)
        for i in range(n):
            v[i] -= coef * basis[b, i]


@numba.njit(cache=True)
def _rigid_basis(z, dim, fields, basis):  # type: ignore[no-untyped-def]
    """Orthonormal basis (rows of ``basis``) of the rigid fields at z; returns its rank.

    *Shapes:* z ``(c,)`` (k nodes x dim, node-major); ``fields`` and ``basis`` are scratch of
    shape ``(dim + n_rot, c)``, n_rot = 3 in 3D and 1 in 2D, overwritten.
    """
    c = z.shape[0]
    k = c // dim
    nf = fields.shape[0]
    fields[:, :] = 0.0
    zb0 = 0.0
    zb1 = 0.0
    zb2 = 0.0
    for a in range(k):
        zb0 += z[a * dim] / k
        zb1 += z[a * dim + 1] / k
        if dim == 3:
            zb2 += z[a * dim + 2] / k
    for i in range(dim):
        for a in range(k):
            fields[i, a * dim + i] = 1.0
    for a in range(k):
        r0 = z[a * dim] - zb0
        r1 = z[a * dim + 1] - zb1
        if dim == 2:
            fields[2, a * 2] = -r1
            fields[2, a * 2 + 1] = r0
        else:
            r2 = z[a * dim + 2] - zb2
            # e_i x r for i = x, y, z
            fields[3, a * 3 + 1] = -r2
            fields[3, a * 3 + 2] = r1
            fields[4, a * 3 + 0] = r2
            fields[4, a * 3 + 2] = -r0
            fields[5, a * 3 + 0] = -r1
            fields[5, a * 3 + 1] = r0
    rank = 0
    for f in range(nf):
        v = fields[f]  # orthogonalised in place (Gram-Schmidt with re-orthogonalisation)
        n0 = np.sqrt(_dot(v, v, c))
        for _ in range(2):
            _remove(v, basis, rank, c)
        nv = np.sqrt(_dot(v, v, c))
        if nv > 1e-10 * n0 and nv > 0.0:
            for i in range(c):
                basis[rank, i] = v[i] / nv
            rank += 1
    return rank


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
    nf = dim + (3 if dim == 3 else 1)
    out = grad_mid.copy()
    for p in numba.prange(n_p):
        if not _contributes(f_n[p], f_1[p], grad_mid[p]):
            continue  # beta = 0: the discrete gradient is the (zero) midpoint gradient
        # scratch of this pair: dq, z, w and the rigid fields and their basis
        work = np.empty((3, c))
        dq = work[0]
        z = work[1]
        w = work[2]
        dd = 0.0
        for j in range(c):
            dq[j] = q_1[p, j] - q_n[p, j]
            dd += dq[j] * dq[j]
        if dd == 0.0:
            continue
        for j in range(c):
            z[j] = 0.5 * (q_n[p, j] + q_1[p, j])
        fields = np.empty((nf, c))
        basis = np.empty((nf, c))
        rank = _rigid_basis(z, dim, fields, basis)
        w[:] = dq
        for _ in range(2):
            _remove(w, basis, rank, c)
        wd = _dot(w, dq, c)
        if _dot(w, w, c) <= rtol * dd or wd <= 0.0:
            continue
        for a in range(r):
            beta = (f_1[p, a] - f_n[p, a] - _dot(grad_mid[p, a], dq, c)) / wd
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
