"""3D mortar segmentation of bilinear quad pairs: clip areas, mortar integrals, derivatives.

Pairs are ``[x_1..x_4, y_1..y_4]`` (nonmortar then mortar, node-major). The reference
nonmortar face is the unit square ``[0, 1]^2`` in ``z = 0``, counter-clockwise seen from +z
(outward normal +z); a mortar face above it faces it when it is clockwise seen from +z.
"""

from __future__ import annotations

import numpy as np
import pytest

from emcontact.contact.mortar_gap_3d import (
    COMPLEX_STEP,
    SegmentationError,
    mortar_pairs_3d,
    mortar_weighted_gap_3d,
    mortar_weighted_gap_gradient_3d,
    mortar_weighted_gap_gradient_3d_complex_step,
    mortar_weighted_gap_hessian_3d,
    segmentation_polygons_3d,
)
from emcontact.contact.mortar_segments_3d import (
    FACING_FULL,
    FACING_MIN,
    MAX_POLY,
    SLIVER_3D,
    STATUS_NONCONVEX,
    STATUS_OK,
    TRI_RULE,
    clip_polygon_area,
    facing_weight,
    pair_frame,
    segment_pair,
)
from emcontact.contact.mortar_tangents_3d import (
    plane_jacobian,
    plane_jacobian_complex_step,
    segment_pair_gradient,
)
from emcontact.contact.projected_gradient import (
    RIGID_RTOL,
    net_force_and_torque_3d,
    projected_discrete_gradient,
)
from tests.unit.contact.samples import rotation
from tests.unit.materials.samples import random_rotation

EXACT_TOL = 1e-14
"""Relative tolerance of results that are exact up to round-off (unit-size faces)."""
INVARIANCE_TOL = 1e-13
"""Relative tolerance of the rigid-motion invariance of g, D, M and the clip area."""
GRADIENT_FD_TOL = 1e-7
"""Relative: the exact gradient against central differences of step 1e-6 of the face size."""
FORWARD_TOL = 1e-13
"""Relative: forward-mode gradients against the complex step (both exact to round-off)."""
"""Relative tolerance of the complex-step gradient against central differences."""
HESSIAN_FD_TOL = 1e-5
"""Relative tolerance of the forward-difference Hessian against central differences."""
MOMENTUM_TOL = 1e-14
"""Relative tolerance of the net force and torque of gradients and discrete gradients."""
DIRECTIONALITY_TOL = 1e-14
"""Relative tolerance of DG . dq = g(q_1) - g(q_n)."""

SQUARE = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
FACE_MASS = np.array([[4, 2, 1, 2], [2, 4, 2, 1], [1, 2, 4, 2], [2, 1, 2, 4]]) / 36.0
"""Consistent mass matrix of the bilinear unit square."""
XI = np.array([-1.0, 1.0, 1.0, -1.0])
ETA = np.array([-1.0, -1.0, 1.0, 1.0])


# --------------------------------------------------------------------------- helpers


def _shape(xi: float, eta: float) -> np.ndarray:
    return 0.25 * (1.0 + XI * xi) * (1.0 + ETA * eta)


def _rect_mortar(x0: float, x1: float, y0: float, y1: float, h: object = 0.0) -> np.ndarray:
    """Axis-aligned rectangle, clockwise seen from +z (facing the reference square)."""
    pts = np.array([[x0, y0, 0.0], [x0, y1, 0.0], [x1, y1, 0.0], [x1, y0, 0.0]])
    pts[:, 2] = np.broadcast_to(np.asarray(h, dtype=float), 4)
    return pts


