import numpy as np
import pytest

from emcontact.contact import (
    closest_segment,
    closest_segments,
    net_force_and_torque_2d,
    nts_constraint,
    nts_constraints,
    nts_convective_coordinate,
    nts_convective_coordinates,
    nts_discrete_gradient,
    nts_discrete_gradient_tangent,
    nts_discrete_gradients,
    nts_gap,
    nts_gaps,
    nts_gradient,
    nts_gradients,
)
from tests.unit.contact.samples import rotation


def _phi(q: np.ndarray) -> float:
    return nts_constraint(q[0:2], q[2:4], q[4:6])


def _random_q(rng: np.random.Generator) -> np.ndarray:
    x1 = rng.normal(0.0, 2.0, 2)
    a = rng.normal(0.0, 1.0, 2)
    xs = x1 + rng.uniform(-0.2, 1.2) * a + rng.normal(0.0, 0.3, 2)
    return np.concatenate([xs, x1, x1 + a])


def test_sign_convention_single_segment() -> None:
    # master body above the edge (0,0)->(1,0): outward normal (0,-1)
    x1, x2 = np.array([0.0, 0.0]), np.array([1.0, 0.0])
    outside = np.array([0.5, -0.2])
    inside = np.array([0.25, 0.1])
    assert nts_constraint(outside, x1, x2) == pytest.approx(0.2)
    assert nts_gap(outside, x1, x2) == pytest.approx(0.2)
    assert nts_convective_coordinate(outside, x1, x2) == pytest.approx(0.5)
    assert nts_gap(inside, x1, x2) == pytest.approx(-0.1)
    assert nts_convective_coordinate(inside, x1, x2) == pytest.approx(0.25)
    # Phi = |a| g
    x2_long = np.array([3.0, 0.0])
    assert nts_constraint(outside, x1, x2_long) == pytest.approx(3.0 * 0.2)
    assert nts_gap(outside, x1, x2_long) == pytest.approx(0.2)
    # gradient w.r.t. the slave node is |a| n
    np.testing.assert_allclose(nts_gradient(outside, x1, x2_long)[:2], [0.0, -3.0])


def test_sign_convention_on_a_ccw_square() -> None:
    nodes = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    edges = np.array([[0, 1], [1, 2], [2, 3], [3, 0]])  # CCW: body on the left
    segs = nodes[edges]
    cases = [
        (np.array([1.3, 0.5]), 1, 0.3),  # right of the square
        (np.array([0.5, 0.9]), 2, -0.1),  # inside, near the top
        (np.array([-0.2, 0.4]), 3, 0.2),  # left
        (np.array([0.6, -0.05]), 0, 0.05),  # below
        (np.array([0.3, 0.2]), 0, -0.2),  # inside, nearest the bottom
    ]
    for xs, seg, gap in cases:
        assert closest_segment(xs, segs) == seg
        assert nts_gap(xs, *segs[seg]) == pytest.approx(gap)
        assert (nts_constraint(xs, *segs[seg]) > 0) == (gap > 0)
    # beyond the corner: no segment has xi in [0, 1] ...
    corner = np.array([1.2, -0.3])
    assert closest_segment(corner, segs) == -1
    # ... unless the range is widened
    assert closest_segment(corner, segs, xi_tolerance=0.5) in (0, 1)


@pytest.mark.parametrize("seed", range(50))
def test_exact_discrete_gradient_momentum_and_fd(seed: int) -> None:
    rng = np.random.default_rng(seed)
    q_n = _random_q(rng)
    q_np1 = q_n + rng.normal(0.0, float(rng.choice([1e-8, 1e-3, 0.3, 2.0])), 6)
    gbar = nts_discrete_gradient(q_n, q_np1)
    dq = q_np1 - q_n
    dphi = _phi(q_np1) - _phi(q_n)
    scale = abs(_phi(q_n)) + abs(_phi(q_np1)) + np.abs(gbar * dq).sum()
    assert abs(gbar @ dq - dphi) <= 1e-12 * scale
    z = 0.5 * (q_n + q_np1)
    force, torque = net_force_and_torque_2d(z, gbar)
    fscale = np.abs(gbar).sum()
    tscale = np.sum(
        np.linalg.norm(z.reshape(3, 2), axis=1) * np.linalg.norm(gbar.reshape(3, 2), axis=1)
    )
    assert np.abs(force).max() <= 1e-14 * fscale
    assert abs(torque) <= 1e-13 * tscale
    # exact gradient against central differences
    g = nts_gradient(q_n[0:2], q_n[2:4], q_n[4:6])
    h = 1e-6
    fd = np.array([(_phi(q_n + h * e) - _phi(q_n - h * e)) / (2 * h) for e in np.eye(6)])
    assert np.abs(g - fd).max() <= 1e-8 * np.abs(g).max()
    np.testing.assert_allclose(nts_discrete_gradient(q_n, q_n), g, rtol=0, atol=1e-15 * fscale)


