"""Element residuals and tangents of every scheme, checked against finite differences; the
discrete-gradient force is directional and free of net force and torque about the midpoint."""

from __future__ import annotations

import numpy as np
import pytest

from emcontact.assembly.internal_force import ForceMode
from emcontact.assembly.system import InternalForceAssembler
from tests.conftest import block_model


def _model(dim: int, material: str):
    return block_model(dim, material, [2, 2] if dim == 2 else [2, 1, 1])


def _distorted(model, rng, amp):
    X = model.reference
    return (X + amp * rng.standard_normal(X.shape)).ravel() - X.ravel()


@pytest.mark.parametrize("mode", list(ForceMode))
@pytest.mark.parametrize("material", ["saint_venant_kirchhoff", "neo_hookean"])
@pytest.mark.parametrize("dim", [2, 3])
def test_tangent_matches_finite_differences(dim, material, mode, rng) -> None:
    model = _model(dim, material)
    asm = InternalForceAssembler(model)
    ua = _distorted(model, rng, 0.05)
    ub = _distorted(model, rng, 0.08)
    _, K, bad = asm.assemble(mode, ua, ub, True)
    assert bad is None
    K = K.toarray().copy()
    h = 1e-6
    K_fd = np.empty_like(K)
    for j in range(ub.size):
        e = np.zeros_like(ub)
        e[j] = h
        fp, _, _ = asm.assemble(mode, ua, ub + e, False)
        fm, _, _ = asm.assemble(mode, ua, ub - e, False)
        K_fd[:, j] = (fp - fm) / (2 * h)
    err = np.abs(K - K_fd).max() / np.abs(K).max()
    assert err < 1e-7, err


@pytest.mark.parametrize("material", ["saint_venant_kirchhoff", "neo_hookean"])
@pytest.mark.parametrize("dim", [2, 3])
def test_endpoint_force_is_energy_gradient(dim, material, rng) -> None:
    model = _model(dim, material)
    asm = InternalForceAssembler(model)
    u = _distorted(model, rng, 0.08)
    f, _, _ = asm.assemble(ForceMode.ENDPOINT, u, u, False)
    h = 1e-6
    g = np.array([
        (asm.strain_energy(u + h * e) - asm.strain_energy(u - h * e)) / (2 * h)
        for e in np.eye(u.size)
    ])  # fmt: skip
    assert np.abs(f - g).max() < 1e-7 * np.abs(f).max()


@pytest.mark.parametrize("material", ["saint_venant_kirchhoff", "neo_hookean"])
@pytest.mark.parametrize("dim", [2, 3])
def test_discrete_gradient_force_is_directional_and_momentum_free(dim, material, rng) -> None:
    model = _model(dim, material)
    asm = InternalForceAssembler(model)
    X = model.reference.ravel()
    for _ in range(5):
        ua = _distorted(model, rng, 0.1)
        ub = _distorted(model, rng, 0.1) + 0.3 * rng.standard_normal()  # far apart states
        f, _, _ = asm.assemble(ForceMode.DISCRETE_GRADIENT, ua, ub, False)
        dV = asm.strain_energy(ub) - asm.strain_energy(ua)
        work = f @ (ub - ua)
        scale = np.abs(f).sum() * np.abs(ub - ua).max()
        assert abs(work - dV) <= 1e-13 * scale
        F = f.reshape(-1, dim)
        z = (0.5 * (ua + ub) + X).reshape(-1, dim)
        assert np.abs(F.sum(axis=0)).max() <= 1e-13 * np.abs(F).sum()
        if dim == 2:
            torque = np.array([np.sum(z[:, 0] * F[:, 1] - z[:, 1] * F[:, 0])])
        else:
            torque = np.cross(z, F).sum(axis=0)
        assert np.abs(torque).max() <= 1e-13 * (np.abs(z).max() * np.abs(F).sum())


@pytest.mark.parametrize("dim", [2, 3])
def test_rigid_motion_gives_no_force(dim, rng) -> None:
    model = _model(dim, "neo_hookean")
    asm = InternalForceAssembler(model)
    X = model.reference
    if dim == 2:
        c, s = np.cos(0.7), np.sin(0.7)
        R = np.array([[c, -s], [s, c]])
    else:
        R, _ = np.linalg.qr(rng.standard_normal((3, 3)))
        R *= np.sign(np.linalg.det(R))
    u = (X @ R.T + rng.standard_normal(dim) - X).ravel()
    f, _, _ = asm.assemble(ForceMode.ENDPOINT, u, u, False)
    assert np.abs(f).max() < 1e-12
    assert abs(asm.strain_energy(u)) < 1e-12


def test_inverted_element_is_reported() -> None:
    model = _model(2, "neo_hookean")
    asm = InternalForceAssembler(model)
    X = model.reference
    # mirror in x: det F = -1 in every cell
    u = (X * np.array([-1.0, 1.0]) - X).ravel()
    _, _, bad = asm.assemble(ForceMode.ENDPOINT, u, u, True)
    assert bad is not None and bad.body == "b" and bad.cell == 0
