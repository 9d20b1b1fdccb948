"""Shared sample data of the contact kernel tests: rigid motions and random mortar pairs."""

from __future__ import annotations

import numpy as np


def rotation(theta: float) -> np.ndarray:
    """The 2D rotation by ``theta``."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def rigid(q: np.ndarray, rot: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Apply x -> rot x + c to every point of the flattened coordinates ``q``."""
    return (q.reshape(-1, 2) @ rot.T + c).reshape(q.shape)


def random_pair(rng: np.random.Generator) -> np.ndarray:
    """Nonmortar x1->x2 and an opposing mortar segment, randomly placed (gap of either sign)."""
    length = rng.uniform(0.5, 2.0)
    u = np.sort(rng.uniform(-0.6, 1.6, 2))[::-1]
    h = rng.normal(0.0, 0.15 * length, 2)
    local = np.array([[0.0, 0.0], [length, 0.0], [u[0] * length, -h[0]], [u[1] * length, -h[1]]])
    return rigid(local.reshape(-1), rotation(rng.uniform(0, 2 * np.pi)), rng.normal(0, 3, 2))
