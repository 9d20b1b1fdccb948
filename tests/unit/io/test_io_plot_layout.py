"""The plot figures place their texts by hand: nothing cut off at the edges, nothing on top.

Each figure is drawn as the plot functions draw it; every text the renderer draws (tick
labels, axis labels, titles, offset texts, legends, notes) is checked to lie inside the
image, to overlap no other text, and to lie either inside an axes box or clear of it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg
from matplotlib.figure import Figure
from matplotlib.text import Text
from matplotlib.transforms import Bbox
from PIL import Image

import emcontact.plotting.history as history_module
from emcontact.plotting import (
    plot_contact_history,
    plot_energies,
    plot_energy_comparison,
    plot_momenta,
    plot_newton,
    plot_snapshots,
)
from emcontact.plotting._layout import InView
from emcontact.plotting._png import write_png
from emcontact.plotting.contact import _below_zero
from emcontact.plotting.history import DPI
from tests.unit.io.test_io_contact_plots import _contact_history, _runs, _two_rings
from tests.unit.io.test_io_plots import _history

LONG_TITLE = (
    "two rings colliding obliquely, energy-momentum integrator, mortar contact, "
    "consistent mass, time step 0.01"
)
#: Overlaps up to this many pixels are antialiasing, not texts on top of each other.
_SLACK = 1.0


@pytest.fixture
def drawn(monkeypatch: pytest.MonkeyPatch) -> Iterator[list[tuple[Figure, list[Text]]]]:
    """The figures written by the plot functions, each with the texts its draw drew."""
    figures: list[tuple[Figure, list[Text]]] = []
    texts: list[Text] = []
    draw_text = RendererAgg.draw_text
    write = history_module.write_png

    def recording_draw_text(self: RendererAgg, *args: Any, **kwargs: Any) -> None:
        mtext = kwargs.get("mtext", args[6] if len(args) > 6 else None)
        if mtext is not None and all(mtext is not t for t in texts):
            texts.append(mtext)
        draw_text(self, *args, **kwargs)

    def recording_write(fig: Figure, path: Path) -> None:
        texts.clear()
        write(fig, path)
        figures.append((fig, list(texts)))

    monkeypatch.setattr(RendererAgg, "draw_text", recording_draw_text)
    monkeypatch.setattr(history_module, "write_png", recording_write)
    yield figures


def _boxes(fig: Figure, texts: list[Text]) -> list[tuple[str, Bbox]]:
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    return [(t.get_text(), t.get_window_extent(renderer)) for t in texts if t.get_text()]


def _overlap(a: Bbox, b: Bbox) -> bool:
    return min(a.x1, b.x1) - max(a.x0, b.x0) > _SLACK and min(a.y1, b.y1) - max(a.y0, b.y0) > _SLACK


def _inside(inner: Bbox, outer: Bbox) -> bool:
    return (
        inner.x0 >= outer.x0 - _SLACK
        and inner.y0 >= outer.y0 - _SLACK
        and inner.x1 <= outer.x1 + _SLACK
        and inner.y1 <= outer.y1 + _SLACK
    )


def _check(fig: Figure, texts: list[Text]) -> None:
    boxes = _boxes(fig, texts)
    assert boxes, "nothing drawn"
    for label, box in boxes:
        assert _inside(box, fig.bbox), f"{label!r} is cut off: {box.bounds} in {fig.bbox.bounds}"
    for i, (label_a, a) in enumerate(boxes):
        for label_b, b in boxes[i + 1 :]:
            assert not _overlap(a, b), f"{label_a!r} overlaps {label_b!r}"
    for ax in fig.axes:
        frame = ax.bbox
        for label, box in boxes:
            assert _inside(box, frame) or not _overlap(box, frame), (
                f"{label!r} lies across the edge of an axes"
            )


def _cases(tmp: Path) -> Iterator[Callable[[], Path]]:
    rings = _history(2, 400)
    short = _history(2, 4)
    yield lambda: plot_energies(rings, tmp / "e.png", "rings", "tolerance 1e-10")
    yield lambda: plot_energies(short, tmp / "e_short.png", LONG_TITLE, "tolerance 1e-10")
    empty = {name: np.zeros(0) for name in _history(2, 1)}
    yield lambda: plot_energies(empty, tmp / "e_empty.png")
    big = dict(_history(2, 50))
    big["kinetic_energy"] = 3.7e5 + big["kinetic_energy"] * 1.1e5
    big["total_energy"] = big["kinetic_energy"] + big["strain_energy"]
    yield lambda: plot_energies(big, tmp / "e_big.png", "big energies")
    yield lambda: plot_momenta(rings, tmp / "m.png", dim=2)
    yield lambda: plot_momenta(_history(3, 20), tmp / "m3.png", dim=3)
    yield lambda: plot_momenta(short, tmp / "m_short.png", dim=2)
    yield lambda: plot_newton(rings, tmp / "n.png")
    yield lambda: plot_newton(short, tmp / "n_short.png")
    yield lambda: plot_newton({"newton_iterations": np.array([4.0, 5.0])}, tmp / "n_min.png")
    contact = _contact_history(200)
    for scale in ("auto", "linear", "symlog"):
        yield lambda s=scale: plot_contact_history(contact, tmp / f"c_{s}.png", gap_scale=s)  # type: ignore[misc]
    yield lambda: plot_contact_history(_contact_history(12), tmp / "c_short.png", LONG_TITLE)
    yield lambda: plot_energy_comparison(_runs(300), tmp / "cmp.png", title="integrators")
    runs = _runs(20)
    runs["zero"] = {"time": runs["hht"]["time"], "total_energy": np.zeros(20)}
    yield lambda: plot_energy_comparison(runs, tmp / "cmp_zero.png")
    frames, outlines = _two_rings(6)
    yield lambda: plot_snapshots(frames, outlines, tmp / "s.png", title="two rings")
    yield lambda: plot_snapshots(frames, outlines, tmp / "s_long.png", title=LONG_TITLE)
    yield lambda: plot_snapshots(frames[:1], outlines, tmp / "s_one.png", title="one frame")
    column = np.stack([np.zeros(5), np.linspace(0.0, 4.0, 5)], axis=-1)
    tall = [(t, column + np.array([0.1 * t, -t])) for t in (0.0, 0.5, 1.0)]
    yield lambda: plot_snapshots(tall, [np.arange(5)], tmp / "s_tall.png", closed=False)


def test_no_text_is_cut_off_or_covered(
    tmp_path: Path, drawn: list[tuple[Figure, list[Text]]]
) -> None:
    for case in _cases(tmp_path):
        path = case()
        fig, texts = drawn[-1]
        _check(fig, texts)
        assert path.read_bytes().startswith(b"\x89PNG")


def test_title_clears_the_offset_text(
    tmp_path: Path, drawn: list[tuple[Figure, list[Text]]], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A title over a narrow axes is lifted above the ``1e-14`` at its left end."""
    hist = _history(2, 30)
    hist["angular_momentum_z"] = 1e-14 * np.sin(np.linspace(0.0, 5.0, 30))
    new_figure = history_module._new_figure

    def narrow(width: float, height: float) -> Figure:
        return new_figure(5.0, height)

    monkeypatch.setattr(history_module, "_new_figure", narrow)
    plot_momenta(hist, tmp_path / "narrow.png", dim=2)
    fig, texts = drawn[-1]
    _check(fig, texts)
    assert any(t.get_text().startswith("1e") for t in texts)


