r"""3D node-to-segment (NTS) pair kernels: a slave node against a bilinear quad master face.

A pair is a slave node :math:`x_s` and a master face :math:`x_1 \dots x_4`, outward oriented
(counter-clockwise seen from outside the master body, so :math:`(x_2 - x_1)\times(x_4 - x_1)`
points out of it). Pair coordinates are :math:`[x_s, x_1, \dots, x_4]` flattened node-major:
*shape* ``(n_pairs, 15)``.

**Face.** :math:`x(\xi, \eta) = \sum_i N_i(\xi, \eta)\, x_i` with
:math:`N_i = \tfrac14(1 + \xi_i\xi)(1 + \eta_i\eta)` and the corners
:math:`(\xi_i, \eta_i) = (-1, -1), (1, -1), (1, 1), (-1, 1)`; tangents :math:`x_\xi, x_\eta`,
the twist :math:`x_{\xi\eta}` (:math:`x_{\xi\xi} = x_{\eta\eta} = 0`) and the outward unit
normal :math:`n = x_\xi\times x_\eta / |x_\xi\times x_\eta|`.

**Closest-point projection.** :math:`(\xi^*, \eta^*)` solves, with :math:`d = x_s - x(\xi, \eta)`,

.. math:: F(\xi, \eta) = \begin{pmatrix} d\cdot x_\xi \\ d\cdot x_\eta \end{pmatrix} = 0,
    \qquad
    M = -\frac{\partial F}{\partial(\xi, \eta)} =
    \begin{pmatrix} x_\xi\cdot x_\xi & x_\xi\cdot x_\eta - d\cdot x_{\xi\eta} \\
    x_\xi\cdot x_\eta - d\cdot x_{\xi\eta} & x_\eta\cdot x_\eta \end{pmatrix},

by Newton, :math:`(\xi, \eta) \leftarrow (\xi, \eta) + t M^{-1}F`, from the centre
:math:`(0, 0)`, on the bilinear surface extended beyond the face. :math:`M` is the Hessian of
:math:`\tfrac12|d|^2`; far from a minimum (a strongly warped face, a node far on its concave
side) it may be indefinite, and is then shifted, :math:`M + \mu I`, until its smallest
eigenvalue is :data:`MIN_CURVATURE` of its trace; steps longer than :data:`MAX_STEP` are
shortened and :math:`t` backtracks (Armijo) on :math:`\tfrac12|d|^2`, so the iteration finds a
(local) minimum of the distance, not a saddle. It stops when a plain, full Newton step is below
:data:`PROJECTION_TOL` :math:`(1 + \max(|\xi|, |\eta|))` and then takes
:data:`EXTRA_ITERATIONS` more plain Newton steps, so that the real part sits at round-off and the
imaginary part of a complex-step evaluation has converged as well (Newton's map has zero
derivative at the root).

**Gap.** :math:`g = (x_s - x(\xi^*))\cdot n(\xi^*)`, positive when the slave node lies outside
the master body. At the projection :math:`d \parallel n`, so :math:`g = \pm|d|`, and the gap is
invariant under rigid motions of the five nodes (the iterates are equivariant). Its gradient is

.. math:: \frac{\partial g}{\partial x_s} = n, \qquad
    \frac{\partial g}{\partial x_i} = -N_i(\xi^*)\, n,

since :math:`d\cdot\partial n = 0` (:math:`d \parallel n`, :math:`|n| = 1`) and
:math:`n\cdot x_\xi = n\cdot x_\eta = 0`.

**Derivatives.** All branch decisions (convergence, shifts, step shortening, line search,
failure tests) use real parts, every factor they produce is real, and the arithmetic is analytic
otherwise, so the kernel runs on complex coordinates
:math:`q + i h e_j` (:math:`h` = :data:`COMPLEX_STEP`):

* :func:`nts_gap_gradient_3d`: :math:`\partial g/\partial q_j = \operatorname{Im} g(q + i h
  e_j)/h`, exact to round-off;
* :func:`nts_gap_hessian_3d`: the complex step of the closed-form gradient above (evaluated with
  the complex projection), which is the exact Hessian to round-off, at the cost of 15 complex
  projections per pair; it is symmetrised.

A projection that does not converge in :data:`MAX_ITERATIONS` (or meets a singular :math:`M`
or a degenerate face) raises :class:`ProjectionError` in the raising entry points;
:func:`nts_evaluate_3d` reports it per pair instead.
"""

