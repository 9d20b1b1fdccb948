"""3D node-to-segment contact: the closest-point kernels (projection, gap, exact derivatives,
invariance, discrete gradient) and the constraint block on two small hex8 boxes (face choice,
hysteresis, covers, values/Jacobian/force matrix/tangent, gaps and pressures)."""

from __future__ import annotations

import numpy as np
import pytest

from emcontact.assembly.internal_force import ForceMode
from emcontact.contact.nts_3d import (
    ProjectionError,
    nts_evaluate_3d,
    nts_gap_3d,
    nts_gap_gradient_3d,
    nts_gap_hessian_3d,
    nts_projection_3d,
)
from emcontact.contact.nts_contact_3d import (
    XI_HYSTERESIS,
    NodeToSegmentContact3D,
    nodal_face_areas,
)
from emcontact.contact.projected_gradient import (
    net_force_and_torque_3d,
    projected_discrete_gradient,
)
from emcontact.mesh.generate import box
from emcontact.mesh.mesh import CellType
from emcontact.mesh.topology import boundary_facets

CORNERS = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])


def _shape(xi: float, eta: float) -> np.ndarray:
    return 0.25 * (1.0 + CORNERS[:, 0] * xi) * (1.0 + CORNERS[:, 1] * eta)


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _warped_face(rng: np.random.Generator, warp: float = 0.15) -> np.ndarray:
    """A unit-ish quad in the xy-plane (outward +z), perturbed and warped, then rotated."""
    face = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    face += 0.1 * rng.standard_normal((4, 3)) * np.array([1.0, 1.0, 0.0])
    face[:, 2] += warp * np.array([1.0, -1.0, 1.0, -1.0]) * rng.uniform(0.5, 1.0)
    return face


def _random_pair(rng: np.random.Generator, spread: float = 1.1) -> np.ndarray:
    face = _warped_face(rng)
    xi, eta = rng.uniform(-spread, spread, 2)
    p = _shape(xi, eta) @ face
    xs = p + np.array([0.0, 0.0, rng.uniform(-0.3, 0.3)]) + 0.05 * rng.standard_normal(3)
    rot, shift = _rotation(rng), rng.standard_normal(3)
    return np.concatenate([xs, face.ravel()]).reshape(5, 3) @ rot.T + shift


def _pairs(rng: np.random.Generator, n: int, spread: float = 1.1) -> np.ndarray:
    return np.stack([_random_pair(rng, spread).ravel() for _ in range(n)])


# --------------------------------------------------------------------------- kernels
def test_flat_face_analytic_projection_and_gap(rng) -> None:
    # an affine (parallelogram) face: x = c + xi u + eta v, linear least squares
    for _ in range(20):
        c, u, v = rng.standard_normal(3), rng.standard_normal(3), rng.standard_normal(3)
        face = np.array([c + s * u + t * v for s, t in CORNERS])
        xs = c + rng.uniform(-1.5, 1.5) * u + rng.uniform(-1.5, 1.5) * v
        xs = xs + rng.standard_normal(3)
        local = np.concatenate([xs, face.ravel()])[None]
        sol = np.linalg.lstsq(np.stack([u, v], axis=1), xs - c, rcond=None)[0]
        n = np.cross(u, v) / np.linalg.norm(np.cross(u, v))
        np.testing.assert_allclose(nts_projection_3d(local)[0], sol, rtol=0, atol=1e-12)
        assert nts_gap_3d(local)[0] == pytest.approx((xs - c) @ n, abs=1e-13)
    # the unit square face of a box top, outward +z: gap = height, xi = 2 x - 1
    face = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [1.0, 1.0, 1.0], [0.0, 1.0, 1.0]])
    for xs, g in (([0.3, 0.8, 1.25], 0.25), ([0.6, 0.1, 0.9], -0.1)):
        local = np.concatenate([xs, face.ravel()])[None]
        assert nts_gap_3d(local)[0] == pytest.approx(g, abs=1e-15)
        np.testing.assert_allclose(
            nts_projection_3d(local)[0], [2 * xs[0] - 1, 2 * xs[1] - 1], atol=1e-15
        )
    # reversed orientation (clockwise from +z): the outward normal is -z, the sign flips
    local = np.concatenate([[0.3, 0.8, 1.25], face[::-1].ravel()])[None]
    assert nts_gap_3d(local)[0] == pytest.approx(-0.25, abs=1e-15)


