"""Checkpoints: the complete state of a run, written atomically, in files that are not code.

A checkpoint lives in ``<run folder>/checkpoint/`` as two files:

* ``state_<step>.npz``: the arrays (positions, velocities, multipliers, accelerations, the
  active set, the contact blocks' step memory, the matrix of the linear solver's current
  analysis, the 2D snapshot frames), read back with ``allow_pickle=False``;
* ``checkpoint.toml``: step, time, the loop position, the accumulated work, the step control,
  the field files written so far, the number of history rows, the SHA-256 of the npz file, of
  the model and of the run's ``scenario.toml``, and the text of that scenario itself.

Writing is write-then-rename: the npz goes to a temporary name and is renamed, then the TOML
(the commit point) likewise; older npz files are removed afterwards. A process killed at any
moment (SIGKILL included) leaves either the previous checkpoint or the new one, never a mix.
"""

from __future__ import annotations

import hashlib
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp
import tomli_w

from emcontact._typing import BoolArray, FloatArray
from emcontact.errors import CheckpointError
from emcontact.integrators.base import State
from emcontact.integrators.step_control import StepControl

CHECKPOINT_FORMAT = 1
"""Version of the checkpoint layout; a reader refuses other versions."""

CHECKPOINT_DIR = "checkpoint"
_TOML = "checkpoint.toml"
_STATE_FIELDS = ("q", "v", "lam", "a", "r", "contact_lam", "contact_active", "v_mean")


@dataclass(frozen=True)
class RunPosition:
    """Where the step loop stands after an accepted step.

    Attributes:
        nominal_steps: Nominal steps completed (fixed stepping: the loop index).
        work: External and constraint work accumulated since t = 0.
        control: The adaptive step control (None with fixed steps).
        pending_segmentation: Segmentation output times not reached yet.
    """

    nominal_steps: int
    work: float
    control: StepControl | None
    pending_segmentation: tuple[float, ...]


@dataclass(frozen=True)
class OutputMemory:
    """What the output writer has written so far.

    Attributes:
        last_field_step: Nominal step of the last field file.
        field_entries: ``(time, file name)`` of every field file in ``fields.pvd``.
        frames: ``(time, positions (n_nodes, 2))`` kept for the 2D snapshot figure.
    """

    last_field_step: int
    field_entries: tuple[tuple[float, str], ...]
    frames: tuple[tuple[float, FloatArray], ...]


@dataclass(frozen=True)
class Checkpoint:
    """A complete run state.

    Attributes:
        state: The last accepted state.
        position: The loop position.
        contact_memory: Per contact block, the arrays that carry over between steps.
        output: The output writer's memory (None for a run without outputs).
        history_rows: Rows of ``history.csv`` (initial row included) that belong to the state.
        scenario_sha256: Digest of the run's ``scenario.toml``.
        checkpoint_every: The run's checkpoint cadence (a resumed run keeps it).
        solver_analysis: The matrix of the linear solver's current analysis (PARDISO's
            matching and scaling depend on its values; the resumed solver analyses it again).
        model_sha256: Fingerprint of the model (reference mesh, cells, mass): a resume whose
            rebuilt model differs (a mesh file changed) is refused.
        reuse_factorisation: (c_M, w, s) of the Newton matrix whose factorisation the next
            step may start from, s the scale of its contact rows, which are the state's active
            ones (None: it starts with a new one). Files written before s was kept hold
            (c_M, w) of matrices without rows (s = 1).
        reuse_rows: The contact rows of that matrix (None: none, as in files written before
            they were kept). *Shape:* ``(n_contact_rows,)``.
        solver_factor: Values of the matrix of that factorisation, on the pattern of
            ``solver_analysis`` (the resumed solver factorises it again).
        scenario_text: The run's ``scenario.toml`` (read back from the checkpoint; empty when
            the run folder had none when the checkpoint was written).
    """

    state: State
    position: RunPosition
    contact_memory: tuple[dict[str, np.ndarray], ...]
    output: OutputMemory | None
    history_rows: int
    scenario_sha256: str
    checkpoint_every: int = 0
    solver_analysis: sp.csr_matrix | None = None
    model_sha256: str = ""
    scenario_text: str = ""
    reuse_factorisation: tuple[float, ...] | None = None
    solver_factor: FloatArray | None = None
    reuse_rows: BoolArray | None = None


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _sync_folder(folder: Path) -> None:
    """Flush a folder to disk, so that the renames in it survive a power loss (POSIX)."""
    if os.name != "posix":
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    _sync_folder(path.parent)