from __future__ import annotations

import numba
import numpy as np

from emcontact._typing import BoolArray, FloatArray, IntArray

COMPLEX_STEP = 1e-30
"""Imaginary step of the complex-step derivatives."""

PROJECTION_TOL = 1e-12
"""Newton stops when its step in (xi, eta) is below this times (1 + max(|xi|, |eta|))."""

EXTRA_ITERATIONS = 2
"""Newton steps taken after the stopping test passes (round-off; complex part)."""

MAX_ITERATIONS = 60
"""Newton steps allowed before the projection counts as failed."""

MAX_STEP = 1.0
"""Longest Newton step in (xi, eta) (longer ones are shortened, by a real factor)."""

MIN_CURVATURE = 1e-3
"""Smallest eigenvalue of the Newton matrix, relative to its trace, below which the matrix is
shifted up to it (modified Newton, away from a minimum of the distance), unless the plain
Newton step is already tiny."""

XI_LIMIT = 1e3
"""Iterates beyond this |xi| or |eta| count as diverged."""

STATUS_OK = 0
"""The projection converged."""
STATUS_NOT_CONVERGED = 1
"""Newton did not converge (or diverged beyond :data:`XI_LIMIT`)."""
STATUS_SINGULAR = 2
"""Singular Newton matrix, or a degenerate face (zero normal) at the projection."""

_XI = np.array([-1.0, 1.0, 1.0, -1.0])
_ETA = np.array([-1.0, -1.0, 1.0, 1.0])


@numba.njit(cache=True)
def _surface(x, xi, eta, p, a, b, c):  # type: ignore[no-untyped-def]
    """Point p, tangents a = x_xi, b = x_eta, twist c = x_xieta of the face x[1:5] at (xi, eta)."""
    for k in range(3):
        p[k] = 0.0 * xi
        a[k] = 0.0 * xi
        b[k] = 0.0 * xi
        c[k] = 0.0 * xi
    for i in range(4):
        n = 0.25 * (1.0 + _XI[i] * xi) * (1.0 + _ETA[i] * eta)
        dxi = 0.25 * _XI[i] * (1.0 + _ETA[i] * eta)
        deta = 0.25 * _ETA[i] * (1.0 + _XI[i] * xi)
        dxe = 0.25 * _XI[i] * _ETA[i]
        for k in range(3):
            p[k] += n * x[i + 1, k]
            a[k] += dxi * x[i + 1, k]
            b[k] += deta * x[i + 1, k]
            c[k] += dxe * x[i + 1, k]


@numba.njit(cache=True)
def _half_distance2(x, xi, eta, p, a, b, c):  # type: ignore[no-untyped-def]
    """Real part of |x_s - x(xi, eta)|^2 / 2 (the line-search merit)."""
    _surface(x, xi, eta, p, a, b, c)
    f = 0.0
    for k in range(3):
        d = (x[0, k] - p[k]).real
        f += 0.5 * d * d
    return f


