"""Stroboscopic picture of 2D bodies: their outlines at successive times in one axes.

Like :mod:`emcontact.plotting.history`, the figure is built on
:class:`matplotlib.figure.Figure` with the Agg canvas, not through ``pyplot``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.collections import LineCollection
from matplotlib.colors import Colormap, ListedColormap, Normalize
from matplotlib.figure import Figure
from matplotlib.patches import PathPatch
from matplotlib.path import Path as MplPath
from numpy.typing import ArrayLike

from emcontact._typing import FloatArray, IntArray
from emcontact.plotting._layout import (
    OFFSET_PAD,
    Meter,
    extent,
    measure,
    pin,
    points,
    tick_extent,
    tick_labels,
    ticks_in_view,
    wrap,
)
from emcontact.plotting.history import DPI, _save

#: Above this many frames the frame times are no longer marked on the colour bar.
_MARK_FRAMES = 40
#: Size of the picture (inches): width, and the largest height of a tall one.
_AXES_WIDTH = 6.5
_AXES_MAX_HEIGHT = 8.0
#: Range of height / width of the picture; the data limits are widened to stay inside it.
_ASPECT_RANGE = (0.25, 2.5)


def boundary_loops(facets: ArrayLike) -> list[IntArray]:
    """Chain oriented 2D boundary edges into closed loops of node indices.

    Each edge ``(a, b)`` runs from node ``a`` to node ``b``; outward-oriented boundary edges
    (as in :attr:`emcontact.mesh.mesh.Mesh.facet_sets`) follow each other head to tail, so the
    boundary of a body falls apart into closed loops: counter-clockwise around the outside of
    a body, clockwise around its holes. Each loop lists its nodes once, in the edge direction,
    starting at its smallest node index (the closing edge from the last node back to the first
    is implied); the loops are sorted by that first node.

    Args:
        facets: Oriented edges. *Shape:* ``(n_edges, 2)``.

    Returns:
        The loops; empty when there are no edges. *Shape:* ``(n_loop_nodes,)`` each.

    Raises:
        ValueError: ``facets`` is not an ``(n, 2)`` array of node indices, an edge joins a node
            to itself, a node starts or ends more than one edge (branching boundary), or the
            edges do not close into loops (an open chain, e.g. only part of a boundary).
    """
    arr = np.asarray(facets)
    if arr.size == 0:
        return []
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"facets must have shape (n_edges, 2), got {arr.shape}")
    if not np.issubdtype(arr.dtype, np.integer):
        if not np.issubdtype(arr.dtype, np.number) or np.any(arr != np.round(arr)):
            raise ValueError("facets must hold integer node indices")
    edges = arr.astype(np.int64)
    if np.any(edges < 0):
        raise ValueError("facets must hold non-negative node indices")
    successor: dict[int, int] = {}
    heads: set[int] = set()
    for a, b in edges.tolist():
        if a == b:
            raise ValueError(f"edge ({a}, {b}) joins a node to itself")
        if a in successor:
            raise ValueError(f"node {a} starts more than one edge: the boundary branches there")
        if b in heads:
            raise ValueError(f"node {b} ends more than one edge: the boundary branches there")
        successor[a] = b
        heads.add(b)
    open_ends = sorted(heads - successor.keys())
    if open_ends:
        raise ValueError(
            f"the edges do not close into loops: a chain ends at node {open_ends[0]} "
            f"({len(open_ends)} open chain(s))"
        )
    # every node starts exactly one edge and ends exactly one: the edges form disjoint cycles
    loops: list[IntArray] = []
    visited: set[int] = set()
    for start in sorted(successor):
        if start in visited:
            continue
        loop = [start]
        node = successor[start]
        while node != start:
            loop.append(node)
            node = successor[node]
        visited.update(loop)
        loops.append(np.asarray(loop, dtype=np.int64))
    return loops


def _positions(frame_index: int, positions: ArrayLike) -> FloatArray:
    x = np.asarray(positions, dtype=np.float64)
    if x.ndim == 1 and x.size % 2 == 0:
        x = x.reshape(-1, 2)
    if x.ndim != 2 or x.shape[1] != 2:
        raise ValueError(
            f"frame {frame_index}: node positions must have shape (n_nodes, 2) "
            f"(or be flat of even length), got {np.shape(positions)}"
        )
    return x


def _closed_flags(closed: bool | Sequence[bool], n: int) -> list[bool]:
    if isinstance(closed, bool | np.bool_):
        return [bool(closed)] * n
    flags = [bool(c) for c in closed]
    if len(flags) != n:
        raise ValueError(f"closed has {len(flags)} entries for {n} outlines")
    return flags


def _signed_area(xy: FloatArray) -> float:
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _fill_orientation(loops: Sequence[IntArray], x: FloatArray) -> list[bool]:
    """For each closed loop, whether to reverse it so that holes are left unfilled.

    Matplotlib fills compound paths by the nonzero winding rule; orienting each loop
    counter-clockwise when it lies inside an even number of the other loops and clockwise
    otherwise makes that rule fill the region inside an odd number of loops (the bodies, with
    their holes left open) whatever the orientation the loops were given in.
    """
    paths = [MplPath(x[loop]) for loop in loops]
    reverse = []
    for i, loop in enumerate(loops):
        probe = x[loop[0]]
        depth = sum(
            1 for j, p in enumerate(paths) if j != i and p.contains_point((probe[0], probe[1]))
        )
        ccw = _signed_area(x[loop]) > 0.0
        reverse.append(ccw == (depth % 2 == 1))
    return reverse


def _compound_path(
    loops: Sequence[IntArray], reverse: Sequence[bool], x: FloatArray
) -> MplPath | None:
    vertices: list[FloatArray] = []
    codes: list[IntArray] = []
    for loop, rev in zip(loops, reverse, strict=True):
        xy = x[loop[::-1] if rev else loop]
        if not np.all(np.isfinite(xy)):
            continue
        vertices.append(np.vstack([xy, xy[:1]]))
        c = np.full(xy.shape[0] + 1, MplPath.LINETO, dtype=np.int64)
        c[0] = MplPath.MOVETO
        c[-1] = MplPath.CLOSEPOLY
        codes.append(c)
    if not vertices:
        return None
    return MplPath(np.vstack(vertices), np.concatenate(codes).astype(np.uint8))


def _colormap(cmap: str | Colormap | None) -> Colormap:
    if isinstance(cmap, Colormap):
        return cmap
    from matplotlib import colormaps

    if cmap is not None:
        return colormaps[cmap]
    # plasma run backwards, without its palest yellow: early frames light, the last one dark
    return ListedColormap(colormaps["plasma"](np.linspace(0.85, 0.0, 256)), name="strobe")


def _bounds(pts: FloatArray) -> tuple[float, float, float, float] | None:
    """Padded ``(x0, x1, y0, y1)`` around the finite points, the aspect kept readable.

    A picture much wider than tall (or the reverse) is widened in its short direction, up to
    the aspect ratios in ``_ASPECT_RANGE``, so that neither side shrinks to a sliver.
    """
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if pts.size == 0:
        return None
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = float(np.max(hi - lo))
    pad = 0.05 * span if span > 0.0 else max(1.0, float(np.max(np.abs(pts))))
    x0, x1 = float(lo[0]) - pad, float(hi[0]) + pad
    y0, y1 = float(lo[1]) - pad, float(hi[1]) + pad
    low, high = _ASPECT_RANGE
    w, h = x1 - x0, y1 - y0
    if h < low * w:
        grow = 0.5 * (low * w - h)
        y0, y1 = y0 - grow, y1 + grow
    elif h > high * w:
        grow = 0.5 * (h / high - w)
        x0, x1 = x0 - grow, x1 + grow
    return x0, x1, y0, y1


#: Space around the picture's texts at the edge of the image (inches).
_EDGE = 0.1
#: Colour bar beside the axes: gap and width (inches).
_BAR_GAP, _BAR_WIDTH = 0.12, 0.18


def _picture_axes(aspect: float) -> tuple[Figure, Axes, Axes]:
    """A figure whose axes box has the picture's aspect, with the colour bar beside it.

    Placed by hand rather than by a layout engine: a fixed aspect makes the engine's box
    differ from the one drawn, and the colour bar would not match the axes height. The
    margins here are provisional; :func:`_fit_picture` sizes the image to the texts.
    """
    width = _AXES_WIDTH
    height = width * aspect
    if height > _AXES_MAX_HEIGHT:  # a tall picture: limit the height, narrow the axes
        height = _AXES_MAX_HEIGHT
        width = height / aspect
    left, right, bottom, top = 1.0, 1.3, 0.7, 0.5  # inches; replaced by _fit_picture
    fig_w, fig_h = left + width + right, bottom + height + top
    fig = Figure(figsize=(fig_w, fig_h), dpi=DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((left / fig_w, bottom / fig_h, width / fig_w, height / fig_h))
    cax = fig.add_axes(
        ((left + width + _BAR_GAP) / fig_w, bottom / fig_h, _BAR_WIDTH / fig_w, height / fig_h)
    )
    return fig, ax, cax


def _bar_room(fig: Figure, cax: Axes, meter: Meter) -> tuple[float, float, float]:
    """Room right of a vertical colour bar and above it (pixels), and its label's place."""
    axis = cax.yaxis
    size = mpl.rcParams["ytick.labelsize"]
    widths = [meter.size(s, size)[0] for _, s in tick_labels(axis)]
    ext = tick_extent(fig, "ytick") + max(widths, default=0.0)
    pad = points(fig, float(axis.labelpad))
    x0, _, x1, _ = extent(axis.label, meter.renderer)
    right = ext + (pad + x1 - x0 if x1 > x0 else 0.0)
    offset = axis.get_major_formatter().get_offset()
    above = meter.size(offset, size)[1] + points(fig, OFFSET_PAD) if offset else 0.0
    return right, above, ext + pad


