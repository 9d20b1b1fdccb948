"""Plots of contact runs: the contact history of one run, the energies of several runs.

Like :mod:`emcontact.plotting.history`, the figures are built on
:class:`matplotlib.figure.Figure` with the Agg canvas, not through ``pyplot``; the histories
are mappings of column name -> values per step (as returned by
:func:`emcontact.io.read_history`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection
from matplotlib.ticker import MaxNLocator
from numpy.typing import ArrayLike

from emcontact._typing import FloatArray
from emcontact.plotting._layout import fit_grid
from emcontact.plotting.history import (
    _column,
    _line_style,
    _new_figure,
    _note,
    _save,
    _sci,
    _time,
    _value_axis,
)

#: Background tint of the time intervals with active contacts.
_CONTACT_SHADE: dict[str, Any] = {"color": "tab:orange", "alpha": 0.12, "linewidth": 0.0}
#: Pauses between contacts shorter than this fraction of the run are shaded as contact.
_BRIDGE = 0.01
#: Penetrations below this fraction of the largest gap are round-off, not worth a log axis.
_ROUNDOFF = 1e-6
#: Line styles cycled through the runs of a comparison, so coinciding curves stay visible.
_DASHES = ("-", "--", "-.", ":")


def _contact_intervals(
    t: FloatArray, active: FloatArray, bridge: float = 0.0
) -> list[tuple[float, float]]:
    """Time intervals with active contacts, those less than ``bridge`` apart merged.

    The count in row ``k`` is the active set found by the step that ended at ``t[k]``, so the
    contact is taken to hold over ``(t[k-1], t[k]]`` (over the instant ``t[0]`` alone for the
    initial row).
    """
    intervals: list[tuple[float, float]] = []
    for k in np.flatnonzero(active > 0):
        lo, hi = (float(t[k - 1]) if k > 0 else float(t[0])), float(t[k])
        if intervals and intervals[-1][1] + bridge >= lo:
            intervals[-1] = (intervals[-1][0], hi)
        else:
            intervals.append((lo, hi))
    return intervals


def _shade(ax: Axes, intervals: list[tuple[float, float]], label: str | None = None) -> None:
    """Tint the intervals over the full height of the axes (a line where one is an instant).

    The spans are one collection (drawn at once); they lie inside the time range of the
    curves, so they leave the limits alone.
    """
    spans = [[(lo, 0.0), (lo, 1.0), (hi, 1.0), (hi, 0.0)] for lo, hi in intervals if hi > lo]
    if spans:
        ax.add_collection(
            PolyCollection(
                spans,
                transform=ax.get_xaxis_transform(which="grid"),
                zorder=0,
                label=label,
                **_CONTACT_SHADE,
            ),
            autolim=False,
        )
        label = None
    for lo, hi in intervals:
        if not hi > lo:
            ax.axvline(lo, zorder=0, label=label, **_CONTACT_SHADE)
            label = None


def _below_zero(t: FloatArray, values: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The curve ``min(values, 0)`` with the points where it crosses zero put in.

    Filling between it and zero shades the negative parts only, each ending where the line
    between the samples meets zero (what ``fill_between(..., where=values < 0,
    interpolate=True)`` draws, as one polygon rather than one per part).
    """
    below = values < 0.0
    k = np.flatnonzero(below[:-1] != below[1:])  # zero lies between samples k and k + 1
    a, b = values[k], values[k + 1]
    crossing = t[k] + a / (a - b) * (t[k + 1] - t[k])
    return np.insert(t, k + 1, crossing), np.insert(np.minimum(values, 0.0), k + 1, 0.0)


def _gap_threshold(gap: FloatArray, scale: str) -> float | None:
    """Linear threshold of a symmetric-log gap axis, or None for a linear axis.

    A penetration is usually orders of magnitude smaller than the gaps before and after the
    impact and would vanish on a linear axis; the symmetric-log axis is linear up to the
    largest penetration and logarithmic above it. ``"auto"`` takes it when the penetration
    is below 1% of the largest gap but above round-off (``_ROUNDOFF`` of the largest gap);
    an explicit ``"symlog"`` uses at least that round-off level as its threshold.
    """
    if scale == "linear":
        return None
    finite = gap[np.isfinite(gap)]
    largest = float(np.abs(finite).max()) if finite.size else 0.0
    depth = float(-finite.min()) if finite.size and finite.min() < 0.0 else 0.0
    floor = _ROUNDOFF * largest
    if scale == "auto":
        return depth if floor < depth < 0.01 * largest else None
    return max(depth, floor) if largest > 0.0 else 1.0


