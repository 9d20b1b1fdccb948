import numpy as np
import pytest

from emcontact.contact import (
    TANGENT_SWITCH_RTOL,
    mortar_gap_from_invariants_2d,
    mortar_invariants_2d,
    mortar_invariants_jacobian_2d,
    mortar_overlap_2d,
    mortar_pair_tangent_2d,
    mortar_weighted_gap_2d,
    mortar_weighted_gap_discrete_gradient_2d,
    mortar_weighted_gap_gradient_2d,
    net_force_and_torque_2d,
)
from emcontact.contact.mortar_discrete_gradient_2d import _gap_pi_hessian, _invariants_hessians
from tests.unit.contact.samples import random_pair, rigid, rotation


def _step(rng: np.random.Generator, q_n: np.ndarray, size: float) -> np.ndarray:
    """A large rigid motion about the pair plus a deformation of the given relative size."""
    length = np.linalg.norm(q_n[2:4] - q_n[0:2])
    centre = q_n.reshape(4, 2).mean(axis=0)
    rot = rotation(rng.uniform(-0.8, 0.8))
    moved = rigid(q_n - np.tile(centre, 4), rot, centre + rng.normal(0, 0.3, 2))
    return moved + rng.normal(0.0, size * length, 8)


def _topology(q: np.ndarray) -> tuple[bool, bool, bool]:
    ov = mortar_overlap_2d(q)
    if ov is None:
        return (False, False, False)
    return (True, ov[0] == -1.0, ov[1] == 1.0)


def _check(q_n: np.ndarray, q_np1: np.ndarray) -> tuple[float, float, float]:
    """Relative directionality error, net-force error, net-torque error (worst of both rows)."""
    gbar = mortar_weighted_gap_discrete_gradient_2d(q_n, q_np1)
    g_n = mortar_weighted_gap_2d(q_n)
    g_np1 = mortar_weighted_gap_2d(q_np1)
    dq = q_np1 - q_n
    z = 0.5 * (q_n + q_np1)
    zn = np.linalg.norm(z.reshape(4, 2), axis=1)
    worst = [0.0, 0.0, 0.0]
    for a_ in range(2):
        dphi = g_np1[a_] - g_n[a_]
        scale = abs(dphi) + abs(g_n[a_]) + abs(g_np1[a_]) + np.abs(gbar[a_] * dq).sum()
        if scale > 0:
            worst[0] = max(worst[0], abs(gbar[a_] @ dq - dphi) / scale)
        force, torque = net_force_and_torque_2d(z, gbar[a_])
        fnorm = np.linalg.norm(gbar[a_].reshape(4, 2), axis=1)
        if fnorm.sum() > 0:
            worst[1] = max(worst[1], np.abs(force).max() / fnorm.sum())
            worst[2] = max(worst[2], abs(torque) / (zn @ fnorm))
    return worst[0], worst[1], worst[2]


@pytest.mark.parametrize("size", [1e-10, 1e-6, 1e-3, 0.05, 0.3, 1.0])
def test_directional_and_momentum_free_on_random_steps(size: float) -> None:
    rng = np.random.default_rng(int(size * 1e10) % 2**32)
    changed = 0
    worst = np.zeros(3)
    for _ in range(400):
        q_n = random_pair(rng)
        q_np1 = _step(rng, q_n, size)
        changed += _topology(q_n) != _topology(q_np1)
        worst = np.maximum(worst, _check(q_n, q_np1))
    assert worst[0] <= 1e-12, worst
    assert worst[1] <= 1e-12, worst
    assert worst[2] <= 1e-12, worst
    if size >= 0.05:
        assert changed > 20  # the overlap topology changes within many of these steps


