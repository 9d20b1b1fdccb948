"""Newton options and per-step reports."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class NewtonOptions:
    """Newton stopping rule.

    A step has converged when, at the same iterate,

    * ||R|| <= residual_tolerance * F_ref, with F_ref the largest norm among the terms that
      balance in R (inertia, internal, external and constraint forces), and
    * |Phi_r| <= increment_tolerance * L for every enforced nodal row and
      |Phi_A| <= increment_tolerance * L * w_A for every active contact row (its weight w_A:
      D_A for mortar, |a| for NTS, since those Phi are weighted gaps), and the last increment
      ||dq|| <= increment_tolerance * L, with L the diagonal of the model's reference bounding
      box. The increment test also passes for the predictor itself when ||R|| is at rounding
      level there.

    The residual test passes too when ||R|| is below the rounding error of its own evaluation
    (about 100 eps times the size of the terms that cancel in it), or when ||R|| has stopped
    decreasing (less than a factor 2 over the last iteration) while the last two increments were
    already below the increment tolerance and ||R|| is within 1e3 of that bound: positions carry
    a rounding error eps |x|, so a body that has travelled far cannot reduce R below
    eps |x| E h, and further iterations would only repeat the same iterate.

    Attributes:
        residual_tolerance: Relative force tolerance.
        increment_tolerance: Relative position tolerance.
        max_iterations: Newton iterations before the step counts as failed.
        max_step_cuts: How many times a failed step is retried with half the step.
        reuse_factorisation: Let a dynamic step without bilateral constraint rows solve with
            the last factorisation of the Newton matrix (made at an earlier iterate, possibly
            of an earlier step) while the residual (R and the scaled gaps of the active
            contact rows) falls by at least :data:`REUSE_CONTRACTION` per iteration
            (:data:`REUSE_CONTRACTION_ROWS` with contact rows), and factorise afresh otherwise.
            Contact rows that differ from those of the held matrix are solved for with a
            bordered system (:mod:`emcontact.solvers.bordered`). Such a step converges
            linearly, so its tolerances (force, increment and gaps) are tightened by
            :data:`REUSE_TIGHTENING`: it ends at the rounding level, as the quadratic iteration
            does, and the balances stay exact.
    """

    residual_tolerance: float = 1e-10
    increment_tolerance: float = 1e-10
    max_iterations: int = 30
    max_step_cuts: int = 4
    reuse_factorisation: bool = True


REUSE_CONTRACTION: float = 0.1
"""A reused factorisation is kept while each iteration reduces ||R|| at least this much."""

REUSE_CONTRACTION_ROWS: float = 0.3
"""The same bound for Newton matrices with contact rows. Their fresh factorisation costs far more
than one iteration with a held one (a new analysis, since the rows and pairs change, and the
pairs' second derivatives): measured on the ``tori`` contact window, about 0.9 s against 50 ms,
so that a slower linear iteration still pays. With 0.1 the window took 35-38 s, with 0.3 31 s."""

REUSE_TIGHTENING: float = 1e-5
"""Factor on both tolerances for a step that solved with a reused factorisation: the linear
iteration stops at about the accuracy the quadratic one reaches in its last iteration (measured
on ``rings``: energy drift 3.6e-13 with it, 6e-10 without it)."""


@dataclass(frozen=True, slots=True)
class StepReport:
    """What one accepted step did.

    Attributes:
        iterations: Newton iterations (linear solves).
        residual_norm: ||R|| at the accepted iterate (force units).
        residual_reference: F_ref used in the stopping rule.
        constraint_norm: ||Phi|| at the accepted iterate.
        work: Work of loads and constraint forces over the step, (f_ext + F^T lambda) . dq
            (contact forces excluded: their work is the impact loss).
        active_contacts: Active contact rows at t_{n+1}.
        active_set_iterations: Newton solves needed to settle the active set.
        min_gap: Smallest physical gap over the contact rows at t_{n+1} (NaN without contact).
        impact_energy_loss: sum_A lambda_A Phi_A(q_n) over the active rows: the energy the
            plain step loses (before any energy-consistent correction).
        impact_energy_restored: Kinetic energy given back by the energy-consistent update.
    """

    iterations: int
    residual_norm: float
    residual_reference: float
    constraint_norm: float
    work: float
    active_contacts: int = 0
    active_set_iterations: int = 0
    min_gap: float = float("nan")
    impact_energy_loss: float = 0.0
    impact_energy_restored: float = 0.0


class StepFailedError(Exception):
    """A step did not converge (internal: triggers a step cut).

    Attributes:
        reason: What went wrong.
        after_reuse: The failed iteration had solved with a reused factorisation (the step
            then tries once more with new factorisations).
        iterations: Linear solves the failed iteration made.
    """

    def __init__(self, reason: str) -> None:
        self.reason = reason
        self.after_reuse = False
        self.iterations = 0
        super().__init__(reason)


__all__ = [
    "REUSE_CONTRACTION",
    "REUSE_CONTRACTION_ROWS",
    "REUSE_TIGHTENING",
    "NewtonOptions",
    "StepFailedError",
    "StepReport",
]
