"""Shared sample data of the material tests: parameters, rotations, deformation gradients."""

from __future__ import annotations

import numpy as np

from emcontact.materials import MODEL_NEO_HOOKE, MODEL_SVK

LAM, MU = 1.7, 0.9
MODELS = [MODEL_SVK, MODEL_NEO_HOOKE]
DIMS = [2, 3]


def random_rotation(rng: np.random.Generator, dim: int) -> np.ndarray:
    Q, R = np.linalg.qr(rng.standard_normal((dim, dim)))
    Q = Q * np.sign(np.diag(R))
    if np.linalg.det(Q) < 0.0:
        Q[:, 0] = -Q[:, 0]
    return Q


def random_F(rng: np.random.Generator, dim: int, large: bool) -> np.ndarray:
    """Deformation gradient with det > 0: near identity, or with stretches in [0.4, 2.5]."""
    if not large:
        return np.eye(dim) + 0.05 * rng.standard_normal((dim, dim))
    stretches = rng.uniform(0.4, 2.5, size=dim)
    return random_rotation(rng, dim) @ np.diag(stretches) @ random_rotation(rng, dim)


def right_cauchy_green(F: np.ndarray) -> np.ndarray:
    """C = F^T F, symmetrised exactly."""
    C = F.T @ F
    return 0.5 * (C + C.T)