@pytest.mark.parametrize("seed", range(20))
def test_invariance_under_rigid_motions(seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    q = _random_q(rng)
    rot = rotation(rng.uniform(0, 2 * np.pi))
    c = rng.normal(0.0, 10.0, 2)
    qm = (q.reshape(3, 2) @ rot.T + c).reshape(-1)
    scale = np.linalg.norm(q[4:6] - q[2:4]) * (np.linalg.norm(q[0:2] - q[2:4]) + np.linalg.norm(c))
    assert abs(_phi(qm) - _phi(q)) <= 1e-14 * scale
    xs, x1, x2 = q.reshape(3, 2)
    ys, y1, y2 = qm.reshape(3, 2)
    assert nts_gap(ys, y1, y2) == pytest.approx(nts_gap(xs, x1, x2), abs=1e-13 * scale)
    assert nts_convective_coordinate(ys, y1, y2) == pytest.approx(
        nts_convective_coordinate(xs, x1, x2), abs=1e-12
    )
    # the gradient rotates with the configuration
    g = nts_gradient(xs, x1, x2).reshape(3, 2)
    gm = nts_gradient(ys, y1, y2).reshape(3, 2)
    np.testing.assert_allclose(gm, g @ rot.T, atol=1e-13 * scale)


def test_batched_versions_equal_scalar_ones() -> None:
    rng = np.random.default_rng(5)
    q = np.array([_random_q(rng) for _ in range(30)])
    q1 = q + rng.normal(0.0, 0.1, q.shape)
    for p in range(q.shape[0]):
        xs, x1, x2 = q[p].reshape(3, 2)
        assert nts_constraints(q)[p] == nts_constraint(xs, x1, x2)
        assert nts_gaps(q)[p] == nts_gap(xs, x1, x2)
        assert nts_convective_coordinates(q)[p] == nts_convective_coordinate(xs, x1, x2)
        np.testing.assert_array_equal(nts_gradients(q)[p], nts_gradient(xs, x1, x2))
        np.testing.assert_array_equal(
            nts_discrete_gradients(q, q1)[p], nts_discrete_gradient(q[p], q1[p])
        )
    np.testing.assert_array_equal(nts_constraints(q.reshape(-1, 3, 2)), nts_constraints(q))


def test_tangent_is_exact() -> None:
    rng = np.random.default_rng(11)
    q_n = _random_q(rng)
    q_np1 = q_n + rng.normal(0.0, 0.2, 6)
    lam = 2.5
    k = nts_discrete_gradient_tangent(lam)
    h = 1e-4
    fd = np.column_stack(
        [
            lam
            * (
                nts_discrete_gradient(q_n, q_np1 + h * e)
                - nts_discrete_gradient(q_n, q_np1 - h * e)
            )
            / (2 * h)
            for e in np.eye(6)
        ]
    )
    np.testing.assert_allclose(k, fd, atol=1e-10)
    np.testing.assert_allclose(k, k.T)


def test_same_segment_at_both_ends_even_when_xi_leaves_the_segment() -> None:
    # the segment is chosen once (at q_n); at q_np1 the node has slid past its end (xi > 1),
    # the constraint uses the extended line and the energy balance still holds exactly
    segs = np.array([[[0.0, 0.0], [1.0, 0.0]], [[1.0, 0.0], [2.0, 0.1]]])
    xs_n = np.array([0.9, -0.01])
    xs_np1 = np.array([1.15, 0.02])
    seg = closest_segment(xs_n, segs)
    assert seg == 0
    q_n = np.concatenate([xs_n, segs[seg].reshape(-1)])
    q_np1 = np.concatenate([xs_np1, segs[seg].reshape(-1)])
    assert nts_convective_coordinate(xs_np1, *segs[seg]) > 1.0
    gbar = nts_discrete_gradient(q_n, q_np1)
    assert gbar @ (q_np1 - q_n) == pytest.approx(_phi(q_np1) - _phi(q_n), abs=1e-16)


def test_closest_segments_with_candidates() -> None:
    rng = np.random.default_rng(3)
    theta = np.linspace(0.0, 2 * np.pi, 41)[:-1]
    ring = np.column_stack([np.cos(theta), np.sin(theta)])
    segs = np.stack([ring, np.roll(ring, -1, axis=0)], axis=1)  # CCW ring, body inside
    slaves = rng.normal(0.0, 1.0, (60, 2))
    slaves = slaves / np.linalg.norm(slaves, axis=1)[:, None] * rng.uniform(0.9, 1.1, (60, 1))
    all_ = closest_segments(slaves, segs)
    pairs = np.array([(i, m) for i in range(60) for m in range(40)][::-1])
    np.testing.assert_array_equal(closest_segments(slaves, segs, pairs), all_)
    for i in range(60):
        if all_[i] >= 0:
            gap = nts_gap(slaves[i], *segs[all_[i]])
            # outside the ring <=> positive gap (up to the chord sagitta)
            r = np.linalg.norm(slaves[i])
            if abs(r - 1.0) > 0.01:
                assert (gap > 0) == (r > 1.0)
    with pytest.raises(ValueError):
        closest_segments(slaves, segs, np.array([[0, 40]]))
