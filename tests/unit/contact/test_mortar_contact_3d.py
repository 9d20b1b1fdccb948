"""The 3D mortar contact block on two small boxes, and the segmentation output.

Tolerances: block directionality 1e-12 relative, net force and torque 1e-12 relative, the
Jacobian against central differences of Phi 1e-7 relative, restricted rows equal to the full
evaluation to 1e-15.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any

import meshio
import numpy as np
import pytest

from emcontact.assembly.internal_force import ForceMode
from emcontact.contact.mortar_contact_3d import MortarContact3D
from emcontact.contact.projected_gradient import net_force_and_torque_3d
from emcontact.mesh import generate
from emcontact.output import RunOutput


def _two_boxes(shift: float = 0.02, turn: float = 0.0) -> tuple[MortarContact3D, np.ndarray]:
    """A 3x3x1 box under a 2x2x1 box, non-matching, the upper one shifted, turned by ``turn``
    about the vertical through its centre and slightly penetrating; returns the block
    (nonmortar: the upper box's bottom) and q."""
    low = generate.box((0.0, 0.0, 0.0), (1.0, 1.0, 0.5), (3, 3, 1))
    up = generate.box((0.1, 0.05, 0.5 - shift), (1.0, 1.0, 0.5), (2, 2, 1))
    c, s_ = np.cos(turn), np.sin(turn)
    ctr = up.nodes.mean(axis=0)
    rot = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
    up_nodes = (up.nodes - ctr) @ rot.T + ctr
    n_low = low.nodes.shape[0]
    X = np.concatenate([low.nodes, up_nodes])
    s = np.asarray(up.facet_sets["zmin"]) + n_low
    m = np.asarray(low.facet_sets["zmax"])
    block = MortarContact3D("up -> low", s, m, X.size, margin=0.5, length_scale=1.0)
    return block, X.ravel().copy()


def test_values_jacobian_and_restricted_rows() -> None:
    block, q = _two_boxes()
    rng = np.random.default_rng(3)
    q = q + 1e-3 * rng.standard_normal(q.size)
    block.begin_step(q, q)
    phi = block.values(q)
    assert block.evaluable(q).all() and np.all(phi < 0.0)  # penetrating all over
    G = block.jacobian(q).toarray()
    h = 1e-6
    cols = np.unique(block._dofs)  # the dofs the pairs touch
    err = 0.0
    for j in cols:
        e = np.zeros(q.size)
        e[j] = h
        fd = (block.values(q + e) - block.values(q - e)) / (2 * h)
        err = max(err, float(np.abs(fd - G[:, j]).max()))
    print(f"\n3D mortar block Jacobian vs FD: {err / np.abs(G).max():.2e} (tol 1e-7)")
    assert err <= 1e-7 * np.abs(G).max()
    rows = np.zeros(block.n_rows, dtype=bool)
    rows[[0, 4]] = True
    Gr = block.jacobian(q, rows=rows).toarray()
    assert np.abs(Gr[rows] - G[rows]).max() <= 1e-15 * np.abs(G).max()
    q1 = q + 1e-3 * rng.standard_normal(q.size)
    F = block.force_matrix(q, q1, ForceMode.DISCRETE_GRADIENT).toarray()
    Fr = block.force_matrix(q, q1, ForceMode.DISCRETE_GRADIENT, rows=rows).toarray()
    assert np.abs(Fr[rows] - F[rows]).max() <= 1e-15 * np.abs(F).max()


def _count_pairs_of(monkeypatch: pytest.MonkeyPatch, kernel: str) -> list[int]:
    """Record how many pairs each call of a pair kernel of the 3D mortar block gets."""
    import emcontact.contact.mortar_contact_3d as module

    calls: list[int] = []
    original = getattr(module, kernel)

    def counted(local: np.ndarray) -> Any:
        calls.append(local.shape[0])
        return original(local)

    monkeypatch.setattr(module, kernel, counted)
    return calls


def _stepped_boxes(seed: int) -> tuple[MortarContact3D, np.ndarray, np.ndarray]:
    """The two boxes at a perturbed q_n and q_1 of a step that has begun."""
    rng = np.random.default_rng(seed)
    block, q = _two_boxes()
    qn = q + 1e-3 * rng.standard_normal(q.size)
    q1 = qn + 1e-3 * rng.standard_normal(q.size)
    block.begin_step(qn, q1)
    return block, qn, q1


def test_force_rows_of_a_subset_come_from_the_last_evaluation(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Force rows asked for again at the same configurations, for a subset of the rows, are
    taken from the last evaluation: bit for bit those of a fresh block, without a new
    gradient evaluation; other configurations, modes or supersets are evaluated anew."""
    calls = _count_pairs_of(monkeypatch, "mortar_weighted_gap_gradient_3d")
    block, qn, q1 = _stepped_boxes(5)
    wide = np.zeros(block.n_rows, dtype=bool)
    wide[[0, 1, 4, 5]] = True
    narrow = np.zeros(block.n_rows, dtype=bool)
    narrow[[1, 4]] = True
    mode = ForceMode.DISCRETE_GRADIENT
    block.force_rows(qn, q1, mode, rows=wide)
    n_calls = len(calls)
    kept = block.force_rows(qn, q1.copy(), mode, rows=narrow)  # an equal q, another array
    assert len(calls) == n_calls  # taken from the last evaluation
    fresh_block, _ = _two_boxes()
    fresh_block.begin_step(qn, q1)
    fresh = fresh_block.force_rows(qn, q1, mode, rows=narrow)
    assert np.array_equal(kept.row, fresh.row) and np.array_equal(kept.col, fresh.col)
    assert np.array_equal(kept.data, fresh.data)  # bit for bit
    q2 = q1 + 1e-9
    block.force_rows(qn, q2, mode, rows=narrow)  # another configuration: new
    block.force_rows(qn, q2, mode, rows=wide)  # (the same pairs here: kept)
    block.force_rows(qn, q2, ForceMode.MIDPOINT, rows=narrow)  # another mode: new
    assert len(calls) == n_calls + 3  # with the fresh block's


def test_force_rows_of_more_rows_evaluate_only_the_missing_pairs(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Force rows asked for at the same configurations for more rows than the last evaluation
    (a solve of the active-set loop with rows added) evaluate the pairs not yet evaluated
    alone, and equal a fresh evaluation bit for bit; so do the rows asked for after that."""
    calls = _count_pairs_of(monkeypatch, "mortar_weighted_gap_gradient_3d")
    block, qn, q1 = _stepped_boxes(6)
    narrow = np.zeros(block.n_rows, dtype=bool)
    narrow[0] = True
    wide = narrow.copy()
    wide[5] = True
    mode = ForceMode.DISCRETE_GRADIENT
    pairs_narrow, pairs_wide = block._subset(narrow), block._subset(wide)
    assert pairs_narrow is not None and pairs_wide is not None
    assert 0 < pairs_narrow.size < pairs_wide.size
    block.force_rows(qn, q1, mode, rows=narrow)
    n_calls = len(calls)
    extended = block.force_rows(qn, q1.copy(), mode, rows=wide)
    assert calls[n_calls:] == [pairs_wide.size - pairs_narrow.size]  # the missing pairs only
    again = block.force_rows(qn, q1, mode, rows=narrow)  # from the extended rows: no call
    assert len(calls) == n_calls + 1
    fresh_block, _ = _two_boxes()
    fresh_block.begin_step(qn, q1)
    for got, rows in ((extended, wide), (again, narrow)):
        fresh = fresh_block.force_rows(qn, q1, mode, rows=rows)
        assert np.array_equal(got.row, fresh.row) and np.array_equal(got.col, fresh.col)
        assert np.array_equal(got.data, fresh.data)  # bit for bit


def test_values_and_tolerances_of_rows_segment_only_their_pairs(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Phi and the tolerances of some rows from the pairs of those rows alone: bit for bit the
    full evaluation's on those rows, fewer pairs segmented, and the discrete gradient's end
    values at the same iterate taken from that evaluation."""
    segmented = _count_pairs_of(monkeypatch, "mortar_pairs_3d")
    block, qn, q1 = _stepped_boxes(8)
    rows = np.zeros(block.n_rows, dtype=bool)
    rows[[0, 1]] = True
    phi, tol = block.values_and_tolerances(q1, 1e-10, rows=rows)
    assert segmented == [len(block._subset(rows))] and segmented[0] < block._pairs.shape[0]
    block.force_rows(qn, q1, ForceMode.DISCRETE_GRADIENT, rows=rows)
    assert segmented[1:] == [block._pairs.shape[0]]  # only q_n (all pairs, kept for the step)
    full_phi, full_tol = block.values(q1), block.tolerance(q1, 1e-10)
    assert np.array_equal(phi[rows], full_phi[rows]) and np.array_equal(tol[rows], full_tol[rows])
    everything = block.values_and_tolerances(q1, 1e-10)  # all rows: the kept full evaluation
    assert np.array_equal(everything[0], full_phi) and np.array_equal(everything[1], full_tol)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_block_discrete_gradient_is_directional_and_momentum_free(seed: int) -> None:
    block, q = _two_boxes()
    rng = np.random.default_rng(seed)
    qn = q + 1e-2 * rng.standard_normal(q.size)
    q1 = qn + 2e-2 * rng.standard_normal(q.size)
    block.begin_step(qn, q1)
    F = block.force_matrix(qn, q1, ForceMode.DISCRETE_GRADIENT).toarray()
    dphi = block.values(q1) - block.values(qn)
    scale = np.abs(F).max() * np.abs(q1 - qn).max()
    dir_err = float(np.abs(F @ (q1 - qn) - dphi).max() / scale)
    z = 0.5 * (qn + q1)
    zs = z.reshape(-1, 3)
    worst = 0.0
    for row in F:
        f, t = net_force_and_torque_3d(zs, row)
        worst = max(worst, float(np.abs(f).max()), float(np.abs(t).max()) / np.abs(zs).max())
    print(
        f"\nblock DG: directionality {dir_err:.2e}, net force/torque {worst / np.abs(F).max():.2e}"
    )
    assert dir_err <= 1e-12
    assert worst <= 1e-12 * np.abs(F).max()


def _model_with(block: MortarContact3D, n_dofs: int) -> SimpleNamespace:
    return SimpleNamespace(contacts=(SimpleNamespace(constraint=block),), n_dofs=n_dofs)


def test_segmentation_vtu_has_the_polygons(tmp_path: Path) -> None:
    block, q = _two_boxes()
    block.begin_step(q, q)
    pts, polys, faces = block.segmentation(q)
    area = 0.0
    for poly in polys:
        p = pts[poly]
        area += 0.5 * np.linalg.norm(np.cross(p[1:-1] - p[0], p[2:] - p[0]), axis=1).sum()
    # the upper box's bottom (1 x 1, shifted by (0.1, 0.05)) overlaps the lower top by 0.9 x 0.95
    assert area == pytest.approx(0.9 * 0.95, rel=1e-12)
    assert faces.shape == (len(polys), 2)
    out = RunOutput(tmp_path)
    state = SimpleNamespace(q=q, t=2.0)
    path = out.write_segmentation(_model_with(block, q.size), state, 2.0)  # type: ignore[arg-type]
    assert path is not None and path.name == "segmentation_t2.vtu"
    mesh = meshio.read(path)
    assert sum(len(c.data) for c in mesh.cells) == len(polys)
    assert np.all(np.concatenate(mesh.cell_data["time"]) == 2.0)


def test_segmentation_vtu_with_mixed_polygons(tmp_path: Path) -> None:
    block, q = _two_boxes(turn=0.35)
    block.begin_step(q, q)
    _, polys, _ = block.segmentation(q)
    out = RunOutput(tmp_path)
    state = SimpleNamespace(q=q, t=1.25)
    path = out.write_segmentation(_model_with(block, q.size), state, 1.25)  # type: ignore[arg-type]
    assert path is not None
    mesh = meshio.read(path)
    sizes = {c.data.shape[1] for c in mesh.cells}
    assert len(sizes) >= 2  # several vertex counts in one file
    area = 0.0
    for cell in mesh.cells:
        for poly in cell.data:
            p = mesh.points[poly]
            area += 0.5 * np.linalg.norm(np.cross(p[1:-1] - p[0], p[2:] - p[0]), axis=1).sum()
    # the polygon areas add up to the overlap weight sum_A D_A of the block
    assert area == pytest.approx(block.weights(q).sum(), rel=1e-12)
    assert sum(len(c.data) for c in mesh.cells) == len(polys)


def test_segmentation_without_overlap_writes_nothing(tmp_path: Path) -> None:
    block, q = _two_boxes(shift=-2.0)  # the upper box 2 above: no pair overlaps in range
    block.begin_step(q, q)
    out = RunOutput(tmp_path)
    state = SimpleNamespace(q=q, t=0.0)
    assert out.write_segmentation(_model_with(block, q.size), state, 0.0) is None  # type: ignore[arg-type]
    assert not list(tmp_path.glob("segmentation_*.vtu"))


def test_force_tangent_with_rows_adds_zero_blocks_only() -> None:
    # rows=...: the same values as without, and the pattern of all pairs of those rows, also
    # while their multipliers are zero
    block, q = _two_boxes()
    block.begin_step(q, q)
    rows = np.zeros(block.n_rows, dtype=bool)
    rows[::3] = True
    lam = np.zeros(block.n_rows)
    T0 = block.force_tangent(q, q, lam, ForceMode.DISCRETE_GRADIENT, rows=rows)
    assert T0 is not None and not np.any(T0.toarray())
    lam[np.flatnonzero(rows)[0]] = 0.7
    T1 = block.force_tangent(q, q, lam, ForceMode.DISCRETE_GRADIENT, rows=rows)
    plain = block.force_tangent(q, q, lam, ForceMode.DISCRETE_GRADIENT)
    assert T1 is not None and plain is not None
    np.testing.assert_array_equal(T1.toarray(), plain.toarray())
    a, b = T0.tocsr(), T1.tocsr()
    a.sum_duplicates()
    b.sum_duplicates()
    np.testing.assert_array_equal(a.indptr, b.indptr)
    np.testing.assert_array_equal(a.indices, b.indices)


def test_kept_evaluations_follow_a_configuration_changed_in_place() -> None:
    """The block keeps its last two segmentations; an array changed in place is evaluated anew."""
    from emcontact.scenario.build import build
    from emcontact.scenario.load import load_scenario

    problem = build(load_scenario("tori", overrides=[
        "body[0].mesh.cells_major=16", "body[0].mesh.cells_minor=8",
        "body[1].mesh.cells_major=16", "body[1].mesh.cells_minor=8",
        "body[0].mesh.center=[-124.0, 76.0, -23.0]",
    ]))  # fmt: skip
    c = problem.model.contacts[0].constraint
    q = problem.model.q0.copy()
    c.begin_step(q, q)
    phi = c.values(q)
    assert np.any(phi != 0.0)  # the tubes overlap here: the rows carry weighted gaps
    w = c.weights(q).copy()
    moved = 3 * c.row_nodes  # x of the nonmortar nodes
    q[moved] += 0.5  # in place: same array, other configuration
    fresh = type(c).values(c, q.copy())
    assert np.array_equal(c.values(q), fresh)
    assert not np.array_equal(fresh, phi)
    q[moved] -= 0.5
    assert np.array_equal(c.values(q), phi) and np.array_equal(c.weights(q), w)


def test_sliver_rows_have_no_averaged_gap() -> None:
    """Nonmortar faces that overlap the mortar surface by a strip of 1e-7 of their width: the
    rows of their far edge are slivers (D_A below SLIVER of the tributary area), not evaluable,
    and get no averaged gap (NaN) although Phi_A is not zero; the rows over the mortar surface
    get Phi_A / D_A."""
    low = generate.box((0.0, 0.0, 0.0), (1.0, 1.0, 0.5), (2, 2, 1))
    delta = 5e-8
    up = generate.box((0.5 - delta, 0.0, 0.48), (1.0, 1.0, 0.5), (2, 2, 1))
    n_low = low.nodes.shape[0]
    X = np.concatenate([low.nodes, up.nodes])
    s = np.asarray(up.facet_sets["zmin"]) + n_low
    m = np.asarray(low.facet_sets["zmax"])
    block = MortarContact3D("up -> low", s, m, X.size, margin=0.5, length_scale=1.0)
    q = X.ravel().copy()
    block.begin_step(q, q)
    phi, w, ev, gaps = block.values(q), block.weights(q), block.evaluable(q), block.gaps(q)
    sliver = (w > 0.0) & ~ev
    ratio = w[sliver] / block._tributary[sliver]
    print(f"\nsliver rows: D_A / tributary {ratio}, Phi {phi[sliver]}")
    assert sliver.any() and np.all(phi[sliver] != 0.0)
    assert np.all(np.isnan(gaps[~ev]))
    assert np.all(w[sliver] <= block.SLIVER * block._tributary[sliver])
    assert ev.sum() == 6 and np.all(phi[ev] < 0.0)  # the two node columns over the surface
    np.testing.assert_array_equal(gaps[ev], phi[ev] / w[ev])
    np.testing.assert_allclose(gaps[ev], -0.02, rtol=1e-12)


def test_values_of_all_rows_segment_only_the_pairs_not_yet_evaluated(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """All rows' values at the iterate whose residual segmented some rows' pairs (a set check)
    segment the other pairs alone, and equal a fresh block's bit for bit."""
    calls = _count_pairs_of(monkeypatch, "mortar_pairs_3d")
    block, qn, q1 = _stepped_boxes(7)
    rows = np.zeros(block.n_rows, dtype=bool)
    rows[0] = True
    some = block._subset(rows)
    assert some is not None and 0 < some.size < block._nodes.shape[0]
    block.values_and_tolerances(q1, 1e-10, rows=rows)
    n_calls = len(calls)
    phi = block.values(q1)
    assert calls[n_calls:] == [block._nodes.shape[0] - some.size]  # the others only
    fresh_block, _ = _two_boxes()
    fresh_block.begin_step(qn, q1)
    assert np.array_equal(phi, fresh_block.values(q1))  # bit for bit
    assert np.array_equal(block.tolerance(q1, 1e-10), fresh_block.tolerance(q1, 1e-10))
