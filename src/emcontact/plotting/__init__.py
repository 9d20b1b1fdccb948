"""Plots of run diagnostics (Agg canvas, no pyplot state)."""

from __future__ import annotations

from emcontact.plotting.history import plot_energies, plot_momenta, plot_newton

__all__ = ["plot_energies", "plot_momenta", "plot_newton"]
