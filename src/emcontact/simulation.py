"""The step loop: from a Model and a Scheme to a time history and field files.

``run`` reads like the algorithm: initial state and diagnostics, then for every step the
Newton solve (with bounded step halving on failure), diagnostics, history row, field output.
An unconverged or non-finite step is never accepted.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import signal
import threading
import time as _time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from emcontact._typing import FloatArray
from emcontact.assembly.internal_force import ForceMode
from emcontact.assembly.system import InternalForceAssembler
from emcontact.diagnostics.conserved import Conserved, momenta
from emcontact.errors import ConvergenceError, EmcontactError
from emcontact.integrators.base import Scheme, State
from emcontact.integrators.step_control import AdaptiveStepping, StepControl
from emcontact.integrators.stepper import Stepper
from emcontact.io.checkpoint import Checkpoint, CheckpointError, RunPosition, write_checkpoint
from emcontact.model import Model
from emcontact.output import RunOutput
from emcontact.solvers.linear import SparseDirectSolver, make_linear_solver
from emcontact.solvers.newton import NewtonOptions, StepFailedError, StepReport
from emcontact.solvers.threads import single_threaded_openblas

logger = logging.getLogger(__name__)


def _report_cut(t: float, dt: float, exc: StepFailedError) -> None:
    """Say on the log that the step from t with dt is halved, and why."""
    logger.warning("step from t = %.6g with dt = %.3e cut in half: %s", t, dt, exc.reason)


@dataclass(frozen=True, slots=True)
class RunSettings:
    """How to run a model.

    Attributes:
        time_step: Nominal step dt (> 0).
        end_time: Final time (>= 0); the last step is shortened to land on it.
        output_every: Steps between field outputs (0: only the first and the last).
        newton: Newton stopping rule and step-cut bound.
        linear_solver: Linear solver backend name (``auto``, ``pardiso``, ``superlu``).
        factor_precision: Precision of its factors (``auto``, ``double``, ``single``; see
            :class:`~emcontact.solvers.linear.FactorPrecision`).
        reproducible: PARDISO in its bit-for-bit reproducibility mode (slower solves).
        contact_tolerance: Relative gap tolerance of the KKT check (times the model size).
        max_active_set_iterations: Newton solves allowed to settle the active set per step.
        segmentation_times: Times at which the 3D mortar segmentation is written (at the first
            accepted step that reaches each).
        adaptive: Adaptive step control (None: fixed steps of ``time_step``, a failed step
            halved at most ``newton.max_step_cuts`` times).
    """

    time_step: float
    end_time: float
    output_every: int = 10
    newton: NewtonOptions = field(default_factory=NewtonOptions)
    linear_solver: str = "auto"
    contact_tolerance: float = 1e-10
    max_active_set_iterations: int = 25
    segmentation_times: tuple[float, ...] = ()
    adaptive: AdaptiveStepping | None = None
    factor_precision: str = "auto"
    reproducible: bool = False


@dataclass(frozen=True)
class Progress:
    """Progress of a run, passed to the ``progress`` callback after every accepted step."""

    step: int
    time: float
    end_time: float
    newton_iterations: int
    energy_drift: float
    elapsed: float


@dataclass(frozen=True)
class Results:
    """Outcome of a run.

    Attributes:
        history: Column name -> values per accepted step (row 0 is the initial state).
        final_state: The last accepted state.
        completed: Whether end_time was reached.
        message: Why the run stopped early (empty when completed).
        output_dir: Where the files went (None without outputs).
        interrupted: Whether a signal (Ctrl-C, SIGTERM) stopped the run.
    """

    history: dict[str, FloatArray]
    final_state: State
    completed: bool
    message: str
    output_dir: Path | None
    interrupted: bool = False


def conserved_quantities(
    model: Model, assembler: InternalForceAssembler, state: State
) -> Conserved:
    """Energies and momenta of a state, with the model's mass matrix."""
    T, L, J = momenta(model.mass, state.q, state.v, model.dim)
    V = assembler.strain_energy(state.q - model.reference.ravel())
    return Conserved(T, V, L, J)


