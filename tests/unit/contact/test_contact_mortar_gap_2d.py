import numpy as np
import pytest

from emcontact.contact import (
    gather_pair_coordinates,
    mortar_gap_from_invariants_2d,
    mortar_integrals_2d,
    mortar_invariants_2d,
    mortar_invariants_jacobian_2d,
    mortar_overlap_2d,
    mortar_pair_nodes,
    mortar_weighted_gap_2d,
    mortar_weighted_gap_gradient_2d,
    nodal_weighted_gaps_2d,
)
from tests.unit.contact.samples import random_pair, rigid, rotation


def _reference(q: np.ndarray, n_quad: int = 12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weighted gap, n_AB, n_AC by direct geometry: clip, then shoot along n_e and solve."""
    x1, x2, y1, y2 = q.reshape(4, 2)
    a = x2 - x1
    b = y2 - y1
    length = np.linalg.norm(a)
    n = np.array([a[1], -a[0]]) / length
    g_w = np.zeros(2)
    n_ab = np.zeros((2, 2))
    n_ac = np.zeros((2, 2))
    if a @ b >= 0:
        return g_w, n_ab, n_ac
    xi_k = [2 * (y - x1) @ a / (a @ a) - 1 for y in (y1, y2)]
    lo, hi = max(-1.0, min(xi_k)), min(1.0, max(xi_k))
    if hi <= lo:
        return g_w, n_ab, n_ac
    pts, wts = np.polynomial.legendre.leggauss(n_quad)
    for p, w in zip(pts, wts, strict=True):
        xi = 0.5 * (lo + hi) + 0.5 * (hi - lo) * p
        weight = 0.5 * (hi - lo) * w * length / 2
        x = x1 + 0.5 * (1 + xi) * a
        gap, t = np.linalg.solve(np.column_stack([n, -b]), y1 - x)  # x + gap n = y1 + t b
        assert -1e-9 <= t <= 1 + 1e-9
        nn = np.array([(1 - xi) / 2, (1 + xi) / 2])
        mm = np.array([1 - t, t])
        g_w += weight * nn * gap
        n_ab += weight * np.outer(nn, nn)
        n_ac += weight * np.outer(nn, mm)
    return g_w, n_ab, n_ac


@pytest.mark.parametrize("seed", range(40))
def test_weighted_gap_and_integrals_match_direct_geometry(seed: int) -> None:
    rng = np.random.default_rng(seed)
    q = random_pair(rng)
    g_ref, ab_ref, ac_ref = _reference(q)
    g = mortar_weighted_gap_2d(q)
    ab, ac = mortar_integrals_2d(q)
    length = np.linalg.norm(q[2:4] - q[0:2])
    scale = length * (length + np.abs(q).max())
    np.testing.assert_allclose(g, g_ref, atol=1e-13 * scale)
    np.testing.assert_allclose(ab, ab_ref, atol=1e-14 * scale)
    np.testing.assert_allclose(ac, ac_ref, atol=1e-13 * scale)
    # sum rule per pair, and the nodal (Puso-Laursen) form of the same gap
    np.testing.assert_allclose(ab.sum(axis=1), ac.sum(axis=1), atol=1e-15 * scale)
    x1, x2, y1, y2 = q.reshape(4, 2)
    a = x2 - x1
    n = np.array([a[1], -a[0]]) / np.linalg.norm(a)
    nodal = (ac @ np.array([y1, y2]) - ab @ np.array([x1, x2])) @ n
    np.testing.assert_allclose(g, nodal, atol=1e-13 * scale)


@pytest.mark.parametrize("seed", range(40))
def test_invariance_under_rigid_motions(seed: int) -> None:
    rng = np.random.default_rng(500 + seed)
    q = random_pair(rng)
    rot = rotation(rng.uniform(0, 2 * np.pi))
    c = rng.normal(0.0, 10.0, 2)
    qm = rigid(q, rot, c)
    length = np.linalg.norm(q[2:4] - q[0:2])
    scale = length * (length + np.linalg.norm(c) + np.abs(q).max())
    np.testing.assert_allclose(
        mortar_weighted_gap_2d(qm), mortar_weighted_gap_2d(q), atol=2e-15 * scale
    )
    np.testing.assert_allclose(
        mortar_invariants_2d(qm), mortar_invariants_2d(q), atol=1e-14 * scale
    )
    ab, ac = mortar_integrals_2d(q)
    abm, acm = mortar_integrals_2d(qm)
    np.testing.assert_allclose(abm, ab, atol=1e-14 * scale)
    np.testing.assert_allclose(acm, ac, atol=1e-14 * scale)
    ov, ovm = mortar_overlap_2d(q), mortar_overlap_2d(qm)
    assert (ov is None) == (ovm is None)
    # the gradient rotates with the configuration
    grad = mortar_weighted_gap_gradient_2d(q).reshape(2, 4, 2)
    gradm = mortar_weighted_gap_gradient_2d(qm).reshape(2, 4, 2)
    np.testing.assert_allclose(gradm, grad @ rot.T, atol=1e-13 * scale)


def _kink_distance(q: np.ndarray) -> float:
    pi = mortar_invariants_2d(q)
    s = pi[1:3] / pi[0]
    return float(min(np.abs(s).min(), np.abs(s - 1).min()))


@pytest.mark.parametrize("seed", range(60))
def test_exact_gradient_against_central_differences(seed: int) -> None:
    rng = np.random.default_rng(2000 + seed)
    q = random_pair(rng)
    while _kink_distance(q) < 1e-2 or mortar_overlap_2d(q) is None:
        q = random_pair(rng)
    length = np.linalg.norm(q[2:4] - q[0:2])
    h = 1e-6 * length
    grad = mortar_weighted_gap_gradient_2d(q)
    fd = np.column_stack(
        [
            (mortar_weighted_gap_2d(q + h * e) - mortar_weighted_gap_2d(q - h * e)) / (2 * h)
            for e in np.eye(8)
        ]
    )
    assert np.abs(grad - fd).max() <= 1e-6 * np.abs(grad).max()
    # invariant form: pi-gradient against central differences in pi-space
    pi = mortar_invariants_2d(q)
    _, dpi = mortar_gap_from_invariants_2d(pi)
    hp = 1e-6 * pi[0]
    fd_pi = np.column_stack(
        [
            (
                mortar_gap_from_invariants_2d(pi + hp * e)[0]
                - mortar_gap_from_invariants_2d(pi - hp * e)[0]
            )
            / (2 * hp)
            for e in np.eye(5)
        ]
    )
    assert np.abs(dpi - fd_pi).max() <= 1e-6 * np.abs(dpi).max()
    # invariant Jacobian against central differences (exact: pi is quadratic)
    jac = mortar_invariants_jacobian_2d(q)
    fd_j = np.column_stack(
        [
            (mortar_invariants_2d(q + h * e) - mortar_invariants_2d(q - h * e)) / (2 * h)
            for e in np.eye(8)
        ]
    )
    assert np.abs(jac - fd_j).max() <= 1e-8 * np.abs(jac).max()


def test_hand_computed_pair() -> None:
    # nonmortar (0,0)->(2,0), body above, outward normal (0,-1); mortar below it, facing up
    q = np.array([0.0, 0.0, 2.0, 0.0, 1.5, -0.1, 0.5, -0.3])
    xi_a, xi_b = mortar_overlap_2d(q)
    assert (xi_a, xi_b) == pytest.approx((-0.5, 0.5))
    # gap goes linearly from 0.3 (at x = 0.5) to 0.1 (at x = 1.5); dgamma = dx
    x = np.linspace(0.5, 1.5, 200001)
    gap = 0.3 - 0.2 * (x - 0.5)
    n1, n2 = 1 - x / 2, x / 2
    ref = [np.trapezoid(n1 * gap, x), np.trapezoid(n2 * gap, x)]
    np.testing.assert_allclose(mortar_weighted_gap_2d(q), ref, rtol=1e-9)
    # segments that do not face each other, or do not overlap, contribute nothing
    same_direction = np.array([0.0, 0.0, 2.0, 0.0, 0.5, -0.1, 1.5, -0.3])
    assert mortar_overlap_2d(same_direction) is None
    np.testing.assert_array_equal(mortar_weighted_gap_2d(same_direction), 0.0)
    beside = np.array([0.0, 0.0, 2.0, 0.0, 3.5, -0.1, 2.5, -0.3])
    assert mortar_overlap_2d(beside) is None
    np.testing.assert_array_equal(mortar_weighted_gap_gradient_2d(beside), 0.0)
    # penetration gives a negative weighted gap
    assert np.all(mortar_weighted_gap_2d(q * np.array([1, 1, 1, 1, 1, -1, 1, -1])) < 0)


def _flat_interface(
    x_nonmortar: np.ndarray, x_mortar: np.ndarray, g0: float, rot: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Nonmortar surface on y = 0 (body above), mortar surface on y = -g0 (body below)."""
    ns = x_nonmortar.size
    pts = np.concatenate(
        [
            np.column_stack([x_nonmortar, np.zeros(ns)]),
            np.column_stack([x_mortar, -g0 * np.ones(x_mortar.size)]),
        ]
    )
    pts = pts @ rot.T + c
    nonmortar_segments = np.column_stack([np.arange(ns - 1), np.arange(1, ns)])
    mortar_ids = ns + np.arange(x_mortar.size)
    mortar_segments = np.column_stack([mortar_ids[1:], mortar_ids[:-1]])  # right to left
    return pts, nonmortar_segments, mortar_segments, np.arange(ns)


@pytest.mark.parametrize("seed", range(10))
def test_sum_rule_and_constant_gap_on_a_flat_non_matching_interface(seed: int) -> None:
    rng = np.random.default_rng(3000 + seed)
    n_s = int(rng.integers(2, 6))
    x_nonmortar = np.concatenate([[0.0], np.sort(rng.uniform(0.0, 1.0, n_s - 2)), [1.0]])
    x_mortar = np.concatenate(
        [[-0.3], np.sort(rng.uniform(0.0, 1.0, int(rng.integers(1, 7)))), [1.25]]
    )
    g0 = float(rng.uniform(-0.1, 0.1))
    rot = rotation(rng.uniform(0, 2 * np.pi))
    c = rng.normal(0.0, 5.0, 2)
    pts, nms, ms, nm_nodes = _flat_interface(x_nonmortar, x_mortar, g0, rot, c)
    pairs = np.array([(i, j) for i in range(nms.shape[0]) for j in range(ms.shape[0])])
    nodes = mortar_pair_nodes(nms, ms, pairs)
    q = gather_pair_coordinates(pts, nodes)
    n_ab, n_ac = mortar_integrals_2d(q)
    # nodal integrals: int N_A over the nonmortar surface (piecewise linear hat functions)
    seg_len = np.diff(x_nonmortar)
    int_n = np.zeros(n_s)
    int_n[:-1] += seg_len / 2
    int_n[1:] += seg_len / 2
    sum_ab = nodal_weighted_gaps_2d(n_ab.sum(axis=2), nodes, pts.shape[0])[nm_nodes]
    sum_ac = nodal_weighted_gaps_2d(n_ac.sum(axis=2), nodes, pts.shape[0])[nm_nodes]
    np.testing.assert_allclose(sum_ab, int_n, rtol=0, atol=1e-14)
    np.testing.assert_allclose(sum_ac, int_n, rtol=0, atol=1e-14)
    np.testing.assert_allclose(sum_ab, sum_ac, rtol=0, atol=1e-15)
    gaps = nodal_weighted_gaps_2d(mortar_weighted_gap_2d(q), nodes, pts.shape[0])[nm_nodes]
    np.testing.assert_allclose(gaps, g0 * int_n, rtol=0, atol=1e-14)


def test_single_and_batched_shapes_agree() -> None:
    rng = np.random.default_rng(9)
    q = np.array([random_pair(rng) for _ in range(25)])
    g = mortar_weighted_gap_2d(q)
    grad = mortar_weighted_gap_gradient_2d(q)
    ab, ac = mortar_integrals_2d(q)
    assert g.shape == (25, 2) and grad.shape == (25, 2, 8) and ab.shape == (25, 2, 2)
    for p in range(25):
        np.testing.assert_array_equal(mortar_weighted_gap_2d(q[p]), g[p])
        np.testing.assert_array_equal(mortar_weighted_gap_2d(q[p].reshape(4, 2)), g[p])
        np.testing.assert_array_equal(mortar_weighted_gap_gradient_2d(q[p]), grad[p])
        np.testing.assert_array_equal(mortar_integrals_2d(q[p])[1], ac[p])
    np.testing.assert_array_equal(mortar_weighted_gap_2d(q.reshape(25, 4, 2)), g)
    with pytest.raises(ValueError):
        mortar_weighted_gap_2d(np.zeros(7))