def test_topology_changes_within_the_step() -> None:
    # mortar segment slides along the nonmortar one: overlap clamped at q_n, unclamped at q_np1,
    # gone at q_end; and a pair that starts facing away and turns to face
    base = np.array([0.0, 0.0, 1.0, 0.0, 1.2, -0.05, 0.4, -0.1])
    slide = np.array([0.0, 0.0, 0.0, 0.0, -0.5, 0.0, -0.5, 0.0])
    cases = [
        (base, base + slide),  # [-1,1]-clamped upper bound -> interior bound
        (base, base + 3 * slide),  # overlap -> none
        (base + 3 * slide, base - 3 * slide),  # none -> none, passing through overlap
        (
            np.array([0.0, 0.0, 1.0, 0.0, 0.3, -0.05, 0.8, -0.1]),  # not facing
            np.array([0.0, 0.0, 1.0, 0.0, 0.8, -0.05, 0.3, -0.1]),  # facing
        ),
    ]
    for q_n, q_np1 in cases:
        assert _topology(q_n) != _topology(q_np1) or mortar_overlap_2d(q_n) is None
        err = _check(q_n, q_np1)
        assert max(err) <= 1e-13, err
        gbar = mortar_weighted_gap_discrete_gradient_2d(q_n, q_np1)
        assert np.all(np.isfinite(gbar))
    # passing through without overlap at either end: no energy change, but forces can act
    q_n, q_np1 = cases[2]
    gbar = mortar_weighted_gap_discrete_gradient_2d(q_n, q_np1)
    assert np.all(mortar_weighted_gap_2d(q_n) == 0) and np.all(mortar_weighted_gap_2d(q_np1) == 0)
    assert abs(gbar[0] @ (q_np1 - q_n)) <= 1e-16


@pytest.mark.parametrize("seed", range(30))
def test_consistency_and_equivariance(seed: int) -> None:
    rng = np.random.default_rng(4000 + seed)
    q_n = random_pair(rng)
    q_np1 = _step(rng, q_n, 0.1)
    # Gbar(q, q) is the gradient
    grad = mortar_weighted_gap_gradient_2d(q_n)
    np.testing.assert_allclose(
        mortar_weighted_gap_discrete_gradient_2d(q_n, q_n),
        grad,
        rtol=0,
        atol=1e-15 * (1 + np.abs(grad).max()),
    )
    # rigid motions of both ends rotate Gbar
    rot = rotation(rng.uniform(0, 2 * np.pi))
    c = rng.normal(0.0, 5.0, 2)
    gbar = mortar_weighted_gap_discrete_gradient_2d(q_n, q_np1).reshape(2, 4, 2)
    gbar_m = mortar_weighted_gap_discrete_gradient_2d(rigid(q_n, rot, c), rigid(q_np1, rot, c))
    np.testing.assert_allclose(
        gbar_m.reshape(2, 4, 2), gbar @ rot.T, atol=1e-11 * (1 + np.abs(gbar).max())
    )


def _smooth(q: np.ndarray) -> bool:
    pi = mortar_invariants_2d(q)
    s = pi[1:3] / pi[0]
    return mortar_overlap_2d(q) is not None and min(np.abs(s).min(), np.abs(s - 1).min()) > 1e-2


@pytest.mark.parametrize("seed", range(20))
def test_second_order_consistency_in_smooth_steps(seed: int) -> None:
    rng = np.random.default_rng(5000 + seed)
    q_n = random_pair(rng)
    while not _smooth(q_n):
        q_n = random_pair(rng)
    direction = rng.normal(0.0, 1.0, 8)
    errors = []
    for eps in (1e-2, 5e-3):
        q_np1 = q_n + eps * direction
        z = 0.5 * (q_n + q_np1)
        gbar = mortar_weighted_gap_discrete_gradient_2d(q_n, q_np1)
        errors.append(np.abs(gbar - mortar_weighted_gap_gradient_2d(z)).max())
    if _smooth(q_n + 1e-2 * direction) and errors[0] > 1e-10:
        assert errors[1] / errors[0] < 0.3  # ~ 1/4 for second order


