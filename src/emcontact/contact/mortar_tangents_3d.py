r"""Exact first derivatives of one 3D mortar pair by forward-mode differentiation.

The weighted gaps of a pair (:mod:`emcontact.contact.mortar_segments_3d`) depend on the 24
pair coordinates :math:`q` through the *plane data* of the nonmortar frame: the in-plane
coordinates :math:`s_i, m_i \in \mathbb{R}^2` and the heights :math:`h_{s,i}, h_{m,i}` of the
four nonmortar and four mortar nodes. The heights enter linearly,

.. math::

    \tilde g_A = \sum_i M_{Ai}\, h_{m,i} - \sum_i D_{Ai}\, h_{s,i},

with the mortar integrals :math:`D, M` of the same quadrature, so
:math:`\partial\tilde g_A/\partial h_{m,i} = M_{Ai}` and
:math:`\partial\tilde g_A/\partial h_{s,i} = -D_{Ai}`. The in-plane dependence is carried
through the clip, the fan triangulation and the back-projections in forward mode, with one
tangent per in-plane coordinate (16 of them, :data:`N_PLANE`):

* a clip vertex that is a polygon corner carries that corner's unit tangent; an edge
  intersection :math:`p + t (c - p)` with :math:`t = d_p / (d_p - d_c)` (the signed distances of
  the edge's end points to the clip line) carries
  :math:`\dot p + \dot t (c - p) + t(\dot c - \dot p)`, with
  :math:`\dot t = (d_p \dot d_c - \dot d_p d_c)/(d_p - d_c)^2`;
* a back-projection :math:`\sum_i N_i(\xi) s_i = p` carries, by the implicit function theorem,
  :math:`J\dot\xi = \dot p - \sum_i N_i(\xi)\,\dot s_i` with :math:`J = \partial(\sum_i N_i s_i)
  / \partial\xi`;
* the fan triangle areas, the Gauss points, the shape functions and the gap follow by the
  product rule.

A pair whose mortar face is steep carries its facing weight :math:`\omega`
(:func:`~emcontact.contact.mortar_segments_3d.facing_weight`), whose gradient comes from the
complex step of the weight alone: :math:`\nabla(\omega\tilde g_A) = \omega\nabla\tilde g_A +
\tilde g_A\nabla\omega`.

The chain rule to the pair coordinates uses :math:`\partial(s, m, h_s, h_m)/\partial q`: for the
mortar nodes it is the frame :math:`(t_1, t_2, n_0)` itself; for the nonmortar nodes, which
move the frame, it is the analytic derivative of the frame and the projection
(:func:`plane_jacobian`), tested against the complex step of the projection alone
(:func:`plane_jacobian_complex_step`, :data:`PLANE_STEP`).

Every branch decision (facing, convexity, the clipper's inside tests, the sliver drop, Newton
stopping) is made on the real values with the arithmetic of the value kernel, so the values
computed alongside equal those of :func:`~emcontact.contact.mortar_segments_3d.segment_pair` bit
for bit and the derivatives are those of the segmentation topology of :math:`q`. The complex-step
gradient of the whole segmentation
(:func:`~emcontact.contact.mortar_gap_3d.mortar_weighted_gap_gradient_3d_complex_step`) is the
reference these derivatives are tested against.
"""

from __future__ import annotations

import numba
import numpy as np

from emcontact.contact.mortar_segments_3d import (
    _ETA,
    _XI,
    CLIP_TOL,
    MAX_POLY,
    STATUS_NO_INVERSE,
    STATUS_OK,
    TRI_RULE,
    _cross2,
    clear_pair,
    clip_pair,
    complex_perturbed,
    facing_cosine,
    facing_weight,
    fan_centre,
    fan_triangle,
    gauss_point,
    pair_frame,
    prepare_pair,
    project_pair,
    scale_pair,
)

N_PLANE = 16
"""In-plane coordinates carried as tangents: :math:`s_{i,k}` at ``2 i + k`` and
:math:`m_{i,k}` at ``8 + 2 i + k``."""