def test_warped_face_projection_against_dense_sampling(rng) -> None:
    s = np.linspace(-1.2, 1.2, 1201)
    xi_g, eta_g = np.meshgrid(s, s, indexing="ij")
    shp = 0.25 * (1 + CORNERS[:, 0] * xi_g[..., None]) * (1 + CORNERS[:, 1] * eta_g[..., None])
    worst_xi = worst_d = 0.0
    for _ in range(6):
        x = _random_pair(rng, spread=0.9)
        xs, face = x[0], x[1:]
        pts = shp @ face  # (1201, 1201, 3)
        dist = np.linalg.norm(pts - xs, axis=2)
        i, j = np.unravel_index(np.argmin(dist), dist.shape)
        local = x.ravel()[None]
        g, xi, n, ok = nts_evaluate_3d(local)
        assert ok[0]
        worst_xi = max(worst_xi, np.abs(xi[0] - [s[i], s[j]]).max())
        # the exact minimum lies below every sample, by at most the sampling error
        worst_d = max(worst_d, dist[i, j] - abs(g[0]))
        assert abs(g[0]) <= dist[i, j] + 1e-14
        # stationarity: d is parallel to the normal, |g| = |d|
        p = _shape(*xi[0]) @ face
        np.testing.assert_allclose(xs - p, g[0] * n[0], atol=1e-13)
    assert worst_xi <= 4e-3  # grid spacing 2e-3
    assert worst_d <= 1e-5


def test_strongly_warped_faces_converge_to_a_minimum(rng) -> None:
    # warped faces, nodes up to a face width away (also on the concave side, where the plain
    # Newton matrix is indefinite at the centre): the projection converges to a minimum
    local = []
    for _ in range(500):
        face = _warped_face(rng, warp=0.8)
        xs = _shape(*rng.uniform(-1.5, 1.5, 2)) @ face + [0.0, 0.0, rng.uniform(-1.0, 1.0)]
        local.append(np.concatenate([xs, face.ravel()]))
    local = np.array(local)
    g, xi, n, ok = nts_evaluate_3d(local)
    assert ok.all()
    for p in range(local.shape[0]):
        x = local[p].reshape(5, 3)
        xs, face = x[0], x[1:]
        d = xs - _shape(*xi[p]) @ face
        np.testing.assert_allclose(d, g[p] * n[p], rtol=0, atol=1e-12)
        # second-order condition: [[a.a, a.b - d.c], [., b.b]] positive semi-definite
        dxi = 0.25 * CORNERS[:, 0] * (1 + CORNERS[:, 1] * xi[p, 1])
        deta = 0.25 * CORNERS[:, 1] * (1 + CORNERS[:, 0] * xi[p, 0])
        a, b = dxi @ face, deta @ face
        c = 0.25 * (CORNERS[:, 0] * CORNERS[:, 1]) @ face
        m = np.array([[a @ a, a @ b - d @ c], [a @ b - d @ c, b @ b]])
        assert np.linalg.eigvalsh(m).min() >= -1e-12 * np.trace(m)


def test_gap_sign_on_a_warped_face(rng) -> None:
    for _ in range(10):
        face = _warped_face(rng)
        for h in (0.2, -0.2):
            xs = _shape(0.1, -0.3) @ face + np.array([0.0, 0.0, h])
            g = nts_gap_3d(np.concatenate([xs, face.ravel()])[None])[0]
            assert np.sign(g) == np.sign(h)
            assert abs(g) <= abs(h)


