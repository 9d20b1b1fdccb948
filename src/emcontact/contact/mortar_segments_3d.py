r"""3D mortar segmentation of one (nonmortar face, mortar face) pair of bilinear quads.

For a pair with nonmortar nodes :math:`x_1 \dots x_4` and mortar nodes :math:`y_1 \dots y_4`
(both outward oriented: counter-clockwise seen from outside their bodies) the kernel

1. builds the **auxiliary plane** of the nonmortar face: centre
   :math:`c = \tfrac14\sum_i x_i`, unit normal :math:`n_0 \propto (x_3 - x_1)\times(x_4 - x_2)`
   (the normal of the bilinear surface at its centre), and the in-plane frame
   :math:`t_1 \propto (I - n_0 n_0^T)(x_2 - x_1 + x_3 - x_4)`, :math:`t_2 = n_0\times t_1`;
2. **projects** both faces onto it along :math:`n_0`:
   :math:`s_i = ((x_i - c)\cdot t_1, (x_i - c)\cdot t_2)` and likewise :math:`m_i` for the
   :math:`y_i`. A mortar face is used only when it faces the nonmortar one: with the cosine
   :math:`c = -\hat n_m\cdot n_0` of the mortar face's centre normal, the pair's integrals are
   weighted by :math:`\omega(c)` (:func:`facing_weight`), which is 0 up to :data:`FACING_MIN`,
   1 from :data:`FACING_FULL` on and a C1 smoothstep in between;
3. **clips** the projected mortar quad against the projected nonmortar quad (Sutherland–Hodgman;
   the nonmortar polygon must be convex, which is checked; a mortar face whose projection is
   not a convex quad is seen edge-on and contributes nothing). A clip polygon whose area is below
   :data:`SLIVER_3D` of the nonmortar face's projected area is dropped, for the whole pair, so
   the sum rule holds either way;
4. **triangulates** the (convex) clip polygon of ``n`` vertices as the fan of its ``n - 2``
   triangles from its first vertex and integrates with the 7-point degree-5 rule per triangle;
5. **back-projects** every Gauss point :math:`p` onto both faces (inverse of the projected
   bilinear maps, 2x2 Newton) and accumulates, with :math:`N` the nonmortar and :math:`\hat N`
   the mortar shape functions,

   .. math::

       \tilde g_A = \int N_A\, g\, dA, \quad g = n_0\cdot(y(\hat\xi) - x(\xi)), \qquad
       D_{AB} = \int N_A N_B\, dA, \qquad M_{AC} = \int N_A \hat N_C\, dA.

Every quantity is computed from positions relative to :math:`c` in the frame
:math:`(t_1, t_2, n_0)` that rotates with the nonmortar face, so the results are invariant under
rigid motions of the pair to round-off, and :math:`\sum_B D_{AB} = \sum_C M_{AC}` holds at every
Gauss point (partition of unity). The gap is positive when the mortar face lies outside the
nonmortar body along :math:`n_0`.

All decisions (facing test, inside tests of the clipper, sliver drop, Newton stopping) use real
parts only, and the arithmetic is analytic otherwise, so the same kernel evaluated on complex
coordinates :math:`q + i h e_j` gives exact derivatives by the complex step (the reference of
:mod:`emcontact.contact.mortar_gap_3d`). The production derivatives are forward mode
(:mod:`emcontact.contact.mortar_tangents_3d`), which shares :func:`prepare_pair` and repeats
the clipper's decisions and arithmetic.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from emcontact._typing import FloatArray

SLIVER_3D = 1e-8
"""Clip polygons smaller than this fraction of the nonmortar face's projected area are dropped."""

FACING_MIN = 0.1
"""A mortar face takes part only if its unit normal n_m has c = -n_m . n0 > FACING_MIN (it faces
the nonmortar face at less than about 84 degrees from head-on); faces seen nearly edge-on cannot
be projected reliably and carry no contact."""

FACING_FULL = 0.3
"""From this cosine on (about 73 degrees from head-on) a pair counts fully; between FACING_MIN and
FACING_FULL its integrals fade in smoothly (:func:`facing_weight`). A hard cut at FACING_MIN would
make the weighted gaps jump where a steep mortar face crosses it, by its projected area times
its distance from the nonmortar face: on coarse curved surfaces (the ``tori`` with 26 x 10
cells) the rows of such a face then jumped by about 150 between two Newton iterates, which
cycled without converging."""

