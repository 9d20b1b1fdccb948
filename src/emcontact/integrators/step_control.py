"""Adaptive step-size control: halve on failure, grow back after a run of accepted steps.

The rule is deliberately simple and deterministic, so that a resumed run takes the same steps
as an uninterrupted one: a failed step (Newton divergence, a non-finite state, an inverted
element, an active set that does not settle) is retried with h / 2, and the run stops once
h / 2 would fall below ``min_step``; after ``grow_after`` accepted steps in a row, the next
step is ``min(growth * h, max_step)``. The last step is shortened to land on the end time, and
a step that would leave a remainder shorter than ``min_step`` is stretched (or split in two
equal halves) so that no sliver is left.

Every accepted step is a complete step of the scheme, so the conservation properties of the
scheme hold for each of them whatever its size.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class AdaptiveStepping:
    """Bounds and rates of the adaptive control.

    Attributes:
        min_step: Smallest step, > 0.
        max_step: Largest step, >= min_step.
        growth: Factor of each increase, > 1.
        grow_after: Accepted steps in a row before an increase, >= 1.
    """

    min_step: float
    max_step: float
    growth: float = 1.5
    grow_after: int = 4

    def __post_init__(self) -> None:
        if not (0.0 < self.min_step <= self.max_step):
            raise ValueError(
                f"adaptive stepping needs 0 < min_step <= max_step, got {self.min_step!r}, "
                f"{self.max_step!r}"
            )
        if not self.growth > 1.0 or self.grow_after < 1:
            raise ValueError(
                f"adaptive stepping needs growth > 1 and grow_after >= 1, got {self.growth!r}, "
                f"{self.grow_after!r}"
            )


@dataclass(frozen=True, slots=True)
class StepControl:
    """State of the control between steps (a value: every update returns a new one).

    Attributes:
        step: The step size to try next.
        successes: Accepted steps in a row since the last change of ``step``.
        cuts: Halvings since the last accepted step (reported in the history).
    """

    step: float
    successes: int = 0
    cuts: int = 0

    def next_step(self, t: float, end: float, rule: AdaptiveStepping) -> float:
        """The step to take from t: ``step``, shortened or stretched so as to land on ``end``."""
        remaining = end - t
        h = min(self.step, remaining)
        if 0.0 < remaining - h < rule.min_step:  # would leave a sliver behind
            h = remaining if remaining <= rule.max_step else 0.5 * remaining
        return h

    def accepted(self, rule: AdaptiveStepping) -> StepControl:
        """After an accepted step: count it, and grow the step after ``grow_after`` of them."""
        n = self.successes + 1
        if n >= rule.grow_after and self.step < rule.max_step:
            return StepControl(min(rule.growth * self.step, rule.max_step), 0, 0)
        return StepControl(self.step, n, 0)

    def failed(self, h: float, rule: AdaptiveStepping) -> StepControl | None:
        """After a failed step of size h: half of it, or None once that is below ``min_step``."""
        half = 0.5 * h
        if half < rule.min_step * (1.0 - 1e-12):
            return None
        return dataclasses.replace(self, step=half, successes=0, cuts=self.cuts + 1)


__all__ = ["AdaptiveStepping", "StepControl"]