PLANE_STEP = 1e-170
"""Imaginary step of the complex-step derivative of the projection (its square underflows)."""

# d d1/d x_a, d d2/d x_a and d e/d x_a of the frame's diagonals d1 = x_2 - x_0, d2 = x_3 - x_1
# and axis e = (x_1 - x_0) + (x_2 - x_3) (plane_jacobian)
_SIGN_D1 = np.array([-1.0, 0.0, 1.0, 0.0])
_SIGN_D2 = np.array([0.0, -1.0, 0.0, 1.0])
_SIGN_E = np.array([-1.0, 1.0, 1.0, -1.0])


@numba.njit(cache=True, inline="always")
def _distance_tangent(dclip, k, k1, ex, ey, rx, ry, dpts, i, out):  # type: ignore[no-untyped-def]
    """Tangent of the signed distance ``cross(e, r)`` of ``pts[i]`` to the clip line.

    e = clip[k1] - clip[k] and r = pts[i] - clip[k]; ``rx, ry`` are the values of r.
    """
    for j in range(out.shape[0]):
        dex = dclip[k1, 0, j] - dclip[k, 0, j]
        dey = dclip[k1, 1, j] - dclip[k, 1, j]
        drx = dpts[i, 0, j] - dclip[k, 0, j]
        dry = dpts[i, 1, j] - dclip[k, 1, j]
        out[j] = dex * ry + ex * dry - dey * rx - ey * drx


@numba.njit(cache=True, inline="always")
def _crossing(work, dwork, i_p, i_c, dp, dc, tp, tc, out, dout, n):  # type: ignore[no-untyped-def]
    """Write the clip-line crossing of the edge (work[i_p], work[i_c]) and its tangent at n.

    ``dp``, ``dc``: signed distances of the end points to the clip line; ``tp``, ``tc``: their
    tangents. The values use the arithmetic of :func:`~emcontact.contact.mortar_segments_3d._clip`.
    """
    px = work[i_p, 0]
    py = work[i_p, 1]
    cx = work[i_c, 0]
    cy = work[i_c, 1]
    t = dp / (dp - dc)
    out[n, 0] = px + t * (cx - px)
    out[n, 1] = py + t * (cy - py)
    den = (dp - dc) * (dp - dc)
    for j in range(tp.shape[0]):
        dt = (dp * tc[j] - tp[j] * dc) / den
        d0 = dwork[i_p, 0, j]
        d1 = dwork[i_p, 1, j]
        dout[n, 0, j] = d0 + dt * (cx - px) + t * (dwork[i_c, 0, j] - d0)
        dout[n, 1, j] = d1 + dt * (cy - py) + t * (dwork[i_c, 1, j] - d1)


@numba.njit(cache=True, inline="always")
def _copy_vertices(src, dsrc, n, dst, ddst):  # type: ignore[no-untyped-def]
    """Copy the first n vertices (n x 2) and their tangents (n x 2 x N)."""
    for i in range(n):
        for k in range(2):
            dst[i, k] = src[i, k]
            for j in range(dsrc.shape[2]):
                ddst[i, k, j] = dsrc[i, k, j]


