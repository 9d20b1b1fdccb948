"""emcontact: energy-momentum conserving dynamic contact of hyperelastic bodies."""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