STATUS_OK = 0
"""The pair was evaluated (its contribution may be zero)."""
STATUS_NONCONVEX = 1
"""The nonmortar face projects to a non-convex quad on its own plane (a badly warped face)."""
STATUS_NO_INVERSE = 2
"""A Gauss point could not be mapped back onto one of the faces."""

CLIP_TOL = 1e-12
"""Half-width of the band around a clip edge's line, relative to the edge length, within which
a point counts as lying on the line (see :func:`_clip`)."""

MAX_POLY = 16
"""Room for clip polygon vertices (a convex quad clipped by a quad has at most 8)."""

_S15 = math.sqrt(15.0)
_A1 = (6.0 - _S15) / 21.0
_A2 = (6.0 + _S15) / 21.0
_W1 = (155.0 - _S15) / 1200.0
_W2 = (155.0 + _S15) / 1200.0
TRI_RULE = np.array(
    [
        [1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0, 9.0 / 40.0],
        [_A1, _A1, 1.0 - 2.0 * _A1, _W1],
        [_A1, 1.0 - 2.0 * _A1, _A1, _W1],
        [1.0 - 2.0 * _A1, _A1, _A1, _W1],
        [_A2, _A2, 1.0 - 2.0 * _A2, _W2],
        [_A2, 1.0 - 2.0 * _A2, _A2, _W2],
        [1.0 - 2.0 * _A2, _A2, _A2, _W2],
    ]
)
"""Dunavant's 7-point rule (degree 5): barycentric coordinates and weights (sum 1)."""

_XI = np.array([-1.0, 1.0, 1.0, -1.0])
_ETA = np.array([-1.0, -1.0, 1.0, 1.0])


@numba.njit(cache=True, inline="always")
def _shape(xi, eta, out):  # type: ignore[no-untyped-def]
    for i in range(4):
        out[i] = 0.25 * (1.0 + _XI[i] * xi) * (1.0 + _ETA[i] * eta)


@numba.njit(cache=True, inline="always")
def _bilinear_residual(pts, p0, p1, xi, eta):  # type: ignore[no-untyped-def]
    """Residual sum_i N_i pts[i] - p and its Jacobian d/d(xi, eta) at (xi, eta)."""
    r0 = -p0
    r1 = -p1
    a00 = 0.0 * p0
    a01 = 0.0 * p0
    a10 = 0.0 * p0
    a11 = 0.0 * p0
    for i in range(4):
        n = 0.25 * (1.0 + _XI[i] * xi) * (1.0 + _ETA[i] * eta)
        dxi = 0.25 * _XI[i] * (1.0 + _ETA[i] * eta)
        deta = 0.25 * _ETA[i] * (1.0 + _XI[i] * xi)
        r0 += n * pts[i, 0]
        r1 += n * pts[i, 1]
        a00 += dxi * pts[i, 0]
        a01 += deta * pts[i, 0]
        a10 += dxi * pts[i, 1]
        a11 += deta * pts[i, 1]
    return r0, r1, a00, a01, a10, a11


@numba.njit(cache=True)
def _inverse_bilinear(pts, p0, p1, out):  # type: ignore[no-untyped-def]
    """Solve sum_i N_i(xi, eta) pts[i] = (p0, p1) by Newton from the centre; True on success."""
    xi = 0.0 * p0
    eta = 0.0 * p0
    extra = 0
    for _ in range(40):
        r0, r1, a00, a01, a10, a11 = _bilinear_residual(pts, p0, p1, xi, eta)
        det = a00 * a11 - a01 * a10
        if det.real == 0.0:
            return False
        d0 = (a11 * r0 - a01 * r1) / det
        d1 = (a00 * r1 - a10 * r0) / det
        xi = xi - d0
        eta = eta - d1
        if abs(d0.real) + abs(d1.real) < 1e-14:
            extra += 1
            if extra == 2:
                out[0] = xi
                out[1] = eta
                return abs(xi.real) < 1.5 and abs(eta.real) < 1.5
    return False


@numba.njit(cache=True)
def _cross2(ax, ay, bx, by):  # type: ignore[no-untyped-def]
    return ax * by - ay * bx


