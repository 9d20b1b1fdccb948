import numpy as np
import pytest

from emcontact.contact import (
    candidate_facet_pairs,
    candidate_segment_pairs,
    candidate_segment_pairs_brute_force,
)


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


# --- 3D -----------------------------------------------------------------------------------------


def _quads(rng: np.random.Generator, n: int, spread: tuple[float, ...], size: float) -> np.ndarray:
    """Random (warped) quad faces in 3D: ``(n, 4, 3)`` corner coordinates."""
    centre = rng.uniform(0.0, 1.0, (n, 1, 3)) * np.asarray(spread)
    return centre + rng.normal(0.0, size, (n, 4, 3))


_SPREADS_3D: list[tuple[float, float, float]] = [
    (1.0, 1.0, 1.0),
    (10.0, 0.5, 0.5),
    (0.3, 8.0, 0.5),
    (0.5, 0.3, 9.0),
    (2.0, 2.0, 0.0),
]


@pytest.mark.parametrize("seed", range(20))
def test_sweep_equals_brute_force_on_random_quads_3d(seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    n_s, n_m = (int(v) for v in rng.integers(1, 80, 2))
    spread = _SPREADS_3D[seed % len(_SPREADS_3D)]
    xs = _quads(rng, n_s, spread, 0.2)
    xm = _quads(rng, n_m, spread, 0.2)
    margin = float(rng.choice([0.0, 0.01, 0.1]))
    fast = candidate_segment_pairs(xs, xm, margin)
    slow = candidate_segment_pairs_brute_force(xs, xm, margin)
    assert fast.dtype == np.int64 and fast.shape[1] == 2
    assert slow.dtype == np.int64 and slow.shape[1] == 2
    np.testing.assert_array_equal(fast, slow)
    np.testing.assert_array_equal(fast, _naive(xs, xm, margin))
    key = fast[:, 0] * n_m + fast[:, 1]
    assert np.all(np.diff(key) > 0)


@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("margin", [0.0, 0.05, 0.3])
def test_two_configurations_use_union_of_boxes_3d(seed: int, margin: float) -> None:
    rng = np.random.default_rng(2000 + seed)
    spread = _SPREADS_3D[seed % len(_SPREADS_3D)]
    xs = _quads(rng, 40, spread, 0.15)
    xm = _quads(rng, 50, spread, 0.15)
    xs2 = xs + rng.normal(0.0, 0.3, (40, 1, 3))
    xm2 = xm + rng.normal(0.0, 0.3, (50, 1, 3))
    fast = candidate_segment_pairs(xs, xm, margin, xs2, xm2)
    slow = candidate_segment_pairs_brute_force(xs, xm, margin, xs2, xm2)
    np.testing.assert_array_equal(fast, slow)
    ref = _naive(np.concatenate([xs, xs2], axis=1), np.concatenate([xm, xm2], axis=1), margin)
    np.testing.assert_array_equal(fast, ref)
    for a, b in ((xs, xm), (xs2, xm2)):
        one = {tuple(r) for r in candidate_segment_pairs(a, b, margin)}
        assert one <= {tuple(r) for r in fast}
    # only one side moving
    np.testing.assert_array_equal(
        candidate_segment_pairs(xs, xm, margin, xs2, None),
        candidate_segment_pairs_brute_force(xs, xm, margin, xs2, None),
    )
    np.testing.assert_array_equal(
        candidate_segment_pairs(xs, xm, margin, None, xm2),
        _naive(xs, np.concatenate([xm, xm2], axis=1), margin),
    )


@pytest.mark.parametrize("n", [1, 7, 60])
def test_all_boxes_overlap_3d(n: int) -> None:
    rng = np.random.default_rng(n)
    # every face contains the origin's neighbourhood: corners in opposite octants
    signs = np.array([[1, 1, 1], [-1, -1, 1], [1, -1, -1], [-1, 1, -1]], dtype=np.float64)
    xs = signs[None] * rng.uniform(0.5, 2.0, (n, 4, 3))
    xm = signs[None] * rng.uniform(0.5, 2.0, (n + 3, 4, 3))
    ii, jj = np.meshgrid(np.arange(n), np.arange(n + 3), indexing="ij")
    everything = np.stack([ii.ravel(), jj.ravel()], axis=1)
    for margin in (0.0, 0.1):
        fast = candidate_segment_pairs(xs, xm, margin)
        np.testing.assert_array_equal(fast, everything)
        np.testing.assert_array_equal(fast, candidate_segment_pairs_brute_force(xs, xm, margin))


def test_empty_inputs_3d() -> None:
    rng = np.random.default_rng(3)
    q = _quads(rng, 5, (1.0, 1.0, 1.0), 0.2)
    empty = np.empty((0, 4, 3))
    for f in (candidate_segment_pairs, candidate_segment_pairs_brute_force):
        for a, b in ((empty, q), (q, empty), (empty, empty), (np.empty((0, 3)), q)):
            out = f(a, b, 0.1)
            assert out.shape == (0, 2) and out.dtype == np.int64
        out = f(empty, q, 0.1, empty, q)
        assert out.shape == (0, 2) and out.dtype == np.int64


def test_hand_made_faces_separated_along_z() -> None:
    # unit square in the plane z = 0 and a shifted square in the plane z = gap; they overlap in
    # x and y, so only the z test decides
    square = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    gap = 0.25
    s = square[None]
    m = (square + np.array([0.5, 0.5, gap]))[None]
    for f in (candidate_segment_pairs, candidate_segment_pairs_brute_force):
        assert f(s, m, 0.2).shape == (0, 2)  # gap > margin: no pair
        np.testing.assert_array_equal(f(s, m, 0.3), [[0, 0]])  # within margin
        np.testing.assert_array_equal(f(s, m, gap), [[0, 0]])  # touching (closed intervals)
        # the margin inflates the nonmortar box only, in every direction: same answer below
        assert f(s, (square - np.array([0.0, 0.0, gap]))[None], 0.2).shape == (0, 2)
        np.testing.assert_array_equal(f(s, (square - np.array([0, 0, gap]))[None], 0.3), [[0, 0]])
        # separated along z but swept in x: several faces, known answer
        many_s = np.stack([square + np.array([2.0 * i, 0.0, 0.0]) for i in range(4)])
        many_m = np.stack(
            [square + np.array([2.0 * j + 0.5, 0.0, 0.1 + 0.3 * j]) for j in range(4)]
        )
        # nonmortar i covers x in [2i, 2i + 1]; mortar j covers [2j + 0.5, 2j + 1.5] at
        # z = 0.1 + 0.3 j: only i == j overlaps in x, and z needs 0.1 + 0.3 j <= margin
        np.testing.assert_array_equal(f(many_s, many_m, 0.45), [[0, 0], [1, 1]])
        np.testing.assert_array_equal(f(many_s, many_m, 0.05), np.empty((0, 2)))
        # nodes (k = 1) against faces in 3D
        nodes = np.array([[0.5, 0.5, 0.1], [0.5, 0.5, -0.5], [5.0, 0.5, 0.0]])
        np.testing.assert_array_equal(f(nodes, s, 0.2), [[0, 0]])
        np.testing.assert_array_equal(f(nodes[:, None, :], s, 0.2), [[0, 0]])


def test_sweep_axis_along_z_is_exercised() -> None:
    # boxes spread mostly along z, overlapping in x and y: the sweep runs along z and must still
    # test x and y pair by pair
    rng = np.random.default_rng(11)
    xs = _quads(rng, 50, (0.2, 0.2, 20.0), 0.3)
    xm = _quads(rng, 60, (0.2, 0.2, 20.0), 0.3)
    xm[::3] += np.array([5.0, 0.0, 0.0])  # some far away in x only
    xm[1::3] += np.array([0.0, 5.0, 0.0])  # some far away in y only
    fast = candidate_segment_pairs(xs, xm, 0.05)
    ref = _naive(xs, xm, 0.05)
    assert ref.shape[0] > 0
    np.testing.assert_array_equal(fast, ref)
    np.testing.assert_array_equal(fast, candidate_segment_pairs_brute_force(xs, xm, 0.05))
    assert not np.any(fast[:, 1] % 3 == 0) and not np.any(fast[:, 1] % 3 == 1)


def test_dimension_mismatch_raises() -> None:
    s2 = np.zeros((2, 2, 2))
    s3 = np.zeros((2, 4, 3))
    for f in (candidate_segment_pairs, candidate_segment_pairs_brute_force):
        with pytest.raises(ValueError, match=r"\(2, 2, 2\).*\(2, 4, 3\)"):
            f(s2, s3, 0.0)
        with pytest.raises(ValueError, match=r"\(2, 4, 3\).*\(2, 2, 2\)"):
            f(s3, s2, 0.0)
        with pytest.raises(ValueError, match=r"\(5, 3\).*\(2, 2, 2\)"):
            f(np.zeros((5, 3)), s2, 0.0)
        with pytest.raises(ValueError):
            f(np.zeros((2, 4, 4)), np.zeros((2, 4, 4)), 0.0)
        with pytest.raises(ValueError):
            f(s3, s3, 0.0, np.zeros((2, 4, 2)))


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("seed", range(5))
def test_sweep_kernel_along_every_axis_equals_brute_force(dim: int, seed: int) -> None:
    from emcontact.contact import search

    rng = np.random.default_rng(3000 + seed)
    xs = rng.uniform(0.0, 3.0, (45, 1, dim)) + rng.normal(0.0, 0.3, (45, 4, dim))
    xm = rng.uniform(0.0, 3.0, (35, 1, dim)) + rng.normal(0.0, 0.3, (35, 4, dim))
    bs, bm = search._prepare(xs, xm, 0.05, None, None)
    slow = candidate_segment_pairs_brute_force(xs, xm, 0.05)
    assert slow.shape[0] > 0
    for d in range(dim):
        np.testing.assert_array_equal(search._sweep(bs, bm, d), slow)


def test_sweep_axis_is_largest_centre_spread_lowest_on_ties() -> None:
    from emcontact.contact import search

    def axis(spread: tuple[float, ...]) -> int:
        dim = len(spread)
        a = np.zeros((1, 2, dim))
        b = np.zeros((1, 2, dim))
        b[0, 1] = 2.0 * np.asarray(spread)  # centre of b at `spread`, segment from 0
        bs, bm = search._prepare(a, b, 0.0, None, None)
        return int(search._sweep_axis(bs, bm))

    assert axis((1.0, 0.5)) == 0
    assert axis((0.5, 1.0)) == 1
    assert axis((1.0, 1.0)) == 0
    assert axis((0.1, 0.2, 3.0)) == 2
    assert axis((0.1, 3.0, 0.2)) == 1
    assert axis((0.0, 1.0, 1.0)) == 1
    assert axis((2.0, 2.0, 2.0)) == 0


@pytest.mark.parametrize("seed", range(24))
def test_facet_pairs_equal_point_array_search(seed: int) -> None:
    # facets given by node ids over one shared node array (2D segments, 3D quads, NTS nodes),
    # with and without a second configuration: the same pairs as the point-array search
    rng = np.random.default_rng(500 + seed)
    dim = 2 if seed % 2 == 0 else 3
    shapes = ((2, 2), (3, 2), (1, 2)) if dim == 2 else ((4, 4), (1, 4), (4, 3))
    k_s, k_m = shapes[seed % 3]
    n_nodes = int(rng.integers(5, 120))
    spread = np.array([1.0, 4.0, 0.5][:dim]) if seed % 4 == 1 else np.ones(dim)
    x = rng.uniform(0.0, 1.0, (n_nodes, dim)) * spread
    x2 = x + rng.normal(0.0, 0.05, x.shape)
    s = rng.integers(0, n_nodes, (int(rng.integers(0, 40)), k_s))
    m = rng.integers(0, n_nodes, (int(rng.integers(1, 40)), k_m))
    margin = float(rng.choice([0.0, 0.02, 0.2]))
    for second in (None, x2):
        fast = candidate_facet_pairs(x, s if k_s > 1 else s[:, 0], m, margin, second)
        ref = candidate_segment_pairs(
            x[s], x[m], margin, None if second is None else second[s],
            None if second is None else second[m],
        )  # fmt: skip
        brute = candidate_segment_pairs_brute_force(
            x[s], x[m], margin, None if second is None else second[s],
            None if second is None else second[m],
        )  # fmt: skip
        assert fast.dtype == np.int64 and fast.shape == ref.shape
        np.testing.assert_array_equal(fast, ref)
        np.testing.assert_array_equal(fast, brute)


def test_facet_pairs_reject_bad_input() -> None:
    x = np.zeros((4, 2))
    seg = np.array([[0, 1]])
    with pytest.raises(ValueError, match="margin"):
        candidate_facet_pairs(x, seg, seg, -1.0)
    with pytest.raises(ValueError, match="node ids"):
        candidate_facet_pairs(x, np.array([[0, 4]]), seg, 0.0)
    with pytest.raises(ValueError, match="x_2"):
        candidate_facet_pairs(x, seg, seg, 0.0, np.zeros((3, 2)))
    with pytest.raises(ValueError, match="shape"):
        candidate_facet_pairs(np.zeros((4, 4)), seg, seg, 0.0)
