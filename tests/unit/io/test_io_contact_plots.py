from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

from emcontact.mesh.generate import rectangle, ring
from emcontact.plotting import (
    boundary_loops,
    plot_contact_history,
    plot_energy_comparison,
    plot_snapshots,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _assert_png(path: Path) -> None:
    assert path.is_file()
    data = path.read_bytes()
    assert data.startswith(PNG_SIGNATURE)
    assert len(data) > 5000


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def _circle(n: int, radius: float, centre: tuple[float, float]) -> np.ndarray:
    a = 2.0 * np.pi * np.arange(n) / n
    return np.stack([centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a)], axis=-1)


def _two_rings(n_frames: int) -> tuple[list[tuple[float, np.ndarray]], list[np.ndarray]]:
    """Two rings of points on circles (outer and inner loop each) moving towards each other."""
    m = 24
    outlines = [np.arange(k * m, (k + 1) * m) for k in range(4)]
    frames = []
    for t in np.linspace(0.0, 1.0, n_frames):
        s = 0.9 * t
        pts = np.vstack(
            [
                _circle(m, 1.0, (-2.0 + s, 0.0)),
                _circle(m, 0.8, (-2.0 + s, 0.0)),
                _circle(m, 1.0, (2.0 - s, 0.3)),
                _circle(m, 0.8, (2.0 - s, 0.3)),
            ]
        )
        frames.append((float(t), pts))
    return frames, outlines


def _contact_history(n: int) -> dict[str, np.ndarray]:
    t = np.linspace(0.0, 2.0, n)
    s = np.sin(np.pi * (t - 0.8) / 0.4)
    during = (t > 0.8) & (t <= 1.2)
    gap = np.where(t < 0.8, 0.4 * (0.8 - t), np.where(during, -2e-5 * s, 0.5 * (t - 1.2)))
    active = np.where(during, np.round(6.0 * s) + 1.0, 0.0)
    loss = np.where(during, 1e-3 * np.exp(-(((t - 0.85) / 0.03) ** 2)) + 2e-5, 0.0)
    return {
        "time": t,
        "active_contacts": active,
        "min_gap": gap,
        "impact_energy_loss": loss,
        "impact_energy_restored": 0.98 * loss,
    }


# --------------------------------------------------------------------------- boundary_loops


def test_boundary_loops_ring_outer_is_one_ordered_loop() -> None:
    na, nt = 16, 3
    mesh = ring(0.8, 1.0, na, nt)
    facets = mesh.facet_sets["outer"]
    loops = boundary_loops(facets)
    assert len(loops) == 1
    loop = loops[0]
    assert loop.dtype == np.int64
    # every outer node exactly once
    assert sorted(loop.tolist()) == sorted(mesh.node_sets["outer"].tolist())
    assert len(set(loop.tolist())) == loop.size == na
    # consecutive nodes (and last -> first) are the given edges, in their direction
    chained = {(int(a), int(b)) for a, b in zip(loop, np.roll(loop, -1), strict=True)}
    assert chained == {(int(a), int(b)) for a, b in facets}
    # outward orientation of the outside: counter-clockwise, positive area
    xy = mesh.nodes[loop]
    area = 0.5 * np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - xy[:, 1] * np.roll(xy[:, 0], -1))
    assert area > 0.0
    assert loop[0] == loop.min()


def test_boundary_loops_ring_inner_is_clockwise_and_shuffled_edges_chain() -> None:
    mesh = ring(0.5, 1.0, 12, 2)
    inner = np.asarray(mesh.facet_sets["inner"])
    rng = np.random.default_rng(3)
    (loop,) = boundary_loops(inner[rng.permutation(len(inner))])
    assert sorted(loop.tolist()) == sorted(mesh.node_sets["inner"].tolist())
    xy = mesh.nodes[loop]
    area = 0.5 * np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - xy[:, 1] * np.roll(xy[:, 0], -1))
    assert area < 0.0  # the hole's boundary, outward from the body: clockwise


def test_boundary_loops_several_loops_and_empty() -> None:
    mesh = ring(0.5, 1.0, 10, 1)
    both = np.vstack([mesh.facet_sets["inner"], mesh.facet_sets["outer"]])
    loops = boundary_loops(both)
    assert [lp.size for lp in loops] == [10, 10]
    assert loops[0][0] < loops[1][0]
    assert boundary_loops(np.zeros((0, 2), dtype=np.int64)) == []


