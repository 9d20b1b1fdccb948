"""Margins of the plot figures, measured from their texts: one draw, no layout engine.

A layout engine (constrained or tight layout, ``bbox_inches="tight"``) draws a figure once to
measure it and again to render it, and asks every tick label for its box several times over
(for the axis labels, the titles, the offset texts). The figures here are simple: a grid of
axes with tick labels, axis labels, titles, offset texts (``1e-13``) and maybe a figure title.
So the room each axes needs around it is worked out directly: its tick labels are formatted
from the axis locators and formatters and measured (the text metrics are cached, so the draw
reuses them), the axes are placed with that room, and the axis labels and titles are pinned
where the automatic placement would have put them, so that the draw does no measuring.

Distances are in pixels of the figure (display coordinates) unless said otherwise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.axis import Axis
from matplotlib.backend_bases import RendererBase
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.text import Text
from matplotlib.ticker import Locator, NullLocator

#: Space between the figure edge and its outermost texts (points).
EDGE_PAD = 4.0
#: Space between the texts of neighbouring axes (points).
PANEL_GAP = 5.0
#: Space between the figure title and the axes below it (points).
TITLE_GAP = 4.0
#: matplotlib's distance of an offset text (``1e-13``) from its axis (points).
OFFSET_PAD = 3.0
#: An axes keeps at least this fraction of the figure however long its texts.
_MIN_FRACTION = 0.15


def points(fig: Figure, value: float) -> float:
    """``value`` points in pixels of ``fig``."""
    return value * fig.dpi / 72.0


def renderer(fig: Figure) -> RendererBase:
    """The renderer that will draw ``fig`` (its text metrics are cached per renderer)."""
    canvas = fig.canvas
    if not isinstance(canvas, FigureCanvasAgg):
        canvas = FigureCanvasAgg(fig)
    rend: RendererBase = canvas.get_renderer()  # type: ignore[no-untyped-call]
    return rend


def extent(text: Text, rend: RendererBase) -> tuple[float, float, float, float]:
    """``(x0, y0, x1, y1)`` of a text where it is now; zeros when it shows nothing."""
    if not text.get_visible() or not text.get_text():
        return 0.0, 0.0, 0.0, 0.0
    bb = text.get_window_extent(rend)
    return float(bb.x0), float(bb.y0), float(bb.x1), float(bb.y1)


def wrap(text: Text, rend: RendererBase, width: float) -> None:
    """Break a one-line text at spaces so that no line is wider than ``width`` pixels.

    Math text and texts that fit are left alone; a single word wider than ``width`` stays
    whole on its line.
    """
    content = text.get_text()
    if not content or "$" in content or "\n" in content:
        return
    x0, _, x1, _ = extent(text, rend)
    if x1 - x0 <= width:
        return
    lines: list[str] = []
    line = ""
    for word in content.split():
        trial = f"{line} {word}" if line else word
        text.set_text(trial)
        x0, _, x1, _ = extent(text, rend)
        if line and x1 - x0 > width:
            lines.append(line)
            line = word
        else:
            line = trial
    lines.append(line)
    text.set_text("\n".join(lines))


def tick_extent(fig: Figure, name: Literal["xtick", "ytick"]) -> float:
    """How far the tick marks and label pad push the tick labels off the axes (pixels)."""
    rc = mpl.rcParams
    if name == "xtick":
        size, pad, direction = rc["xtick.major.size"], rc["xtick.major.pad"], rc["xtick.direction"]
    else:
        size, pad, direction = rc["ytick.major.size"], rc["ytick.major.pad"], rc["ytick.direction"]
    outside = {"out": float(size), "inout": 0.5 * float(size)}.get(direction, 0.0)
    return points(fig, outside + float(pad))


def tick_labels(axis: Axis) -> list[tuple[float, str]]:
    """The labels the axis will draw: ``(position as a fraction of the axis, text)``.

    Formats the ticks in view the way the draw does (minor, then major, so that the major
    formatter is left set up for the offset text).
    """
    lo, hi = axis.get_view_interval()
    transform = axis.get_transform()
    with np.errstate(all="ignore"):
        a, b = (float(v) for v in transform.transform(np.array([lo, hi], dtype=np.float64)))
    if not (math.isfinite(a) and math.isfinite(b)) or a == b:
        return []
    tol = 1e-10 * abs(b - a)
    labels: list[tuple[float, str]] = []
    for locs, formatter, locator in (
        (axis.get_minorticklocs, axis.get_minor_formatter(), axis.get_minor_locator()),
        (axis.get_majorticklocs, axis.get_major_formatter(), axis.get_major_locator()),
    ):
        if isinstance(locator, NullLocator):
            continue
        values = np.asarray(locs(), dtype=np.float64)
        texts = formatter.format_ticks(list(values))
        if values.size == 0:
            continue
        with np.errstate(all="ignore"):
            where = np.asarray(transform.transform(values), dtype=np.float64).reshape(-1)
        for w, s in zip(where, texts, strict=True):
            if s and math.isfinite(w) and min(a, b) - tol <= w <= max(a, b) + tol:
                labels.append(((w - a) / (b - a), s))
    return labels


class InView(Locator):
    """The ticks of another locator that lie in the view interval.

    Locators return a tick or two beyond each end of the axis; the draw makes a tick (marks,
    grid line, labels: a dozen artists) for every one before it leaves those out. Handing it
    only the ticks in view saves making them. The labels are the same: the formatters set
    their offset, exponent and precision from the ticks in view.
    """

    def __init__(self, base: Locator) -> None:
        self.base = base

    def set_axis(self, axis: Any) -> None:
        self.base.set_axis(axis)
        super().set_axis(axis)

    def __call__(self) -> Sequence[float]:
        values = np.asarray(self.base(), dtype=np.float64).reshape(-1)
        axis = self.axis
        if axis is None or values.size == 0:
            return values  # type: ignore[return-value]
        lo, hi = axis.get_view_interval()
        transform = axis.get_transform()  # type: ignore[union-attr]
        with np.errstate(all="ignore"):
            a, b = sorted(float(v) for v in transform.transform(np.array([lo, hi], dtype=float)))
            where = np.asarray(transform.transform(values), dtype=np.float64).reshape(-1)
        if not (math.isfinite(a) and math.isfinite(b)):
            return values  # type: ignore[return-value]
        tol = 1e-9 * (b - a)  # a little wider than the draw's own test (1e-10)
        keep = ~((where < a - tol) | (where > b + tol))  # NaN positions are kept
        return values[keep]  # type: ignore[return-value]

    def tick_values(self, vmin: float, vmax: float) -> Sequence[float]:
        return self.base.tick_values(vmin, vmax)

    def view_limits(self, vmin: float, vmax: float) -> tuple[float, float]:
        return self.base.view_limits(vmin, vmax)

    def nonsingular(self, v0: float, v1: float) -> tuple[float, float]:
        return self.base.nonsingular(v0, v1)


def ticks_in_view(ax: Axes) -> None:
    """Have both axes of ``ax`` make ticks only where they are drawn (see :class:`InView`)."""
    for axis in (ax.xaxis, ax.yaxis):
        major, minor = axis.get_major_locator(), axis.get_minor_locator()
        if not isinstance(major, NullLocator | InView):
            axis.set_major_locator(InView(major))
        if not isinstance(minor, NullLocator | InView):
            axis.set_minor_locator(InView(minor))


class Meter:
    """Measures texts in the font sizes of tick labels, with one scratch text."""

    def __init__(self, fig: Figure) -> None:
        self.fig = fig
        self.renderer = renderer(fig)
        self._text = Text(0.0, 0.0, "")
        self._text.set_figure(fig)
        self._size: float | str | None = None

    def size(self, content: str, fontsize: float | str) -> tuple[float, float]:
        """Width and height of ``content`` in pixels."""
        if not content:
            return 0.0, 0.0
        self._text.set_text(content)
        if fontsize != self._size:
            self._text.set_fontsize(fontsize)
            self._size = fontsize
        x0, y0, x1, y1 = extent(self._text, self.renderer)
        return x1 - x0, y1 - y0


@dataclass
class Texts:
    """What the texts around one axes measure, wherever the axes are (pixels).

    The tick labels depend on the axis lengths only through the number of ticks that fit
    (``space``, from :meth:`matplotlib.axis.Axis.get_tick_space`): while that stays, so do
    they, and the axes can be moved and resized without measuring again.
    """

    #: Tick space of the x and the y axis when measured.
    space: tuple[int, int]
    #: Tick marks, tick pad and widest y tick label, left of the axes.
    y_ticks: float
    #: Pad between the y tick labels and the y label.
    label_pad: float
    #: Width of the (rotated) y label; 0 without a label.
    ylabel: float
    #: Half the height of the tallest y tick label (it sticks out over the axes ends).
    half_label: float
    #: The x tick labels: position as a fraction of the axis, and width.
    x_ticks: list[tuple[float, float]]
    #: Distance of the x label's top edge below the axes.
    xlabel_at: float
    #: Room needed below the axes (tick labels, label, offset text).
    below: float
    #: The y offset text (``1e-13``) over the left end of the axes: right end and top.
    offset_width: float
    offset_above: float
    #: The title: extent left and right of the axes centre, and top above the axes.
    title: tuple[float, float] | None
    title_above: float

    @property
    def ylabel_at(self) -> float:
        """Distance of the y label's right edge left of the axes."""
        return self.y_ticks + self.label_pad

    def lift(self, width: float) -> float:
        """How far the title must go up to clear the offset text, for axes ``width`` wide."""
        if self.title is None or not self.offset_above:
            return 0.0
        return self.offset_above if self.offset_width > 0.5 * width + self.title[0] else 0.0

    def margins(self, width: float) -> tuple[float, float, float, float]:
        """Room needed ``(left, right, top, bottom)`` around axes ``width`` pixels wide."""
        left = self.ylabel_at + self.ylabel if self.ylabel else self.y_ticks
        right = 0.0
        for where, w in self.x_ticks:  # a label at an end sticks out by half its width
            left = max(left, 0.5 * w - where * width)
            right = max(right, (where - 1.0) * width + 0.5 * w)
        top = max(self.offset_above, self.half_label)
        if self.title is not None:
            top = max(top, self.title_above + self.lift(width))
        return left, right, top, max(self.below, self.half_label)