@pytest.mark.parametrize("seed", range(20))
def test_pair_tangent_against_wider_differences(seed: int) -> None:
    rng = np.random.default_rng(6000 + seed)
    q_n = random_pair(rng)
    q_np1 = _step(rng, q_n, 0.05)
    while not (_smooth(q_n) and _smooth(q_np1)):
        q_n = random_pair(rng)
        q_np1 = _step(rng, q_n, 0.05)
    lam = rng.uniform(0.5, 2.0, 2)
    k = mortar_pair_tangent_2d(q_n, q_np1, lam)
    h = 1e-4 * np.linalg.norm(q_np1[2:4] - q_np1[0:2])

    def force(q: np.ndarray) -> np.ndarray:
        return lam @ mortar_weighted_gap_discrete_gradient_2d(q_n, q)

    # fourth-order central differences as the reference
    ref = np.column_stack(
        [
            (
                8 * (force(q_np1 + h * e) - force(q_np1 - h * e))
                - force(q_np1 + 2 * h * e)
                + force(q_np1 - 2 * h * e)
            )
            / (12 * h)
            for e in np.eye(8)
        ]
    )
    assert np.abs(k - ref).max() <= 1e-6 * np.abs(ref).max()
    # batched version
    kb = mortar_pair_tangent_2d(q_n[None], q_np1[None], lam[None])
    np.testing.assert_array_equal(kb[0], k)


@pytest.mark.parametrize("seed", range(10))
def test_pair_tangent_for_tiny_steps_is_half_the_hessian(seed: int) -> None:
    # q_np1 ~ q_n: dGbar/dq_np1 -> (1/2) Hess g(z); no round-off blow-up from the correction
    rng = np.random.default_rng(7000 + seed)
    q_n = random_pair(rng)
    while not _smooth(q_n):
        q_n = random_pair(rng)
    q_np1 = q_n + rng.normal(0.0, 1e-9, 8)
    lam = rng.uniform(0.5, 2.0, 2)
    k = mortar_pair_tangent_2d(q_n, q_np1, lam)
    z = 0.5 * (q_n + q_np1)
    h = 1e-5 * np.linalg.norm(z[2:4] - z[0:2])
    hess = np.column_stack(
        [
            lam
            @ (
                mortar_weighted_gap_gradient_2d(z + h * e)
                - mortar_weighted_gap_gradient_2d(z - h * e)
            )
            / (2 * h)
            for e in np.eye(8)
        ]
    )
    assert np.abs(k - 0.5 * hess).max() <= 1e-6 * np.abs(hess).max()