def test_boundary_loops_errors() -> None:
    top = rectangle((0.0, 0.0), (1.0, 1.0), (3, 2)).facet_sets["top"]
    with pytest.raises(ValueError, match="do not close"):
        boundary_loops(top)
    with pytest.raises(ValueError, match="branches"):
        boundary_loops([[0, 1], [1, 2], [2, 0], [0, 3], [3, 0]])
    with pytest.raises(ValueError, match="shape"):
        boundary_loops([0, 1, 2])
    with pytest.raises(ValueError, match="itself"):
        boundary_loops([[1, 1]])
    with pytest.raises(ValueError, match="integer"):
        boundary_loops([[0.5, 1.0], [1.0, 0.5]])


# --------------------------------------------------------------------------- snapshots


@pytest.mark.parametrize("n_frames", [1, 6, 60])
def test_plot_snapshots_two_rings(tmp_path: Path, n_frames: int) -> None:
    frames, outlines = _two_rings(n_frames)
    out = plot_snapshots(frames, outlines, tmp_path / "sub" / "snap.png", title="two rings")
    assert out == tmp_path / "sub" / "snap.png"
    _assert_png(out)
    width, height = _png_size(out)
    assert width > height  # a wide picture gets a wide image


def test_plot_snapshots_from_ring_mesh(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    mesh = ring(0.8, 1.0, 24, 2)
    n = mesh.n_nodes
    loops = [
        loop + offset
        for offset in (0, n)
        for name in ("outer", "inner")
        for loop in boundary_loops(mesh.facet_sets[name])
    ]
    frames = []
    for t in np.linspace(0.0, 2.0, 5):
        left = mesh.nodes + np.array([-2.0 + min(t, 1.0), 0.0])
        right = mesh.nodes + np.array([1.0 + max(t - 1.0, 0.0), 0.2])
        frames.append((float(t), np.vstack([left, right]).ravel()))  # flat positions work
    with caplog.at_level(logging.WARNING):
        _assert_png(plot_snapshots(frames, loops, tmp_path / "rings.png", cmap="viridis"))
        _assert_png(plot_snapshots(frames, loops, tmp_path / "rings_open.png", fill=False))
        pdf = plot_snapshots(frames, loops, tmp_path / "rings.pdf")
    assert not caplog.records
    assert pdf.read_bytes().startswith(b"%PDF")


def test_plot_snapshots_open_outlines_and_tall_picture(tmp_path: Path) -> None:
    column = np.stack([np.zeros(5), np.linspace(0.0, 4.0, 5)], axis=-1)
    frames = [(t, column + np.array([0.1 * t, -t])) for t in (0.0, 0.5, 1.0)]
    out = plot_snapshots(frames, [np.arange(5)], tmp_path / "bar.png", closed=False)
    _assert_png(out)
    width, height = _png_size(out)
    assert height > width


def test_plot_snapshots_errors(tmp_path: Path) -> None:
    frames, outlines = _two_rings(3)
    with pytest.raises(ValueError, match="no frames"):
        plot_snapshots([], outlines, tmp_path / "a.png")
    with pytest.raises(ValueError, match="no outlines"):
        plot_snapshots(frames, [], tmp_path / "a.png")
    with pytest.raises(ValueError, match="node indices"):
        plot_snapshots(frames, [np.array([0, 1, 500])], tmp_path / "a.png")
    with pytest.raises(ValueError, match="shape"):
        plot_snapshots([(0.0, np.zeros((4, 3)))], [np.array([0, 1])], tmp_path / "a.png")
    with pytest.raises(ValueError, match="closed"):
        plot_snapshots(frames, outlines, tmp_path / "a.png", closed=[True])
    with pytest.raises(ValueError, match="at least 2"):
        plot_snapshots(frames, [np.array([3])], tmp_path / "a.png")


# --------------------------------------------------------------------------- contact history


@pytest.mark.parametrize("gap_scale", ["auto", "linear", "symlog"])
def test_plot_contact_history(tmp_path: Path, gap_scale: str) -> None:
    hist = _contact_history(200)
    out = plot_contact_history(hist, tmp_path / "contact.png", "rings", gap_scale=gap_scale)
    assert out == tmp_path / "contact.png"
    _assert_png(out)


def test_plot_contact_history_edge_cases(tmp_path: Path) -> None:
    short = _contact_history(12)
    short["min_gap"][:3] = np.nan  # no candidates yet
    _assert_png(plot_contact_history(short, tmp_path / "short.png"))
    no_contact = {k: np.zeros(4) for k in _contact_history(1)}
    no_contact["time"] = np.arange(4.0)
    no_contact["min_gap"] = np.array([1.0, 0.8, 0.6, 0.4])
    _assert_png(plot_contact_history(no_contact, tmp_path / "none.png", gap_scale="symlog"))
    empty = {k: np.zeros(0) for k in _contact_history(1)}
    _assert_png(plot_contact_history(empty, tmp_path / "empty.png"))


def test_gap_axis_choice() -> None:
    from emcontact.plotting.contact import _gap_threshold

    approach = np.linspace(0.4, 0.0, 50)
    penetrating = np.concatenate([approach, [-2e-5, -1e-5, 0.1]])
    assert _gap_threshold(penetrating, "auto") == pytest.approx(2e-5)
    round_off = np.concatenate([approach, [-1e-15, 0.1]])
    assert _gap_threshold(round_off, "auto") is None  # round-off: linear axis
    assert _gap_threshold(round_off, "symlog") == pytest.approx(0.4e-6)
    deep = np.concatenate([approach, [-0.1]])
    assert _gap_threshold(deep, "auto") is None  # a deep penetration shows on a linear axis
    assert _gap_threshold(penetrating, "linear") is None
    assert _gap_threshold(np.full(3, np.nan), "symlog") == 1.0


def test_plot_contact_history_errors(tmp_path: Path) -> None:
    hist = _contact_history(10)
    del hist["min_gap"]
    with pytest.raises(ValueError, match="min_gap"):
        plot_contact_history(hist, tmp_path / "c.png")
    with pytest.raises(ValueError, match="gap_scale"):
        plot_contact_history(_contact_history(10), tmp_path / "c.png", gap_scale="log")


# --------------------------------------------------------------------------- energy comparison


def _runs(n: int) -> dict[str, dict[str, np.ndarray]]:
    t = np.linspace(0.0, 2.0, n)
    e0 = 2.0
    return {
        "energy_momentum": {"time": t, "total_energy": e0 + 1e-13 * np.sin(9.0 * t)},
        "midpoint": {"time": t, "total_energy": e0 * (1.0 + 0.02 * np.clip(t - 0.8, 0.0, 0.4))},
        "newmark": {"time": t, "total_energy": e0 * (1.0 - 0.01 * (t > 1.0))},
        "hht": {"time": t, "total_energy": e0 * (1.0 - 0.03 * (1.0 - np.exp(-t)))},
    }


@pytest.mark.parametrize("n", [1, 15, 300])
def test_plot_energy_comparison(tmp_path: Path, n: int) -> None:
    out = plot_energy_comparison(_runs(n), tmp_path / "compare.png", title="integrators")
    assert out == tmp_path / "compare.png"
    _assert_png(out)


def test_plot_energy_comparison_edge_cases(tmp_path: Path) -> None:
    runs = _runs(20)
    runs["zero"] = {"time": runs["hht"]["time"], "total_energy": np.zeros(20)}  # E0 = 0
    runs["empty"] = {"time": np.zeros(0), "total_energy": np.zeros(0)}
    _assert_png(plot_energy_comparison(runs, tmp_path / "edge.png"))
    single = {"only": {"time": np.arange(5.0), "kinetic_energy": np.ones(5)}}
    _assert_png(plot_energy_comparison(single, tmp_path / "k.png", column="kinetic_energy"))


def test_plot_energy_comparison_errors(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no runs"):
        plot_energy_comparison({}, tmp_path / "e.png")
    runs = _runs(5)
    del runs["hht"]["total_energy"]
    with pytest.raises(ValueError, match=r"'hht'.*total_energy"):
        plot_energy_comparison(runs, tmp_path / "e.png")
    bad = {"a": {"time": np.arange(3.0), "total_energy": np.ones(4)}}
    with pytest.raises(ValueError, match="rows"):
        plot_energy_comparison(bad, tmp_path / "e.png")
