"""Scalar time functions used for disturbances and the leader's inputs.

A :class:`Signal` is ``bias + sum_k amp_k * sin(omega_k * t + phase_k) + step(t)``, where
``step(t)`` is a piecewise-constant term given as ``(t_from, value)`` pairs. That covers the
paper's disturbances (sums of sinusoids, section 6) and simple leader manoeuvres (constant turn
rates, a turn switched on at some time).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Sine:
    """One term ``amp * sin(omega * t + phase)``."""

    amp: float
    omega: float
    phase: float = 0.0


@dataclass(frozen=True)
class Signal:
    """``bias + sum of sines + piecewise-constant steps``; evaluated with plain floats."""

    bias: float = 0.0
    sines: tuple[Sine, ...] = ()
    steps: tuple[tuple[float, float], ...] = ()

    def __call__(self, t: float) -> float:
        value = self.bias
        for s in self.sines:
            value += s.amp * math.sin(s.omega * t + s.phase)
        if self.steps:
            value += self._step_value(t)
        return value

    def _step_value(self, t: float) -> float:
        """The value of the newest step whose start time has passed (0 before the first)."""
        current = 0.0
        for t_from, step_value in self.steps:
            if t >= t_from:
                current = step_value
        return current

    def bound(self) -> float:
        """An upper bound of ``|signal(t)|`` over all t (the d̄ of Assumption 4)."""
        step_max = max((abs(v) for _, v in self.steps), default=0.0)
        return abs(self.bias) + sum(abs(s.amp) for s in self.sines) + step_max


ZERO = Signal()
