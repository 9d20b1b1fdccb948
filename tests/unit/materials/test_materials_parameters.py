"""Material parameter dataclasses, Lame conversion and the typed Python wrappers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from emcontact.errors import ScenarioError
from emcontact.materials import (
    MODEL_NEO_HOOKE,
    MODEL_SVK,
    HyperelasticMaterial,
    NeoHookean,
    SaintVenantKirchhoff,
    algorithmic_stress,
    energy_density,
    lame_parameters,
    material_tangent,
    pk2_stress,
)

CLASSES = [SaintVenantKirchhoff, NeoHookean]


def test_materials_lame_parameters_match_closed_form() -> None:
    lam, mu = lame_parameters(210e9, 0.3)
    assert lam == pytest.approx(210e9 * 0.3 / (1.3 * 0.4), rel=1e-15)
    assert mu == pytest.approx(210e9 / 2.6, rel=1e-15)
    # Bulk modulus K = lam + 2 mu / 3 = E / (3 (1 - 2 nu)).
    assert lam + 2.0 * mu / 3.0 == pytest.approx(210e9 / (3.0 * 0.4), rel=1e-14)


@pytest.mark.parametrize(
    ("youngs_modulus", "poisson_ratio", "key"),
    [(0.0, 0.3, "youngs_modulus"), (-1.0, 0.3, "youngs_modulus"), (1.0, 0.5, "poisson_ratio"),
     (1.0, -1.0, "poisson_ratio"), (1.0, float("nan"), "poisson_ratio")],
)  # fmt: skip
def test_materials_lame_parameters_reject_bad_input(
    youngs_modulus: float, poisson_ratio: float, key: str
) -> None:
    with pytest.raises(ScenarioError, match=key) as info:
        lame_parameters(youngs_modulus, poisson_ratio)
    assert info.value.key == key


@pytest.mark.parametrize("cls", CLASSES)
def test_materials_dataclass_from_youngs_and_model_id(cls: type) -> None:
    material = cls.from_youngs(1.0e6, 0.25, 1.0e3)
    lam, mu = lame_parameters(1.0e6, 0.25)
    assert (material.lame_lambda, material.shear_modulus, material.density) == (lam, mu, 1.0e3)
    expected = MODEL_SVK if cls is SaintVenantKirchhoff else MODEL_NEO_HOOKE
    assert material.model_id == expected
    assert isinstance(material.model_id, int)


@pytest.mark.parametrize("cls", CLASSES)
@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"lame_lambda": 1.0, "shear_modulus": 0.0, "density": 1.0}, "shear_modulus"),
        ({"lame_lambda": 1.0, "shear_modulus": -2.0, "density": 1.0}, "shear_modulus"),
        ({"lame_lambda": 1.0, "shear_modulus": float("nan"), "density": 1.0}, "shear_modulus"),
        ({"lame_lambda": 1.0, "shear_modulus": 1.0, "density": 0.0}, "density"),
        ({"lame_lambda": 1.0, "shear_modulus": 1.0, "density": -1.0}, "density"),
    ],
)
def test_materials_dataclass_rejects_bad_parameters(
    cls: type, kwargs: dict[str, float], key: str
) -> None:
    with pytest.raises(ScenarioError, match=rf"^{key}: must be > 0, got") as info:
        cls(**kwargs)
    assert info.value.key == key


@pytest.mark.parametrize("cls", CLASSES)
def test_materials_dataclass_is_frozen_value(cls: type) -> None:
    material = cls(lame_lambda=1.0, shear_modulus=2.0, density=3.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        material.shear_modulus = 5.0
    assert dataclasses.replace(material, density=4.0).density == 4.0
    assert material == cls(lame_lambda=1.0, shear_modulus=2.0, density=3.0)


@pytest.mark.parametrize("cls", CLASSES)
@pytest.mark.parametrize("dim", [2, 3])
def test_materials_wrappers_match_kernels(cls: type, dim: int) -> None:
    material: HyperelasticMaterial = cls(lame_lambda=1.3, shear_modulus=0.7, density=1.0)
    rng = np.random.default_rng(dim)
    Fa = np.eye(dim) + 0.3 * rng.standard_normal((dim, dim))
    Fb = np.eye(dim) + 0.3 * rng.standard_normal((dim, dim))
    Ca, Cb = Fa.T @ Fa, Fb.T @ Fb
    args = (material.model_id, 1.3, 0.7)
    S = np.empty((dim, dim))
    D = np.empty((dim,) * 4)
    assert material.energy_density(Ca) == energy_density(*args, Ca)
    pk2_stress(*args, Ca, S)
    np.testing.assert_array_equal(material.pk2_stress(Ca), S)
    material_tangent(*args, Ca, D)
    np.testing.assert_array_equal(material.material_tangent(Ca), D)
    algorithmic_stress(*args, Ca, Cb, S, D)
    S_algo, D_algo = material.algorithmic_stress(Ca, Cb)
    np.testing.assert_array_equal(S_algo, S)
    np.testing.assert_array_equal(D_algo, D)
    # Non-contiguous views are accepted.
    assert material.energy_density(Ca.T) == pytest.approx(energy_density(*args, Ca), rel=1e-14)


@pytest.mark.parametrize("cls", CLASSES)
def test_materials_wrappers_reject_bad_shapes(cls: type) -> None:
    material = cls(lame_lambda=1.0, shear_modulus=1.0, density=1.0)
    with pytest.raises(ValueError, match=r"C must have shape \(2, 2\) or \(3, 3\), got \(4, 4\)"):
        material.pk2_stress(np.eye(4))
    with pytest.raises(ValueError, match="got \\(3,\\)"):
        material.energy_density(np.ones(3))
    with pytest.raises(ValueError, match="differ in shape"):
        material.algorithmic_stress(np.eye(2), np.eye(3))


def test_materials_neo_hookean_wrappers_raise_on_nonpositive_det() -> None:
    material = NeoHookean(lame_lambda=1.0, shear_modulus=1.0, density=1.0)
    bad = np.diag([-1.0, 1.0, 1.0])
    assert np.isnan(material.energy_density(bad))
    with pytest.raises(ValueError, match=r"det C must be > 0, got det C = -1"):
        material.pk2_stress(bad)
    with pytest.raises(ValueError, match="det C must be > 0"):
        material.material_tangent(bad)
    with pytest.raises(ValueError, match=r"det C = 1, -1"):
        material.algorithmic_stress(np.eye(3), bad)
