"""Energy, PK2 stress and material tangent kernels of both models, in 2D (plane strain) and 3D."""

from __future__ import annotations

import numpy as np
import pytest

from emcontact.materials import (
    MODEL_NEO_HOOKE,
    MODEL_SVK,
    STATUS_NONPOSITIVE_DET,
    STATUS_OK,
    STATUS_UNKNOWN_MODEL,
    algorithmic_stress,
    energy_density,
    material_tangent,
    out_of_plane_pk2,
    pk2_stress,
)
from tests.unit.materials.samples import (
    DIMS,
    LAM,
    MODELS,
    MU,
    random_F,
    random_rotation,
    right_cauchy_green,
)

FD_RTOL = 1e-6


def sym_unit(dim: int, k: int, l: int) -> np.ndarray:
    """Symmetric direction P with P:dC-derivative giving component (k, l): (e_k e_l + e_l e_k)/2."""
    P = np.zeros((dim, dim))
    P[k, l] += 0.5
    P[l, k] += 0.5
    return P


def energy(model: int, C: np.ndarray) -> float:
    return float(energy_density(model, LAM, MU, np.ascontiguousarray(C)))


def stress(model: int, C: np.ndarray) -> np.ndarray:
    S = np.empty(C.shape)
    assert pk2_stress(model, LAM, MU, np.ascontiguousarray(C), S) == STATUS_OK
    return S


def tangent(model: int, C: np.ndarray) -> np.ndarray:
    dim = C.shape[0]
    D = np.empty((dim,) * 4)
    assert material_tangent(model, LAM, MU, np.ascontiguousarray(C), D) == STATUS_OK
    return D


def stress_fd_error(model: int, C: np.ndarray, h: float) -> float:
    """Relative error of S against the central difference 2 dW/dC along symmetric directions."""
    dim = C.shape[0]
    S_fd = np.empty((dim, dim))
    for k in range(dim):
        for l in range(dim):
            P = sym_unit(dim, k, l)
            S_fd[k, l] = (energy(model, C + h * P) - energy(model, C - h * P)) / h
    S = stress(model, C)
    return float(np.linalg.norm(S_fd - S) / np.linalg.norm(S))


def tangent_fd_error(model: int, C: np.ndarray, h: float) -> float:
    """Relative error of D against the central difference of S along symmetric directions."""
    dim = C.shape[0]
    D_fd = np.empty((dim,) * 4)
    for k in range(dim):
        for l in range(dim):
            P = sym_unit(dim, k, l)
            D_fd[:, :, k, l] = (stress(model, C + h * P) - stress(model, C - h * P)) / (2.0 * h)
    D = tangent(model, C)
    return float(np.linalg.norm(D_fd - D) / np.linalg.norm(D))


def sample_C(seed: int, dim: int, n: int = 20) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [right_cauchy_green(random_F(rng, dim, large=i % 2 == 1)) for i in range(n)]


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("dim", DIMS)
def test_materials_stress_matches_energy_fd(model: int, dim: int) -> None:
    errors = [stress_fd_error(model, C, 1e-6) for C in sample_C(10 + dim, dim)]
    assert max(errors) < FD_RTOL


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("dim", DIMS)
def test_materials_tangent_matches_stress_fd(model: int, dim: int) -> None:
    errors = [tangent_fd_error(model, C, 1e-6) for C in sample_C(20 + dim, dim)]
    assert max(errors) < FD_RTOL


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("dim", DIMS)
def test_materials_energy_and_stress_vanish_at_rest(model: int, dim: int) -> None:
    identity = np.eye(dim)
    assert energy(model, identity) == 0.0
    assert np.array_equal(stress(model, identity), np.zeros((dim, dim)))


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("dim", DIMS)
def test_materials_tangent_at_rest_is_linear_elasticity(model: int, dim: int) -> None:
    d = np.eye(dim)
    linear = 0.5 * (
        LAM * np.einsum("ij,kl->ijkl", d, d)
        + MU * (np.einsum("ik,jl->ijkl", d, d) + np.einsum("il,jk->ijkl", d, d))
    )
    np.testing.assert_allclose(tangent(model, d), linear, rtol=0.0, atol=1e-15)


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("dim", DIMS)
def test_materials_tangent_has_major_and_minor_symmetry(model: int, dim: int) -> None:
    for C in sample_C(30 + dim, dim):
        D = tangent(model, C)
        scale = np.abs(D).max()
        assert np.abs(D - D.transpose(2, 3, 0, 1)).max() <= 1e-14 * scale
        assert np.abs(D - D.transpose(1, 0, 2, 3)).max() <= 1e-14 * scale
        assert np.abs(D - D.transpose(0, 1, 3, 2)).max() <= 1e-14 * scale
        S = stress(model, C)
        assert np.abs(S - S.T).max() <= 1e-14 * np.abs(S).max()


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("dim", DIMS)
def test_materials_energy_is_objective_and_isotropic(model: int, dim: int) -> None:
    rng = np.random.default_rng(40 + dim)
    for i in range(20):
        F = random_F(rng, dim, large=i % 2 == 1)
        Q = random_rotation(rng, dim)
        W = energy(model, right_cauchy_green(F))
        assert abs(energy(model, right_cauchy_green(Q @ F)) - W) <= 1e-12 * abs(W)
        assert abs(energy(model, right_cauchy_green(F @ Q)) - W) <= 1e-12 * abs(W)