def test_gradient_against_central_differences_and_closed_form(rng) -> None:
    local = _pairs(rng, 20)
    grad = nts_gap_gradient_3d(local)
    h = 1e-6
    fd = np.empty_like(grad)
    for j in range(15):
        e = np.zeros(15)
        e[j] = h
        fd[:, j] = (nts_gap_3d(local + e) - nts_gap_3d(local - e)) / (2 * h)
    rel = np.abs(grad - fd).max() / np.abs(grad).max()
    assert rel <= 1e-7
    # closed form [n, -N_1 n, ..., -N_4 n]
    _, xi, n, _ = nts_evaluate_3d(local)
    closed = np.concatenate(
        [n[:, None, :], -np.array([_shape(*x) for x in xi])[:, :, None] * n[:, None, :]], axis=1
    ).reshape(-1, 15)
    np.testing.assert_allclose(grad, closed, rtol=0, atol=1e-14)


def test_hessian_symmetric_and_against_differences_of_the_gradient(rng) -> None:
    local = _pairs(rng, 10)
    lam = rng.uniform(0.5, 2.0, 10)
    hess = nts_gap_hessian_3d(local, lam)
    assert hess.shape == (10, 15, 15)
    np.testing.assert_array_equal(hess, hess.transpose(0, 2, 1))
    h = 1e-6
    fd = np.empty_like(hess)
    for j in range(15):
        e = np.zeros(15)
        e[j] = h
        fd[:, :, j] = (
            lam[:, None]
            * (nts_gap_gradient_3d(local + e) - nts_gap_gradient_3d(local - e))
            / (2 * h)
        )
    assert np.abs(hess - fd).max() / np.abs(hess).max() <= 1e-7
    # pairs without a multiplier get zeros
    lam[3] = 0.0
    assert not np.any(nts_gap_hessian_3d(local, lam)[3])
    # translations are in the null space: rows of H sum to zero over the five nodes
    tr = hess.reshape(10, 15, 5, 3).sum(axis=2)
    assert np.abs(tr).max() <= 1e-12 * np.abs(hess).max()


def test_invariance_under_rigid_motions(rng) -> None:
    local = _pairs(rng, 20)
    g0 = nts_gap_3d(local)
    xi0 = nts_projection_3d(local)
    grad0 = nts_gap_gradient_3d(local).reshape(-1, 5, 3)
    for _ in range(5):
        rot, shift = _rotation(rng), 10.0 * rng.standard_normal(3)
        moved = (local.reshape(-1, 5, 3) @ rot.T + shift).reshape(-1, 15)
        np.testing.assert_allclose(nts_gap_3d(moved), g0, rtol=0, atol=1e-13)
        np.testing.assert_allclose(nts_projection_3d(moved), xi0, rtol=0, atol=1e-12)
        grad = nts_gap_gradient_3d(moved).reshape(-1, 5, 3)
        np.testing.assert_allclose(grad, grad0 @ rot.T, rtol=0, atol=1e-13)


def test_discrete_gradient_directional_and_momentum_free(rng) -> None:
    worst_dir = worst_mom = 0.0
    for amp in (1e-3, 1e-2, 0.1):
        q_n = _pairs(rng, 30)
        q_1 = q_n + amp * rng.standard_normal(q_n.shape)
        z = 0.5 * (q_n + q_1)
        f_n, f_1 = nts_gap_3d(q_n), nts_gap_3d(q_1)
        dg = projected_discrete_gradient(
            f_n[:, None], f_1[:, None], nts_gap_gradient_3d(z)[:, None, :], q_n, q_1, 3
        )[:, 0, :]
        dq = q_1 - q_n
        err = np.abs(np.einsum("pi,pi->p", dg, dq) - (f_1 - f_n))
        worst_dir = max(worst_dir, float(err.max()))
        for p in range(q_n.shape[0]):
            force, torque = net_force_and_torque_3d(z[p], dg[p])
            s = np.abs(dg[p]).sum()
            worst_mom = max(worst_mom, np.abs(force).max() / s)
            worst_mom = max(worst_mom, np.abs(torque).max() / (s * np.abs(z[p]).max()))
    assert worst_dir <= 1e-14
    assert worst_mom <= 1e-14


