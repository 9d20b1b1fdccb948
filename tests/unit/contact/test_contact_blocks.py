"""The assembled 2D contact blocks (mortar and NTS) on two overlapping rings: the block force
matrix is a directional discrete gradient with no net force or torque, its Jacobian and force
tangent match finite differences, and the step definition is one function at both ends."""

from __future__ import annotations

import numpy as np
import pytest

from emcontact.assembly.internal_force import ForceMode
from emcontact.scenario.build import build_model
from emcontact.scenario.load import scenario_from_dict


def _blocks(method: str):
    def ring(name, cx):
        return {"name": name,
                "mesh": {"generator": "ring", "center": [cx, 0.3], "inner_radius": 1.5,
                         "outer_radius": 2.0, "cells_around": 16, "cells_through": 1},
                "material": {"model": "neo_hookean", "youngs_modulus": 1.0,
                             "poisson_ratio": 0.3, "density": 1.0}}  # fmt: skip

    sc = scenario_from_dict({
        "simulation": {"time_step": 0.1, "end_time": 1.0},
        "body": [ring("a", -1.9), ring("b", 1.9)],
        "contact": [{"nonmortar": "a.outer", "mortar": "b.outer", "method": method}],
    })  # fmt: skip
    model = build_model(sc)
    return model, model.contacts[0].constraint


def _states(model, rng, amp):
    X = model.reference.ravel()
    q_n = X + 0.02 * rng.standard_normal(X.size)
    q_1 = q_n + amp * rng.standard_normal(X.size)
    return q_n, q_1


@pytest.mark.parametrize("method", ["mortar", "node_to_segment"])
def test_block_discrete_gradient_is_directional_and_momentum_free(method, rng) -> None:
    model, c = _blocks(method)
    for _ in range(10):
        q_n, q_1 = _states(model, rng, 0.05)
        c.begin_step(q_n, q_1)
        F = c.force_matrix(q_n, q_1, ForceMode.DISCRETE_GRADIENT).toarray()
        dphi = c.values(q_1) - c.values(q_n)
        scale = np.abs(F).sum(axis=1) * np.abs(q_1 - q_n).max() + np.abs(dphi)
        assert np.all(np.abs(F @ (q_1 - q_n) - dphi) <= 1e-12 * (scale + 1e-300))
        z = (0.5 * (q_n + q_1)).reshape(-1, 2)
        for row in F:
            f = row.reshape(-1, 2)
            s = np.abs(f).sum() + 1e-300
            assert np.abs(f.sum(axis=0)).max() <= 1e-13 * s
            torque = np.sum(z[:, 0] * f[:, 1] - z[:, 1] * f[:, 0])
            assert abs(torque) <= 1e-13 * s * np.abs(z).max()
    assert np.abs(F).sum() > 0  # the rings really overlap in projection


@pytest.mark.parametrize("method", ["mortar", "node_to_segment"])
def test_block_jacobian_matches_finite_differences(method, rng) -> None:
    model, c = _blocks(method)
    q_n, q_1 = _states(model, rng, 0.02)
    c.begin_step(q_n, q_1)
    G = c.jacobian(q_1).toarray()
    h = 1e-7
    cols = np.flatnonzero(np.abs(G).sum(axis=0))
    for j in cols:
        e = np.zeros_like(q_1)
        e[j] = h
        fd = (c.values(q_1 + e) - c.values(q_1 - e)) / (2 * h)
        assert np.abs(fd - G[:, j]).max() <= 1e-6 * np.abs(G).max()


@pytest.mark.parametrize("mode", list(ForceMode))
@pytest.mark.parametrize("method", ["mortar", "node_to_segment"])
def test_block_force_tangent_matches_finite_differences(method, mode, rng) -> None:
    model, c = _blocks(method)
    q_n, q_1 = _states(model, rng, 0.02)
    c.begin_step(q_n, q_1)
    lam = rng.uniform(0.5, 1.5, c.n_rows)
    T = c.force_tangent(q_n, q_1, lam, mode).toarray()
    h = 1e-6
    cols = np.flatnonzero(np.abs(T).sum(axis=0))
    assert cols.size
    for j in cols:
        e = np.zeros_like(q_1)
        e[j] = h
        fp = c.force_matrix(q_n, q_1 + e, mode).T @ lam
        fm = c.force_matrix(q_n, q_1 - e, mode).T @ lam
        fd = (fp - fm) / (2 * h)
        assert np.abs(fd - T[:, j]).max() <= 1e-5 * np.abs(T).max()


def _covers_by_search(c, q_1) -> bool:
    """The brute-force twin of ``covers``: always search the boxes at q_1."""
    guess = c._guess
    c._guess = None
    try:
        return bool(c.covers(q_1))
    finally:
        c._guess = guess