def _space(ax: Axes) -> tuple[int, int]:
    return ax.xaxis.get_tick_space(), ax.yaxis.get_tick_space()


def measure(ax: Axes, meter: Meter) -> Texts:
    """Measure the texts around ``ax`` (its tick labels as they are at its present size)."""
    fig, rend = meter.fig, meter.renderer
    box = ax.bbox
    ax_x0, ax_y1 = float(box.x0), float(box.y1)
    ax_cx = 0.5 * (float(box.x0) + float(box.x1))
    half_label = 0.0

    # y axis: tick labels on the left, the label left of them, the offset text on top
    yaxis = ax.yaxis
    shown = yaxis.get_tick_params(which="major").get("labelleft", True)
    y_width = 0.0
    if shown:
        size = mpl.rcParams["ytick.labelsize"]
        for _, s in tick_labels(yaxis):
            w, h = meter.size(s, size)
            y_width = max(y_width, w)
            half_label = max(half_label, 0.5 * h)
    yaxis.offsetText.set_text(yaxis.get_major_formatter().get_offset() if shown else "")
    yaxis.offsetText.set_position((0.0, ax_y1 + points(fig, OFFSET_PAD)))
    _, _, off_x1, off_y1 = extent(yaxis.offsetText, rend)
    offset = bool(yaxis.offsetText.get_text())
    label_pad = points(fig, float(yaxis.labelpad))
    lx0, _, lx1, _ = extent(yaxis.label, rend)

    # x axis: tick labels below (centred on the ticks), the label below them
    xaxis = ax.xaxis
    x_ext = tick_extent(fig, "xtick")
    x_height = 0.0
    x_ticks: list[tuple[float, float]] = []
    below = points(fig, float(mpl.rcParams["xtick.major.size"]))
    if xaxis.get_tick_params(which="major").get("labelbottom", True):
        size = mpl.rcParams["xtick.labelsize"]
        labels = sorted(tick_labels(xaxis))
        if len(labels) > 2 and not any("$" in s or "\n" in s for _, s in labels):
            # plain one-line labels are all as tall; only those at the ends can stick out
            labels = [labels[0], labels[-1]]
        for where, s in labels:
            w, h = meter.size(s, size)
            x_height = max(x_height, h)
            x_ticks.append((where, w))
        xoff = xaxis.get_major_formatter().get_offset()
        if xoff and xaxis.offsetText.get_visible():
            h = meter.size(xoff, size)[1]
            below = max(below, x_ext + x_height + points(fig, OFFSET_PAD) + h)
    xlabel_at = x_ext + x_height + points(fig, float(xaxis.labelpad)) if x_height else x_ext
    _, ly0, _, ly1 = extent(xaxis.label, rend)
    if ly1 > ly0:
        below = max(below, xlabel_at + (ly1 - ly0))
    elif x_height:
        below = max(below, x_ext + x_height)

    # above: the title (lifted over the offset text where they would overlap)
    title: tuple[float, float] | None = None
    title_above = 0.0
    if ax.title.get_text():
        ax.title.set_y(1.0)
        tx0, _, tx1, ty1 = extent(ax.title, rend)
        title, title_above = (tx0 - ax_cx, tx1 - ax_cx), ty1 - ax_y1
    return Texts(
        space=_space(ax),
        y_ticks=tick_extent(fig, "ytick") + y_width,
        label_pad=label_pad,
        ylabel=lx1 - lx0 if lx1 > lx0 else 0.0,
        half_label=half_label,
        x_ticks=x_ticks,
        xlabel_at=xlabel_at,
        below=below,
        offset_width=off_x1 - ax_x0 if offset else 0.0,
        offset_above=off_y1 - ax_y1 if offset else 0.0,
        title=title,
        title_above=title_above,
    )