@numba.njit(cache=True)
def _clip_tangent(subject, dsub, n_sub, clip, dclip, work, dwork, out, dout):  # type: ignore[no-untyped-def]
    """The clipper of the value kernel (same decisions, same arithmetic) with tangents.

    *Shapes:* subject ``(n_sub, 2)`` with tangents dsub ``(n_sub, 2, N)``; clip ``(4, 2)`` with
    dclip ``(4, 2, N)``; work, out ``(MAX_POLY, 2)``; dwork, dout ``(MAX_POLY, 2, N)``.
    Returns the vertex count written into ``out`` and ``dout`` (-1: overflow, not expected).
    """
    n_t = dsub.shape[2]
    tp = np.empty(n_t)
    tc = np.empty(n_t)
    n_in = n_sub
    _copy_vertices(subject, dsub, n_sub, out, dout)
    for k in range(4):
        if n_in == 0:
            return 0
        _copy_vertices(out, dout, n_in, work, dwork)
        k1 = (k + 1) % 4
        ax = clip[k, 0]
        ay = clip[k, 1]
        ex = clip[k1, 0] - ax
        ey = clip[k1, 1] - ay
        band = CLIP_TOL * (ex * ex + ey * ey)
        n_out = 0
        i_p = n_in - 1
        rx = work[i_p, 0] - ax
        ry = work[i_p, 1] - ay
        dp = _cross2(ex, ey, rx, ry)
        _distance_tangent(dclip, k, k1, ex, ey, rx, ry, dwork, i_p, tp)
        for i in range(n_in):
            cx = work[i, 0]
            cy = work[i, 1]
            dc = _cross2(ex, ey, cx - ax, cy - ay)
            _distance_tangent(dclip, k, k1, ex, ey, cx - ax, cy - ay, dwork, i, tc)
            if dc >= -band:  # cur in or on
                if dp < -band and dc > band:  # out -> in: enter
                    _crossing(work, dwork, i_p, i, dp, dc, tp, tc, out, dout, n_out)
                    n_out += 1
                out[n_out, 0] = cx
                out[n_out, 1] = cy
                for d in range(2):
                    for j in range(n_t):
                        dout[n_out, d, j] = dwork[i, d, j]
                n_out += 1
            elif dp > band:  # in -> out: leave
                _crossing(work, dwork, i_p, i, dp, dc, tp, tc, out, dout, n_out)
                n_out += 1
            i_p = i
            dp = dc
            for j in range(n_t):
                tp[j] = tc[j]
            if n_out > MAX_POLY - 2:
                return -1
        n_in = n_out
    return n_in


@numba.njit(cache=True, inline="always")
def _xi_tangent(pts, xi, eta, dpx, dpy, offset, out):  # type: ignore[no-untyped-def]
    """Tangent of the back-projection sum_i N_i(xi) pts[i] = p (implicit function theorem).

    ``pts`` carries the unit tangents of the in-plane coordinates ``offset + 2 i + k``.
    *Shapes:* dpx, dpy ``(N,)``; out ``(2, N)``.
    """
    a00 = 0.0
    a01 = 0.0
    a10 = 0.0
    a11 = 0.0
    for i in range(4):
        dxi = 0.25 * _XI[i] * (1.0 + _ETA[i] * eta)
        deta = 0.25 * _ETA[i] * (1.0 + _XI[i] * xi)
        a00 += dxi * pts[i, 0]
        a01 += deta * pts[i, 0]
        a10 += dxi * pts[i, 1]
        a11 += deta * pts[i, 1]
    inv = 1.0 / (a00 * a11 - a01 * a10)
    # right-hand side (dpx, dpy) minus N_i at the point's own coordinates (no temporaries)
    for j in range(dpx.shape[0]):
        out[0, j] = (a11 * dpx[j] - a01 * dpy[j]) * inv
        out[1, j] = (a00 * dpy[j] - a10 * dpx[j]) * inv
    for i in range(4):
        n = 0.25 * (1.0 + _XI[i] * xi) * (1.0 + _ETA[i] * eta)
        j0 = offset + 2 * i  # the x coordinate of point i: r0 = dpx - n there
        rx = dpx[j0] - n
        out[0, j0] = (a11 * rx - a01 * dpy[j0]) * inv
        out[1, j0] = (a00 * dpy[j0] - a10 * rx) * inv
        j1 = j0 + 1  # its y coordinate: r1 = dpy - n there
        ry = dpy[j1] - n
        out[0, j1] = (a11 * dpx[j1] - a01 * ry) * inv
        out[1, j1] = (a00 * ry - a10 * dpx[j1]) * inv