def plot_contact_history(
    history: Mapping[str, ArrayLike],
    path: str | os.PathLike[str],
    title: str = "",
    *,
    gap_scale: Literal["auto", "linear", "symlog"] = "auto",
) -> Path:
    """Plot the contact history of a run: active nodes, minimum gap and impact energies.

    Three panels share the time axis: the number of active contact nodes, the minimum gap
    over the contact nodes (negative: penetration, shaded red, with a zero line) and the
    impact energy lost by the plain step and restored by the energy-consistent update, per
    step (their sums over the run are noted). The time intervals with active contacts are
    tinted in all three panels (pauses shorter than 1% of the run tinted with them).

    Args:
        history: Columns ``time``, ``active_contacts``, ``min_gap``, ``impact_energy_loss``,
            ``impact_energy_restored``. *Shape:* ``(n_steps,)`` each. NaN gaps (no contact
            candidates) are left out.
        path: Image file to write.
        title: Figure title.
        gap_scale: Scale of the gap axis: ``"linear"``, ``"symlog"`` (linear up to the
            largest penetration, logarithmic beyond), or ``"auto"``: symlog when the largest
            penetration is under 1% of the largest gap but more than round-off (1e-6 of it).

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        ValueError: A required column is missing, or ``gap_scale`` is not one of the above.
    """
    if gap_scale not in ("auto", "linear", "symlog"):
        raise ValueError(f"gap_scale must be 'auto', 'linear' or 'symlog', got {gap_scale!r}")
    t = _time(history)
    active = _column(history, "active_contacts")
    gap = _column(history, "min_gap")
    loss = _column(history, "impact_energy_loss")
    restored = _column(history, "impact_energy_restored")
    style = _line_style(t.size)
    # a chattering contact would shade as hairlines: bridge pauses under 1% of the run
    span = float(np.nanmax(t) - np.nanmin(t)) if t.size else 0.0
    intervals = _contact_intervals(t, active, bridge=_BRIDGE * span)

    fig = _new_figure(8.0, 8.0)
    ax_n, ax_g, ax_e = fig.subplots(3, 1, sharex=True, height_ratios=[2, 3, 3])

    # active contact nodes
    _shade(ax_n, intervals, label="in contact")
    if t.size:
        ax_n.fill_between(t, active, step="pre", color="tab:blue", alpha=0.3, linewidth=0.0)
        ax_n.step(t, active, where="pre", color="tab:blue", label="active nodes")
        peak = int(np.nanmax(active)) if np.isfinite(active).any() else 0
        top = max(peak, 1)
        ax_n.set_ylim(0.0, top * 1.25 + 0.5)
        if peak > 0:
            k = int(np.nanargmax(active))
            _note(ax_n, f"at most {peak} active node(s), at t = {t[k]:.4g}")
        else:
            _note(ax_n, "no contact")
    else:
        _note(ax_n, "no steps recorded")
    ax_n.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax_n.set_ylabel("active contact\nnodes")
    ax_n.grid(True, alpha=0.3)

    # minimum gap
    _shade(ax_g, intervals)
    ax_g.axhline(0.0, color="0.3", linewidth=0.9)
    finite = np.isfinite(gap)
    if np.any(finite):
        ax_g.plot(t, gap, color="black", **style)
        below = finite & (gap < 0.0)
        if np.any(below):
            tt, depth = _below_zero(t, np.where(finite, gap, 0.0))
            ax_g.fill_between(tt, depth, 0.0, color="tab:red", alpha=0.35, linewidth=0.0)
            k = int(np.nanargmin(gap))
            text = f"largest penetration {-gap[k]:.3g} at t = {t[k]:.4g}"
        else:
            text = f"no penetration; smallest gap {np.nanmin(gap):.3g}"
        if not np.all(finite):
            text += "\nno gap while no node is a contact candidate"
        _note(ax_g, text)
    else:
        _note(ax_g, "no gap recorded")
    threshold = _gap_threshold(gap, gap_scale)
    if threshold is not None:
        ax_g.set_yscale("symlog", linthresh=threshold, linscale=1.0)
        ax_g.set_ylabel("minimum gap\n(symmetric log)")
    else:
        _sci(ax_g)
        ax_g.set_ylabel("minimum gap")
    if np.any(finite):  # headroom for the note
        lo, hi = float(np.nanmin(gap)), float(np.nanmax(gap))
        if threshold is not None and hi > threshold:
            ax_g.set_ylim(top=hi * 6.0)
        elif hi > lo:
            ax_g.set_ylim(top=hi + 0.4 * (hi - lo))
    ax_g.grid(True, alpha=0.3)

    # impact energies
    _shade(ax_e, intervals)
    ax_e.axhline(0.0, color="0.5", linewidth=0.8)
    ax_e.plot(t, loss, color="tab:red", label="impact energy loss", **style)
    ax_e.plot(t, restored, color="tab:green", linestyle="--", label="restored energy", **style)
    if t.size:
        total_loss, total_restored = float(np.nansum(loss)), float(np.nansum(restored))
        _note(ax_e, f"sum loss {total_loss:.4g}\nsum restored {total_restored:.4g}")
    _sci(ax_e)
    ax_e.set_ylabel("energy per step")
    ax_e.legend(loc="upper right", fontsize=8)
    ax_e.grid(True, alpha=0.3)
    ax_e.set_xlabel("time")
    fit_grid(
        fig, [[ax_n], [ax_g], [ax_e]], height_ratios=[2, 3, 3], title=title or "contact history"
    )
    return _save(fig, path)