def pin(ax: Axes, texts: Texts) -> None:
    """Fix the axis labels and the title where the draw would have put them."""
    box = ax.bbox
    ax_w, ax_h = float(box.width), float(box.height)
    if ax_w > 0.0 and ax_h > 0.0:
        ax.yaxis.set_label_coords(-texts.ylabel_at / ax_w, 0.5)
        ax.xaxis.set_label_coords(0.5, -texts.xlabel_at / ax_h)
        if ax.title.get_text():
            ax.title.set_y(1.0 + texts.lift(ax_w) / ax_h)


def _shares(total: float, ratios: Sequence[float]) -> list[float]:
    weights = np.asarray(ratios, dtype=np.float64)
    return [float(v) for v in total * weights / weights.sum()]


def fit_grid(
    fig: Figure,
    rows: Sequence[Sequence[Axes]],
    *,
    height_ratios: Sequence[float] | None = None,
    width_ratios: Sequence[float] | None = None,
    title: str = "",
) -> None:
    """Place a grid of axes in ``fig`` with room for their texts, under an optional title.

    Args:
        fig: The figure (its size is kept).
        rows: The axes, row by row (top first), the same number in each row.
        height_ratios: Relative heights of the rows; equal by default.
        width_ratios: Relative widths of the columns; equal by default.
        title: Figure title, wrapped to the figure width when too long.
    """
    n_rows, n_cols = len(rows), len(rows[0])
    heights = list(height_ratios) if height_ratios is not None else [1.0] * n_rows
    widths = list(width_ratios) if width_ratios is not None else [1.0] * n_cols
    meter = Meter(fig)
    fig_w, fig_h = float(fig.bbox.width), float(fig.bbox.height)
    edge, gap = points(fig, EDGE_PAD), points(fig, PANEL_GAP)

    head = edge
    if title:
        sup = fig.suptitle(title, y=1.0 - edge / fig_h, va="top")
        wrap(sup, meter.renderer, fig_w - 2.0 * edge)
        _, y0, _, y1 = extent(sup, meter.renderer)
        head += (y1 - y0) + points(fig, TITLE_GAP)

    every = [ax for row in rows for ax in row]
    for ax in every:
        ticks_in_view(ax)
    texts = {id(ax): measure(ax, meter) for ax in every}
    # the room each axes gets only grows, so that the placement settles
    floor = {id(ax): [0.0, 0.0, 0.0, 0.0] for ax in every}
    for _ in range(8):
        grew = False
        for ax in every:
            have = floor[id(ax)]
            for k, m in enumerate(texts[id(ax)].margins(float(ax.bbox.width))):
                if m > have[k] + 0.5:
                    have[k], grew = m, True
        if not grew:  # placed: measure again where the ticks that fit have changed
            stale = [ax for ax in every if _space(ax) != texts[id(ax)].space]
            if not stale:
                break
            for ax in stale:
                texts[id(ax)] = measure(ax, meter)
            continue
        left = [max(floor[id(rows[r][c])][0] for r in range(n_rows)) for c in range(n_cols)]
        right = [max(floor[id(rows[r][c])][1] for r in range(n_rows)) for c in range(n_cols)]
        top = [max(floor[id(ax)][2] for ax in row) for row in rows]
        bottom = [max(floor[id(ax)][3] for ax in row) for row in rows]
        v_space = sum(bottom[r] + gap + top[r + 1] for r in range(n_rows - 1))
        free_h = max(fig_h - head - edge - top[0] - bottom[-1] - v_space, _MIN_FRACTION * fig_h)
        h_space = sum(right[c] + gap + left[c + 1] for c in range(n_cols - 1))
        free_w = max(fig_w - 2.0 * edge - left[0] - right[-1] - h_space, _MIN_FRACTION * fig_w)
        row_h, col_w = _shares(free_h, heights), _shares(free_w, widths)
        y = fig_h - head - top[0]
        for r, row in enumerate(rows):
            y -= row_h[r]
            x = edge + left[0]
            for c, ax in enumerate(row):
                ax.set_position((x / fig_w, y / fig_h, col_w[c] / fig_w, row_h[r] / fig_h))
                if c + 1 < n_cols:
                    x += col_w[c] + right[c] + gap + left[c + 1]
            if r + 1 < n_rows:
                y -= bottom[r] + gap + top[r + 1]
    for ax in every:
        pin(ax, texts[id(ax)])


__all__ = [
    "OFFSET_PAD",
    "InView",
    "Meter",
    "Texts",
    "extent",
    "fit_grid",
    "measure",
    "pin",
    "points",
    "renderer",
    "tick_extent",
    "tick_labels",
    "ticks_in_view",
    "wrap",
]