@numba.njit(cache=True)
def _project(x, sol):  # type: ignore[no-untyped-def]
    """Closest point (xi, eta) of x[0] on the face x[1:5] into sol; returns a status."""
    p = np.zeros_like(x[0])
    a = np.zeros_like(x[0])
    b = np.zeros_like(x[0])
    c = np.zeros_like(x[0])
    xi = 0.0 * x[0, 0]
    eta = 0.0 * x[0, 0]
    extra = -1
    for _ in range(MAX_ITERATIONS):
        _surface(x, xi, eta, p, a, b, c)
        f0 = 0.0 * xi
        f1 = 0.0 * xi
        m00 = 0.0 * xi
        m11 = 0.0 * xi
        m01 = 0.0 * xi
        merit = 0.0
        for k in range(3):
            d = x[0, k] - p[k]
            merit += 0.5 * d.real * d.real
            f0 += d * a[k]
            f1 += d * b[k]
            m00 += a[k] * a[k]
            m11 += b[k] * b[k]
            m01 += a[k] * b[k] - d * c[k]
        # the Newton matrix is the Hessian of |d|^2 / 2; away from a minimum it may be
        # indefinite: shift it (by a real amount) until it is safely positive definite
        tr = m00.real + m11.real
        if not (tr > 0.0):
            return STATUS_SINGULAR
        half_gap = 0.5 * np.sqrt((m00.real - m11.real) ** 2 + 4.0 * m01.real * m01.real)
        low = 0.5 * tr - half_gap
        shift = 0.0
        size = np.inf
        dxi = 0.0 * xi
        deta = 0.0 * xi
        if low > 0.0:  # the plain Newton step
            det = m00 * m11 - m01 * m01
            dxi = (m11 * f0 - m01 * f1) / det
            deta = (m00 * f1 - m01 * f0) / det
            size = max(abs(dxi.real), abs(deta.real))
        if low < MIN_CURVATURE * tr and not (size < 1e-6):
            shift = MIN_CURVATURE * tr - low
            s00 = m00 + shift
            s11 = m11 + shift
            det = s00 * s11 - m01 * m01
            dxi = (s11 * f0 - m01 * f1) / det
            deta = (s00 * f1 - m01 * f0) / det
            size = max(abs(dxi.real), abs(deta.real))
        if not (size < np.inf):
            return STATUS_SINGULAR
        if size > MAX_STEP:
            dxi = dxi * (MAX_STEP / size)
            deta = deta * (MAX_STEP / size)
            size = MAX_STEP
        # backtracking on |d|^2 / 2 (Armijo), except for round-off-sized Newton steps
        t = 1.0
        if extra < 0 and (shift > 0.0 or size > 1e-6):
            slope = (f0 * dxi + f1 * deta).real  # = -grad(merit) . step > 0
            for _ls in range(40):
                trial = _half_distance2(x, xi + t * dxi, eta + t * deta, p, a, b, c)
                if trial <= merit - 1e-4 * t * slope:
                    break
                t *= 0.5
        xi = xi + t * dxi
        eta = eta + t * deta
        if max(abs(xi.real), abs(eta.real)) > XI_LIMIT:
            return STATUS_NOT_CONVERGED
        if extra >= 0:
            extra += 1
        elif (
            shift == 0.0
            and t == 1.0
            and size <= PROJECTION_TOL * (1.0 + max(abs(xi.real), abs(eta.real)))
        ):
            extra = 0
        if extra == EXTRA_ITERATIONS:
            sol[0] = xi
            sol[1] = eta
            return STATUS_OK
    return STATUS_NOT_CONVERGED


@numba.njit(cache=True)
def _gap(x, sol, nrm):  # type: ignore[no-untyped-def]
    """Project, then return (status, g); sol gets (xi, eta), nrm the unit outward normal."""
    st = _project(x, sol)
    g = 0.0 * x[0, 0]
    if st != STATUS_OK:
        return st, g
    p = np.zeros_like(x[0])
    a = np.zeros_like(x[0])
    b = np.zeros_like(x[0])
    c = np.zeros_like(x[0])
    _surface(x, sol[0], sol[1], p, a, b, c)
    nrm[0] = a[1] * b[2] - a[2] * b[1]
    nrm[1] = a[2] * b[0] - a[0] * b[2]
    nrm[2] = a[0] * b[1] - a[1] * b[0]
    nn = nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]
    if not (nn.real > 0.0):
        return STATUS_SINGULAR, g
    inv = 1.0 / np.sqrt(nn)
    for k in range(3):
        nrm[k] = nrm[k] * inv
        g += (x[0, k] - p[k]) * nrm[k]
    return STATUS_OK, g