@numba.njit(cache=True, inline="always")
def _shape_tangent(xi, eta, dxi, out):  # type: ignore[no-untyped-def]
    """Tangents of the four bilinear shape functions at (xi, eta).

    *Shapes:* dxi ``(2, N)`` (the tangents of xi and eta), out ``(4, N)``.
    """
    for i in range(4):
        gx = 0.25 * _XI[i] * (1.0 + _ETA[i] * eta)
        ge = 0.25 * _ETA[i] * (1.0 + _XI[i] * xi)
        for j in range(dxi.shape[1]):
            out[i, j] = gx * dxi[0, j] + ge * dxi[1, j]


@numba.njit(cache=True, inline="always")
def _cross_into(a0, a1, a2, b0, b1, b2, out):  # type: ignore[no-untyped-def]
    out[0] = a1 * b2 - a2 * b1
    out[1] = a2 * b0 - a0 * b2
    out[2] = a0 * b1 - a1 * b0


@numba.njit(cache=True, inline="always")
def _mortar_columns(xy, jac):  # type: ignore[no-untyped-def]
    """Zero ``jac`` and fill its mortar columns (the frame itself); returns the frame."""
    for r in range(24):
        for c in range(24):
            jac[r, c] = 0.0
    fr = pair_frame(xy[:4])
    for i in range(4):
        for d in range(3):
            c = 12 + 3 * i + d
            jac[8 + 2 * i, c] = fr[1, d]
            jac[8 + 2 * i + 1, c] = fr[2, d]
            jac[20 + i, c] = fr[3, d]
    return fr