def _fit_picture(fig: Figure, ax: Axes, cax: Axes | None) -> None:
    """Size the image to the axes box plus the room its texts (and colour bar) take.

    Does what ``bbox_inches="tight"`` did (crop the margins to the texts, ``_EDGE`` around
    them), without its extra draw: the axes keep their size in pixels, so their ticks stay.
    A title wider than the image is wrapped.
    """
    meter = Meter(fig)
    ticks_in_view(ax)
    dpi = fig.dpi
    ax_w, ax_h = float(ax.bbox.width), float(ax.bbox.height)
    edge = _EDGE * dpi
    texts = measure(ax, meter)
    left, right, top, bottom = texts.margins(ax_w)
    bar_above = bar_label_at = 0.0
    if cax is not None:
        bar_right, bar_above, bar_label_at = _bar_room(fig, cax, meter)
        right = max(right, (_BAR_GAP + _BAR_WIDTH) * dpi + bar_right)
    if ax.title.get_text():
        before = ax.title.get_text()
        wrap(ax.title, meter.renderer, ax_w + 2.0 * min(left, right))
        if ax.title.get_text() != before:
            texts = measure(ax, meter)
            top = texts.margins(ax_w)[2]
    top = max(top, bar_above)
    fig_w = edge + left + ax_w + right + edge
    fig_h = edge + bottom + ax_h + top + edge
    fig.set_size_inches(fig_w / dpi, fig_h / dpi)
    x0, y0 = edge + left, edge + bottom
    ax.set_position((x0 / fig_w, y0 / fig_h, ax_w / fig_w, ax_h / fig_h))
    pin(ax, texts)
    if cax is not None:
        bar_x = x0 + ax_w + _BAR_GAP * dpi
        cax.set_position((bar_x / fig_w, y0 / fig_h, _BAR_WIDTH * dpi / fig_w, ax_h / fig_h))
        cax.yaxis.set_label_coords(1.0 + bar_label_at / (_BAR_WIDTH * dpi), 0.5)


