"""The allocation-free kernels of the element loops against the public material kernels (which
the finite-difference tests check), with and without the tangent."""

from __future__ import annotations

import numpy as np
import pytest

from emcontact.materials import STATUS_OK, algorithmic_stress, material_tangent, pk2_stress
from emcontact.materials.base import WORK_SLOTS, algorithmic_stress_work, stress_tangent_work
from tests.unit.materials.samples import DIMS, LAM, MODELS, MU, random_F, right_cauchy_green


def _outputs(dim):
    return np.full((dim, dim), 7.0), np.full((dim,) * 4, 7.0), np.full((WORK_SLOTS, dim, dim), 7.0)


@pytest.mark.parametrize("large", [False, True])
@pytest.mark.parametrize("dim", DIMS)
@pytest.mark.parametrize("model", MODELS)
def test_materials_stress_tangent_work_matches_kernels(model, dim, large, rng) -> None:
    C = right_cauchy_green(random_F(rng, dim, large))
    S_ref = np.empty((dim, dim))
    D_ref = np.empty((dim,) * 4)
    assert pk2_stress(model, LAM, MU, C, S_ref) == STATUS_OK
    assert material_tangent(model, LAM, MU, C, D_ref) == STATUS_OK
    S, D, work = _outputs(dim)
    assert stress_tangent_work(dim, model, LAM, MU, C, True, S, D, work) == STATUS_OK
    np.testing.assert_allclose(S, S_ref, rtol=1e-14, atol=1e-14 * np.abs(S_ref).max())
    np.testing.assert_allclose(D, D_ref, rtol=1e-14, atol=1e-14 * np.abs(D_ref).max())
    S2, D2, work = _outputs(dim)
    assert stress_tangent_work(dim, model, LAM, MU, C, False, S2, D2, work) == STATUS_OK
    assert np.array_equal(S2, S)
    assert np.all(D2 == 7.0)  # not written without the tangent


@pytest.mark.parametrize("step", [1e-12, 1e-4, 0.3])
@pytest.mark.parametrize("dim", DIMS)
@pytest.mark.parametrize("model", MODELS)
def test_materials_algorithmic_work_matches_kernel(model, dim, step, rng) -> None:
    F = random_F(rng, dim, True)
    Ca = right_cauchy_green(F)
    Cb = right_cauchy_green(F + step * rng.standard_normal((dim, dim)))
    S_ref = np.empty((dim, dim))
    D_ref = np.empty((dim,) * 4)
    assert algorithmic_stress(model, LAM, MU, Ca, Cb, S_ref, D_ref) == STATUS_OK
    S, D, work = _outputs(dim)
    assert algorithmic_stress_work(dim, model, LAM, MU, Ca, Cb, True, S, D, work) == STATUS_OK
    assert np.array_equal(S, S_ref) and np.array_equal(D, D_ref)
    S2, D2, work = _outputs(dim)
    assert algorithmic_stress_work(dim, model, LAM, MU, Ca, Cb, False, S2, D2, work) == STATUS_OK
    assert np.array_equal(S2, S_ref)
    assert np.all(D2 == 7.0)


@pytest.mark.parametrize("dim", DIMS)
def test_materials_work_kernels_report_nonpositive_det(dim) -> None:
    from emcontact.materials import MODEL_NEO_HOOKE

    C = np.eye(dim)
    C[0, 0] = -1.0
    S, D, work = _outputs(dim)
    assert stress_tangent_work(dim, MODEL_NEO_HOOKE, LAM, MU, C, True, S, D, work) != STATUS_OK
    assert np.isnan(S).all() and np.isnan(D).all()
    S, D, work = _outputs(dim)
    status = algorithmic_stress_work(
        dim, MODEL_NEO_HOOKE, LAM, MU, np.eye(dim), C, False, S, D, work
    )
    assert status != STATUS_OK and np.isnan(S).all()