@numba.njit(cache=True)
def plane_jacobian(xy, jac):  # type: ignore[no-untyped-def]
    r"""Derivatives of the plane data (s, m, h_s, h_m) with respect to the pair coordinates.

    Rows: :math:`s_{i,k}` at ``2 i + k``, :math:`m_{i,k}` at ``8 + 2 i + k``, :math:`h_{s,i}` at
    ``16 + i``, :math:`h_{m,i}` at ``20 + i``; columns: the 24 pair coordinates. The mortar
    columns are the frame itself. The nonmortar columns also move the frame of
    :func:`~emcontact.contact.mortar_segments_3d.pair_frame` (centre :math:`c`, normal
    :math:`n_0 = N/|N|` with :math:`N = d_1\times d_2`, axis :math:`t_1 = e'/|e'|` with
    :math:`e' = (I - n_0 n_0^T) e`, :math:`t_2 = n_0\times t_1`); for a unit displacement of
    nonmortar coordinate :math:`x_{a,d}`:

    .. math::

        \dot c = e_d/4, \quad \dot N = \dot d_1\times d_2 + d_1\times\dot d_2, \quad
        \dot n_0 = (I - n_0 n_0^T)\,\dot N/|N|,

        \dot e' = \dot e - (\dot e\cdot n_0 + e\cdot\dot n_0)\, n_0 - (e\cdot n_0)\,\dot n_0,
        \quad \dot t_1 = (I - t_1 t_1^T)\,\dot e'/|e'|, \quad
        \dot t_2 = \dot n_0\times t_1 + n_0\times\dot t_1,

    and each projected coordinate :math:`(p - c)\cdot t` changes by
    :math:`(\dot p - \dot c)\cdot t + (p - c)\cdot\dot t`. Tested against
    :func:`plane_jacobian_complex_step`. A face with crossed diagonals (``N = 0``) or with
    ``e'`` = 0 keeps zero nonmortar columns: the segmentation rejects such faces before any
    derivative is taken. *Shapes:* xy ``(8, 3)`` (real), jac ``(24, 24)``.
    """
    fr = _mortar_columns(xy, jac)
    d1 = np.empty(3)
    d2 = np.empty(3)
    e = np.empty(3)
    for d in range(3):
        d1[d] = xy[2, d] - xy[0, d]
        d2[d] = xy[3, d] - xy[1, d]
        e[d] = (xy[1, d] - xy[0, d]) + (xy[2, d] - xy[3, d])
    big = np.empty(3)
    _cross_into(d1[0], d1[1], d1[2], d2[0], d2[1], d2[2], big)
    nn = np.sqrt(big[0] * big[0] + big[1] * big[1] + big[2] * big[2])
    if nn == 0.0:  # crossed diagonals: segment_pair rejects the pair
        return
    n0 = fr[3]
    t1 = fr[1]
    t2 = fr[2]
    en = e[0] * n0[0] + e[1] * n0[1] + e[2] * n0[2]
    ep0 = e[0] - en * n0[0]
    ep1 = e[1] - en * n0[1]
    ep2 = e[2] - en * n0[2]
    ee = np.sqrt(ep0 * ep0 + ep1 * ep1 + ep2 * ep2)
    if ee == 0.0:
        return
    # the positions of all eight nodes relative to the centre
    rel = np.empty((8, 3))
    for k in range(8):
        for d in range(3):
            rel[k, d] = xy[k, d] - fr[0, d]
    dd1 = np.empty(3)
    dd2 = np.empty(3)
    dN = np.empty(3)
    tmp = np.empty(3)
    dn0 = np.empty(3)
    dt1 = np.empty(3)
    dt2 = np.empty(3)
    de = np.empty(3)
    dep = np.empty(3)
    for a in range(4):
        for d in range(3):
            col = 3 * a + d
            for k in range(3):
                dd1[k] = 0.0
                dd2[k] = 0.0
                de[k] = 0.0
            dd1[d] = _SIGN_D1[a]
            dd2[d] = _SIGN_D2[a]
            de[d] = _SIGN_E[a]
            _cross_into(dd1[0], dd1[1], dd1[2], d2[0], d2[1], d2[2], dN)
            _cross_into(d1[0], d1[1], d1[2], dd2[0], dd2[1], dd2[2], tmp)
            for k in range(3):
                dN[k] += tmp[k]
            ndn = n0[0] * dN[0] + n0[1] * dN[1] + n0[2] * dN[2]
            for k in range(3):
                dn0[k] = (dN[k] - n0[k] * ndn) / nn
            den = de[0] * n0[0] + de[1] * n0[1] + de[2] * n0[2]
            edn = e[0] * dn0[0] + e[1] * dn0[1] + e[2] * dn0[2]
            for k in range(3):
                dep[k] = de[k] - (den + edn) * n0[k] - en * dn0[k]
            tdep = t1[0] * dep[0] + t1[1] * dep[1] + t1[2] * dep[2]
            for k in range(3):
                dt1[k] = (dep[k] - t1[k] * tdep) / ee
            _cross_into(dn0[0], dn0[1], dn0[2], t1[0], t1[1], t1[2], dt2)
            _cross_into(n0[0], n0[1], n0[2], dt1[0], dt1[1], dt1[2], tmp)
            for k in range(3):
                dt2[k] += tmp[k]
            for k in range(8):
                # (d p - d c) . t + (p - c) . d t, d c = e_d / 4, d p = e_d for p = x_a
                dp = (1.0 if k == a else 0.0) - 0.25
                r0 = rel[k, 0]
                r1 = rel[k, 1]
                r2 = rel[k, 2]
                v1 = dp * t1[d] + r0 * dt1[0] + r1 * dt1[1] + r2 * dt1[2]
                v2 = dp * t2[d] + r0 * dt2[0] + r1 * dt2[1] + r2 * dt2[2]
                vh = dp * n0[d] + r0 * dn0[0] + r1 * dn0[1] + r2 * dn0[2]
                if k < 4:
                    jac[2 * k, col] = v1
                    jac[2 * k + 1, col] = v2
                    jac[16 + k, col] = vh
                else:
                    jac[8 + 2 * (k - 4), col] = v1
                    jac[8 + 2 * (k - 4) + 1, col] = v2
                    jac[20 + (k - 4), col] = vh