@numba.njit(cache=True)
def _clip(subject, n_sub, clip, work, out):  # type: ignore[no-untyped-def]
    """Sutherland–Hodgman: clip ``subject`` (n_sub x 2) by the convex CCW quad ``clip``.

    Against each clip edge a point is *in*, *on* (within :data:`CLIP_TOL` times the edge
    length of its line) or *out*. Points on the line count as inside, and an intersection is
    computed only between an *in* and an *out* point, whose distances to the line then differ
    by more than twice the band: the intersection of nearly coincident edges, whose position
    along the edge is ill-conditioned, is never formed (its derivative would be round-off
    divided by the tiny distance).

    Returns the vertex count of the result, written into ``out``; ``work`` is scratch space.
    """
    n_in = n_sub
    for i in range(n_sub):
        out[i, 0] = subject[i, 0]
        out[i, 1] = subject[i, 1]
    for k in range(4):
        if n_in == 0:
            return 0
        for i in range(n_in):
            work[i, 0] = out[i, 0]
            work[i, 1] = out[i, 1]
        ax = clip[k, 0]
        ay = clip[k, 1]
        ex = clip[(k + 1) % 4, 0] - ax
        ey = clip[(k + 1) % 4, 1] - ay
        band = CLIP_TOL * (ex.real * ex.real + ey.real * ey.real)
        n_out = 0
        px = work[n_in - 1, 0]
        py = work[n_in - 1, 1]
        dp = _cross2(ex, ey, px - ax, py - ay)
        for i in range(n_in):
            cx = work[i, 0]
            cy = work[i, 1]
            dc = _cross2(ex, ey, cx - ax, cy - ay)
            if dc.real >= -band:  # cur in or on
                if dp.real < -band and dc.real > band:  # out -> in: enter
                    t = dp / (dp - dc)
                    out[n_out, 0] = px + t * (cx - px)
                    out[n_out, 1] = py + t * (cy - py)
                    n_out += 1
                out[n_out, 0] = cx
                out[n_out, 1] = cy
                n_out += 1
            elif dp.real > band:  # in -> out: leave
                t = dp / (dp - dc)
                out[n_out, 0] = px + t * (cx - px)
                out[n_out, 1] = py + t * (cy - py)
                n_out += 1
            px = cx
            py = cy
            dp = dc
            if n_out > MAX_POLY - 2:
                return -1  # cannot happen for convex quads (at most 8 vertices); guarded
        n_in = n_out
    return n_in


@numba.njit(cache=True)
def _convex_ccw(quad):  # type: ignore[no-untyped-def]
    """Whether a quad (4 x 2) is strictly convex and counter-clockwise (real parts)."""
    for i in range(4):
        j = (i + 1) % 4
        k = (i + 2) % 4
        ax = quad[j, 0].real - quad[i, 0].real
        ay = quad[j, 1].real - quad[i, 1].real
        bx = quad[k, 0].real - quad[j, 0].real
        by = quad[k, 1].real - quad[j, 1].real
        if ax * by - ay * bx <= 0.0:
            return False
    return True


@numba.njit(cache=True)
def _polygon_area(poly, n):  # type: ignore[no-untyped-def]
    a = 0.0 * poly[0, 0]
    for i in range(n):
        j = (i + 1) % n
        a += poly[i, 0] * poly[j, 1] - poly[j, 0] * poly[i, 1]
    return 0.5 * a


@numba.njit(cache=True)
def pair_frame(x):  # type: ignore[no-untyped-def]
    """Centre c, normal n0 and in-plane axes t1, t2 of a nonmortar face ``x`` (4 x 3).

    Returns an array (4, 3): rows c, t1, t2, n0 (same dtype as ``x``).
    """
    f = np.empty((4, 3), dtype=x.dtype)
    for d in range(3):
        f[0, d] = 0.25 * (x[0, d] + x[1, d] + x[2, d] + x[3, d])
    d1 = x[2] - x[0]
    d2 = x[3] - x[1]
    n = np.empty(3, dtype=x.dtype)
    n[0] = d1[1] * d2[2] - d1[2] * d2[1]
    n[1] = d1[2] * d2[0] - d1[0] * d2[2]
    n[2] = d1[0] * d2[1] - d1[1] * d2[0]
    nn = np.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
    if nn.real == 0.0:  # crossed diagonals (a bow-tie face): segment_pair rejects it
        nn = 1.0 + 0.0 * nn
    for d in range(3):
        f[3, d] = n[d] / nn
    e = (x[1] - x[0]) + (x[2] - x[3])
    en = e[0] * f[3, 0] + e[1] * f[3, 1] + e[2] * f[3, 2]
    for d in range(3):
        e[d] = e[d] - en * f[3, d]
    ee = np.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    if ee.real == 0.0:
        ee = 1.0 + 0.0 * ee
    for d in range(3):
        f[1, d] = e[d] / ee
    f[2, 0] = f[3, 1] * f[1, 2] - f[3, 2] * f[1, 1]
    f[2, 1] = f[3, 2] * f[1, 0] - f[3, 0] * f[1, 2]
    f[2, 2] = f[3, 0] * f[1, 1] - f[3, 1] * f[1, 0]
    return f


