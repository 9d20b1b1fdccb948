import numpy as np
import pytest

from emcontact.contact import (
    gather_pair_coordinates,
    gonzalez_discrete_gradient,
    mortar_pair_nodes,
    net_force_and_torque_2d,
    nodal_weighted_gaps_2d,
    nts_pair_nodes,
)


def _f(x: np.ndarray) -> np.ndarray:
    return np.array([np.sin(x[0]) * x[1] + x[2] ** 3, np.exp(0.3 * x.sum())])


def _grad(x: np.ndarray) -> np.ndarray:
    e = np.exp(0.3 * x.sum())
    return np.array(
        [[np.cos(x[0]) * x[1], np.sin(x[0]), 3 * x[2] ** 2], [0.3 * e, 0.3 * e, 0.3 * e]]
    )


@pytest.mark.parametrize("seed", range(20))
def test_gonzalez_formula_is_directional_and_consistent(seed: int) -> None:
    rng = np.random.default_rng(seed)
    x = rng.normal(0.0, 1.0, 3)
    for size in (1e-12, 1e-6, 1e-2, 1.0):
        y = x + rng.normal(0.0, size, 3)
        z = 0.5 * (x + y)
        gbar = gonzalez_discrete_gradient(_f(x), _f(y), _grad(z), x, y)
        df = _f(y) - _f(x)
        scale = np.abs(_f(x)) + np.abs(_f(y)) + np.abs(gbar * (y - x)).sum(axis=1)
        assert np.all(np.abs(gbar @ (y - x) - df) <= 1e-14 * scale)
        if size <= 1e-6:
            np.testing.assert_allclose(gbar, _grad(z), atol=1e-8)
    # identical arguments: the plain gradient
    np.testing.assert_array_equal(
        gonzalez_discrete_gradient(_f(x), _f(x), _grad(x), x, x), _grad(x)
    )
    with pytest.raises(ValueError):
        gonzalez_discrete_gradient(_f(x), _f(x), _grad(x)[:, :2], x, x)


def test_net_force_and_torque() -> None:
    z = np.array([[0.0, 0.0], [1.0, 0.0]])
    f = np.array([[0.0, -1.0], [0.0, 1.0]])  # a couple
    force, torque = net_force_and_torque_2d(z, f)
    np.testing.assert_array_equal(force, [0.0, 0.0])
    assert torque == 1.0
    force, torque = net_force_and_torque_2d(z.reshape(-1), -f.reshape(-1))
    assert torque == -1.0


def test_gathered_pair_coordinates_against_fancy_indexing() -> None:
    # the compiled gather (all pairs or a subset, in its order) against numpy's x[nodes[pairs]]
    rng = np.random.default_rng(3)
    for dim in (2, 3):
        x = rng.standard_normal((50, dim))
        nodes = rng.integers(0, 50, (40, 8))
        np.testing.assert_array_equal(gather_pair_coordinates(x, nodes), x[nodes].reshape(40, -1))
        sub = rng.permutation(40)[:17]
        got = gather_pair_coordinates(x, nodes, sub)
        np.testing.assert_array_equal(got, x[nodes[sub]].reshape(17, -1))
        assert gather_pair_coordinates(x, nodes, sub[:0]).shape == (0, 8 * dim)
    with pytest.raises(IndexError, match="pair_nodes"):
        gather_pair_coordinates(x, np.array([[0, 50]]))
    with pytest.raises(IndexError, match="pairs"):
        gather_pair_coordinates(x, nodes, np.array([40]))


def test_pair_bookkeeping() -> None:
    x = np.arange(20, dtype=float).reshape(10, 2)
    nonmortar = np.array([[0, 1], [1, 2], [2, 3]])
    mortar = np.array([[7, 6], [6, 5], [5, 4]])
    pairs = np.array([[0, 2], [1, 1], [2, 0], [2, 1]])
    nodes = mortar_pair_nodes(nonmortar, mortar, pairs)
    np.testing.assert_array_equal(nodes, [[0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [2, 3, 6, 5]])
    q = gather_pair_coordinates(x, nodes)
    assert q.shape == (4, 8)
    np.testing.assert_array_equal(q[1], [2, 3, 4, 5, 12, 13, 10, 11])
    vals = np.array([[1.0, 2.0], [10.0, 20.0], [100.0, 200.0], [1000.0, 2000.0]])
    phi = nodal_weighted_gaps_2d(vals, nodes, 10)
    np.testing.assert_array_equal(phi, [1, 12, 1120, 2200, 0, 0, 0, 0, 0, 0])
    sl_nodes, which = nts_pair_nodes(np.array([8, 9, 0]), mortar, np.array([1, -1, 2]))
    np.testing.assert_array_equal(sl_nodes, [[8, 6, 5], [0, 5, 4]])
    np.testing.assert_array_equal(which, [0, 2])
    assert gather_pair_coordinates(x, sl_nodes).shape == (2, 6)
