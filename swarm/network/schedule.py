"""The switching signal sigma(t) of section 2.1, on the simulation step grid.

A schedule is a sorted list of ``(step, graph_index)`` switches, the first at step 0. Graph
``graph_index`` (0-based into the scenario's graph set) is active for steps
``[step, next_step)``. Switch times are given in seconds and rounded to the step grid of ``h``.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass


class ScheduleError(ValueError):
    """A switching schedule that cannot be built."""


@dataclass(frozen=True)
class Schedule:
    """Piecewise-constant graph index on the step grid."""

    switches: tuple[tuple[int, int], ...]

    def __post_init__(self) -> None:
        if not self.switches or self.switches[0][0] != 0:
            raise ScheduleError("the schedule must start with a graph at t = 0")
        steps = [s for s, _ in self.switches]
        if any(b <= a for a, b in zip(steps, steps[1:], strict=False)):
            raise ScheduleError(f"switch steps must increase strictly, got {steps}")
        object.__setattr__(self, "_steps", steps)

    def graph_at(self, k: int) -> int:
        """sigma at step ``k``: the index of the graph active for that step."""
        pos = bisect.bisect_right(self._steps, k) - 1  # type: ignore[attr-defined]
        return self.switches[pos][1]

    def switch_steps(self, n_steps: int) -> list[int]:
        """The steps ``0 < k < n_steps`` at which the graph changes."""
        out = []
        prev = self.switches[0][1]
        for step, g in self.switches[1:]:
            if step >= n_steps:
                break
            if g != prev:
                out.append(step)
            prev = g
        return out

    def segments(self, n_steps: int) -> list[tuple[int, int, int]]:
        """``[(start, stop, graph_index)]`` covering ``[0, n_steps)`` with no repeated graph."""
        cuts = [0, *self.switch_steps(n_steps), n_steps]
        return [(a, b, self.graph_at(a)) for a, b in zip(cuts, cuts[1:], strict=False) if b > a]


def to_step(t: float, h: float, what: str) -> int:
    """Round a time to the step grid; it must lie on the grid to within 1e-6 of a step."""
    k = round(t / h)
    if abs(k * h - t) > 1e-6 * h + 1e-12:
        raise ScheduleError(f"{what} = {t} s is not a multiple of the step h = {h} s")
    return int(k)


def periodic(period: float, order: list[int], h: float, duration: float) -> Schedule:
    """Cycle through ``order`` (graph indices), dwelling ``period`` seconds on each."""
    if period <= 0:
        raise ScheduleError(f"schedule.period must be > 0, got {period}")
    if not order:
        raise ScheduleError("schedule.order must name at least one graph")
    k_period = to_step(period, h, "schedule.period")
    n = max(1, int(round(duration / h)))
    switches = []
    for n_switch, step in enumerate(range(0, n, k_period)):
        switches.append((step, order[n_switch % len(order)]))
    return Schedule(tuple(switches))


def explicit(times: list[tuple[float, int]], h: float) -> Schedule:
    """Switch to graph ``g`` at each ``(t, g)``; the first time must be 0."""
    switches = tuple((to_step(t, h, f"schedule.times[{n}]"), g) for n, (t, g) in enumerate(times))
    return Schedule(switches)