def initial_state(model: Model, scheme: Scheme, stepper: Stepper) -> State:
    """State at t = 0; the Newmark family also gets a_0 (and lambda_0) from the equations."""
    m = model.n_constraint_rows
    lam0 = np.zeros(m)
    s0 = State(0, 0.0, model.q0.copy(), model.v0.copy(), lam0)
    if not scheme.needs_acceleration:
        return s0
    u0 = model.q0 - model.reference.ravel()
    f_int, _, bad = stepper.assembler.assemble(ForceMode.ENDPOINT, u0, u0, False)
    if bad is not None:
        raise EmcontactError(f"inverted element in body {bad.body!r}, cell {bad.cell} at t = 0")
    rhs = model.external_force(0.0) - f_int
    if m:
        G = sp.vstack([c.jacobian(model.q0, 0.0) for c in model.constraints], format="csr")
        A = sp.bmat([[model.mass, -G.T], [G, None]], format="csc")
        x = spla.spsolve(A, np.concatenate([rhs, np.zeros(m)]))
        a0, lam0 = x[: model.n_dofs], x[model.n_dofs :]
    else:
        a0 = spla.spsolve(model.mass.tocsc(), rhs)
    s0 = State(0, 0.0, s0.q, s0.v, lam0, np.asarray(a0))
    r0 = stepper.force_term(s0, s0.q, lam0, 0.0)
    return State(0, 0.0, s0.q, s0.v, lam0, s0.a, r0)


def _row(
    model: Model,
    state: State,
    c: Conserved,
    dt: float,
    work: float,
    rep: StepReport | None,
    cuts: int,
    initial_gap: float = float("nan"),
) -> dict[str, float]:
    row: dict[str, float] = {
        "step": state.step,
        "time": state.t,
        "time_step": dt,
        "kinetic_energy": c.kinetic_energy,
        "strain_energy": c.strain_energy,
        "total_energy": c.total_energy,
        "external_work": work,
    }
    for i, ax in enumerate("xyz"[: model.dim]):
        row[f"linear_momentum_{ax}"] = float(c.linear_momentum[i])
    if model.dim == 2:
        row["angular_momentum_z"] = float(c.angular_momentum[0])
    else:
        for i, ax in enumerate("xyz"):
            row[f"angular_momentum_{ax}"] = float(c.angular_momentum[i])
    row["newton_iterations"] = rep.iterations if rep else 0
    row["residual_norm"] = rep.residual_norm if rep else 0.0
    row["step_cuts"] = cuts
    if model.contacts:
        row["active_contacts"] = rep.active_contacts if rep else 0
        row["active_set_iterations"] = rep.active_set_iterations if rep else 0
        row["min_gap"] = rep.min_gap if rep else initial_gap
        row["impact_energy_loss"] = rep.impact_energy_loss if rep else 0.0
        row["impact_energy_restored"] = rep.impact_energy_restored if rep else 0.0
    return row


def _advance(
    stepper: Stepper, state: State, dt: float, max_cuts: int, level: int = 0
) -> Iterator[tuple[State, StepReport, float, int]]:
    """Advance by dt, halving (recursively, at most ``max_cuts`` levels) on failure.

    Yields every accepted piece as soon as it is accepted, so that a later failure keeps it.
    """
    try:
        new, rep = stepper.step(state, dt)
    except StepFailedError as exc:
        if level >= max_cuts:
            raise ConvergenceError(
                f"step from t = {state.t:.6g} failed after {level} step cuts "
                f"(dt = {dt:.3e}): {exc.reason}"
            ) from exc
        _report_cut(state.t, dt, exc)
        last = state
        for piece in _advance(stepper, state, 0.5 * dt, max_cuts, level + 1):
            last = piece[0]
            yield piece
        yield from _advance(stepper, last, 0.5 * dt, max_cuts, level + 1)
        return
    yield new, rep, dt, level