def plot_snapshots(
    frames: Sequence[tuple[float, ArrayLike]],
    outlines: Sequence[ArrayLike],
    path: str | os.PathLike[str],
    title: str = "",
    *,
    closed: bool | Sequence[bool] = True,
    fill: bool = True,
    cmap: str | Colormap | None = None,
) -> Path:
    """Draw the bodies at successive times in one axes, coloured by time.

    Each frame draws every outline through the frame's node positions, in the colour of the
    frame's time on ``cmap`` (with a colour bar labelled ``time`` on which the frame times are
    marked); earlier frames are drawn thinner and fainter than later ones, so the picture
    reads like a stroboscopic photograph. With ``fill``, the region enclosed by the closed
    outlines (the bodies, holes left open) is tinted lightly in the frame colour. The axes have
    equal aspect, the image is sized to the picture (a very elongated one is given room in
    its short direction). When all frames share one time, the colour bar is replaced by a
    note of that time.

    Args:
        frames: ``(time, positions)`` per frame, in drawing order (usually by time);
            positions are the nodal coordinates. *Shape:* ``(n_nodes, 2)`` each, or flat
            ``(2 * n_nodes,)``.
        outlines: Polylines of node indices into the positions, e.g. the loops of
            :func:`boundary_loops` of each body's boundary (in global node numbering).
            *Shape:* ``(n_outline_nodes,)`` each.
        path: Image file to write.
        title: Axes title.
        closed: Whether each outline is closed (its last node joins its first): one flag for
            all or one per outline. Only closed outlines are filled.
        fill: Tint the bodies enclosed by the closed outlines.
        cmap: Colormap (name or object) for the frame times; by default plasma run
            backwards, from orange for the first frame to dark blue for the last.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        ValueError: No frames or no outlines, a non-finite time, positions of the wrong
            shape, an outline with a node index out of range or fewer than 2 nodes, or
            ``closed`` of the wrong length.
    """
    if len(frames) == 0:
        raise ValueError("no frames to draw")
    if len(outlines) == 0:
        raise ValueError("no outlines to draw")
    lines = [np.asarray(o, dtype=np.int64).reshape(-1) for o in outlines]
    for k, line in enumerate(lines):
        if line.size < 2:
            raise ValueError(f"outline {k} has {line.size} node(s); at least 2 are needed")
    flags = _closed_flags(closed, len(lines))
    times = np.array([float(t) for t, _ in frames])
    if not np.all(np.isfinite(times)):
        raise ValueError("frame times must be finite")
    positions = [_positions(i, x) for i, (_, x) in enumerate(frames)]
    top = max(int(line.max()) for line in lines)
    low = min(int(line.min()) for line in lines)
    for i, x in enumerate(positions):
        if low < 0 or top >= x.shape[0]:
            raise ValueError(
                f"frame {i} has {x.shape[0]} nodes, but the outlines use node indices {low}..{top}"
            )

    colormap = _colormap(cmap)
    t_lo, t_hi = float(times.min()), float(times.max())
    single_time = not t_hi > t_lo
    norm = Normalize(vmin=t_lo, vmax=t_hi if not single_time else t_lo + 1.0)
    n = len(frames)
    # order of drawing: 0 for the first frame, 1 for the last
    rank = np.linspace(0.0, 1.0, n) if n > 1 else np.ones(1)
    # earlier fills fainter, and fainter still the more frames overlap
    fill_alpha = min(0.12, 1.0 / n) * (0.5 + 0.5 * rank)

    loops = [line for line, c in zip(lines, flags, strict=True) if c and line.size >= 3]
    reverse = _fill_orientation(loops, positions[0]) if fill and loops else []

    used = np.unique(np.concatenate(lines))
    bounds = _bounds(np.concatenate([x[used] for x in positions]))
    aspect = 0.75 if bounds is None else (bounds[3] - bounds[2]) / (bounds[1] - bounds[0])
    fig, ax, cax = _picture_axes(aspect)
    for i, (t, x) in enumerate(zip(times, positions, strict=True)):
        colour = colormap(1.0 if single_time else norm(t))
        last = i == n - 1
        segments = [
            x[np.append(line, line[0])] if c else x[line]
            for line, c in zip(lines, flags, strict=True)
        ]
        ax.add_collection(
            LineCollection(
                segments,
                colors=[colour],
                linewidths=2.0 if last else 0.8 + 0.7 * rank[i],
                alpha=1.0 if last else 0.45 + 0.45 * rank[i],
                zorder=2.0 + i / n,
                capstyle="round",
                joinstyle="round",
            ),
            autolim=False,
        )
        if fill and loops:
            compound = _compound_path(loops, reverse, x)
            if compound is not None:  # the limits are set below: no need to scan the path
                ax.add_artist(
                    PathPatch(
                        compound,
                        facecolor=colour,
                        edgecolor="none",
                        alpha=0.22 if last else fill_alpha[i],
                        zorder=1.0 + i / n,
                    )
                )

    if bounds is not None:
        ax.set_xlim(bounds[0], bounds[1])
        ax.set_ylim(bounds[2], bounds[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.grid(True, alpha=0.25, zorder=0)
    ax.set_axisbelow(True)
    if title:
        ax.set_title(title, y=1.0)

    if single_time:  # nothing to map: say the time instead
        cax.remove()
        ax.text(
            0.99,
            0.98,
            f"time = {t_lo:.6g}",
            transform=ax.transAxes,
            ha="right",
            va="top",
            fontsize=9,
            bbox={"boxstyle": "round", "facecolor": "white", "alpha": 0.8, "edgecolor": "0.7"},
        )
        _fit_picture(fig, ax, None)
        return _save(fig, path)
    bar = fig.colorbar(ScalarMappable(norm=norm, cmap=colormap), cax=cax)
    bar.set_label("time")
    if n <= _MARK_FRAMES:  # a black line on a white one across the bar at each frame time
        marks = [[(0.0, float(t)), (1.0, float(t))] for t in times if np.isfinite(t)]
        for colour, width in (("white", 1.6), ("black", 0.7)):
            bar.ax.add_collection(
                LineCollection(
                    marks, colors=colour, linewidths=width, transform=bar.ax.get_yaxis_transform()
                ),
                autolim=False,
            )
    bar.ax.ticklabel_format(axis="y", useOffset=False)
    _fit_picture(fig, ax, cax)
    return _save(fig, path)


__all__ = ["boundary_loops", "plot_snapshots"]