@pytest.mark.parametrize("model", MODELS)
def test_materials_plane_strain_equals_3d_with_unit_c33(model: int) -> None:
    for C2 in sample_C(50, 2):
        C3 = np.eye(3)
        C3[:2, :2] = C2
        W2, W3 = energy(model, C2), energy(model, C3)
        assert abs(W2 - W3) <= 1e-14 * abs(W3)
        np.testing.assert_allclose(stress(model, C2), stress(model, C3)[:2, :2], rtol=1e-13)
        D3 = tangent(model, C3)[:2, :2, :2, :2]
        np.testing.assert_allclose(tangent(model, C2), D3, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("model", MODELS)
def test_materials_out_of_plane_stress_matches_3d_component(model: int) -> None:
    for C2 in sample_C(70, 2):
        C3 = np.eye(3)
        C3[:2, :2] = C2
        S33 = stress(model, C3)[2, 2]
        assert (
            abs(out_of_plane_pk2(model, LAM, MU, C2) - S33)
            <= 1e-14 * np.abs(stress(model, C3)).max()
        )
    for C3 in sample_C(71, 3):
        S = stress(model, C3)
        assert abs(out_of_plane_pk2(model, LAM, MU, C3) - S[2, 2]) <= 1e-14 * np.abs(S).max()
    assert np.isnan(out_of_plane_pk2(7, LAM, MU, np.eye(2)))


def test_materials_neo_hookean_reports_nonpositive_det() -> None:
    for dim in DIMS:
        bad = np.diag([-1.0] + [1.0] * (dim - 1))
        assert np.isnan(energy(MODEL_NEO_HOOKE, bad))
        assert np.isnan(out_of_plane_pk2(MODEL_NEO_HOOKE, LAM, MU, bad))
        S = np.zeros((dim, dim))
        D = np.zeros((dim,) * 4)
        assert pk2_stress(MODEL_NEO_HOOKE, LAM, MU, bad, S) == STATUS_NONPOSITIVE_DET
        assert material_tangent(MODEL_NEO_HOOKE, LAM, MU, bad, D) == STATUS_NONPOSITIVE_DET
        assert np.isnan(S).all() and np.isnan(D).all()
        status = algorithmic_stress(MODEL_NEO_HOOKE, LAM, MU, np.eye(dim), bad, S, D)
        assert status == STATUS_NONPOSITIVE_DET
        assert np.isnan(S).all() and np.isnan(D).all()
        # SVK is defined for any C.
        assert np.isfinite(energy(MODEL_SVK, bad))


def test_materials_unknown_model_is_reported() -> None:
    C = np.eye(3)
    S = np.zeros((3, 3))
    D = np.zeros((3, 3, 3, 3))
    assert np.isnan(energy_density(7, LAM, MU, C))
    assert pk2_stress(7, LAM, MU, C, S) == STATUS_UNKNOWN_MODEL
    assert material_tangent(7, LAM, MU, C, D) == STATUS_UNKNOWN_MODEL
    assert algorithmic_stress(7, LAM, MU, C, C, S, D) == STATUS_UNKNOWN_MODEL
    assert np.isnan(S).all() and np.isnan(D).all()


def test_materials_svk_matches_closed_form() -> None:
    rng = np.random.default_rng(60)
    C = right_cauchy_green(random_F(rng, 3, large=True))
    E = 0.5 * (C - np.eye(3))
    W = 0.5 * LAM * np.trace(E) ** 2 + MU * np.sum(E * E)
    assert abs(energy(MODEL_SVK, C) - W) <= 1e-14 * W
    np.testing.assert_allclose(
        stress(MODEL_SVK, C), LAM * np.trace(E) * np.eye(3) + 2.0 * MU * E, rtol=1e-14
    )


def test_materials_neo_hookean_matches_closed_form() -> None:
    rng = np.random.default_rng(61)
    C = right_cauchy_green(random_F(rng, 3, large=True))
    ln_J = 0.5 * np.log(np.linalg.det(C))
    W = 0.5 * MU * (np.trace(C) - 3.0) - MU * ln_J + 0.5 * LAM * ln_J**2
    assert abs(energy(MODEL_NEO_HOOKE, C) - W) <= 1e-13 * abs(W)
    Ci = np.linalg.inv(C)
    S = MU * (np.eye(3) - Ci) + LAM * ln_J * Ci
    np.testing.assert_allclose(stress(MODEL_NEO_HOOKE, C), S, rtol=1e-12, atol=1e-14)