def plot_energy_comparison(
    histories: Mapping[str, Mapping[str, ArrayLike]],
    path: str | os.PathLike[str],
    title: str = "",
    *,
    column: str = "total_energy",
) -> Path:
    """Plot the total energy of several runs against time, and its relative change.

    Meant to compare time integrators (energy-momentum, midpoint, Newmark, HHT, ...) on the
    same problem: one curve per run, labelled by its key, in the upper panel; the lower panel
    shows ``(E - E0) / E0`` of each run (``E0`` its first value; the absolute change
    ``E - E0`` for all runs when some run starts at ``E0 = 0``); the legend gives each run's
    largest magnitude of it.

    Args:
        histories: Run label -> history with columns ``time`` and ``column``.
            *Shape:* ``(n_steps,)`` each.
        path: Image file to write.
        title: Figure title.
        column: The energy column to compare.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        ValueError: No runs, or a run lacks a required column (the message names the run).
    """
    if not histories:
        raise ValueError("no runs to compare")
    runs: list[tuple[str, FloatArray, FloatArray]] = []
    for label, history in histories.items():
        try:
            t, energy = _time(history), _column(history, column)
        except ValueError as exc:
            raise ValueError(f"run {label!r}: {exc}") from None
        if t.size != energy.size:
            raise ValueError(
                f"run {label!r}: time has {t.size} rows but {column} has {energy.size}"
            )
        runs.append((label, t, energy))
    relative = all(e.size == 0 or e[0] != 0.0 for _, _, e in runs)
    many = max(t.size for _, t, _ in runs)
    measure = r"$|\Delta E / E_0|$" if relative else r"$|\Delta E|$"

    fig = _new_figure(8.0, 6.5)
    ax_e, ax_d = fig.subplots(2, 1, sharex=True, height_ratios=[3, 2])
    colours = [f"C{i % 10}" for i in range(len(runs))]
    shown = []
    for i, (label, t, energy) in enumerate(runs):
        line = {
            "color": colours[i],
            "linestyle": _DASHES[i % len(_DASHES)],
            "linewidth": 1.6,
            **_line_style(many),
        }
        if energy.size == 0:
            ax_e.plot([], [], label=f"{label} (no steps)", **line)
            continue
        change = (energy - energy[0]) / energy[0] if relative else energy - energy[0]
        worst = float(np.nanmax(np.abs(change))) if np.isfinite(change).any() else float("nan")
        ax_e.plot(t, energy, label=f"{label}  (max {measure} = {worst:.2g})", **line)
        ax_d.plot(t, change, **line)
        shown.append(energy)
    _value_axis(ax_e, shown)
    ax_e.set_ylabel("total energy" if column == "total_energy" else column.replace("_", " "))
    ax_e.legend(loc="best", fontsize=9)
    ax_e.grid(True, alpha=0.3)

    ax_d.axhline(0.0, color="0.5", linewidth=0.8)
    if relative:
        ax_d.set_ylabel(r"$(E - E_0)\,/\,E_0$")
        ax_d.set_title("relative change", fontsize=10, y=1.0)
    else:
        ax_d.set_ylabel(r"$E - E_0$")
        ax_d.set_title("change (a run starts at E0 = 0)", fontsize=10, y=1.0)
    _sci(ax_d)
    ax_d.grid(True, alpha=0.3)
    ax_d.set_xlabel("time")
    fit_grid(fig, [[ax_e], [ax_d]], height_ratios=[3, 2], title=title)
    return _save(fig, path)


__all__ = ["plot_contact_history", "plot_energy_comparison"]