def test_long_titles_are_wrapped_not_cut(
    tmp_path: Path, drawn: list[tuple[Figure, list[Text]]]
) -> None:
    plot_energies(_history(2, 30), tmp_path / "e.png", LONG_TITLE * 2)
    fig, _ = drawn[-1]
    title = fig.get_suptitle()
    assert "\n" in title
    assert title.split() == (LONG_TITLE * 2).split()


def test_png_is_the_image_savefig_writes(tmp_path: Path) -> None:
    fig = Figure(figsize=(4.0, 3.0), dpi=DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot(np.linspace(0.0, 1.0, 50), np.sin(np.linspace(0.0, 6.0, 50)), label="sin")
    ax.set_title("a title")
    ax.legend()
    write_png(fig, tmp_path / "fast.png")
    fig.savefig(tmp_path / "slow.png", dpi=DPI)
    with Image.open(tmp_path / "fast.png") as fast, Image.open(tmp_path / "slow.png") as slow:
        assert fast.mode == "RGB"
        assert fast.size == slow.size == (4 * DPI, 3 * DPI)
        assert np.array_equal(np.asarray(fast), np.asarray(slow.convert("RGB")))
        assert fast.info["dpi"] == pytest.approx(slow.info["dpi"])
        assert "Matplotlib" in fast.info["Software"]


def test_in_view_locator_keeps_the_drawn_ticks_and_labels() -> None:
    fig = Figure(dpi=DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot([0.0, 20.0], [-0.37e-14, 1.6e-14])
    axis = ax.yaxis
    every = np.asarray(axis.get_major_locator()(), dtype=float)
    labels = dict(zip(every, axis.get_major_formatter().format_ticks(list(every)), strict=True))
    offset = axis.get_major_formatter().get_offset()
    axis.set_major_locator(InView(axis.get_major_locator()))
    kept = np.asarray(axis.get_major_locator()(), dtype=float)
    lo, hi = ax.get_ylim()
    assert kept.size < every.size
    assert np.array_equal(kept, every[(every >= lo) & (every <= hi)])
    assert axis.get_major_formatter().format_ticks(list(kept)) == [labels[v] for v in kept]
    assert axis.get_major_formatter().get_offset() == offset


def test_penetration_fill_ends_where_the_gap_crosses_zero() -> None:
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    gap = np.array([1.0, -1.0, -3.0, 1.0, 2.0])
    tt, depth = _below_zero(t, gap)
    np.testing.assert_allclose(tt, [0.0, 0.5, 1.0, 2.0, 2.75, 3.0, 4.0])
    np.testing.assert_allclose(depth, [0.0, 0.0, -1.0, -3.0, 0.0, 0.0, 0.0])
    flat, same = _below_zero(t, np.ones(5))
    np.testing.assert_array_equal(flat, t)
    np.testing.assert_array_equal(same, np.zeros(5))