@numba.njit(cache=True)
def project_pair(xy, fr, s, m, hs, hm):  # type: ignore[no-untyped-def]
    r"""Plane coordinates of both faces in the frame ``fr`` of :func:`pair_frame`.

    Writes :math:`s_i = ((x_i - c)\cdot t_1, (x_i - c)\cdot t_2)`, :math:`h_{s,i} = (x_i - c)
    \cdot n_0` and likewise :math:`m_i, h_{m,i}` for the mortar nodes. *Shapes:* xy ``(8, 3)``,
    s and m ``(4, 2)``, hs and hm ``(4,)`` (same dtype as ``xy``).
    """
    for i in range(4):
        for k in range(2):
            s[i, k] = 0.0
            m[i, k] = 0.0
        hs[i] = 0.0
        hm[i] = 0.0
        for d in range(3):
            rx = xy[i, d] - fr[0, d]
            ry = xy[4 + i, d] - fr[0, d]
            s[i, 0] += rx * fr[1, d]
            s[i, 1] += rx * fr[2, d]
            hs[i] += rx * fr[3, d]
            m[i, 0] += ry * fr[1, d]
            m[i, 1] += ry * fr[2, d]
            hm[i] += ry * fr[3, d]


@numba.njit(cache=True)
def facing_weight(c):  # type: ignore[no-untyped-def]
    r"""Weight :math:`\omega(c)` of a pair whose mortar face is at cosine c to the nonmortar one.

    0 for :math:`c \le` :data:`FACING_MIN`, 1 for :math:`c \ge` :data:`FACING_FULL`, and
    :math:`\omega = \tau^2 (3 - 2\tau)` with :math:`\tau = (c - c_0)/(c_1 - c_0)` in between
    (continuous with its first derivative). Branches on the real part (complex step).
    """
    if c.real <= FACING_MIN:
        return 0.0 * c
    if c.real >= FACING_FULL:
        return 1.0 + 0.0 * c
    tau = (c - FACING_MIN) / (FACING_FULL - FACING_MIN)
    return tau * tau * (3.0 - 2.0 * tau)


@numba.njit(cache=True)
def facing_cosine(xy, n0):  # type: ignore[no-untyped-def]
    """Cosine c = -n_m . n0 of the mortar face's unit centre normal n_m (0 for a degenerate face).

    *Shapes:* xy ``(8, 3)`` (the mortar nodes are rows 4-7), n0 ``(3,)``.
    """
    e1 = xy[6] - xy[4]
    e2 = xy[7] - xy[5]
    nmx = e1[1] * e2[2] - e1[2] * e2[1]
    nmy = e1[2] * e2[0] - e1[0] * e2[2]
    nmz = e1[0] * e2[1] - e1[1] * e2[0]
    nn = nmx * nmx + nmy * nmy + nmz * nmz
    if nn.real == 0.0:
        return 0.0 * nn
    return -(nmx * n0[0] + nmy * n0[1] + nmz * n0[2]) / np.sqrt(nn)


@numba.njit(cache=True)
def prepare_pair(xy, s, m, hs, hm, sub):  # type: ignore[no-untyped-def]
    """Steps 1-2 of the segmentation and the convexity checks of step 3.

    Fills the plane coordinates (see :func:`project_pair`) and ``sub``, the projected mortar
    quad reversed to counter-clockwise order (*shape* ``(4, 2)``).

    Returns:
        ``(status, go, weight)``: ``go`` is False when the pair contributes nothing (not facing,
        or the mortar face seen edge-on; status OK) or cannot be segmented (status NONCONVEX);
        ``weight`` is the pair's :func:`facing_weight` (same dtype as ``xy``).
    """
    fr = pair_frame(xy[:4])
    weight = facing_weight(facing_cosine(xy, fr[3]))
    if weight.real == 0.0:
        return STATUS_OK, False, weight
    project_pair(xy, fr, s, m, hs, hm)
    if not _convex_ccw(s):
        return STATUS_NONCONVEX, False, weight
    # the mortar quad is clockwise seen along n0: reverse it for the clipper
    for i in range(4):
        sub[i, 0] = m[3 - i, 0]
        sub[i, 1] = m[3 - i, 1]
    if not _convex_ccw(sub):
        return STATUS_OK, False, weight  # seen edge-on from the nonmortar plane: no contact pair
    return STATUS_OK, True, weight