@pytest.mark.parametrize("seed", range(20))
def test_mortar_covers_shortcut_agrees_with_the_search(seed: int) -> None:
    """covers() skips the search when no surface node moved by margin / 2 from the step's
    guess; on random moves below, near and above that bound it must give what the search
    gives whenever it skips it (and never claim coverage the search would deny)."""
    rng = np.random.default_rng(seed)
    model, c = _blocks("mortar")
    X = model.reference.ravel()
    q_n = X + 0.02 * rng.standard_normal(X.size)
    q_g = q_n + 0.05 * rng.standard_normal(X.size)
    c.begin_step(q_n, q_g)
    for scale in (0.05, 0.3, 0.49, 0.51, 1.0, 3.0):
        d = rng.uniform(-1.0, 1.0, X.size)
        q_1 = q_g + scale * c._margin * d / np.abs(d).max()
        fast = c.covers(q_1)
        full = _covers_by_search(c, q_1)
        if scale < 0.5:
            assert fast  # the shortcut applies below half the margin ...
        assert fast == full  # ... and agrees with the search there and everywhere else


@pytest.mark.parametrize("mode", list(ForceMode))
@pytest.mark.parametrize("method", ["mortar", "node_to_segment"])
def test_block_restricted_rows_equal_the_full_evaluation(method, mode, rng) -> None:
    # with rows=..., the requested rows of G and F are complete and equal to the full matrices
    # (bit for bit: the same pair values, summed in the same order); no rows at all is allowed
    model, c = _blocks(method)
    q_n, q_1 = _states(model, rng, 0.02)
    c.begin_step(q_n, q_1)
    G = c.jacobian(q_1).toarray()
    F = c.force_matrix(q_n, q_1, mode).toarray()
    touched = np.flatnonzero(np.abs(G).sum(axis=1))
    assert touched.size >= 3
    for pick in (touched[:1], touched[::2], np.zeros(0, dtype=np.int64)):
        rows = np.zeros(c.n_rows, dtype=bool)
        rows[pick] = True
        Gr = c.jacobian(q_1, rows=rows).toarray()
        Fr = c.force_matrix(q_n, q_1, mode, rows=rows).toarray()
        np.testing.assert_array_equal(Gr[rows], G[rows])
        np.testing.assert_array_equal(Fr[rows], F[rows])


@pytest.mark.parametrize("method", ["mortar", "node_to_segment"])
def test_force_tangent_pattern_follows_the_rows_not_the_multipliers(method, rng) -> None:
    # with rows=..., the tangent has the same values as without (zero blocks added) and one
    # pattern whatever multipliers those rows carry, zero ones included
    model, c = _blocks(method)
    q_n, q_1 = _states(model, rng, 0.02)
    c.begin_step(q_n, q_1)
    touched = np.flatnonzero(np.abs(c.jacobian(q_1).toarray()).sum(axis=1))
    rows = np.zeros(c.n_rows, dtype=bool)
    rows[touched[::2]] = True
    patterns = []
    for lam_on in (
        np.zeros(rows.sum()),
        rng.random(rows.sum()),
        np.r_[1.0, np.zeros(rows.sum() - 1)],
    ):
        lam = np.zeros(c.n_rows)
        lam[rows] = lam_on
        T = c.force_tangent(q_n, q_1, lam, ForceMode.DISCRETE_GRADIENT, rows=rows)
        assert T is not None
        Tc = T.tocsr()
        Tc.sum_duplicates()
        patterns.append((Tc.indptr.copy(), Tc.indices.copy()))
        plain = c.force_tangent(q_n, q_1, lam, ForceMode.DISCRETE_GRADIENT)
        ref = np.zeros(T.shape) if plain is None else plain.toarray()
        np.testing.assert_array_equal(T.toarray(), ref)
    for indptr, indices in patterns[1:]:
        np.testing.assert_array_equal(indptr, patterns[0][0])
        np.testing.assert_array_equal(indices, patterns[0][1])


def test_mortar_values_follow_the_configuration_not_the_array(rng) -> None:
    # the kept last result must not survive an in-place change of q, nor a new pair set
    model, c = _blocks("mortar")
    q_n, q_1 = _states(model, rng, 0.02)
    c.begin_step(q_n, q_1)
    q = q_1.copy()
    first = c.values(q)
    first[:] = -1.0  # the caller owns the returned array
    again = c.values(q)
    assert np.any(again != -1.0)
    q += 1e-3 * rng.standard_normal(q.size)
    fresh_block = _blocks("mortar")[1]
    fresh_block.begin_step(q_n, q_1)
    np.testing.assert_array_equal(c.values(q), fresh_block.values(q))
    c.begin_step(q_n, q)
    fresh_block.begin_step(q_n, q)
    np.testing.assert_array_equal(c.values(q), fresh_block.values(q))