@numba.njit(cache=True, parallel=True)
def _evaluate(local):  # type: ignore[no-untyped-def]
    n_p = local.shape[0]
    g = np.full(n_p, np.nan)
    xi = np.full((n_p, 2), np.nan)
    nrm = np.full((n_p, 3), np.nan)
    status = np.zeros(n_p, dtype=np.int64)
    for p in numba.prange(n_p):
        sol = np.zeros(2)
        nv = np.zeros(3)
        st, gp = _gap(local[p].reshape(5, 3), sol, nv)
        status[p] = st
        if st == STATUS_OK:
            g[p] = gp
            xi[p, 0] = sol[0]
            xi[p, 1] = sol[1]
            for k in range(3):
                nrm[p, k] = nv[k]
    return g, xi, nrm, status


@numba.njit(cache=True, parallel=True)
def _gradient(local):  # type: ignore[no-untyped-def]
    n_p = local.shape[0]
    out = np.zeros((n_p, 15))
    status = np.zeros(n_p, dtype=np.int64)
    for p in numba.prange(n_p):
        x = np.empty((5, 3), dtype=np.complex128)
        sol = np.zeros(2, dtype=np.complex128)
        nv = np.zeros(3, dtype=np.complex128)
        for j in range(15):
            for k in range(15):
                x[k // 3, k % 3] = local[p, k]
            x[j // 3, j % 3] += 1j * COMPLEX_STEP
            st, g = _gap(x, sol, nv)
            if st != STATUS_OK:
                status[p] = st
                break
            out[p, j] = g.imag / COMPLEX_STEP
    return out, status


@numba.njit(cache=True, parallel=True)
def _hessian(local, lam):  # type: ignore[no-untyped-def]
    """Hessians lam d(grad g)/dq: complex step of grad g = [n, -N_1 n, ..., -N_4 n]."""
    n_p = local.shape[0]
    out = np.zeros((n_p, 15, 15))
    status = np.zeros(n_p, dtype=np.int64)
    for p in numba.prange(n_p):
        if lam[p] == 0.0:
            continue
        x = np.empty((5, 3), dtype=np.complex128)
        sol = np.zeros(2, dtype=np.complex128)
        nv = np.zeros(3, dtype=np.complex128)
        for j in range(15):
            for k in range(15):
                x[k // 3, k % 3] = local[p, k]
            x[j // 3, j % 3] += 1j * COMPLEX_STEP
            st, _ = _gap(x, sol, nv)
            if st != STATUS_OK:
                status[p] = st
                break
            for k in range(3):
                out[p, k, j] = lam[p] * nv[k].imag / COMPLEX_STEP
            for i in range(4):
                ni = 0.25 * (1.0 + _XI[i] * sol[0]) * (1.0 + _ETA[i] * sol[1])
                for k in range(3):
                    out[p, 3 + 3 * i + k, j] = -lam[p] * (ni * nv[k]).imag / COMPLEX_STEP
    return out, status


class ProjectionError(ValueError):
    """Pairs whose closest-point projection failed (no convergence, or a degenerate face)."""

    def __init__(self, pairs: IntArray, status: IntArray) -> None:
        self.pairs = pairs
        self.status = status
        super().__init__(
            f"the closest-point projection failed for {pairs.size} pair(s) "
            f"(first: pair {int(pairs[0])}, status {int(status[0])})"
        )


def _as_pairs(local: FloatArray) -> FloatArray:
    arr = np.ascontiguousarray(local, dtype=np.float64)
    if arr.ndim == 1 and arr.shape[0] == 15:
        arr = arr.reshape(1, 15)
    if arr.ndim != 2 or arr.shape[1] != 15:
        raise ValueError(f"pair coordinates must have shape (n_pairs, 15), got {np.shape(local)}")
    return arr


def _check(status: IntArray) -> None:
    bad = np.flatnonzero(status != STATUS_OK)
    if bad.size:
        raise ProjectionError(bad, status[bad])


def nts_evaluate_3d(local: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, BoolArray]:
    r"""Gap, projection and normal of each pair, without raising on failed projections.

    Args:
        local: Pair coordinates :math:`[x_s, x_1, \dots, x_4]`. *Shape:* ``(n_pairs, 15)``.

    Returns:
        ``(g, xi, n, ok)``: gaps (*shape* ``(n_pairs,)``), convective coordinates
        :math:`(\xi^*, \eta^*)` (*shape* ``(n_pairs, 2)``), unit outward master normals at the
        projection (*shape* ``(n_pairs, 3)``), all NaN where the projection failed, and whether
        it converged (*shape* ``(n_pairs,)``).
    """
    g, xi, nrm, status = _evaluate(_as_pairs(local))
    ok: BoolArray = status == STATUS_OK
    return g, xi, nrm, ok


def nts_gap_3d(local: FloatArray) -> FloatArray:
    r"""Normal gaps :math:`g = (x_s - x(\xi^*))\cdot n(\xi^*)`, positive when separated.

    Args:
        local: Pair coordinates. *Shape:* ``(n_pairs, 15)``.

    Returns:
        *Shape:* ``(n_pairs,)``.

    Raises:
        ProjectionError: Where the projection does not converge.
    """
    g, _, _, status = _evaluate(_as_pairs(local))
    _check(status)
    out: FloatArray = g
    return out


def nts_projection_3d(local: FloatArray) -> FloatArray:
    r"""Convective coordinates :math:`(\xi^*, \eta^*)` of the closest point on the (extended) face.

    Args:
        local: Pair coordinates. *Shape:* ``(n_pairs, 15)``.

    Returns:
        *Shape:* ``(n_pairs, 2)``; the face itself is :math:`[-1, 1]^2`.

    Raises:
        ProjectionError: Where the projection does not converge.
    """
    _, xi, _, status = _evaluate(_as_pairs(local))
    _check(status)
    out: FloatArray = xi
    return out


def nts_gap_gradient_3d(local: FloatArray) -> FloatArray:
    r"""Exact gradients :math:`\partial g/\partial q` (complex step through the projection).

    Args:
        local: Pair coordinates. *Shape:* ``(n_pairs, 15)``.

    Returns:
        *Shape:* ``(n_pairs, 15)``; equal to :math:`[n, -N_1 n, \dots, -N_4 n]` to round-off.

    Raises:
        ProjectionError: Where the projection does not converge.
    """
    out, status = _gradient(_as_pairs(local))
    _check(status)
    result: FloatArray = out
    return result


def nts_gap_hessian_3d(local: FloatArray, lam: FloatArray) -> FloatArray:
    r"""Second derivatives :math:`\lambda\,\nabla^2 g` of each pair (Newton matrices).

    The complex step of the closed-form gradient :math:`[n, -N_1 n, \dots, -N_4 n]`, with
    :math:`n` and :math:`N_i` at the complex projection: exact to round-off (including the
    motion of the projection point and the rotation of the normal), then symmetrised. Pairs
    with :math:`\lambda = 0` get zeros without being evaluated.

    Args:
        local: Pair coordinates. *Shape:* ``(n_pairs, 15)``.
        lam: Multiplier of each pair. *Shape:* ``(n_pairs,)``.

    Returns:
        *Shape:* ``(n_pairs, 15, 15)``.

    Raises:
        ProjectionError: Where the projection does not converge.
    """
    x = _as_pairs(local)
    lp = np.ascontiguousarray(lam, dtype=np.float64).reshape(x.shape[0])
    out, status = _hessian(x, lp)
    _check(status)
    result: FloatArray = 0.5 * (out + out.transpose(0, 2, 1))
    return result


__all__ = [
    "COMPLEX_STEP",
    "EXTRA_ITERATIONS",
    "MAX_ITERATIONS",
    "PROJECTION_TOL",
    "ProjectionError",
    "nts_evaluate_3d",
    "nts_gap_3d",
    "nts_gap_gradient_3d",
    "nts_gap_hessian_3d",
    "nts_projection_3d",
]