@numba.njit(cache=True)
def scale_pair(weight, g, dmat, mmat):  # type: ignore[no-untyped-def]
    """Multiply a pair's integrals by its facing weight (nothing to do at weight 1)."""
    if weight.real == 1.0:
        return
    for a in range(4):
        g[a] = g[a] * weight
        for b in range(4):
            dmat[a, b] = dmat[a, b] * weight
            mmat[a, b] = mmat[a, b] * weight


@numba.njit(cache=True)
def clear_pair(g, dmat, mmat):  # type: ignore[no-untyped-def]
    """Zero a pair's outputs g ``(4,)``, D and M ``(4, 4)``."""
    for a in range(4):
        g[a] = 0.0
        for b in range(4):
            dmat[a, b] = 0.0
            mmat[a, b] = 0.0


@numba.njit(cache=True)
def clip_pair(s, sub, work, poly):  # type: ignore[no-untyped-def]
    """Step 3: clip the projected mortar quad ``sub`` by the nonmortar quad ``s``, into ``poly``.

    Returns ``(status, n_vertices)``; the count is 0 when the polygon is empty or a sliver
    (area at most :data:`SLIVER_3D` of the nonmortar face's), status NONCONVEX on an overflow.
    *Shapes:* s, sub ``(4, 2)``; work, poly ``(MAX_POLY, 2)``.
    """
    nv = _clip(sub, 4, s, work, poly)
    if nv < 0:
        return STATUS_NONCONVEX, 0
    if nv < 3:
        return STATUS_OK, 0
    if _polygon_area(poly, nv).real <= SLIVER_3D * _polygon_area(s, 4).real:
        return STATUS_OK, 0
    return STATUS_OK, nv


@numba.njit(cache=True, inline="always")
def fan_centre(poly, nv):  # type: ignore[no-untyped-def]
    """The apex (ox, oy) of the fan triangulation: the clip polygon's first vertex."""
    return poly[0, 0], poly[0, 1]


@numba.njit(cache=True, inline="always")
def fan_triangle(poly, nv, t, ox, oy):  # type: ignore[no-untyped-def]
    """Edge vectors a, b (from the apex to vertices t + 1 and t + 2) and area of fan triangle t.

    The clip polygon is convex (the intersection of two convex quads), so its ``nv - 2`` fan
    triangles ``t = 0 .. nv - 3`` from the first vertex tile it. Returns ``(ax, ay, bx, by,
    area)``.
    """
    ax = poly[t + 1, 0] - ox
    ay = poly[t + 1, 1] - oy
    bx = poly[t + 2, 0] - ox
    by = poly[t + 2, 1] - oy
    return ax, ay, bx, by, 0.5 * _cross2(ax, ay, bx, by)