@numba.njit(cache=True)
def plane_jacobian_complex_step(xy, jac):  # type: ignore[no-untyped-def]
    r"""The plane Jacobian of :func:`plane_jacobian`, its nonmortar columns by the complex step.

    The reference the analytic derivatives are tested against (12 complex evaluations of the
    frame and the projection). *Shapes:* xy ``(8, 3)`` (real), jac ``(24, 24)``.
    """
    _mortar_columns(xy, jac)
    xc = np.empty((8, 3), dtype=np.complex128)
    s = np.empty((4, 2), dtype=np.complex128)
    m = np.empty((4, 2), dtype=np.complex128)
    hs = np.empty(4, dtype=np.complex128)
    hm = np.empty(4, dtype=np.complex128)
    for c in range(12):
        complex_perturbed(xy, c, PLANE_STEP, xc)
        frc = pair_frame(xc[:4])
        project_pair(xc, frc, s, m, hs, hm)
        for i in range(4):
            for k in range(2):
                jac[2 * i + k, c] = s[i, k].imag / PLANE_STEP
                jac[8 + 2 * i + k, c] = m[i, k].imag / PLANE_STEP
            jac[16 + i, c] = hs[i].imag / PLANE_STEP
            jac[20 + i, c] = hm[i].imag / PLANE_STEP


@numba.njit(cache=True)
def weight_gradient(xy, out):  # type: ignore[no-untyped-def]
    """Gradient of the pair's facing weight with respect to its 24 coordinates (complex step).

    *Shapes:* xy ``(8, 3)`` (real), out ``(24,)``.
    """
    xc = np.empty((8, 3), dtype=np.complex128)
    for c in range(24):
        complex_perturbed(xy, c, PLANE_STEP, xc)
        fr = pair_frame(xc[:4])
        out[c] = facing_weight(facing_cosine(xc, fr[3])).imag / PLANE_STEP