def test_projection_failure_and_bad_shapes() -> None:
    degenerate = np.zeros((1, 15))
    degenerate[0, :3] = [0.0, 0.0, 1.0]
    with pytest.raises(ProjectionError) as info:
        nts_gap_3d(degenerate)
    assert isinstance(info.value, ValueError)
    assert list(info.value.pairs) == [0]
    with pytest.raises(ProjectionError):
        nts_gap_gradient_3d(degenerate)
    with pytest.raises(ProjectionError):
        nts_gap_hessian_3d(degenerate, np.ones(1))
    g, xi, n, ok = nts_evaluate_3d(degenerate)
    assert not ok[0] and np.isnan(g[0]) and np.all(np.isnan(xi)) and np.all(np.isnan(n))
    with pytest.raises(ValueError, match="15"):
        nts_gap_3d(np.zeros((2, 12)))


# --------------------------------------------------------------------------- the block
def _two_boxes(offset=(0.0, 0.0), overlap: float = 0.02):
    """Box A = [0,1]^3 (2x2x2 cells) below box B (3x3x1 cells) whose bottom is at 1 - overlap."""
    a = box((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (2, 2, 2))
    b = box((0.1 + offset[0], 0.15 + offset[1], 1.0 - overlap), (0.8, 0.7, 0.5), (3, 3, 1))
    off = a.n_nodes
    nodes = np.vstack([a.nodes, b.nodes])
    slave = b.facet_sets["zmin"] + off
    return nodes, a, b, off, slave


def _block(nodes, slave, master, margin: float = 0.1) -> NodeToSegmentContact3D:
    return NodeToSegmentContact3D("b.zmin -> a.zmax", slave, master, nodes.size, margin, 1.0, nodes)


def test_block_face_choice_values_and_gaps() -> None:
    nodes, a, _, _, slave = _two_boxes()
    # master: every boundary face of A; the facing test and the margin leave only the top
    master = boundary_facets(a.cells, CellType.HEX8)
    c = _block(nodes, slave, master, margin=3.0)
    q = nodes.ravel()
    assert c.n_rows == 16 and c.label == "b.zmin -> a.zmax" and not c.is_time_dependent
    np.testing.assert_array_equal(c.row_nodes, np.unique(slave))
    assert not c.evaluable(q).any() and np.all(np.isnan(c.gaps(q)))
    c.begin_step(q, q)
    top = {tuple(f) for f in a.facet_sets["zmax"]}
    faces = c.master_face_of_rows
    assert np.all(faces >= 0)
    for row, f in zip(c.row_nodes, faces, strict=True):
        fx = nodes[master[f]]
        assert tuple(master[f]) in top
        x, y = nodes[row, :2]
        assert fx[:, 0].min() <= x <= fx[:, 0].max() and fx[:, 1].min() <= y <= fx[:, 1].max()
    np.testing.assert_allclose(c.values(q), -0.02, atol=1e-15)
    np.testing.assert_allclose(c.gaps(q), -0.02, atol=1e-15)
    assert c.evaluable(q).all()
    np.testing.assert_allclose(c.tolerance(q, 1e-6), 1e-6)
    # tributary areas add up to the slave surface, pressures are lam / area
    area = c.tributary_areas
    assert area.sum() == pytest.approx(0.8 * 0.7, rel=1e-14)
    lam = np.linspace(1.0, 2.0, c.n_rows)
    np.testing.assert_allclose(c.pressures(q, lam), lam / area)
    np.testing.assert_allclose(
        nodal_face_areas(nodes, a.facet_sets["zmax"]), 0.25 * 0.25 * np.ones((4, 4))
    )
    assert np.all(np.abs(c.projections(q)) <= 1.0)


def test_block_rows_without_face() -> None:
    nodes, a, _, _, slave = _two_boxes(offset=(-0.45, 0.0))  # B overhangs A at x < 0
    c = _block(nodes, slave, a.facet_sets["zmax"])
    q = nodes.ravel()
    c.begin_step(q, q)
    x = nodes[c.row_nodes, 0]
    ev = c.evaluable(q)
    np.testing.assert_array_equal(ev, x > -0.25 * XI_HYSTERESIS)
    assert np.all(np.isnan(c.gaps(q)[~ev])) and np.all(c.values(q)[~ev] == 0.0)
    np.testing.assert_allclose(c.gaps(q)[ev], -0.02, atol=1e-15)
    assert c.jacobian(q).toarray()[~ev].sum() == 0.0
    # far apart: no candidates, no pairs, an empty jacobian
    far = nodes.copy()
    far[np.unique(slave)] += [0.0, 0.0, 5.0]
    c.begin_step(far.ravel(), far.ravel())
    assert not c.evaluable(far.ravel()).any()
    assert c.jacobian(far.ravel()).nnz == 0
    assert c.force_tangent(far.ravel(), far.ravel(), np.ones(c.n_rows), ForceMode.ENDPOINT) is None
    assert c.covers(far.ravel())


def test_block_hysteresis_and_covers() -> None:
    nodes, a, _, off, slave = _two_boxes()
    # tilt the master faces x in [0.5, 1] down a little, so that a fresh choice prefers them
    # (smaller |g|) for a node just past x = 0.5
    top_right = a.facet_sets["zmax"].ravel()
    top_right = np.unique(top_right[np.isclose(nodes[top_right, 0], 1.0)])
    nodes[top_right, 2] -= 0.01
    master = a.facet_sets["zmax"]
    c = _block(nodes, slave, master)
    q0 = nodes.ravel()
    c.begin_step(q0, q0)
    assert c.covers(q0)
    body_b = np.arange(off, nodes.shape[0])
    # the slave column at x = 0.1 + 0.8 / 3 lies on the master faces x in [0, 0.5]: xi ~ 0.47
    x_col = 0.1 + 0.8 / 3.0
    rows = np.flatnonzero(np.isclose(nodes[c.row_nodes, 0], x_col))
    before = c.master_face_of_rows[rows]

    def shifted(dx: float) -> np.ndarray:
        x = nodes.copy()
        x[body_b, 0] += dx
        return x.ravel()

    # xi = 1 + 0.4 XI_HYSTERESIS: within the band, the face is kept ...
    q_in = shifted(0.5 + 0.25 * (1.0 + 0.4 * XI_HYSTERESIS) - x_col - 0.25)
    fresh = _block(nodes, slave, master)
    fresh.begin_step(q_in, q_in)
    assert np.all(fresh.master_face_of_rows[rows] != before)  # ... a new choice would switch
    assert c.covers(q_in)
    c.begin_step(q0, q_in)
    np.testing.assert_array_equal(c.master_face_of_rows[rows], before)
    np.testing.assert_allclose(c.projections(q_in)[rows, 0], 1.0 + 0.4 * XI_HYSTERESIS)
    np.testing.assert_allclose(c.gaps(q_in)[rows], -0.02, atol=1e-14)
    # the column that slid past the far edge of the master surface has no face any more
    gone = np.isclose(nodes[c.row_nodes, 0], 0.9)
    assert not c.evaluable(q_in)[gone].any() and c.evaluable(q_in)[~gone].all()
    # beyond the band the node has left its face and penetrates the neighbour: not covered
    q_out = shifted(0.5 + 0.25 * (1.0 + 2.0 * XI_HYSTERESIS) - x_col - 0.25)
    assert not c.covers(q_out)
    c.begin_step(q0, q_out)
    assert np.all(c.master_face_of_rows[rows] != before)
    assert c.covers(q_out)
    # ... but lifted off the surface (no penetration) it is covered without a new face
    c.begin_step(q0, q0)
    lifted = shifted(0.5 + 0.25 * (1.0 + 2.0 * XI_HYSTERESIS) - x_col - 0.25).reshape(-1, 3)
    lifted[body_b, 2] += 0.05
    assert c.covers(lifted.ravel())


def _deformed(nodes, rng, amp):
    q = nodes.ravel() + amp * rng.standard_normal(nodes.size)
    return q


def test_block_jacobian_and_force_matrices(rng) -> None:
    nodes, a, _, _, slave = _two_boxes()
    c = _block(nodes, slave, a.facet_sets["zmax"])
    q_n = _deformed(nodes, rng, 0.01)
    q_1 = q_n + 0.01 * rng.standard_normal(q_n.size)
    c.begin_step(q_n, q_1)
    assert c.evaluable(q_1).all()
    G = c.jacobian(q_1).toarray()
    assert G.shape == (c.n_rows, nodes.size)
    h = 1e-6
    fd = np.empty_like(G)
    for j in range(nodes.size):
        e = np.zeros(nodes.size)
        e[j] = h
        fd[:, j] = (c.values(q_1 + e) - c.values(q_1 - e)) / (2 * h)
    assert np.abs(G - fd).max() <= 1e-7 * np.abs(G).max()
    z = 0.5 * (q_n + q_1)
    np.testing.assert_allclose(
        c.force_matrix(q_n, q_1, ForceMode.MIDPOINT).toarray(), c.jacobian(z).toarray()
    )
    np.testing.assert_allclose(c.force_matrix(q_n, q_1, ForceMode.ENDPOINT).toarray(), G)


def test_block_discrete_gradient_directional_and_momentum_free(rng) -> None:
    nodes, a, _, _, slave = _two_boxes()
    c = _block(nodes, slave, a.facet_sets["zmax"])
    worst_dir = worst_mom = 0.0
    for _ in range(5):
        q_n = _deformed(nodes, rng, 0.01)
        q_1 = q_n + 0.03 * rng.standard_normal(q_n.size)
        c.begin_step(q_n, q_1)
        F = c.force_matrix(q_n, q_1, ForceMode.DISCRETE_GRADIENT).toarray()
        dphi = c.values(q_1) - c.values(q_n)
        worst_dir = max(worst_dir, float(np.abs(F @ (q_1 - q_n) - dphi).max()))
        z = 0.5 * (q_n + q_1)
        for row in F:
            force, torque = net_force_and_torque_3d(z, row)
            s = np.abs(row).sum()
            worst_mom = max(worst_mom, np.abs(force).max() / s, np.abs(torque).max() / s)
    assert worst_dir <= 1e-14
    assert worst_mom <= 1e-14


@pytest.mark.parametrize("mode", [ForceMode.ENDPOINT, ForceMode.MIDPOINT])
def test_block_force_tangent_against_differences(mode, rng) -> None:
    nodes, a, _, _, slave = _two_boxes()
    c = _block(nodes, slave, a.facet_sets["zmax"])
    q_n = _deformed(nodes, rng, 0.01)
    q_1 = q_n + 0.01 * rng.standard_normal(q_n.size)
    c.begin_step(q_n, q_1)
    lam = rng.uniform(0.5, 1.5, c.n_rows)
    lam[:5] = 0.0
    K = c.force_tangent(q_n, q_1, lam, mode).toarray()
    h = 1e-6
    fd = np.empty_like(K)
    for j in range(nodes.size):
        e = np.zeros(nodes.size)
        e[j] = h
        fp = c.force_matrix(q_n, q_1 + e, mode).T @ lam
        fm = c.force_matrix(q_n, q_1 - e, mode).T @ lam
        fd[:, j] = (fp - fm) / (2 * h)
    assert np.abs(K - fd).max() <= 1e-6 * np.abs(K).max()
    if mode is ForceMode.MIDPOINT:
        Kdg = c.force_tangent(q_n, q_1, lam, ForceMode.DISCRETE_GRADIENT).toarray()
        np.testing.assert_array_equal(Kdg, K)
    assert c.force_tangent(q_n, q_1, np.zeros(c.n_rows), mode) is None
