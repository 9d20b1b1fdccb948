"""Plots of the per-step history: energies, momenta and Newton iterations.

The figures are built on :class:`matplotlib.figure.Figure` with the Agg canvas directly, not
through ``pyplot``: no global figure state, no display needed, safe to call from threads.
Each function takes the history as a mapping of column name -> values per step (as returned
by :func:`emcontact.io.read_history`) and returns the path of the image written; the format
follows the file suffix (PNG, PDF, SVG, ...).

No layout engine: :func:`emcontact.plotting._layout.fit_grid` places the axes from their
measured texts, so that a figure is drawn once; PNG files are written by
:func:`emcontact.plotting._png.write_png`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.gridspec import SubplotSpec
from matplotlib.ticker import MaxNLocator
from numpy.typing import ArrayLike

from emcontact._typing import FloatArray
from emcontact.plotting._layout import fit_grid
from emcontact.plotting._png import write_png

DPI = 120
#: Histories with at most this many rows are drawn with markers as well as lines.
_MARKER_ROWS = 40


def _column(history: Mapping[str, ArrayLike], name: str) -> FloatArray:
    if name not in history:
        raise ValueError(
            f"history has no column {name!r} (columns: {', '.join(history) or 'none'})"
        )
    values = np.asarray(history[name], dtype=np.float64).reshape(-1)
    return values


def _time(history: Mapping[str, ArrayLike]) -> FloatArray:
    return _column(history, "time")


def _line_style(n: int) -> dict[str, Any]:
    return {"marker": "o", "markersize": 3} if n <= _MARKER_ROWS else {}


def _new_figure(width: float, height: float) -> Figure:
    """A figure on the Agg canvas, without a layout engine: :func:`fit_grid` places the axes."""
    fig = Figure(figsize=(width, height), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: str | os.PathLike[str]) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() == ".png":
        write_png(fig, out)
    else:
        fig.savefig(out, dpi=DPI)
    return out


def _sci(ax: Axes) -> None:
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4), useOffset=False)


def _value_axis(ax: Axes, arrays: Sequence[FloatArray]) -> None:
    """Plain tick labels; nearly constant data is shown against zero, not magnified.

    Conserved quantities are constant up to round-off; autoscaling would blow that noise up
    to the full panel height (the deviation panels show it on purpose instead).
    """
    ax.ticklabel_format(axis="y", useOffset=False)
    finite = [a[np.isfinite(a)] for a in arrays]
    values = np.concatenate(finite) if finite else np.zeros(0)
    if values.size == 0:
        return
    lo, hi = float(values.min()), float(values.max())
    scale = max(abs(lo), abs(hi))
    if scale == 0.0:
        ax.set_ylim(-1.0, 1.0)
    elif hi - lo <= 1e-3 * scale:
        ax.set_ylim(min(0.0, lo) - 0.1 * scale, max(0.0, hi) + 0.1 * scale)


def _note(ax: Axes, text: str) -> None:
    ax.text(
        0.01,
        0.95,
        text,
        transform=ax.transAxes,
        va="top",
        ha="left",
        fontsize=8,
        bbox={"boxstyle": "round", "facecolor": "white", "alpha": 0.8, "edgecolor": "0.7"},
    )


def plot_energies(
    history: Mapping[str, ArrayLike],
    path: str | os.PathLike[str],
    title: str = "",
    tolerance_note: str = "",
) -> Path:
    """Plot kinetic, strain and total energy versus time, and the total-energy drift.

    The upper panel shows the energies (and the external work when the history has a nonzero
    ``external_work`` column); the lower panel shows the relative drift
    ``(E - E0) / |E0|`` of the total energy on a linear axis (the absolute drift ``E - E0``
    when ``E0 = 0``), annotated with its largest magnitude and ``tolerance_note``.

    Args:
        history: Columns ``time``, ``kinetic_energy``, ``strain_energy``, ``total_energy``
            (optionally ``external_work``). *Shape:* ``(n_steps,)`` each.
        path: Image file to write.
        title: Figure title.
        tolerance_note: Free text shown in the drift panel, e.g. ``"Newton tolerance 1e-10"``.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        ValueError: A required column is missing.
    """
    t = _time(history)
    kinetic = _column(history, "kinetic_energy")
    strain = _column(history, "strain_energy")
    total = _column(history, "total_energy")
    style = _line_style(t.size)

    fig = _new_figure(8.0, 6.5)
    ax_e, ax_d = fig.subplots(2, 1, sharex=True, height_ratios=[2, 1])
    ax_e.plot(t, kinetic, label="kinetic", **style)
    ax_e.plot(t, strain, label="strain", **style)
    ax_e.plot(t, total, label="total", color="black", linewidth=2.0, **style)
    shown = [kinetic, strain, total]
    if "external_work" in history:
        work = _column(history, "external_work")
        if np.any(work != 0.0):
            ax_e.plot(t, work, label="external work", linestyle="--", **style)
            shown.append(work)
    _value_axis(ax_e, shown)
    ax_e.set_ylabel("energy")
    ax_e.legend(loc="best")
    ax_e.grid(True, alpha=0.3)

    notes: list[str] = []
    if total.size:
        e0 = total[0]
        if e0 != 0.0:
            drift = (total - e0) / abs(e0)
            ax_d.set_ylabel(r"$(E - E_0)\,/\,|E_0|$")
            notes.append(f"max |relative drift| = {np.nanmax(np.abs(drift)):.3g}")
        else:
            drift = total - e0
            ax_d.set_ylabel(r"$E - E_0$")
            notes.append(f"max |drift| = {np.nanmax(np.abs(drift)):.3g}  (E0 = 0)")
        ax_d.plot(t, drift, color="black", **style)
    else:
        notes.append("no steps recorded")
        ax_d.set_ylabel("total energy drift")
    if tolerance_note:
        notes.append(tolerance_note)
    ax_d.axhline(0.0, color="0.5", linewidth=0.8)
    _sci(ax_d)
    _note(ax_d, "\n".join(notes))
    ax_d.set_xlabel("time")
    ax_d.grid(True, alpha=0.3)
    ax_e.set_title("energies", y=1.0)
    ax_d.set_title("total energy drift", fontsize=10, y=1.0)
    fit_grid(fig, [[ax_e], [ax_d]], height_ratios=[2, 1], title=title)
    return _save(fig, path)


def _momentum_components(dim: int) -> tuple[tuple[str, ...], tuple[str, ...]]:
    if dim == 2:
        return ("x", "y"), ("z",)
    if dim == 3:
        return ("x", "y", "z"), ("x", "y", "z")
    raise ValueError(f"dim must be 2 or 3, got {dim}")


def _momentum_column(
    fig: Figure,
    spec_main: SubplotSpec,
    spec_dev: SubplotSpec,
    t: FloatArray,
    history: Mapping[str, ArrayLike],
    prefix: str,
    components: Sequence[str],
    label: str,
    symbol: str,
) -> tuple[Axes, Axes]:
    ax = fig.add_subplot(spec_main)
    ax_dev = fig.add_subplot(spec_dev, sharex=ax)
    style = _line_style(t.size)
    shown = []
    for comp in components:
        values = _column(history, f"{prefix}_{comp}")
        ax.plot(t, values, label=f"${symbol}_{comp}$", **style)
        dev = values - values[0] if values.size else values
        ax_dev.plot(t, dev, label=f"${symbol}_{comp}$", **style)
        shown.append(values)
    _value_axis(ax, shown)
    ax.set_title(label, y=1.0)
    ax.set_ylabel(label)
    ax.legend(loc="best")
    ax.grid(True, alpha=0.3)
    ax.tick_params(labelbottom=False)
    ax_dev.axhline(0.0, color="0.5", linewidth=0.8)
    ax_dev.set_ylabel("deviation from\ninitial value", fontsize=9)
    ax_dev.set_xlabel("time")
    ax_dev.grid(True, alpha=0.3)
    _sci(ax_dev)
    return ax, ax_dev


def plot_momenta(history: Mapping[str, ArrayLike], path: str | os.PathLike[str], dim: int) -> Path:
    """Plot linear and angular momentum components versus time.

    Left: the linear momentum components; right: the angular momentum component(s) (``z`` in
    2D, ``x, y, z`` in 3D). Below each, a small panel of the deviation from the initial value.

    Args:
        history: Columns ``time``, ``linear_momentum_x``, ``_y`` (``_z`` in 3D) and
            ``angular_momentum_z`` (``_x, _y, _z`` in 3D). *Shape:* ``(n_steps,)`` each.
        path: Image file to write.
        dim: Spatial dimension, 2 or 3.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        ValueError: ``dim`` is not 2 or 3, or a required column is missing.
    """
    linear, angular = _momentum_components(dim)
    t = _time(history)
    fig = _new_figure(11.0, 6.0)
    grid = fig.add_gridspec(2, 2, height_ratios=[3, 1])
    lin, lin_dev = _momentum_column(
        fig, grid[0, 0], grid[1, 0], t, history, "linear_momentum", linear, "linear momentum", "p"
    )
    ang, ang_dev = _momentum_column(
        fig,
        grid[0, 1],
        grid[1, 1],
        t,
        history,
        "angular_momentum",
        angular,
        "angular momentum",
        "L",
    )
    fit_grid(fig, [[lin, ang], [lin_dev, ang_dev]], height_ratios=[3, 1])
    return _save(fig, path)


def plot_newton(history: Mapping[str, ArrayLike], path: str | os.PathLike[str]) -> Path:
    """Plot the Newton iterations per step (and the final residual norm when recorded).

    Steps whose time step was cut (``step_cuts > 0``) are marked. When the history has a
    ``residual_norm`` column, a second panel shows it on a log axis (non-positive values are
    left out).

    Args:
        history: Column ``newton_iterations``; optional ``step`` (else the row index is
            used), ``step_cuts`` and ``residual_norm``. *Shape:* ``(n_steps,)`` each.
        path: Image file to write.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        ValueError: The ``newton_iterations`` column is missing.
    """
    iterations = _column(history, "newton_iterations")
    if "step" in history:
        step = _column(history, "step")
    else:
        step = np.arange(iterations.size, dtype=np.float64)
    has_residual = "residual_norm" in history
    fig = _new_figure(8.0, 6.0 if has_residual else 4.0)
    if has_residual:
        ax, ax_r = fig.subplots(2, 1, sharex=True, height_ratios=[3, 2])
    else:
        ax = fig.subplots(1, 1)
        ax_r = None
    if iterations.size <= 100:
        ax.bar(step, iterations, width=0.8, color="tab:blue", label="Newton iterations")
    else:  # bars would merge; draw the outline instead
        ax.fill_between(step, iterations, step="mid", color="tab:blue", alpha=0.35)
        ax.step(step, iterations, where="mid", color="tab:blue", label="Newton iterations")
    if "step_cuts" in history:
        cuts = _column(history, "step_cuts")
        cut = cuts > 0
        if np.any(cut):
            ax.plot(
                step[cut],
                iterations[cut] + 0.3,
                linestyle="none",
                marker="v",
                color="tab:red",
                label="time step cut",
            )
    if iterations.size and np.isfinite(iterations).any():
        ax.set_ylim(0.0, float(np.nanmax(iterations)) * 1.15 + 1.5)  # room for the legend
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("Newton iterations")
    ax.set_title("Newton iterations per step", y=1.0)
    ax.legend(loc="upper left", ncols=2)
    ax.grid(True, axis="y", alpha=0.3)
    if ax_r is None:
        ax.set_xlabel("step")
    else:
        res = _column(history, "residual_norm")
        positive = res > 0
        ax_r.semilogy(step[positive], res[positive], marker="o", markersize=3, linestyle="-")
        ax_r.set_ylabel("final residual norm")
        ax_r.set_xlabel("step")
        ax_r.grid(True, which="both", alpha=0.3)
    if ax_r is None:
        fit_grid(fig, [[ax]])
    else:
        fit_grid(fig, [[ax], [ax_r]], height_ratios=[3, 2])
    return _save(fig, path)


__all__ = ["plot_energies", "plot_momenta", "plot_newton"]