def write_checkpoint(run_dir: Path, ck: Checkpoint) -> Path:
    """Write ``ck`` into ``run_dir/checkpoint`` atomically; returns the TOML path."""
    folder = Path(run_dir) / CHECKPOINT_DIR
    folder.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, np.ndarray] = {}
    for name in _STATE_FIELDS:
        value = getattr(ck.state, name)
        if value is not None:
            arrays[f"state.{name}"] = np.asarray(value)
    for k, memory in enumerate(ck.contact_memory):
        for name, value in memory.items():
            arrays[f"contact{k}.{name}"] = np.asarray(value)
    if ck.solver_analysis is not None:
        A = ck.solver_analysis
        arrays["solver.data"] = A.data
        arrays["solver.indices"] = A.indices
        arrays["solver.indptr"] = A.indptr
        arrays["solver.shape"] = np.array(A.shape, dtype=np.int64)
        if ck.reuse_factorisation is not None and ck.solver_factor is not None:
            if ck.solver_factor.shape != A.data.shape:
                raise ValueError("the factored matrix must have the pattern of the analysis")
            arrays["solver.factor_data"] = ck.solver_factor
            if ck.reuse_rows is not None:
                arrays["solver.reuse_rows"] = np.asarray(ck.reuse_rows, dtype=bool)
    if ck.output is not None and ck.output.frames:
        arrays["frames.t"] = np.array([t for t, _ in ck.output.frames])
        arrays["frames.x"] = np.stack([x for _, x in ck.output.frames])
    npz_name = f"state_{ck.state.step:08d}.npz"
    tmp = folder / f".{npz_name}.{os.getpid()}.tmp.npz"
    try:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)  # type: ignore[arg-type]
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, folder / npz_name)
    finally:
        tmp.unlink(missing_ok=True)
    _sync_folder(folder)
    p = ck.position
    meta: dict[str, Any] = {
        "format": CHECKPOINT_FORMAT,
        "arrays": npz_name,
        "arrays_sha256": file_sha256(folder / npz_name),
        "scenario_sha256": ck.scenario_sha256,
        "step": ck.state.step,
        "time": ck.state.t,
        "history_rows": ck.history_rows,
        "nominal_steps": p.nominal_steps,
        "work": p.work,
        "pending_segmentation": list(p.pending_segmentation),
        "contact_blocks": len(ck.contact_memory),
        "checkpoint_every": ck.checkpoint_every,
        "model_sha256": ck.model_sha256,
    }
    scenario_file = Path(run_dir) / "scenario.toml"
    if scenario_file.is_file():
        meta["scenario"] = scenario_file.read_text(encoding="utf-8")
    if ck.reuse_factorisation is not None and "solver.factor_data" in arrays:
        meta["reuse_factorisation"] = [float(x) for x in ck.reuse_factorisation]
    if p.control is not None:
        meta["control"] = {
            "step": p.control.step,
            "successes": p.control.successes,
            "cuts": p.control.cuts,
        }
    if ck.output is not None:
        meta["output"] = {
            "last_field_step": ck.output.last_field_step,
            "field_times": [t for t, _ in ck.output.field_entries],
            "field_files": [name for _, name in ck.output.field_entries],
        }
    toml_path = folder / _TOML
    _write_atomic(toml_path, tomli_w.dumps(meta).encode("utf-8"))
    for old in folder.glob("state_*.npz"):
        if old.name != npz_name:
            old.unlink(missing_ok=True)
    return toml_path


_MAX_CONTACT_BLOCKS = 256


def _check_meta(meta: dict[str, Any], path: Path) -> None:
    """Types and ranges of the metadata, so that a damaged file cannot pass as a checkpoint."""

    def integer(name: str, low: int, high: int | None = None) -> int:
        value = meta[name]
        if not isinstance(value, int) or isinstance(value, bool):
            raise CheckpointError(f"{path}: {name} must be an integer (got {value!r})")
        if value < low or (high is not None and value > high):
            raise CheckpointError(f"{path}: {name} = {value} is out of range")
        return value

    def real(name: str) -> float:
        value = meta[name]
        if not isinstance(value, int | float) or isinstance(value, bool):
            raise CheckpointError(f"{path}: {name} must be a number (got {value!r})")
        if not np.isfinite(value):
            raise CheckpointError(f"{path}: {name} must be finite (got {value!r})")
        return float(value)

    step = integer("step", 0)
    integer("history_rows", step + 1, step + 1)  # one row per accepted step, plus row 0
    integer("nominal_steps", 0, step)
    integer("contact_blocks", 0, _MAX_CONTACT_BLOCKS)
    integer("checkpoint_every", 0)
    if real("time") < 0.0:
        raise CheckpointError(f"{path}: time must be >= 0 (got {meta['time']!r})")
    real("work")
    if not all(isinstance(t, int | float) and np.isfinite(t) for t in meta["pending_segmentation"]):
        raise CheckpointError(f"{path}: pending_segmentation must be finite times")
    if "control" in meta:
        c = meta["control"]
        ok = (
            isinstance(c.get("step"), int | float)
            and np.isfinite(c["step"])
            and c["step"] > 0
            and all(isinstance(c.get(k), int) and c[k] >= 0 for k in ("successes", "cuts"))
        )
        if not ok:
            raise CheckpointError(f"{path}: damaged step control {c!r}")
    for name in ("arrays_sha256", "scenario_sha256", "model_sha256"):
        if not isinstance(meta[name], str):
            raise CheckpointError(f"{path}: {name} must be a string")
    if "reuse_factorisation" in meta:
        key = meta["reuse_factorisation"]
        ok = (
            isinstance(key, list)
            and len(key) in (2, 3)
            and all(isinstance(x, int | float) and not isinstance(x, bool) for x in key)
            and all(np.isfinite(x) for x in key)
        )
        if not ok:
            raise CheckpointError(f"{path}: damaged reuse_factorisation {key!r}")


