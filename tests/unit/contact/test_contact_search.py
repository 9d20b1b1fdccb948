import numpy as np
import pytest

from emcontact.contact import candidate_segment_pairs, candidate_segment_pairs_brute_force


def _soup(rng: np.random.Generator, n: int, spread: tuple[float, float], size: float) -> np.ndarray:
    start = rng.uniform(0.0, 1.0, (n, 1, 2)) * np.asarray(spread)
    return start + np.concatenate([np.zeros((n, 1, 2)), rng.normal(0.0, size, (n, 1, 2))], axis=1)


def _naive(bs_pts: np.ndarray, bm_pts: np.ndarray, margin: float) -> np.ndarray:
    lo_s = bs_pts.min(axis=1) - margin
    hi_s = bs_pts.max(axis=1) + margin
    lo_m = bm_pts.min(axis=1)
    hi_m = bm_pts.max(axis=1)
    rows = [
        (i, j)
        for i in range(bs_pts.shape[0])
        for j in range(bm_pts.shape[0])
        if np.all(lo_s[i] <= hi_m[j]) and np.all(lo_m[j] <= hi_s[i])
    ]
    return np.asarray(rows, dtype=np.int64).reshape(-1, 2)


@pytest.mark.parametrize("seed", range(20))
def test_sweep_equals_brute_force_on_random_soups(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n_s, n_m = rng.integers(1, 80, 2)
    spread = (1.0, 1.0) if seed % 3 == 0 else ((10.0, 0.5) if seed % 3 == 1 else (0.3, 8.0))
    xs = _soup(rng, int(n_s), spread, 0.2)
    xm = _soup(rng, int(n_m), spread, 0.2)
    margin = float(rng.choice([0.0, 0.01, 0.1]))
    fast = candidate_segment_pairs(xs, xm, margin)
    slow = candidate_segment_pairs_brute_force(xs, xm, margin)
    assert fast.dtype == np.int64 and fast.shape[1] == 2
    np.testing.assert_array_equal(fast, slow)
    np.testing.assert_array_equal(fast, _naive(xs, xm, margin))
    # lexicographic order
    key = fast[:, 0] * max(int(n_m), 1) + fast[:, 1]
    assert np.all(np.diff(key) > 0)


@pytest.mark.parametrize("seed", range(10))
def test_two_configurations_use_union_of_boxes(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    xs = _soup(rng, 40, (3.0, 3.0), 0.2)
    xm = _soup(rng, 50, (3.0, 3.0), 0.2)
    xs2 = xs + rng.normal(0.0, 0.3, xs.shape)
    xm2 = xm + rng.normal(0.0, 0.3, xm.shape)
    fast = candidate_segment_pairs(xs, xm, 0.05, xs2, xm2)
    slow = candidate_segment_pairs_brute_force(xs, xm, 0.05, xs2, xm2)
    np.testing.assert_array_equal(fast, slow)
    ref = _naive(np.concatenate([xs, xs2], axis=1), np.concatenate([xm, xm2], axis=1), 0.05)
    np.testing.assert_array_equal(fast, ref)
    # the union contains the pairs of each configuration alone
    for a, b in ((xs, xm), (xs2, xm2)):
        one = {tuple(r) for r in candidate_segment_pairs(a, b, 0.05)}
        assert one <= {tuple(r) for r in fast}


def test_points_as_entities_and_degenerate_inputs() -> None:
    rng = np.random.default_rng(7)
    nodes = rng.uniform(0.0, 2.0, (30, 2))
    segs = _soup(rng, 25, (2.0, 2.0), 0.3)
    fast = candidate_segment_pairs(nodes, segs, 0.1)
    np.testing.assert_array_equal(fast, candidate_segment_pairs_brute_force(nodes, segs, 0.1))
    np.testing.assert_array_equal(fast, _naive(nodes[:, None, :], segs, 0.1))
    assert candidate_segment_pairs(np.empty((0, 2, 2)), segs, 0.1).shape == (0, 2)
    assert candidate_segment_pairs(segs, np.empty((0, 2, 2)), 0.1).shape == (0, 2)
    # touching boxes count (closed intervals)
    s = np.array([[[0.0, 0.0], [1.0, 0.0]]])
    m = np.array([[[1.0, 0.0], [2.0, 0.0]]])
    np.testing.assert_array_equal(candidate_segment_pairs(s, m, 0.0), [[0, 0]])
    m_far = m + np.array([1e-3, 0.0])
    assert candidate_segment_pairs(s, m_far, 0.0).shape == (0, 2)
    np.testing.assert_array_equal(candidate_segment_pairs(s, m_far, 2e-3), [[0, 0]])


def test_bad_arguments() -> None:
    s = np.zeros((2, 2, 2))
    with pytest.raises(ValueError):
        candidate_segment_pairs(s, s, -1.0)
    with pytest.raises(ValueError):
        candidate_segment_pairs(np.zeros((2, 2, 3)), s, 0.0)
    with pytest.raises(ValueError):
        candidate_segment_pairs(s, s, 0.0, np.zeros((3, 2, 2)))
