"""The one-pass Newton residual and its norms against the NumPy expressions they replace."""

from __future__ import annotations

import numpy as np
import pytest

from emcontact.integrators.residual import newton_residual


@pytest.mark.parametrize("with_mass", [True, False])
@pytest.mark.parametrize("with_old", [True, False])
def test_residual_and_norms_match_numpy(with_mass: bool, with_old: bool) -> None:
    rng = np.random.default_rng(3)
    n = 1001
    v = [rng.standard_normal(n) * 10.0 ** rng.uniform(-3, 3) for _ in range(9)]
    Md, f_int, f_ext, f_b, f_k, r_old, d, d_hat, u_b = v
    mass_rows = np.abs(rng.standard_normal(n))
    c_mass = 2.0e4 if with_mass else 0.0
    w_new, w_old = 0.7, 0.3
    res = newton_residual(
        c_mass, w_new, w_old, Md if with_mass else None, f_int, f_ext, f_b, f_k,
        r_old if with_old else None, mass_rows, d, d_hat, u_b,
    )  # fmt: skip
    inertia = c_mass * Md if with_mass else np.zeros(n)
    R = inertia + w_new * (f_int - f_ext - f_b - f_k)
    if with_old:
        R = R + w_old * r_old
    assert np.array_equal(res.R, R)  # the same operations in the same order per entry
    rel = 1e-13
    norm = np.linalg.norm
    assert res.finite
    assert res.norm == pytest.approx(norm(R), rel=rel)
    assert res.inertia == pytest.approx(norm(inertia), rel=rel, abs=0.0)
    assert res.internal == pytest.approx(norm(f_int), rel=rel)
    assert res.external == pytest.approx(norm(f_ext), rel=rel)
    assert res.constraint == pytest.approx(norm(f_b + f_k), rel=rel)
    scale = norm(mass_rows * (np.abs(d) + np.abs(d_hat))) if with_mass else 0.0
    assert res.mass_scale == pytest.approx(scale, rel=rel, abs=0.0)
    assert res.u_max == np.abs(u_b).max()


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_residual_is_reported(bad: float) -> None:
    n = 50
    z = np.zeros(n)
    f_int = np.ones(n)
    f_int[17] = bad
    res = newton_residual(1.0, 1.0, 0.0, z, f_int, z, z, z, None, z, z, z, z)
    assert not res.finite
    # large finite entries whose squares overflow are still finite
    f_int = np.full(n, 1e200)
    assert newton_residual(1.0, 1.0, 0.0, z, f_int, z, z, z, None, z, z, z, z).finite


def test_vectors_of_the_wrong_length_are_refused() -> None:
    z = np.zeros(5)
    with pytest.raises(ValueError, match="r_old has shape"):
        newton_residual(1.0, 1.0, 0.5, z, z, z, z, z, np.zeros(4), z, z, z, z)