@numba.njit(cache=True)
def segment_pair_gradient(xy, g, dmat, mmat, grad):  # type: ignore[no-untyped-def]
    r"""Weighted gaps, mortar integrals and the exact gradient of the weighted gaps of one pair.

    Args:
        xy: Nonmortar then mortar node coordinates (real). *Shape:* ``(8, 3)``.
        g: Output :math:`\tilde g_A`. *Shape:* ``(4,)``.
        dmat: Output :math:`D_{AB}`. *Shape:* ``(4, 4)``.
        mmat: Output :math:`M_{AC}`. *Shape:* ``(4, 4)``.
        grad: Output :math:`\partial\tilde g_A/\partial q_j`, node-major. *Shape:* ``(4, 24)``.

    Returns:
        ``(status, n_vertices)`` as :func:`~emcontact.contact.mortar_segments_3d.segment_pair`;
        the values equal that kernel's bit for bit. The outputs are zeroed first.
    """
    n_t = N_PLANE
    clear_pair(g, dmat, mmat)
    for a in range(4):
        for j in range(24):
            grad[a, j] = 0.0
    s = np.empty((4, 2))
    m = np.empty((4, 2))
    hs = np.empty(4)
    hm = np.empty(4)
    sub = np.empty((4, 2))
    status, go, weight = prepare_pair(xy, s, m, hs, hm, sub)
    if not go:
        return status, 0
    poly = np.empty((MAX_POLY, 2))
    work = np.empty((MAX_POLY, 2))
    # most candidate pairs do not overlap: find out with the plain clipper first
    status, nv = clip_pair(s, sub, work, poly)
    if nv == 0:
        return status, 0
    # unit tangents of the corners: s_i at 2 i + k; sub_i = m_{3 - i} at 8 + 2 (3 - i) + k
    dclip = np.zeros((4, 2, n_t))
    dsub = np.zeros((4, 2, n_t))
    for i in range(4):
        for k in range(2):
            dclip[i, k, 2 * i + k] = 1.0
            dsub[i, k, 8 + 2 * (3 - i) + k] = 1.0
    dpoly = np.empty((MAX_POLY, 2, n_t))
    dwork = np.empty((MAX_POLY, 2, n_t))
    nv = _clip_tangent(sub, dsub, 4, s, dclip, work, dwork, poly, dpoly)  # the same polygon
    ox, oy = fan_centre(poly, nv)  # the first vertex
    dox = dpoly[0, 0]
    doy = dpoly[0, 1]
    ls = np.empty(2)
    lm = np.empty(2)
    ns = np.empty(4)
    nm = np.empty(4)
    dax = np.empty(n_t)
    day = np.empty(n_t)
    dbx = np.empty(n_t)
    dby = np.empty(n_t)
    darea = np.empty(n_t)
    dpx = np.empty(n_t)
    dpy = np.empty(n_t)
    dls = np.empty((2, n_t))
    dlm = np.empty((2, n_t))
    dns = np.empty((4, n_t))
    dnm = np.empty((4, n_t))
    dgap = np.empty(n_t)
    dg = np.zeros((4, n_t))
    for t in range(nv - 2):
        ax, ay, bx, by, area = fan_triangle(poly, nv, t, ox, oy)
        for j in range(n_t):
            dax[j] = dpoly[t + 1, 0, j] - dox[j]
            day[j] = dpoly[t + 1, 1, j] - doy[j]
            dbx[j] = dpoly[t + 2, 0, j] - dox[j]
            dby[j] = dpoly[t + 2, 1, j] - doy[j]
            darea[j] = 0.5 * (dax[j] * by + ax * dby[j] - day[j] * bx - ay * dbx[j])
        for q in range(TRI_RULE.shape[0]):
            r1 = TRI_RULE[q, 1]
            r2 = TRI_RULE[q, 2]
            px = ox + r1 * ax + r2 * bx
            py = oy + r1 * ay + r2 * by
            w = TRI_RULE[q, 3] * area
            ok, gap = gauss_point(s, m, hs, hm, px, py, w, ls, lm, ns, nm, g, dmat, mmat)
            if not ok:
                return STATUS_NO_INVERSE, 0
            # tangents of the Gauss point, its back-projections, shape functions and gap
            for j in range(n_t):
                dpx[j] = dox[j] + r1 * dax[j] + r2 * dbx[j]
                dpy[j] = doy[j] + r1 * day[j] + r2 * dby[j]
            _xi_tangent(s, ls[0], ls[1], dpx, dpy, 0, dls)
            _xi_tangent(m, lm[0], lm[1], dpx, dpy, 8, dlm)
            _shape_tangent(ls[0], ls[1], dls, dns)
            _shape_tangent(lm[0], lm[1], dlm, dnm)
            for j in range(n_t):
                acc = 0.0
                for i in range(4):
                    acc += dnm[i, j] * hm[i] - dns[i, j] * hs[i]
                dgap[j] = acc
            wq = TRI_RULE[q, 3]
            for a in range(4):
                c0 = wq * ns[a] * gap
                c1 = w * gap
                c2 = w * ns[a]
                for j in range(n_t):
                    dg[a, j] += c0 * darea[j] + c1 * dns[a, j] + c2 * dgap[j]
    # chain rule to the pair coordinates, the heights through D and M
    jac = np.empty((24, 24))
    plane_jacobian(xy, jac)
    for a in range(4):
        for c in range(24):
            acc = 0.0
            for r in range(n_t):
                acc += dg[a, r] * jac[r, c]
            for i in range(4):
                acc += mmat[a, i] * jac[20 + i, c] - dmat[a, i] * jac[16 + i, c]
            grad[a, c] = acc
    if weight != 1.0:  # a steep mortar face: d(w g) = w dg + g dw
        dw = np.empty(24)
        weight_gradient(xy, dw)
        for a in range(4):
            for c in range(24):
                grad[a, c] = weight * grad[a, c] + g[a] * dw[c]
        scale_pair(weight, g, dmat, mmat)
    return STATUS_OK, nv


__all__ = [
    "N_PLANE",
    "PLANE_STEP",
    "plane_jacobian",
    "plane_jacobian_complex_step",
    "segment_pair_gradient",
    "weight_gradient",
]