@numba.njit(cache=True)
def complex_perturbed(xy, c, h, out):  # type: ignore[no-untyped-def]
    """Write xy + i h e_c into the complex array ``out`` (complex-step derivatives).

    *Shapes:* xy and out ``(8, 3)``; c indexes the 24 coordinates node-major.
    """
    for a in range(8):
        for d in range(3):
            out[a, d] = xy[a, d]
    out[c // 3, c % 3] += 1j * h


@numba.njit(cache=True, inline="always")
def gauss_point(s, m, hs, hm, px, py, w, ls, lm, ns, nm, g, dmat, mmat):  # type: ignore[no-untyped-def]
    """Step 5 at one Gauss point p = (px, py) of weight w (rule weight times triangle area).

    Back-projects p onto both projected faces (``ls``, ``lm`` receive xi, eta), evaluates the
    shape functions into ``ns``, ``nm`` and adds ``w N_A g``, ``w N_A N_B`` and ``w N_A N^_C``
    to ``g``, ``dmat`` and ``mmat``. Returns ``(ok, gap)``; ok is False if a back-projection
    failed (nothing is added then).
    """
    if not _inverse_bilinear(s, px, py, ls):
        return False, 0.0 * px
    if not _inverse_bilinear(m, px, py, lm):
        return False, 0.0 * px
    _shape(ls[0], ls[1], ns)
    _shape(lm[0], lm[1], nm)
    gap = 0.0 * px
    for i in range(4):
        gap += nm[i] * hm[i] - ns[i] * hs[i]
    for a in range(4):
        wa = w * ns[a]
        g[a] += wa * gap
        for b in range(4):
            dmat[a, b] += wa * ns[b]
            mmat[a, b] += wa * nm[b]
    return True, gap


@numba.njit(cache=True)
def segment_pair(xy, g, dmat, mmat, poly):  # type: ignore[no-untyped-def]
    """Segment and integrate one pair; see the module docstring.

    Args:
        xy: Nonmortar then mortar node coordinates. *Shape:* ``(8, 3)`` (float or complex).
        g: Output weighted-gap contributions of the 4 nonmortar nodes. *Shape:* ``(4,)``.
        dmat: Output D_AB. *Shape:* ``(4, 4)``.
        mmat: Output M_AC. *Shape:* ``(4, 4)``.
        poly: Output clip polygon in plane coordinates. *Shape:* ``(MAX_POLY, 2)``.

    Returns:
        ``(status, n_vertices)``: a ``STATUS_*`` code and the vertex count of the clip polygon
        (0 when the pair contributes nothing). The outputs are zeroed first.
    """
    clear_pair(g, dmat, mmat)
    s = np.empty((4, 2), dtype=xy.dtype)
    m = np.empty((4, 2), dtype=xy.dtype)
    hs = np.empty(4, dtype=xy.dtype)
    hm = np.empty(4, dtype=xy.dtype)
    sub = np.empty((4, 2), dtype=xy.dtype)
    status, go, weight = prepare_pair(xy, s, m, hs, hm, sub)
    if not go:
        return status, 0
    work = np.empty((MAX_POLY, 2), dtype=xy.dtype)
    status, nv = clip_pair(s, sub, work, poly)
    if nv == 0:
        return status, 0
    ox, oy = fan_centre(poly, nv)
    ls = np.empty(2, dtype=xy.dtype)
    lm = np.empty(2, dtype=xy.dtype)
    ns = np.empty(4, dtype=xy.dtype)
    nm = np.empty(4, dtype=xy.dtype)
    for t in range(nv - 2):
        ax, ay, bx, by, area = fan_triangle(poly, nv, t, ox, oy)
        for q in range(TRI_RULE.shape[0]):
            px = ox + TRI_RULE[q, 1] * ax + TRI_RULE[q, 2] * bx
            py = oy + TRI_RULE[q, 1] * ay + TRI_RULE[q, 2] * by
            w = TRI_RULE[q, 3] * area
            ok, _ = gauss_point(s, m, hs, hm, px, py, w, ls, lm, ns, nm, g, dmat, mmat)
            if not ok:
                return STATUS_NO_INVERSE, 0
    scale_pair(weight, g, dmat, mmat)
    return STATUS_OK, nv


def clip_polygon_area(xy: FloatArray) -> tuple[int, float]:
    """Area of the clip polygon of one pair on the nonmortar plane (for tests and output).

    Args:
        xy: Nonmortar then mortar nodes. *Shape:* ``(8, 3)``.

    Returns:
        ``(status, area)``; the area is 0 when the pair does not overlap or is dropped.
    """
    a = np.ascontiguousarray(xy, dtype=np.float64).reshape(8, 3)
    g = np.empty(4)
    d = np.empty((4, 4))
    m = np.empty((4, 4))
    poly = np.empty((MAX_POLY, 2))
    status, nv = segment_pair(a, g, d, m, poly)
    return int(status), float(_polygon_area(poly, nv)) if nv else 0.0


__all__ = [
    "CLIP_TOL",
    "FACING_FULL",
    "FACING_MIN",
    "MAX_POLY",
    "SLIVER_3D",
    "STATUS_NONCONVEX",
    "STATUS_NO_INVERSE",
    "STATUS_OK",
    "TRI_RULE",
    "clear_pair",
    "clip_pair",
    "clip_polygon_area",
    "complex_perturbed",
    "facing_cosine",
    "facing_weight",
    "fan_centre",
    "fan_triangle",
    "gauss_point",
    "pair_frame",
    "prepare_pair",
    "project_pair",
    "scale_pair",
    "segment_pair",
]