def _pair(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.vstack([x, y]).reshape(24)


def _kernel(
    q: np.ndarray,
) -> tuple[int, int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The single-pair kernel on one flattened pair: (status, nv, g, D, M, polygon)."""
    xy = np.ascontiguousarray(q, dtype=float).reshape(8, 3)
    g = np.empty(4)
    d = np.empty((4, 4))
    m = np.empty((4, 4))
    poly = np.empty((MAX_POLY, 2))
    status, nv = segment_pair(xy, g, d, m, poly)
    return int(status), int(nv), g, d, m, poly[:nv].copy()


def _reference_on_square(
    hs: np.ndarray, y: np.ndarray, box: tuple[float, float, float, float], n_gauss: int = 6
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """g, D, M by tensor Gauss rules over an overlap rectangle ``box`` of the unit square.

    The nonmortar face is the unit square with node heights ``hs`` (its projection is the unit
    square when the heights are (e, -e, e, -e)); the mortar face ``y`` must project to a
    parallelogram, so its bilinear map is affine and inverted exactly.
    """
    g = np.zeros(4)
    d = np.zeros((4, 4))
    m = np.zeros((4, 4))
    x0, x1, y0, y1 = box
    if x1 <= x0 or y1 <= y0:
        return g, d, m
    pts, wts = np.polynomial.legendre.leggauss(n_gauss)
    ym = y[:, :2]
    centre = ym.mean(axis=0)
    jac = np.column_stack(
        [(ym[1] - ym[0] + ym[2] - ym[3]) / 4.0, (ym[3] - ym[0] + ym[2] - ym[1]) / 4.0]
    )
    for pu, wu in zip(pts, wts, strict=True):
        for pv, wv in zip(pts, wts, strict=True):
            px = 0.5 * (x0 + x1) + 0.5 * (x1 - x0) * pu
            py = 0.5 * (y0 + y1) + 0.5 * (y1 - y0) * pv
            w = 0.25 * (x1 - x0) * (y1 - y0) * wu * wv
            ns = _shape(2.0 * px - 1.0, 2.0 * py - 1.0)
            nm = _shape(*np.linalg.solve(jac, np.array([px, py]) - centre))
            gap = nm @ y[:, 2] - ns @ hs
            g += w * ns * gap
            d += w * np.outer(ns, ns)
            m += w * np.outer(ns, nm)
    return g, d, m


def _overlap_box(x0: float, x1: float, y0: float, y1: float) -> tuple[float, float, float, float]:
    return max(x0, 0.0), min(x1, 1.0), max(y0, 0.0), min(y1, 1.0)


def _rigid3(q: np.ndarray, rot: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Apply x -> rot x + c to every node of the flattened coordinates ``q``."""
    out: np.ndarray = (q.reshape(-1, 3) @ rot.T + c).reshape(q.shape)
    return out


def _random_pair(rng: np.random.Generator, warp: float = 0.03, gap: float = 0.1) -> np.ndarray:
    """A random, slightly warped, partially overlapping facing pair in a random placement."""
    base = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    while True:
        size = rng.uniform(0.5, 2.0)
        xs = (base + rng.uniform(-0.08, 0.08, (4, 2))) * size
        xh = rng.normal(0.0, warp * size, 4)
        scale = rng.uniform(0.6, 1.4)
        ms = (base * scale + rng.uniform(-0.08, 0.08, (4, 2))) @ rotation(
            rng.uniform(0.0, 2.0 * np.pi)
        ).T * size + rng.uniform(-0.6, 0.6, 2) * size
        mh = rng.normal(0.0, gap * size) + rng.normal(0.0, warp * size, 4)
        local = np.vstack([np.column_stack([xs, xh]), np.column_stack([ms[::-1], mh])])
        q = _rigid3(local.reshape(24), random_rotation(rng, 3), rng.normal(0.0, 3.0, 3))
        status, area = clip_polygon_area(q.reshape(8, 3))
        assert status == STATUS_OK
        # partial overlap, clearly away from containment and from no overlap
        if 0.05 * size**2 < area < 0.9 * min(1.0, scale**2) * size**2:
            return q


def _face_size(q: np.ndarray) -> float:
    return float(np.linalg.norm(q[6:9] - q[0:3]))


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max |b| (or the absolute error when b vanishes)."""
    scale = float(np.abs(b).max())
    return float(np.abs(a - b).max()) / (scale if scale > 0.0 else 1.0)


def _momentum_errors(z: np.ndarray, forces: np.ndarray) -> tuple[float, float]:
    """Relative net force and torque (about the origin) of nodal forces at positions z."""
    f, t = net_force_and_torque_3d(z, forces)
    fn = np.linalg.norm(forces.reshape(-1, 3), axis=1)
    zn = np.linalg.norm(z.reshape(-1, 3), axis=1)
    if fn.sum() == 0.0:
        return 0.0, 0.0
    return float(np.abs(f).max() / fn.sum()), float(np.abs(t).max() / (zn @ fn))


# --------------------------------------------------------------------------- 1. clip areas


def test_triangle_rule_is_a_partition() -> None:
    np.testing.assert_allclose(TRI_RULE[:, :3].sum(axis=1), 1.0, rtol=0, atol=1e-15)
    assert abs(TRI_RULE[:, 3].sum() - 1.0) <= 1e-15


RECTANGLES = {
    "partial": ((0.5, 1.5, 0.25, 1.25), 0.375),
    "contained": ((0.2, 0.7, 0.3, 0.6), 0.15),
    "containing": ((-0.5, 1.5, -1.0, 2.0), 1.0),
    "corner": ((-0.3, 0.4, 0.8, 1.7), 0.08),
    "disjoint": ((1.2, 2.0, 0.0, 1.0), 0.0),
    "disjoint_diagonal": ((-1.0, -0.1, -1.0, -0.1), 0.0),
}


@pytest.mark.parametrize("delta", [0.0, 1e-3, 0.2, -0.05])
@pytest.mark.parametrize("name", sorted(RECTANGLES))
def test_flat_rectangles_exact_area_and_integrals(name: str, delta: float) -> None:
    box, area = RECTANGLES[name]
    y = _rect_mortar(*box, h=delta)
    q = _pair(SQUARE, y)
    status, nv, g, d, m, _ = _kernel(q)
    assert status == STATUS_OK
    st, clip = clip_polygon_area(q.reshape(8, 3))
    assert st == STATUS_OK
    assert abs(clip - area) <= EXACT_TOL, (clip, area, EXACT_TOL)
    assert abs(d.sum() - area) <= EXACT_TOL, (d.sum(), area)
    if area == 0.0:
        assert nv == 0
        for arr in (g, d, m):
            np.testing.assert_array_equal(arr, 0.0)
        return
    gr, dr, mr = _reference_on_square(np.zeros(4), y, _overlap_box(*box))
    for got, ref in ((d, dr), (m, mr)):
        assert np.abs(got - ref).max() <= EXACT_TOL, (np.abs(got - ref).max(), EXACT_TOL)
    assert np.abs(g - gr).max() <= EXACT_TOL, (np.abs(g - gr).max(), EXACT_TOL)
    # the gap of parallel flat faces: g_A = delta * sum_B D_AB
    assert np.abs(g - delta * d.sum(axis=1)).max() <= EXACT_TOL * max(abs(delta), 1.0)


def test_square_rotated_45_degrees() -> None:
    centre = np.array([0.5, 0.5, 0.0])
    rot = np.eye(3)
    rot[:2, :2] = rotation(np.pi / 4)
    y = (SQUARE[::-1] - centre) @ rot.T + centre + [0.0, 0.0, 0.1]
    q = _pair(SQUARE, y)
    status, nv, g, d, m, _ = _kernel(q)
    exact = 2.0 * np.sqrt(2.0) - 2.0
    assert status == STATUS_OK and nv == 8, (status, nv)
    assert abs(d.sum() - exact) <= EXACT_TOL, (d.sum() - exact, EXACT_TOL)
    assert abs(clip_polygon_area(q.reshape(8, 3))[1] - exact) <= EXACT_TOL
    assert np.abs(d.sum(axis=1) - m.sum(axis=1)).max() <= EXACT_TOL
    # symmetric overlap: every nonmortar node gets a quarter of the area
    np.testing.assert_allclose(d.sum(axis=1), exact / 4, rtol=0, atol=EXACT_TOL)
    np.testing.assert_allclose(g, 0.1 * exact / 4, rtol=0, atol=EXACT_TOL)


@pytest.mark.parametrize("eps", [0.0, 0.01, 0.1])
@pytest.mark.parametrize("name", ["partial", "contained", "containing", "corner"])
def test_warped_nonmortar_projects_to_the_unit_square(name: str, eps: float) -> None:
    hs = eps * np.array([1.0, -1.0, 1.0, -1.0])
    x = SQUARE.copy()
    x[:, 2] = hs
    frame = pair_frame(x)
    expected = np.array([[0.5, 0.5, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(frame, expected, rtol=0, atol=1e-16)
    box, area = RECTANGLES[name]
    y = _rect_mortar(*box, h=0.05)
    q = _pair(x, y)
    status, nv, g, d, m, _ = _kernel(q)
    assert status == STATUS_OK and nv >= 3
    assert abs(d.sum() - area) <= EXACT_TOL, (d.sum(), area)
    gr, dr, mr = _reference_on_square(hs, y, _overlap_box(*box))
    for got, ref in ((g, gr), (d, dr), (m, mr)):
        assert np.abs(got - ref).max() <= EXACT_TOL, (np.abs(got - ref).max(), EXACT_TOL)
    if name == "containing":
        # g_A = int N_A (0.05 - eps xi eta) = 0.05/4 - eps xi_A eta_A / 36
        np.testing.assert_allclose(g, 0.05 / 4 - eps * XI * ETA / 36, rtol=0, atol=EXACT_TOL)


@pytest.mark.parametrize("name", ["partial", "contained", "containing", "corner"])
def test_warped_mortar_with_rectangular_footprint(name: str) -> None:
    box, area = RECTANGLES[name]
    y = _rect_mortar(*box, h=[0.1, 0.3, -0.05, 0.2])
    q = _pair(SQUARE, y)
    status, nv, g, d, m, _ = _kernel(q)
    assert status == STATUS_OK and nv >= 3
    assert abs(d.sum() - area) <= EXACT_TOL, (d.sum(), area)
    gr, dr, mr = _reference_on_square(np.zeros(4), y, _overlap_box(*box))
    for got, ref in ((g, gr), (d, dr), (m, mr)):
        assert np.abs(got - ref).max() <= EXACT_TOL, (np.abs(got - ref).max(), EXACT_TOL)


@pytest.mark.parametrize("tilt", [0.0, 0.3, 1.2])
def test_mortar_not_facing_contributes_nothing(tilt: float) -> None:
    # counter-clockwise seen from +z: normal along +n0 (tilted about the x axis, still n.n0 > 0)
    y = _rect_mortar(0.2, 0.9, 0.1, 0.8, h=0.05)[::-1].copy()
    y[:, 2] += np.tan(tilt) * (y[:, 1] - 0.45)
    q = _pair(SQUARE, y)
    status, nv, g, d, m, _ = _kernel(q)
    assert status == STATUS_OK and nv == 0
    for arr in (g, d, m):
        np.testing.assert_array_equal(arr, 0.0)
    assert clip_polygon_area(q.reshape(8, 3)) == (STATUS_OK, 0.0)
    # the same face flipped (facing) does contribute
    assert clip_polygon_area(_pair(SQUARE, y[::-1]).reshape(8, 3))[1] > 0.1


def _tilted_mortar(cosine: float) -> np.ndarray:
    """A facing mortar rectangle over the unit square, turned about the line y = 0.45, z = 0.05
    until its normal is at the given cosine to the nonmortar normal (c = -n_m . n0)."""
    theta = np.arccos(cosine)
    y = _rect_mortar(0.2, 0.9, 0.1, 0.8, h=0.05)
    dy, dz = y[:, 1] - 0.45, y[:, 2] - 0.05
    y[:, 1] = 0.45 + dy * np.cos(theta) - dz * np.sin(theta)
    y[:, 2] = 0.05 + dy * np.sin(theta) + dz * np.cos(theta)
    return y


def test_facing_weight_fades_in_smoothly() -> None:
    assert facing_weight(FACING_MIN) == 0.0 and facing_weight(FACING_MIN - 1e-3) == 0.0
    assert facing_weight(FACING_FULL) == 1.0 and facing_weight(1.0) == 1.0
    mid = 0.5 * (FACING_MIN + FACING_FULL)
    assert facing_weight(mid) == pytest.approx(0.5, abs=EXACT_TOL)
    # C1: the one-sided slopes at both ends are zero
    h = 1e-7
    for c in (FACING_MIN, FACING_FULL):
        for side in (-1.0, 1.0):
            slope = abs(facing_weight(c + side * h) - facing_weight(c)) / h
            assert slope <= 1e-5, (c, side, slope)


def test_weighted_gap_is_continuous_through_the_facing_threshold() -> None:
    # a mortar face turned from head-on towards edge-on: its weighted gaps fall to zero without
    # a jump (a hard cut at FACING_MIN would drop them from a finite value to zero)
    cosines = np.linspace(FACING_FULL + 0.05, FACING_MIN - 0.05, 401)
    g = np.array([_kernel(_pair(SQUARE, _tilted_mortar(c)))[2] for c in cosines])
    assert np.abs(g[0]).max() > 1e-3  # the steep face does carry a gap at full weight
    assert np.array_equal(g[-1], np.zeros(4))
    steps = np.abs(np.diff(g, axis=0)).max()
    assert steps <= 1e-2 * np.abs(g).max(), (steps, np.abs(g).max())  # a hard cut: 0.16
    # sum D_AB is the weight times the area of the clip polygon: all of it from FACING_FULL on,
    # half of it in the middle of the band
    for c, weight in ((FACING_FULL + 0.01, 1.0), (0.5 * (FACING_MIN + FACING_FULL), 0.5)):
        q = _pair(SQUARE, _tilted_mortar(c))
        status, nv, _, d, _, _ = _kernel(q)
        st, area = clip_polygon_area(q.reshape(8, 3))
        assert status == st == STATUS_OK and nv > 0 and area > 0.0
        assert abs(d.sum() - weight * area) <= EXACT_TOL * area, (c, d.sum(), weight * area)


def test_slivers_are_dropped() -> None:
    for width, kept in ((0.1 * SLIVER_3D, False), (100.0 * SLIVER_3D, True)):
        q = _pair(SQUARE, _rect_mortar(1.0 - width, 2.0, 0.0, 1.0, h=0.1))
        status, nv, g, d, m, _ = _kernel(q)
        assert status == STATUS_OK
        assert (nv > 0) == kept, (width, nv)
        if kept:
            assert abs(d.sum() - width) <= 1e-6 * width, (d.sum(), width)
            np.testing.assert_allclose(d.sum(axis=1), m.sum(axis=1), rtol=0, atol=1e-20)
        else:
            for arr in (g, d, m):
                np.testing.assert_array_equal(arr, 0.0)


# --------------------------------------------------------------------------- 2. D and M


@pytest.mark.parametrize("delta", [0.0, 0.1])
def test_coincident_squares_give_the_face_mass_matrix(delta: float) -> None:
    perm = [0, 3, 2, 1]  # mortar node C sits on nonmortar node perm[C]
    y = SQUARE[perm] + [0.0, 0.0, delta]
    status, nv, g, d, m, _ = _kernel(_pair(SQUARE, y))
    assert status == STATUS_OK and nv >= 4
    assert np.abs(d - FACE_MASS).max() <= EXACT_TOL, (np.abs(d - FACE_MASS).max(), EXACT_TOL)
    assert np.abs(m - FACE_MASS[:, perm]).max() <= EXACT_TOL, np.abs(m - FACE_MASS[:, perm]).max()
    np.testing.assert_allclose(g, delta / 4, rtol=0, atol=EXACT_TOL)


def test_coincident_warped_faces() -> None:
    # a warped face against the same surface (opposite orientation): zero gap, D = M reordered
    x = SQUARE.copy()
    x[:, 2] = 0.1 * np.array([1.0, -1.0, 1.0, -1.0])
    perm = [0, 3, 2, 1]
    status, nv, g, d, m, _ = _kernel(_pair(x, x[perm]))
    assert status == STATUS_OK and nv >= 4
    assert np.abs(d - FACE_MASS).max() <= EXACT_TOL
    assert np.abs(m - FACE_MASS[:, perm]).max() <= EXACT_TOL
    assert np.abs(g).max() <= EXACT_TOL, np.abs(g).max()


# --------------------------------------------------------------------------- 3. sum rule


def test_sum_rule_on_random_pairs() -> None:
    rng = np.random.default_rng(11)
    q = np.array([_random_pair(rng) for _ in range(40)])
    _, d, m = mortar_pairs_3d(q)
    sizes = np.array([_face_size(p) for p in q])
    err = np.abs(d.sum(axis=2) - m.sum(axis=2)).max(axis=1) / sizes**2
    assert err.max() <= EXACT_TOL, (err.max(), EXACT_TOL)
    # D is symmetric and positive on the overlap; sum of D is the clip area
    assert np.abs(d - d.transpose(0, 2, 1)).max() <= EXACT_TOL
    pts, counts = segmentation_polygons_3d(q)
    for p in range(q.shape[0]):
        st, area = clip_polygon_area(q[p].reshape(8, 3))
        assert st == STATUS_OK
        assert abs(d[p].sum() - area) <= EXACT_TOL * sizes[p] ** 2
        # the polygon's own (shoelace) area in 3D
        v = pts[p, : counts[p]]
        shoelace = 0.5 * np.linalg.norm(np.cross(v - v[0], np.roll(v, -1, axis=0) - v[0]).sum(0))
        assert abs(shoelace - area) <= EXACT_TOL * sizes[p] ** 2, (shoelace, area)


# --------------------------------------------------------------------------- 4. gap


@pytest.mark.parametrize("delta", [0.3, 0.01, 0.0, -0.01, -0.2])
def test_gap_of_parallel_flat_faces(delta: float) -> None:
    rng = np.random.default_rng(int(1000 * abs(delta)) + (delta < 0))
    for _ in range(10):
        q = _random_pair(rng, warp=0.0, gap=0.0).reshape(8, 3)
        # move the (flat, coplanar) mortar face along the nonmortar normal by delta
        n0 = pair_frame(q[:4])[3]
        q[4:] += delta * n0
        status, nv, g, d, _, _ = _kernel(q.reshape(24))
        assert status == STATUS_OK and nv >= 3
        size = _face_size(q.reshape(24))
        err = np.abs(g - delta * d.sum(axis=1)).max()
        assert err <= EXACT_TOL * size**3, (err, EXACT_TOL)
        if delta < 0:
            assert np.all(g[d.sum(axis=1) > 1e-12] < 0.0), g
        elif delta > 0:
            assert np.all(g[d.sum(axis=1) > 1e-12] > 0.0), g


# --------------------------------------------------------------------------- 5. invariance


def test_frame_indifference() -> None:
    rng = np.random.default_rng(21)
    q = np.array([_random_pair(rng) for _ in range(30)])
    rots = [random_rotation(rng, 3) for _ in range(q.shape[0])]
    shifts = rng.normal(0.0, 5.0, (q.shape[0], 3))
    qm = np.array([_rigid3(p, r, c) for p, r, c in zip(q, rots, shifts, strict=True)])
    g, d, m = mortar_pairs_3d(q)
    gm, dm, mm = mortar_pairs_3d(qm)
    worst = np.zeros(3)
    for p in range(q.shape[0]):
        # g relative to the weighted gap of a gap of one face size (g itself may be ~0)
        g_scale = _face_size(q[p]) * d[p].sum()
        worst[0] = max(worst[0], np.abs(gm[p] - g[p]).max() / g_scale)
        worst[1] = max(worst[1], _rel(dm[p], d[p]))
        worst[2] = max(worst[2], _rel(mm[p], m[p]))
    assert worst.max() <= INVARIANCE_TOL, (worst, INVARIANCE_TOL)
    areas = np.array([clip_polygon_area(p.reshape(8, 3))[1] for p in q])
    areas_m = np.array([clip_polygon_area(p.reshape(8, 3))[1] for p in qm])
    assert np.abs(areas_m / areas - 1.0).max() <= INVARIANCE_TOL
    pts, counts = segmentation_polygons_3d(q)
    pts_m, counts_m = segmentation_polygons_3d(qm)
    np.testing.assert_array_equal(counts, counts_m)
    for p in range(q.shape[0]):
        moved = pts[p, : counts[p]] @ rots[p].T + shifts[p]
        scale = np.abs(pts_m[p, : counts[p]]).max()
        err = np.abs(pts_m[p, : counts[p]] - moved).max() / scale
        assert err <= INVARIANCE_TOL, (p, err, INVARIANCE_TOL)


# --------------------------------------------------------------------------- 6. gradient


def test_gradient_against_central_differences() -> None:
    rng = np.random.default_rng(31)
    q = np.array([_random_pair(rng, warp=0.05) for _ in range(12)])
    grad = mortar_weighted_gap_gradient_3d(q)
    assert grad.shape == (12, 4, 24)
    hs = 1e-6 * np.array([_face_size(p) for p in q])
    fd = np.empty_like(grad)
    for j in range(24):
        e = np.zeros(24)
        e[j] = 1.0
        gp = mortar_weighted_gap_3d(q + hs[:, None] * e)
        gm = mortar_weighted_gap_3d(q - hs[:, None] * e)
        fd[:, :, j] = (gp - gm) / (2.0 * hs[:, None])
    worst = max(_rel(fd[p], grad[p]) for p in range(q.shape[0]))
    assert worst <= GRADIENT_FD_TOL, (worst, GRADIENT_FD_TOL)
    # invariance: no net force or torque in any row
    for p in range(q.shape[0]):
        for a in range(4):
            ef, et = _momentum_errors(q[p], grad[p, a])
            assert ef <= MOMENTUM_TOL and et <= MOMENTUM_TOL, (p, a, ef, et, MOMENTUM_TOL)


def _gradient_cases() -> dict[str, np.ndarray]:
    """Pairs of every clip topology, degenerate ones included, in random rigid placements."""
    rng = np.random.default_rng(37)
    warped = SQUARE.copy()
    warped[:, 2] = 0.1 * np.array([1.0, -1.0, 1.0, -1.0])
    cases = {f"random_{k}": _random_pair(rng, warp=0.05) for k in range(10)}
    for name, (box, _) in RECTANGLES.items():
        if "disjoint" not in name:
            cases[name] = _pair(SQUARE, _rect_mortar(*box, h=0.05))
    cases["coincident"] = _pair(SQUARE, SQUARE[[0, 3, 2, 1]] + [0.0, 0.0, 0.02])
    cases["coincident_warped"] = _pair(warped, warped[[0, 3, 2, 1]])
    cases["shared_edge"] = _pair(SQUARE, _rect_mortar(0.0, 0.6, 0.3, 1.4, h=0.01))
    rot = (SQUARE[:, :2] - 0.5) @ rotation(np.pi / 4).T + 0.5
    cases["rotated_45"] = _pair(SQUARE, np.column_stack([rot, np.full(4, 0.03)])[::-1])
    cases["steep_faded"] = _pair(SQUARE, _tilted_mortar(0.5 * (FACING_MIN + FACING_FULL)))
    return {
        k: _rigid3(q, random_rotation(rng, 3), rng.normal(0.0, 3.0, 3)) for k, q in cases.items()
    }


def test_forward_mode_gradient_against_the_complex_step() -> None:
    cases = _gradient_cases()
    q = np.array(list(cases.values()))
    grad = mortar_weighted_gap_gradient_3d(q)
    ref = mortar_weighted_gap_gradient_3d_complex_step(q)
    for p, name in enumerate(cases):
        scale = np.abs(ref[p]).max()
        assert scale > 0.0, name
        err = np.abs(grad[p] - ref[p]).max() / scale
        assert err <= FORWARD_TOL, (name, err, FORWARD_TOL)


def test_analytic_plane_jacobian_against_the_complex_step() -> None:
    """The frame's analytic derivatives equal the complex step of the projection."""
    rng = np.random.default_rng(11)
    cases = list(_gradient_cases().values()) + [rng.normal(0.0, 3.0, 24) for _ in range(20)]
    for k, q in enumerate(cases):
        xy = np.asarray(q, dtype=np.float64).reshape(8, 3)
        jac = np.empty((24, 24))
        ref = np.empty((24, 24))
        plane_jacobian(xy, jac)
        plane_jacobian_complex_step(xy, ref)
        err = np.abs(jac - ref).max() / np.abs(ref).max()
        assert err <= FORWARD_TOL, (k, err, FORWARD_TOL)


def test_forward_mode_values_equal_the_value_kernel_bit_for_bit() -> None:
    for name, q in _gradient_cases().items():
        status, nv, g, d, m, _ = _kernel(q)
        gt = np.empty(4)
        dt = np.empty((4, 4))
        mt = np.empty((4, 4))
        grad = np.empty((4, 24))
        st, nt = segment_pair_gradient(q.reshape(8, 3), gt, dt, mt, grad)
        assert (st, nt) == (status, nv), name
        for a, b in ((gt, g), (dt, d), (mt, m)):
            np.testing.assert_array_equal(a, b, err_msg=name)


def test_gradient_is_zero_without_overlap() -> None:
    q = np.array(
        [
            _pair(SQUARE, _rect_mortar(1.2, 2.0, 0.0, 1.0, h=0.1)),
            _pair(SQUARE, _rect_mortar(0.2, 0.9, 0.1, 0.8, h=0.1)[::-1]),  # not facing
        ]
    )
    np.testing.assert_array_equal(mortar_weighted_gap_gradient_3d(q), 0.0)


# --------------------------------------------------------------------------- 7. Hessian


def test_hessian_symmetric_and_against_central_differences() -> None:
    rng = np.random.default_rng(41)
    q = np.array([_random_pair(rng, warp=0.05) for _ in range(4)])
    lam = rng.uniform(0.5, 2.0, (4, 4))
    hess = mortar_weighted_gap_hessian_3d(q, lam)
    assert hess.shape == (4, 24, 24)
    np.testing.assert_array_equal(hess, hess.transpose(0, 2, 1))
    hs = 1e-5 * np.array([_face_size(p) for p in q])
    ref = np.empty_like(hess)
    for j in range(24):
        e = np.zeros(24)
        e[j] = 1.0
        gp = np.einsum("pa,pai->pi", lam, mortar_weighted_gap_gradient_3d(q + hs[:, None] * e))
        gm = np.einsum("pa,pai->pi", lam, mortar_weighted_gap_gradient_3d(q - hs[:, None] * e))
        ref[:, :, j] = (gp - gm) / (2.0 * hs[:, None])
    for p in range(q.shape[0]):
        # the reference itself is symmetric: the gradient is a gradient
        asym = _rel(ref[p], ref[p].T)
        assert asym <= HESSIAN_FD_TOL, (p, asym, HESSIAN_FD_TOL)
        err = _rel(hess[p], ref[p])
        assert err <= HESSIAN_FD_TOL, (p, err, HESSIAN_FD_TOL)
        # translations are in the null space
        for k in range(3):
            t = np.tile(np.eye(3)[k], 8)
            assert np.abs(hess[p] @ t).max() <= HESSIAN_FD_TOL * np.abs(hess[p]).max()


# --------------------------------------------------------------------------- 8. discrete gradient


def _step(rng: np.random.Generator, q_n: np.ndarray, size: float) -> np.ndarray:
    """A large rigid motion about the pair's centre plus a deformation of the given size."""
    centre = q_n.reshape(8, 3).mean(axis=0)
    axis = rng.normal(0.0, 1.0, 3)
    axis /= np.linalg.norm(axis)
    angle = rng.uniform(-0.8, 0.8)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rot = np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * k @ k
    moved = _rigid3(q_n - np.tile(centre, 8), rot, centre + rng.normal(0.0, 0.3, 3))
    return moved + rng.uniform(-size, size, 24) * _face_size(q_n)


def _discrete_gradient(q_n: np.ndarray, q_1: np.ndarray) -> tuple[np.ndarray, ...]:
    z = 0.5 * (q_n + q_1)
    g_n = mortar_weighted_gap_3d(q_n)
    g_1 = mortar_weighted_gap_3d(q_1)
    grad_mid = mortar_weighted_gap_gradient_3d(z)
    dg = projected_discrete_gradient(g_n, g_1, grad_mid, q_n, q_1, 3)
    return dg, g_n, g_1, grad_mid, z


def _directionality(dg: np.ndarray, g_n: np.ndarray, g_1: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """|DG . dq - (g_1 - g_n)| / (|g_n| + |g_1| + sum |DG dq|) per row."""
    lhs = np.einsum("pai,pi->pa", dg, dq)
    scale = np.abs(g_n) + np.abs(g_1) + np.abs(dg * dq[:, None, :]).sum(axis=2)
    out: np.ndarray = np.abs(lhs - (g_1 - g_n)) / np.where(scale > 0.0, scale, 1.0)
    return out


@pytest.mark.parametrize("size", [1e-6, 1e-3, 0.03, 0.1])
def test_discrete_gradient_directional_and_momentum_free(size: float) -> None:
    rng = np.random.default_rng(51 + int(-np.log10(size)))
    q_n = np.array([_random_pair(rng, warp=0.05) for _ in range(16)])
    q_1 = np.array([_step(rng, p, size) for p in q_n])
    dg, g_n, g_1, grad_mid, z = _discrete_gradient(q_n, q_1)
    err = _directionality(dg, g_n, g_1, q_1 - q_n)
    assert err.max() <= DIRECTIONALITY_TOL, (err.max(), DIRECTIONALITY_TOL)
    # the midpoint gradient alone is not directional for finite deforming steps
    if size >= 0.03:
        assert _directionality(grad_mid, g_n, g_1, q_1 - q_n).max() > 1e3 * DIRECTIONALITY_TOL
    worst = 0.0
    for p in range(q_n.shape[0]):
        for a in range(4):
            worst = max(worst, *_momentum_errors(z[p], dg[p, a]))
    assert worst <= MOMENTUM_TOL, (worst, MOMENTUM_TOL)


def test_discrete_gradient_for_a_finite_rigid_motion_is_the_midpoint_gradient() -> None:
    rng = np.random.default_rng(61)
    q_n = np.array([_random_pair(rng, warp=0.05) for _ in range(16)])
    q_1 = np.array([_step(rng, p, 0.0) for p in q_n])
    dg, g_n, g_1, grad_mid, _ = _discrete_gradient(q_n, q_1)
    # the correction is dropped: w = P_z dq vanishes to round-off (well below RIGID_RTOL)
    np.testing.assert_array_equal(dg, grad_mid)
    err = _directionality(dg, g_n, g_1, q_1 - q_n)
    assert err.max() <= DIRECTIONALITY_TOL, (err.max(), DIRECTIONALITY_TOL)
    assert RIGID_RTOL < 1e-12


def test_discrete_gradient_tends_to_the_midpoint_gradient() -> None:
    rng = np.random.default_rng(71)
    q_n = np.array([_random_pair(rng, warp=0.05) for _ in range(8)])
    direction = rng.uniform(-1.0, 1.0, q_n.shape) * np.array([_face_size(p) for p in q_n])[:, None]
    errors = []
    for size in (1e-2, 1e-3, 1e-4):
        q_1 = q_n + size * direction
        dg, _, _, grad_mid, _ = _discrete_gradient(q_n, q_1)
        errors.append(max(_rel(dg[p], grad_mid[p]) for p in range(q_n.shape[0])))
    # second order: DG - grad(z) = O(|dq|^2) (ratio ~ 1/100 per decade)
    assert errors[2] <= 1e-6, errors
    assert errors[1] <= 0.05 * errors[0] and errors[2] <= 0.05 * errors[1], errors
    # dq = 0: exactly the gradient
    dg, _, _, grad_mid, _ = _discrete_gradient(q_n, q_n.copy())
    np.testing.assert_array_equal(dg, grad_mid)


# --------------------------------------------------------------------------- 9. wrappers


def test_vectorised_wrappers_agree_with_the_kernel() -> None:
    rng = np.random.default_rng(81)
    q = np.array(
        [_random_pair(rng) for _ in range(5)]
        + [
            _pair(SQUARE, _rect_mortar(1.2, 2.0, 0.0, 1.0, h=0.1)),  # disjoint
            _pair(SQUARE, _rect_mortar(0.2, 0.9, 0.1, 0.8, h=0.1)[::-1]),  # not facing
            _pair(SQUARE, SQUARE[[0, 3, 2, 1]]),  # coincident
        ]
    )
    g, d, m = mortar_pairs_3d(q)
    np.testing.assert_array_equal(mortar_weighted_gap_3d(q), g)
    grad = mortar_weighted_gap_gradient_3d(q)
    pts, counts = segmentation_polygons_3d(q)
    assert pts.shape == (q.shape[0], MAX_POLY, 3) and counts.shape == (q.shape[0],)
    for p in range(q.shape[0]):
        status, nv, gk, dk, mk, poly = _kernel(q[p])
        assert status == STATUS_OK
        assert counts[p] == nv
        for a, b in ((g[p], gk), (d[p], dk), (m[p], mk)):
            assert np.abs(a - b).max() <= EXACT_TOL * max(np.abs(b).max(), 1e-300)
        frame = pair_frame(q[p].reshape(8, 3)[:4])
        np.testing.assert_allclose(
            pts[p, :nv], frame[0] + poly @ frame[1:3], rtol=0, atol=EXACT_TOL * 10
        )
        np.testing.assert_array_equal(pts[p, nv:], 0.0)
        # one complex-step column of the gradient by hand
        j = int(rng.integers(24))
        xy = q[p].astype(complex).reshape(8, 3)
        xy[j // 3, j % 3] += 1j * COMPLEX_STEP
        gc = np.empty(4, complex)
        dc = np.empty((4, 4), complex)
        mc = np.empty((4, 4), complex)
        polyc = np.empty((MAX_POLY, 2), complex)
        st, _ = segment_pair(xy, gc, dc, mc, polyc)
        assert st == STATUS_OK
        np.testing.assert_allclose(grad[p, :, j], gc.imag / COMPLEX_STEP, rtol=1e-14, atol=0)
        np.testing.assert_allclose(gc.real, gk, rtol=0, atol=EXACT_TOL * np.abs(gk).max())
    # an empty batch
    g0, d0, m0 = mortar_pairs_3d(np.empty((0, 24)))
    assert g0.shape == (0, 4) and d0.shape == (0, 4, 4) and m0.shape == (0, 4, 4)


@pytest.mark.parametrize("shape", [(24,), (2, 23), (2, 8, 3), (1, 25)])
def test_wrong_shapes_raise(shape: tuple[int, ...]) -> None:
    bad = np.zeros(shape)
    for fn in (
        mortar_pairs_3d,
        mortar_weighted_gap_3d,
        mortar_weighted_gap_gradient_3d,
        segmentation_polygons_3d,
    ):
        with pytest.raises(ValueError, match="shape"):
            fn(bad)
    with pytest.raises(ValueError):
        mortar_weighted_gap_hessian_3d(bad, np.ones((2, 4)))


def test_wrong_multiplier_shape_raises() -> None:
    q = _pair(SQUARE, _rect_mortar(0.5, 1.5, 0.25, 1.25, h=0.1))[None]
    with pytest.raises(ValueError):
        mortar_weighted_gap_hessian_3d(q, np.ones((1, 3)))


def test_bow_tie_nonmortar_raises() -> None:
    # a generic bow-tie: nodes 3 and 4 of a quad swapped (the centre normal is well defined)
    bow = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.1, 1.0, 0.0], [1.0, 1.2, 0.0]])
    good = _pair(SQUARE, _rect_mortar(0.5, 1.5, 0.25, 1.25, h=0.1))
    bad = _pair(bow, _rect_mortar(0.2, 0.8, 0.2, 0.8, h=0.1))
    assert _kernel(bad)[0] == STATUS_NONCONVEX
    assert clip_polygon_area(bad.reshape(8, 3))[0] == STATUS_NONCONVEX
    q = np.array([good, bad, good])
    for fn in (mortar_pairs_3d, mortar_weighted_gap_3d, mortar_weighted_gap_gradient_3d):
        with pytest.raises(SegmentationError) as info:
            fn(q)
        np.testing.assert_array_equal(info.value.pairs, [1])
        np.testing.assert_array_equal(info.value.status, [STATUS_NONCONVEX])
    with pytest.raises(SegmentationError):
        mortar_weighted_gap_hessian_3d(q, np.ones((3, 4)))
    # the good pairs alone are fine
    mortar_pairs_3d(q[[0, 2]])