def _q_space_tangent(q_n: np.ndarray, q_np1: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """The former tangent: central differences of lam . Gbar in q_np1, h = 1e-6 max(|a|, |b|).

    Below the switch only the midpoint term D pi(z)^T grad g(pi_m) is differentiated.
    """
    h = 1e-6 * max(np.linalg.norm(q_np1[2:4] - q_np1[0:2]), np.linalg.norm(q_np1[6:8] - q_np1[4:6]))
    pi_n, pi_np1 = mortar_invariants_2d(q_n), mortar_invariants_2d(q_np1)
    rel = np.linalg.norm(pi_np1 - pi_n) / (np.linalg.norm(pi_n) + np.linalg.norm(pi_np1))
    stencil = np.concatenate([q_np1 + h * np.eye(8), q_np1 - h * np.eye(8)])
    if rel > TANGENT_SWITCH_RTOL:
        g = mortar_weighted_gap_discrete_gradient_2d(np.tile(q_n, (16, 1)), stencil)
    else:
        g = np.array(
            [
                mortar_gap_from_invariants_2d(0.5 * (pi_n + mortar_invariants_2d(q)))[1]
                @ mortar_invariants_jacobian_2d(0.5 * (q_n + q))
                for q in stencil
            ]
        )
    f = np.einsum("a,pai->pi", lam, g)
    return (f[:8] - f[8:]).T / (2 * h)


def _smooth_pi(pi: np.ndarray) -> bool:
    s = pi[1:3] / pi[0]
    return bool(pi[2] < pi[1] and min(np.abs(s).min(), np.abs(s - 1).min()) > 1e-2)


@pytest.mark.parametrize("size", [0.3, 0.05, 1e-3, 1e-8])
def test_pair_tangent_matches_the_q_space_differences(size: int) -> None:
    # The chain-rule tangent is exact to round-off (~1e-16 (|pi|/|dpi|)^2 relative); the former
    # q-space differences are accurate to a few 1e-8 at these step sizes (about 1e-9 for the large
    # steps and below the switch, 2e-8 at 1e-3; measured against a 60-digit reference). The
    # tolerance 1e-6 is the documented accuracy bound of the former tangent on smooth
    # configurations (<= 4e-7); steps with |dpi| near the switch (where the former tangent's error
    # reaches a few 1e-6) are not drawn here.
    rng = np.random.default_rng(8000 + int(-np.log10(size) * 10))
    n_full = 0
    for _ in range(25):
        while True:
            q_n = random_pair(rng)
            q_np1 = _step(rng, q_n, size)
            pi_n, pi_np1 = mortar_invariants_2d(q_n), mortar_invariants_2d(q_np1)
            if _smooth(q_n) and _smooth(q_np1) and _smooth_pi(0.5 * (pi_n + pi_np1)):
                break
        rel = np.linalg.norm(pi_np1 - pi_n) / (np.linalg.norm(pi_n) + np.linalg.norm(pi_np1))
        assert rel > 30 * TANGENT_SWITCH_RTOL or rel < 0.1 * TANGENT_SWITCH_RTOL
        n_full += rel > TANGENT_SWITCH_RTOL
        lam = rng.uniform(-0.5, 2.0, 2)
        k = mortar_pair_tangent_2d(q_n, q_np1, lam)
        ref = _q_space_tangent(q_n, q_np1, lam)
        assert np.abs(k - ref).max() <= 1e-6 * np.abs(ref).max()
    assert n_full == (25 if size > 1e-6 else 0)


def test_invariant_hessians_against_differences_of_the_jacobian() -> None:
    d2 = _invariants_hessians()
    assert d2.shape == (5, 8, 8)
    np.testing.assert_array_equal(d2, np.transpose(d2, (0, 2, 1)))
    rng = np.random.default_rng(9000)
    for _ in range(10):
        q = random_pair(rng)
        h = 1e-3 * np.linalg.norm(q[2:4] - q[0:2])
        # the Jacobian is linear in q: central differences are exact up to round-off
        fd = np.stack(
            [
                (
                    mortar_invariants_jacobian_2d(q + h * e)
                    - mortar_invariants_jacobian_2d(q - h * e)
                )
                / (2 * h)
                for e in np.eye(8)
            ],
            axis=2,
        )
        np.testing.assert_allclose(d2, fd, rtol=0, atol=1e-10)
        # pi is quadratic: its second-order Taylor expansion is exact
        dq = rng.normal(0.0, 1.0, 8)
        taylor = (
            mortar_invariants_2d(q)
            + mortar_invariants_jacobian_2d(q) @ dq
            + 0.5 * np.einsum("rij,i,j->r", d2, dq, dq)
        )
        np.testing.assert_allclose(taylor, mortar_invariants_2d(q + dq), rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", range(10))
def test_gap_pi_hessian_against_differences_of_the_gradient(seed: int) -> None:
    # at averages of the invariants of two configurations (no configuration themselves)
    rng = np.random.default_rng(9100 + seed)
    checked = 0
    while checked < 10:
        q_n = random_pair(rng)
        pi = 0.5 * (mortar_invariants_2d(q_n) + mortar_invariants_2d(_step(rng, q_n, 0.3)))
        val, grad, hess = _gap_pi_hessian(pi)
        ref_val, ref_grad = mortar_gap_from_invariants_2d(pi)
        np.testing.assert_allclose(val, ref_val, rtol=0, atol=1e-14 * (1 + np.abs(ref_val).max()))
        np.testing.assert_allclose(
            grad, ref_grad, rtol=0, atol=1e-14 * (1 + np.abs(ref_grad).max())
        )
        if not (_smooth_pi(pi) and np.any(hess)):
            continue
        checked += 1
        # central differences: O(h^2) error, up to ~5e-10 relative here where s_k is near 0 or 1
        h = 1e-6 * pi[0]
        fd = np.stack(
            [
                (
                    mortar_gap_from_invariants_2d(pi + h * e)[1]
                    - mortar_gap_from_invariants_2d(pi - h * e)[1]
                )
                / (2 * h)
                for e in np.eye(5)
            ],
            axis=2,
        )
        assert np.abs(hess - fd).max() <= 1e-8 * np.abs(fd).max()
        np.testing.assert_allclose(
            hess, np.transpose(hess, (0, 2, 1)), rtol=0, atol=1e-14 * np.abs(hess).max()
        )
        assert np.all(hess[:, 3:, 3:] == 0.0)  # g is linear in pi_3, pi_4
