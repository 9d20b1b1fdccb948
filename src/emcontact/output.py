"""Files written by a run: history.csv (row by row), VTU/PVD fields, PNG plots, status."""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Iterator, Mapping
from pathlib import Path

import meshio
import numpy as np

try:
    import fcntl
except ImportError:  # not POSIX: no folder lock
    fcntl = None  # type: ignore[assignment]

from emcontact._typing import FloatArray
from emcontact.assembly.stress import cell_cauchy_stress
from emcontact.assembly.system import InternalForceAssembler
from emcontact.errors import EmcontactError
from emcontact.integrators.base import State
from emcontact.io.checkpoint import CHECKPOINT_DIR, Checkpoint, CheckpointError, OutputMemory
from emcontact.io.history import HistoryWriter, history_columns, read_history
from emcontact.io.vtk import VtkSeriesWriter, von_mises
from emcontact.mesh.topology import boundary_facets
from emcontact.model import Model
from emcontact.plotting.contact import plot_contact_history
from emcontact.plotting.history import plot_energies, plot_momenta, plot_newton
from emcontact.plotting.snapshots import boundary_loops, plot_snapshots

SNAPSHOT_FRAMES = 10
"""Frames shown in ``snapshots.png`` (chosen evenly among the field outputs)."""

_MESHIO_CELL = {"quad4": "quad", "hex8": "hexahedron"}

STALE_OUTPUTS = (
    "status.txt",
    "energy.png",
    "momentum.png",
    "newton.png",
    "snapshots.png",
    "contact.png",
)
"""Files written at the end of a run; a new run in the same folder removes them first."""

LOCK_FILE = ".emcontact.lock"
"""Lock file that keeps two runs out of one output folder."""


class OutputLockedError(EmcontactError):
    """Another run is writing into the same output folder."""


