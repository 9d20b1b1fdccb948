"""Energy-momentum (discrete-gradient) stresses: directionality, consistency, tangent, fallback.

Energy differences are checked against an exact reference evaluated with ``decimal`` at 60
significant digits, so that the cancellation in ``W(Cb) - W(Ca)`` does not hide errors.
"""

from __future__ import annotations

from decimal import Decimal, localcontext

import numpy as np
import pytest

from emcontact.materials import (
    MODEL_NEO_HOOKE,
    MODEL_SVK,
    STATUS_OK,
    algorithmic_stress,
    material_tangent,
    pk2_stress,
)
from tests.unit.materials.samples import (
    DIMS,
    LAM,
    MODELS,
    MU,
    random_F,
    right_cauchy_green,
)

FALLBACK_RTOL = 1e-8


def random_sym(rng: np.random.Generator, dim: int) -> np.ndarray:
    A = rng.standard_normal((dim, dim))
    A = 0.5 * (A + A.T)
    return A / np.linalg.norm(A)


def algo(model: int, Ca: np.ndarray, Cb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    dim = Ca.shape[0]
    S = np.empty((dim, dim))
    D = np.empty((dim,) * 4)
    assert algorithmic_stress(model, LAM, MU, Ca, Cb, S, D) == STATUS_OK
    return S, D


def stress(model: int, C: np.ndarray) -> np.ndarray:
    S = np.empty(C.shape)
    assert pk2_stress(model, LAM, MU, C, S) == STATUS_OK
    return S


def tangent(model: int, C: np.ndarray) -> np.ndarray:
    D = np.empty((C.shape[0],) * 4)
    assert material_tangent(model, LAM, MU, C, D) == STATUS_OK
    return D


def exact_energy(model: int, C: np.ndarray) -> Decimal:
    """W(C) for the float64 entries of C, to 60 significant digits."""
    with localcontext() as ctx:
        ctx.prec = 60
        dim = C.shape[0]
        c = [[Decimal(float(C[i, j])) for j in range(dim)] for i in range(dim)]
        lam, mu = Decimal(LAM), Decimal(MU)
        if model == MODEL_SVK:
            e = [[(c[i][j] - (1 if i == j else 0)) / 2 for j in range(dim)] for i in range(dim)]
            tr_e = sum(e[i][i] for i in range(dim))
            e_dot_e = sum(e[i][j] * e[i][j] for i in range(dim) for j in range(dim))
            return lam / 2 * tr_e * tr_e + mu * e_dot_e
        if dim == 2:
            det = c[0][0] * c[1][1] - c[0][1] * c[1][0]
        else:
            det = (
                c[0][0] * (c[1][1] * c[2][2] - c[1][2] * c[2][1])
                - c[0][1] * (c[1][0] * c[2][2] - c[1][2] * c[2][0])
                + c[0][2] * (c[1][0] * c[2][1] - c[1][1] * c[2][0])
            )
        ln_J = det.ln() / 2
        tr_c = sum(c[i][i] for i in range(dim))
        return mu / 2 * (tr_c - dim) - mu * ln_J + lam / 2 * ln_J * ln_J


def directionality_error(model: int, Ca: np.ndarray, Cb: np.ndarray) -> float:
    """Error of 1/2 S_algo:(Cb - Ca) = W(Cb) - W(Ca), both sides evaluated exactly in decimal.

    The error is relative to max(|dW|, 1/2 sum_IJ |S_IJ (Cb - Ca)_IJ|): storing S_algo in float64
    alone perturbs the work by up to eps/2 times the second term, which exceeds |dW| where the
    terms of the contraction cancel.
    """
    S, _ = algo(model, Ca, Cb)
    dim = Ca.shape[0]
    with localcontext() as ctx:
        ctx.prec = 60
        terms = [
            Decimal(float(S[i, j])) * (Decimal(float(Cb[i, j])) - Decimal(float(Ca[i, j])))
            for i in range(dim)
            for j in range(dim)
        ]
        work = sum(terms) / 2
        scale = sum(abs(term) for term in terms) / 2
        dW = exact_energy(model, Cb) - exact_energy(model, Ca)
        return float(abs(work - dW) / max(abs(dW), scale))


def random_pairs(seed: int, dim: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Independent large-strain pairs, and pairs at distances 1e-1 ... 1e-6 in F, near and far."""
    rng = np.random.default_rng(seed)
    pairs = []
    for _ in range(40):
        pairs.append(
            (
                right_cauchy_green(random_F(rng, dim, True)),
                right_cauchy_green(random_F(rng, dim, True)),
            )
        )
    for large in (False, True):
        for scale in (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6):
            for _ in range(10):
                Fa = random_F(rng, dim, large)
                Fb = Fa + scale * rng.standard_normal((dim, dim))
                pairs.append((right_cauchy_green(Fa), right_cauchy_green(Fb)))
    return pairs


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("dim", DIMS)
def test_materials_algorithmic_stress_is_directional(model: int, dim: int) -> None:
    errors = [directionality_error(model, Ca, Cb) for Ca, Cb in random_pairs(100 + dim, dim)]
    assert max(errors) <= 1e-13


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("dim", DIMS)
def test_materials_algorithmic_stress_is_symmetric(model: int, dim: int) -> None:
    for Ca, Cb in random_pairs(110 + dim, dim)[:40]:
        S, D = algo(model, Ca, Cb)
        assert np.abs(S - S.T).max() <= 1e-14 * np.abs(S).max()
        scale = np.abs(D).max()
        assert np.abs(D - D.transpose(1, 0, 2, 3)).max() <= 1e-14 * scale
        assert np.abs(D - D.transpose(0, 1, 3, 2)).max() <= 1e-14 * scale


def consistency_errors(
    model: int, Ca: np.ndarray, M0: np.ndarray, steps: list[float]
) -> list[float]:
    """||S_algo(Ca, Ca + t M0) - S(Ca + t M0/2)|| / ||S|| for each t."""
    errors = []
    for t in steps:
        Cb = Ca + t * M0
        S_algo, _ = algo(model, Ca, Cb)
        S_mid = stress(model, 0.5 * (Ca + Cb))
        errors.append(float(np.linalg.norm(S_algo - S_mid) / np.linalg.norm(S_mid)))
    return errors


@pytest.mark.parametrize("dim", DIMS)
def test_materials_gonzalez_stress_tends_to_midpoint_stress_quadratically(dim: int) -> None:
    rng = np.random.default_rng(200 + dim)
    steps = [1e-2 / 2**k for k in range(7)]
    for large in (False, True):
        Ca = right_cauchy_green(random_F(rng, dim, large))
        errors = consistency_errors(MODEL_NEO_HOOKE, Ca, random_sym(rng, dim), steps)
        ratios = np.array(errors[:-1]) / np.array(errors[1:])
        assert np.all((ratios > 3.5) & (ratios < 4.5)), ratios


@pytest.mark.parametrize("dim", DIMS)
def test_materials_simo_tarnow_stress_is_stress_at_average_strain(dim: int) -> None:
    rng = np.random.default_rng(210 + dim)
    for large in (False, True):
        Ca = right_cauchy_green(random_F(rng, dim, large))
        errors = consistency_errors(MODEL_SVK, Ca, random_sym(rng, dim), [0.5, 1e-3, 1e-6])
        assert max(errors) <= 1e-14


def algorithmic_tangent_fd_error(model: int, Ca: np.ndarray, Cb: np.ndarray, h: float) -> float:
    """Relative error of dS_algo/dCb against central differences along symmetric directions."""
    dim = Ca.shape[0]
    D_fd = np.empty((dim,) * 4)
    for k in range(dim):
        for l in range(dim):
            P = np.zeros((dim, dim))
            P[k, l] += 0.5
            P[l, k] += 0.5
            S_plus, _ = algo(model, Ca, Cb + h * P)
            S_minus, _ = algo(model, Ca, Cb - h * P)
            D_fd[:, :, k, l] = (S_plus - S_minus) / (2.0 * h)
    _, D = algo(model, Ca, Cb)
    return float(np.linalg.norm(D_fd - D) / np.linalg.norm(D))


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("dim", DIMS)
def test_materials_algorithmic_tangent_matches_fd(model: int, dim: int) -> None:
    rng = np.random.default_rng(300 + dim)
    errors = []
    for i in range(30):
        Ca = right_cauchy_green(random_F(rng, dim, large=i % 2 == 0))
        if i < 10:
            Cb = right_cauchy_green(random_F(rng, dim, large=True))
        else:
            Cb = Ca + 10.0 ** rng.uniform(-3.0, -0.5) * random_sym(rng, dim)
        errors.append(algorithmic_tangent_fd_error(model, Ca, Cb, 1e-6))
    assert max(errors) < 1e-6


@pytest.mark.parametrize("dim", DIMS)
def test_materials_svk_algorithmic_tangent_is_half_material_tangent(dim: int) -> None:
    rng = np.random.default_rng(310 + dim)
    Ca, Cb = (right_cauchy_green(random_F(rng, dim, True)) for _ in range(2))
    _, D = algo(MODEL_SVK, Ca, Cb)
    np.testing.assert_array_equal(D, 0.5 * tangent(MODEL_SVK, Cb))


@pytest.mark.parametrize("dim", DIMS)
def test_materials_gonzalez_fallback_is_midpoint(dim: int) -> None:
    rng = np.random.default_rng(400 + dim)
    for large in (False, True):
        Ca = right_cauchy_green(random_F(rng, dim, large))
        for Cb in (Ca.copy(), Ca + 1e-10 * random_sym(rng, dim)):
            S, D = algo(MODEL_NEO_HOOKE, Ca, Cb)
            Cbar = 0.5 * (Ca + Cb)
            np.testing.assert_array_equal(S, stress(MODEL_NEO_HOOKE, Cbar))
            np.testing.assert_array_equal(D, 0.5 * tangent(MODEL_NEO_HOOKE, Cbar))


@pytest.mark.parametrize("dim", DIMS)
def test_materials_gonzalez_switch_keeps_directionality(dim: int) -> None:
    """Across the fallback threshold the stress stays continuous and directional."""
    rng = np.random.default_rng(500 + dim)
    for large in (False, True):
        Ca = right_cauchy_green(random_F(rng, dim, large))
        direction = random_sym(rng, dim)
        threshold = FALLBACK_RTOL * (1.0 + np.linalg.norm(Ca))
        for factor in (0.5, 0.9, 0.99, 1.01, 1.1, 2.0, 10.0):
            Cb = Ca + factor * threshold * direction
            assert directionality_error(MODEL_NEO_HOOKE, Ca, Cb) <= 1e-13
            S_algo, _ = algo(MODEL_NEO_HOOKE, Ca, Cb)
            S_mid = stress(MODEL_NEO_HOOKE, 0.5 * (Ca + Cb))
            assert np.linalg.norm(S_algo - S_mid) <= 1e-12 * np.linalg.norm(S_mid)


@pytest.mark.parametrize("model", MODELS)
def test_materials_algorithmic_plane_strain_equals_3d_with_unit_c33(model: int) -> None:
    for Ca2, Cb2 in random_pairs(600, 2)[:60]:
        Ca3, Cb3 = np.eye(3), np.eye(3)
        Ca3[:2, :2] = Ca2
        Cb3[:2, :2] = Cb2
        S2, D2 = algo(model, Ca2, Cb2)
        S3, D3 = algo(model, Ca3, Cb3)
        scale_S = np.abs(S3).max()
        assert np.abs(S2 - S3[:2, :2]).max() <= 1e-12 * scale_S
        scale_D = np.abs(D3).max()
        assert np.abs(D2 - D3[:2, :2, :2, :2]).max() <= 1e-10 * scale_D


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("dim", DIMS)
def test_materials_algorithmic_stress_at_equal_states_is_stress(model: int, dim: int) -> None:
    rng = np.random.default_rng(700 + dim)
    C = right_cauchy_green(random_F(rng, dim, True))
    S, D = algo(model, C, C)
    np.testing.assert_allclose(S, stress(model, C), rtol=1e-14, atol=0.0)
    np.testing.assert_allclose(D, 0.5 * tangent(model, C), rtol=1e-14, atol=1e-300)