@contextlib.contextmanager
def _stop_requests(enabled: bool) -> Iterator[Callable[[], bool]]:
    """While active, SIGINT (Ctrl-C) and SIGTERM ask the loop to stop after the current step.

    A second signal raises KeyboardInterrupt at once. Handlers are installed only in the main
    thread and only when ``enabled``; otherwise nothing is ever requested.
    """
    if not enabled or threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return
    hit = [False]

    def handler(signum: int, frame: object) -> None:
        if hit[0]:
            raise KeyboardInterrupt
        hit[0] = True

    old = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield lambda: hit[0]
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


def _factor_values(solver: SparseDirectSolver, stepper: Stepper) -> FloatArray | None:
    """Values of the solver's factored matrix when the next step may reuse its factors."""
    A = solver.factored_matrix
    if stepper.reusable_factorisation is None or A is None:
        return None
    analysed = solver.analysed_matrix
    assert analysed is not None and analysed.nnz == A.nnz  # factor() analyses new patterns
    return np.asarray(A.data)


def run(
    model: Model,
    scheme: Scheme,
    settings: RunSettings,
    output: RunOutput | None = None,
    progress: Callable[[Progress], None] | None = None,
    *,
    checkpoint_every: int = 0,
    resume_from: Checkpoint | None = None,
    scenario_sha256: str = "",
    catch_interrupt: bool = False,
) -> Results:
    """Integrate ``model`` from t = 0 (or from a checkpoint) to ``settings.end_time``.

    Args:
        model: The assembled model.
        scheme: Time-integration scheme.
        settings: Step size (and adaptive control), end time, output cadence, Newton options,
            linear solver.
        output: Where to write history, fields and plots (None: in memory only).
        progress: Called after every accepted step.
        checkpoint_every: Write a checkpoint (``output.directory/checkpoint``) every this many
            steps (nominal steps with fixed stepping, accepted steps with adaptive stepping);
            0: only when the run is stopped by a signal. Needs ``output``.
        resume_from: Continue from this checkpoint instead of starting at t = 0; ``output``
            must be the folder it belongs to. The rows after the checkpoint come out as in an
            uninterrupted run, bit for bit.
        scenario_sha256: Digest of the run's ``scenario.toml``, stored in checkpoints.
        catch_interrupt: Let SIGINT / SIGTERM stop the run cleanly after the current step
            (outputs flushed, a checkpoint written); a second signal interrupts at once.

    The time loop and the final outputs run with OpenBLAS on one thread
    (:func:`emcontact.solvers.threads.single_threaded_openblas`); the previous thread counts are
    restored on return.

    Returns:
        The :class:`Results`. A failure mid-run (a step that fails down to the smallest step)
        ends the run with ``completed = False`` and the reason in ``message``; everything up to
        the last accepted step is kept (and written).
    """
    if (checkpoint_every or resume_from is not None) and output is None:
        raise ValueError("checkpoints need an output folder")
    # Newton checks its own residual, so the solver's residual check is not repeated here
    solver = make_linear_solver(
        settings.linear_solver,
        size_hint=model.n_dofs + model.n_constraint_rows,
        residual_tol=None,
        precision=settings.factor_precision,
        reproducible=settings.reproducible,
    )
    stepper = Stepper(
        model, scheme, solver, settings.newton,
        contact_tolerance=settings.contact_tolerance,
        max_active_set_iterations=settings.max_active_set_iterations,
        mass_solver=make_linear_solver(
            settings.linear_solver,
            size_hint=model.n_dofs + model.n_constraint_rows,
            residual_tol=None,
            reproducible=settings.reproducible,
        ),
    )  # fmt: skip
    asm = stepper.assembler
    dt, end, rule = settings.time_step, settings.end_time, settings.adaptive
    fingerprint = model_fingerprint(model) if output is not None else ""

    if resume_from is None:
        state = initial_state(model, scheme, stepper)
        c0 = conserved_quantities(model, asm, state)
        gap0 = float("nan")
        if model.contacts:
            for blk in model.contacts:
                blk.constraint.begin_step(state.q, state.q)
            g = stepper.contact_gaps(state.q)
            gap0 = float(np.nanmin(g)) if np.any(np.isfinite(g)) else float("nan")
        rows = [_row(model, state, c0, 0.0, 0.0, None, 0, gap0)]
        if output is not None:
            output.start(model, asm, state, rows[0])
        position = RunPosition(
            0,
            0.0,
            StepControl(dt) if rule is not None else None,
            tuple(sorted(settings.segmentation_times)) if output is not None else (),
        )
    else:
        assert output is not None
        state, position = resume_from.state, resume_from.position
        _check_resumable(model, resume_from, rule, fingerprint, dt, end)
        for blk, memory in zip(model.contacts, resume_from.contact_memory, strict=True):
            blk.constraint.restore_step_memory(memory)
        if resume_from.solver_analysis is not None:  # the solver state of the original run
            solver.analyse(resume_from.solver_analysis)
            if resume_from.reuse_factorisation is not None:
                assert resume_from.solver_factor is not None
                A = resume_from.solver_analysis
                solver.factor(
                    sp.csr_matrix((resume_from.solver_factor, A.indices, A.indptr), shape=A.shape)
                )
                stepper.restore_reusable_factorisation(
                    resume_from.reuse_factorisation, resume_from.reuse_rows
                )
        rows = output.resume(model, resume_from)
    k, work, control = position.nominal_steps, position.work, position.control
    pending = list(position.pending_segmentation)
    e_start = float(rows[0]["total_energy"])
    e0 = abs(e_start) or 1.0

    def segmentation_due(s: State) -> None:
        while pending and output is not None and s.t >= pending[0] - 1e-9 * dt:
            output.write_segmentation(model, s, pending.pop(0))

    def accept(new: State, rep: StepReport, h: float, cuts: int, nominal: int) -> None:
        nonlocal state, work
        state = new
        work += rep.work
        c = conserved_quantities(model, asm, state)
        row = _row(model, state, c, h, work, rep, cuts)
        rows.append(row)
        if output is not None:
            output.step(model, asm, state, row, nominal, settings.output_every)
            segmentation_due(state)
        if progress is not None:
            drift = (c.total_energy - work - e_start) / e0
            progress(
                Progress(state.step, state.t, end, rep.iterations, drift,
                         _time.perf_counter() - t_start)
            )  # fmt: skip

    def save_checkpoint() -> None:
        assert output is not None
        output.sync()  # the rows the checkpoint counts are on disk before it is committed
        write_checkpoint(
            output.directory,
            Checkpoint(
                state,
                RunPosition(k, work, control, tuple(pending)),
                tuple(blk.constraint.step_memory() for blk in model.contacts),
                output.memory(),
                len(rows),
                scenario_sha256,
                checkpoint_every,
                solver.analysed_matrix,
                fingerprint,
                reuse_factorisation=stepper.reusable_factorisation,
                reuse_rows=stepper.reusable_rows,
                solver_factor=_factor_values(solver, stepper),
            ),
        )

    if resume_from is None:
        segmentation_due(state)
    n_steps = int(np.ceil(end / dt - 1e-9)) if end > 0 else 0
    t_start = _time.perf_counter()
    message = ""
    completed = True
    interrupted = False
    with _stop_requests(catch_interrupt) as stop_requested, single_threaded_openblas():
        try:
            while True:
                if rule is None:  # fixed steps, cut steps land back on the nominal times
                    if k >= n_steps:
                        break
                    t_target = min((k + 1) * dt, end)
                    pieces = _advance(
                        stepper, state, t_target - state.t, settings.newton.max_step_cuts
                    )
                    for new, rep, h, cuts in pieces:
                        at_target = abs(new.t - t_target) <= 1e-9 * dt
                        accept(new, rep, h, cuts, k + 1 if at_target else -1)
                else:
                    assert control is not None
                    if end - state.t <= 1e-12 * max(abs(end), rule.min_step):
                        break
                    h = control.next_step(state.t, end, rule)
                    try:
                        new, rep = stepper.step(state, h)
                    except StepFailedError as exc:
                        smaller = control.failed(h, rule)
                        if smaller is None:
                            raise ConvergenceError(
                                f"step from t = {state.t:.6g} failed with dt = {h:.3e}; half of "
                                f"it is below min_time_step = {rule.min_step:.3e}: {exc.reason}"
                            ) from exc
                        _report_cut(state.t, h, exc)
                        control = smaller
                        continue
                    accept(new, rep, h, control.cuts, k + 1)
                    control = control.accepted(rule)
                k += 1
                if checkpoint_every and k % checkpoint_every == 0:
                    save_checkpoint()
                if stop_requested():
                    completed, interrupted = False, True
                    message = f"interrupted at t = {state.t:.6g} (step {state.step})"
                    if output is not None:
                        save_checkpoint()
                    break
        except (ConvergenceError, EmcontactError) as exc:
            completed = False
            message = str(exc)
        # still inside the signal guard: a first Ctrl-C now lets the plots and status finish
        history = {name: np.array([r[name] for r in rows], dtype=np.float64) for name in rows[0]}
        if output is not None:
            output.finish(model, asm, state, history, completed, message, interrupted)
    return Results(
        history, state, completed, message, output.directory if output else None, interrupted
    )


