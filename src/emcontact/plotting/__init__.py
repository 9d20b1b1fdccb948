"""Plots of run diagnostics (Agg canvas, no pyplot state)."""

from __future__ import annotations

from emcontact.plotting.contact import plot_contact_history, plot_energy_comparison
from emcontact.plotting.history import plot_energies, plot_momenta, plot_newton
from emcontact.plotting.snapshots import boundary_loops, plot_snapshots

__all__ = [
    "boundary_loops",
    "plot_contact_history",
    "plot_energies",
    "plot_energy_comparison",
    "plot_momenta",
    "plot_newton",
    "plot_snapshots",
]