def has_checkpoint(run_dir: Path) -> bool:
    """Whether ``run_dir`` holds a checkpoint."""
    return (Path(run_dir) / CHECKPOINT_DIR / _TOML).is_file()


def read_checkpoint(run_dir: Path) -> Checkpoint:
    """Read the checkpoint of ``run_dir``.

    Raises:
        CheckpointError: No checkpoint, an unknown format, a digest mismatch, missing arrays.
    """
    folder = Path(run_dir) / CHECKPOINT_DIR
    toml_path = folder / _TOML
    if not toml_path.is_file():
        raise CheckpointError(f"no checkpoint in {run_dir} (expected {toml_path})")
    try:
        meta = tomllib.loads(toml_path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise CheckpointError(f"{toml_path}: not a valid checkpoint file ({exc})") from None
    if meta.get("format") != CHECKPOINT_FORMAT or isinstance(meta.get("format"), bool):
        raise CheckpointError(
            f"{toml_path}: checkpoint format {meta.get('format')!r}, "
            f"this version reads {CHECKPOINT_FORMAT}"
        )
    try:
        npz_path = folder / str(meta["arrays"])
        if Path(str(meta["arrays"])).name != str(meta["arrays"]) or not npz_path.is_file():
            raise CheckpointError(f"{toml_path}: arrays file {meta['arrays']!r} is missing")
        if file_sha256(npz_path) != meta["arrays_sha256"]:
            raise CheckpointError(f"{npz_path}: contents do not match the checkpoint's digest")
        with np.load(npz_path, allow_pickle=False) as data:
            arrays = {name: np.array(data[name]) for name in data.files}
        state_kw: dict[str, Any] = {name: arrays.get(f"state.{name}") for name in _STATE_FIELDS}
        for name in ("q", "v", "lam"):
            if state_kw[name] is None:
                raise CheckpointError(f"{npz_path}: array state.{name} is missing")
        _check_meta(meta, toml_path)
        state = State(step=int(meta["step"]), t=float(meta["time"]), **state_kw)
        memory = []
        for k in range(int(meta["contact_blocks"])):
            prefix = f"contact{k}."
            memory.append({n[len(prefix) :]: v for n, v in arrays.items() if n.startswith(prefix)})
        control = None
        if "control" in meta:
            c = meta["control"]
            control = StepControl(float(c["step"]), int(c["successes"]), int(c["cuts"]))
        position = RunPosition(
            int(meta["nominal_steps"]),
            float(meta["work"]),
            control,
            tuple(float(t) for t in meta["pending_segmentation"]),
        )
        output = None
        if "output" in meta:
            o = meta["output"]
            frames: tuple[tuple[float, FloatArray], ...] = ()
            if "frames.t" in arrays:
                frames = tuple(zip(arrays["frames.t"].tolist(), arrays["frames.x"], strict=True))
            output = OutputMemory(
                int(o["last_field_step"]),
                tuple(zip(map(float, o["field_times"]), map(str, o["field_files"]), strict=True)),
                frames,
            )
        analysis = None
        if "solver.data" in arrays:
            analysis = sp.csr_matrix(
                (arrays["solver.data"], arrays["solver.indices"], arrays["solver.indptr"]),
                shape=tuple(int(n) for n in arrays["solver.shape"]),
            )
        reuse = None
        factor = None
        reuse_rows = None
        if "reuse_factorisation" in meta:
            if analysis is None or "solver.factor_data" not in arrays:
                raise ValueError("reuse_factorisation without the solver's matrices")
            factor = np.asarray(arrays["solver.factor_data"], dtype=np.float64)
            if factor.shape != analysis.data.shape or not np.all(np.isfinite(factor)):
                raise ValueError("solver.factor_data does not fit the analysed pattern")
            reuse = tuple(float(k) for k in meta["reuse_factorisation"])
            if "solver.reuse_rows" in arrays:
                reuse_rows = np.asarray(arrays["solver.reuse_rows"], dtype=bool)
                if reuse_rows.ndim != 1:
                    raise ValueError("solver.reuse_rows must be one-dimensional")
        return Checkpoint(
            state,
            position,
            tuple(memory),
            output,
            int(meta["history_rows"]),
            str(meta["scenario_sha256"]),
            int(meta["checkpoint_every"]),
            analysis,
            str(meta["model_sha256"]),
            str(meta.get("scenario", "")),
            reuse,
            factor,
            reuse_rows,
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"{toml_path}: damaged checkpoint ({exc!r})") from None


__all__ = [
    "CHECKPOINT_DIR",
    "CHECKPOINT_FORMAT",
    "Checkpoint",
    "CheckpointError",
    "OutputMemory",
    "RunPosition",
    "file_sha256",
    "has_checkpoint",
    "read_checkpoint",
    "write_checkpoint",
]
