"""When the swarm is held and rewired: the event plan shared by every runner.

In lockstep, the orchestrator holds the swarm only at events. A topology switch at step ``k_s``
is announced while the swarm is held at ``hold = max(k_s - D, previous event)``, where ``D`` is
the largest delay (in steps) any link can impose: from ``hold`` on, each follower is subscribed
to its old **and** new neighbours (new subscriptions are declared before old ones are dropped),
so the samples a delayed link needs after the switch are already flowing; at ``k_s`` the old
ones are undeclared. A link that is new in the graph starts at ``hold`` (see
:class:`swarm.impairments.LinkBuffer`). With no delay, ``hold == k_s``.

Network changes at step ``c`` are applied while the swarm is held at ``c``. The in-process
reference runner follows the very same plan, so both produce the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

from swarm.impairments import NetworkChange
from swarm.scenario import Scenario


@dataclass(frozen=True)
class Rewire:
    """Graph ``graph`` is in force from ``step``; announced while held at ``hold``."""

    epoch: int
    hold: int
    step: int
    graph: int


@dataclass(frozen=True)
class Plan:
    rewires: tuple[Rewire, ...]
    changes: tuple[NetworkChange, ...]
    n_steps: int

    def hold_steps(self) -> list[int]:
        """Every step at which the swarm is held (sorted, without 0 and the end)."""
        steps = {r.hold for r in self.rewires[1:]} | {c.step for c in self.changes}
        return sorted(s for s in steps if 0 < s < self.n_steps)

    def rewires_held_at(self, hold: int) -> list[Rewire]:
        return [r for r in self.rewires if r.hold == hold]

    def changes_at(self, step: int) -> list[NetworkChange]:
        return [c for c in self.changes if c.step == step]


def plan(scenario: Scenario, lead: int | None = None) -> Plan:
    """The events of a run: the initial wiring (epoch 1, at step 0), every switch, every change.

    ``lead`` (steps) defaults to the largest delay of the scenario's network; a run whose
    impairments were changed live keeps the lead it started with, and a replay passes it here.
    """
    n = scenario.n_steps
    if lead is None:
        lead = scenario.network.max_delay_steps(scenario.h)
    segments = scenario.schedule.segments(n)
    rewires = [Rewire(1, 0, 0, segments[0][2])]
    for start, _, graph in segments[1:]:
        hold = max(start - lead, rewires[-1].step)
        rewires.append(Rewire(len(rewires) + 1, hold, start, graph))
    changes = tuple(c for c in scenario.network.changes if 0 < c.step < n)
    return Plan(tuple(rewires), changes, n)