@contextlib.contextmanager
def locked_folder(directory: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``directory`` (created if missing) while the block runs.

    The lock is an ``flock`` on ``directory/.emcontact.lock``, released when the block ends or
    the process dies, however it dies. A second run or resume on the same folder meanwhile gets
    :class:`OutputLockedError`.
    """
    directory.mkdir(parents=True, exist_ok=True)
    with open(directory / LOCK_FILE, "a+b") as fh:
        if fcntl is not None:
            try:
                fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                raise OutputLockedError(f"{directory} is in use by another emcontact run") from None
        yield


CONTACT_COLUMNS = (
    "active_contacts",
    "active_set_iterations",
    "min_gap",
    "impact_energy_loss",
    "impact_energy_restored",
)
"""History columns added when the model has contact pairs."""


def contact_fields(model: Model, state: State) -> dict[str, FloatArray]:
    """Nodal contact pressure and gap on the contact surfaces (0 and NaN elsewhere)."""
    pressure = np.zeros(model.n_nodes)
    gap = np.full(model.n_nodes, np.nan)
    active = np.zeros(model.n_nodes)
    lam = state.contact_lam
    offset = 0
    for blk in model.contacts:
        c = blk.constraint
        sl = slice(offset, offset + c.n_rows)
        offset += c.n_rows
        gap[c.row_nodes] = c.gaps(state.q)
        if lam is not None:
            pressure[c.row_nodes] = c.pressures(state.q, lam[sl])
        if state.contact_active is not None:
            active[c.row_nodes] = state.contact_active[sl]
    return {"contact_pressure": pressure, "contact_gap": gap, "contact_active": active}


class RunOutput:
    """Writes the outputs of one run into a folder (created if missing).

    Files: ``history.csv`` (one row per accepted step, flushed as it goes), ``fields.pvd`` with
    ``fields_*.vtu`` (displacement, velocity, Cauchy and von Mises stress, body id; contact
    pressure, gap and active flag when there is contact), ``energy.png``, ``momentum.png``,
    ``newton.png``, in 2D ``snapshots.png`` (the bodies at successive field-output times in one
    picture), with contact ``contact.png`` (active nodes, minimum gap, impact energy), and
    ``status.txt`` (``completed`` or the reason of the failure).
    """

    def __init__(self, directory: Path, title: str = "", tolerance_note: str = "") -> None:
        """Prepare the folder; nothing is written before :meth:`start`."""
        self.directory = Path(directory)
        self.title = title
        self.tolerance_note = tolerance_note
        self._history: HistoryWriter | None = None
        self._vtk: VtkSeriesWriter | None = None
        self._last_field_step = -1
        self._frames: list[tuple[float, FloatArray]] = []

    def start(
        self, model: Model, asm: InternalForceAssembler, state: State, row: Mapping[str, float]
    ) -> None:
        """Open the history and write the initial row and fields.

        Files that only the end of a run (or a checkpoint) writes are removed first, so that a
        folder reused by a new run never shows the status, plots or checkpoint of an old one.
        """
        self.directory.mkdir(parents=True, exist_ok=True)
        for name in STALE_OUTPUTS:
            (self.directory / name).unlink(missing_ok=True)
        for old in self.directory.glob("segmentation_t*.vtu"):
            old.unlink()
        shutil.rmtree(self.directory / CHECKPOINT_DIR, ignore_errors=True)
        extra = tuple(CONTACT_COLUMNS) if model.contacts else ()
        self._history = HistoryWriter(
            self.directory / "history.csv", history_columns(model.dim, extra)
        )
        self._history.write(row)
        self._vtk = VtkSeriesWriter(self.directory, "fields")
        self.write_fields(model, state)
        self._last_field_step = 0

    def resume(self, model: Model, ck: Checkpoint) -> list[dict[str, float]]:
        """Continue the outputs of the run that wrote ``ck`` into this folder.

        ``history.csv`` keeps its first ``ck.history_rows`` rows byte for byte (later rows, of
        steps after the checkpoint, are removed and will be written again), the field series
        continues after the files listed in the checkpoint. Returns the kept history rows.

        Raises:
            CheckpointError: The history or the field files do not match the checkpoint.
        """
        if ck.output is None:
            raise CheckpointError("the checkpoint was written without outputs")
        path = self.directory / "history.csv"
        extra = tuple(CONTACT_COLUMNS) if model.contacts else ()
        columns = history_columns(model.dim, extra)
        # everything is checked before anything is changed
        try:
            kept = read_history(path)
        except (OSError, ValueError) as exc:
            raise CheckpointError(f"cannot read {path}: {exc}") from None
        n = ck.history_rows
        if list(kept) != list(columns) or kept["step"].shape[0] < n:
            raise CheckpointError(f"{path} does not match the checkpoint (columns or row count)")
        if kept["step"][n - 1] != ck.state.step or kept["time"][n - 1] != ck.state.t:
            raise CheckpointError(
                f"{path}: row {n - 1} is not the checkpoint's step {ck.state.step} at "
                f"t = {ck.state.t!r}"
            )
        try:
            # the series checks its files before it rewrites the .pvd; the history is cut last
            self._vtk = VtkSeriesWriter(self.directory, "fields")
            self._vtk.restore(ck.output.field_entries)
            self._history = HistoryWriter(path, columns, keep_rows=n)
        except (OSError, ValueError) as exc:
            raise CheckpointError(f"cannot resume the outputs in {self.directory}: {exc}") from None
        self._last_field_step = ck.output.last_field_step
        self._frames = [(t, np.asarray(x)) for t, x in ck.output.frames]
        return [{name: float(kept[name][i]) for name in columns} for i in range(n)]

    def sync(self) -> None:
        """Force the history rows written so far onto the disk (before a checkpoint)."""
        if self._history is not None:
            self._history.sync()

    def memory(self) -> OutputMemory:
        """What a checkpoint needs to continue these outputs."""
        assert self._vtk is not None
        return OutputMemory(self._last_field_step, self._vtk.file_entries, tuple(self._frames))

    def step(
        self,
        model: Model,
        asm: InternalForceAssembler,
        state: State,
        row: Mapping[str, float],
        nominal_step: int,
        every: int,
    ) -> None:
        """Write the history row; fields every ``every`` nominal steps.

        ``nominal_step`` < 0 marks a piece of a cut step that ends before the nominal time.
        """
        assert self._history is not None
        self._history.write(row)
        if (
            every > 0
            and nominal_step > 0
            and nominal_step % every == 0
            and nominal_step != self._last_field_step
        ):
            self.write_fields(model, state)
            self._last_field_step = nominal_step

    def write_fields(self, model: Model, state: State) -> Path:
        """One VTU with all bodies at ``state``."""
        assert self._vtk is not None
        dim = model.dim
        if dim == 2:
            self._frames.append((state.t, state.q.reshape(-1, 2).copy()))
        u = (state.q - model.reference.ravel()).reshape(-1, dim)
        v = state.v.reshape(-1, dim)
        extra_points = contact_fields(model, state) if model.contacts else {}
        blocks = []
        sig, vm, body_id = [], [], []
        for k, b in enumerate(model.bodies):
            blocks.append((_MESHIO_CELL[b.mesh.cell_type.value], b.cells))
            s = cell_cauchy_stress(b, u)
            sig.append(s)
            vm.append(von_mises(s))
            body_id.append(np.full(b.mesh.n_cells, k, dtype=np.int64))
        return self._vtk.write(
            state.t,
            model.reference,
            blocks,
            point_data={"displacement": u, "velocity": v, **extra_points},
            cell_data={"cauchy_stress": sig, "von_mises": vm, "body": body_id},
        )

    def write_segmentation(self, model: Model, state: State, requested: float) -> Path | None:
        """The clip polygons of every 3D mortar pair at ``state`` as one VTU file.

        The file is ``segmentation_t<requested>.vtu``. Cell data per polygon: ``contact`` (pair
        index in the scenario), ``nonmortar_face`` and ``mortar_face`` (facet indices in the
        pair's surfaces) and ``time`` (the time of ``state``: the first accepted step at or
        after the requested time). Blocks without segmentation (2D, node-to-segment)
        contribute nothing; no file is written (None is returned) when there is no polygon.
        """
        points: list[FloatArray] = []
        groups: dict[int, list[tuple[FloatArray, int, int, int]]] = {}
        start = 0
        for k, blk in enumerate(model.contacts):
            seg = getattr(blk.constraint, "segmentation", None)
            if seg is None:
                continue
            pts, polys, faces = seg(state.q)
            for poly, (fs, fm) in zip(polys, faces, strict=True):
                groups.setdefault(poly.size, []).append((poly + start, k, int(fs), int(fm)))
            points.append(pts)
            start += pts.shape[0]
        if not groups:
            return None  # no clip polygon at this time (no pair overlaps): nothing to write
        cells: list[meshio.CellBlock] = []
        data: dict[str, list[FloatArray]] = {
            "contact": [],
            "nonmortar_face": [],
            "mortar_face": [],
            "time": [],
        }
        for n in sorted(groups):
            items = groups[n]
            kind = "triangle" if n == 3 else "quad" if n == 4 else "polygon"
            cells.append(meshio.CellBlock(kind, np.array([it[0] for it in items])))
            for name, col in (("contact", 1), ("nonmortar_face", 2), ("mortar_face", 3)):
                data[name].append(np.array([it[col] for it in items], dtype=np.int64))
            data["time"].append(np.full(len(items), state.t))
        mesh = meshio.Mesh(np.concatenate(points), cells, cell_data=data)
        path = self.directory / f"segmentation_t{requested:.10g}.vtu"
        mesh.write(path)
        return path

    def finish(
        self,
        model: Model,
        asm: InternalForceAssembler,
        state: State,
        history: dict[str, FloatArray],
        completed: bool,
        message: str,
        interrupted: bool = False,
    ) -> None:
        """Close the history, write the last fields (if not yet written), plots and status."""
        if self._history is not None:
            self._history.close()
        if self._vtk is not None and state.step != 0 and self._vtk.entries[-1][0] != state.t:
            self.write_fields(model, state)
        plot_energies(history, self.directory / "energy.png", self.title, self.tolerance_note)
        plot_momenta(history, self.directory / "momentum.png", model.dim)
        plot_newton(history, self.directory / "newton.png")
        if model.dim == 2 and self._frames:
            pick = np.unique(np.linspace(0, len(self._frames) - 1, SNAPSHOT_FRAMES).round())
            outlines = [
                loop + b.node_offset
                for b in model.bodies
                for loop in boundary_loops(boundary_facets(b.mesh.cells, b.mesh.cell_type))
            ]
            frames = [self._frames[int(k)] for k in pick]
            plot_snapshots(frames, outlines, self.directory / "snapshots.png", self.title)
        if model.contacts:
            plot_contact_history(history, self.directory / "contact.png", self.title)
        if completed:
            status = "completed\n"
        elif interrupted:
            status = f"stopped: {message}; continue with emcontact resume\n"
        else:
            status = f"failed: {message}\n"
        (self.directory / "status.txt").write_text(status, encoding="utf-8")


__all__ = [
    "CONTACT_COLUMNS",
    "LOCK_FILE",
    "STALE_OUTPUTS",
    "OutputLockedError",
    "RunOutput",
    "contact_fields",
    "locked_folder",
]