def model_fingerprint(model: Model) -> str:
    """SHA-256 of what a model is made of: reference coordinates, cells, sizes, mass matrix.

    A resumed run rebuilds the model from ``scenario.toml``; a mesh file changed since the
    checkpoint gives another fingerprint, and the resume is refused.
    """
    h = hashlib.sha256()
    sizes = (model.dim, model.n_dofs, model.n_constraint_rows, model.n_contact_rows)
    h.update(np.array(sizes, dtype=np.int64).tobytes())
    h.update(np.ascontiguousarray(model.reference, dtype=np.float64).tobytes())
    for b in model.bodies:
        h.update(np.ascontiguousarray(b.cells, dtype=np.int64).tobytes())
    h.update(np.ascontiguousarray(model.mass.tocsr().data, dtype=np.float64).tobytes())
    return h.hexdigest()


def _check_resumable(
    model: Model,
    ck: Checkpoint,
    rule: AdaptiveStepping | None,
    fingerprint: str,
    dt: float,
    end: float,
) -> None:
    """The checkpoint belongs to the model rebuilt from the run's scenario, and is consistent."""
    if ck.model_sha256 != fingerprint:
        raise CheckpointError(
            "the model built from scenario.toml differs from the checkpoint's "
            "(a mesh file changed since the checkpoint was written?)"
        )
    s = ck.state
    n, m, n_c = model.n_dofs, model.n_constraint_rows, model.n_contact_rows
    sizes = {
        "q": (s.q, n),
        "v": (s.v, n),
        "lam": (s.lam, m),
        "a": (s.a, n),
        "r": (s.r, n),
        "v_mean": (s.v_mean, n),
        "contact_lam": (s.contact_lam, n_c),
        "contact_active": (s.contact_active, n_c),
    }
    for name, (value, size) in sizes.items():
        empty_r = name == "r" and value is not None and value.shape == (0,)  # Newmark: unused
        if value is not None and value.shape != (size,) and not empty_r:
            raise CheckpointError(
                f"checkpoint array {name} has shape {value.shape}, the model needs ({size},)"
            )
    if len(ck.contact_memory) != len(model.contacts):
        raise CheckpointError(
            f"checkpoint has {len(ck.contact_memory)} contact blocks, the model "
            f"{len(model.contacts)}"
        )
    if (ck.position.control is None) != (rule is None):
        raise CheckpointError("checkpoint and scenario disagree on adaptive stepping")
    k = ck.position.nominal_steps
    if rule is None and not abs(s.t - min(k * dt, end)) <= 1e-9 * dt:
        raise CheckpointError(
            f"checkpoint time {s.t!r} is not the end of nominal step {k} (time_step {dt!r})"
        )
    if not s.t <= end * (1.0 + 1e-12) + 1e-300:
        raise CheckpointError(f"checkpoint time {s.t!r} lies after end_time {end!r}")


__all__ = ["Progress", "Results", "RunSettings", "conserved_quantities", "initial_state", "run"]
