"""When the swarm is held and rewired: the event plan shared by every runner.

In lockstep, the orchestrator holds the swarm only at events. The graph may change at a
**breakpoint** ``s``: a switch of the schedule, a radio update (every ``update`` seconds, the
graph then follows the agents' positions, :mod:`swarm.network.radio`), or the start or end of a fault
(an agent out of the graph). A change at ``s`` is announced while the swarm is held at
``hold = max(s - D, previous breakpoint)``, where ``D`` is the largest delay (in steps) any
link can impose: from ``hold`` on, each follower is subscribed to its old **and** new
neighbours (new subscriptions are declared before old ones are dropped), so the samples a
delayed link needs after the switch are already flowing; at ``s`` the old ones are undeclared.
A link that is new in the graph starts at ``hold`` (see :class:`swarm.network.impairments.LinkBuffer`).
With no delay, ``hold == s``. A breakpoint at which the graph does not change costs a hold and
nothing else.

Faults (:mod:`swarm.scenario.faults`): the swarm is also held at every step where a fault begins or ends
(the orchestrator kills, freezes or brings back the agent there, :attr:`Held.faults`). A change
that brings an agent (back) in at ``s`` is announced at ``hold = s``: the agent sends nothing
before ``s``, so no link of it can start earlier. Faults added during the run
(:meth:`Planner.add_fault`, :meth:`Planner.end_fault`, and :meth:`Planner.keep_out` for a return
that cannot happen yet) re-plan the holds still to come, and a graph announced earlier for a later
step is announced again without the agents that are out then.

The hold steps are fixed in advance; what is decided at a hold may depend on the run: the
radio graph of the next breakpoint and the link quality of the samples sent from the hold on
are computed from the agents' consensus coordinates ``z`` at the hold. Network changes at step
``c`` are applied while the swarm is held at ``c``. The in-process reference runner calls the
same :class:`Planner` with the same ``z``, so both produce the same numbers.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace

from swarm.network import radio as radio_mod
from swarm.network.graphs import Graph
from swarm.network.impairments import NetworkChange
from swarm.scenario.faults import Fault, FaultEvent, check_added, events_at
from swarm.scenario.faults import breakpoints as fault_breakpoints
from swarm.scenario.model import Scenario, to_consensus


@dataclass(frozen=True)
class Rewire:
    """Graph ``graph`` (index ``sigma``) is in force from ``step``; announced while held at ``hold``.

    ``out`` are the agents out of the swarm from ``step`` (faults), whose edges ``graph`` lacks.
    """

    epoch: int
    hold: int
    step: int
    graph: Graph
    sigma: int
    out: frozenset[int] = frozenset()
    base: Graph | None = None  # the graph before the out agents were taken out of it

    def unreached(self) -> list[int]:
        """Present followers the leader cannot reach in this graph (Assumption 6 fails if any)."""
        return self.graph.unreached_present(self.out)


@dataclass
class Held:
    """What to do while the swarm is held at ``step``: the faults that begin or end there first,
    then impairment changes, then rewires."""

    step: int
    changes: list[NetworkChange] = field(default_factory=list)
    rewires: list[Rewire] = field(default_factory=list)
    faults: list[FaultEvent] = field(default_factory=list)
    network_update: bool = False  # every link's impairment is announced from ``step`` (a change, or the start)


def initial_z(scenario: Scenario) -> dict[int, tuple[float, ...]]:
    """Every agent's consensus coordinates at step 0, from the scenario's initial states."""
    return {a.id: to_consensus(a.plant.model, a.initial) for a in scenario.agents}


class Planner:
    """The run's events, decided hold by hold (see the module docstring).

    Call :meth:`start` once, then :meth:`at_hold` at every step of :meth:`hold_steps`, in order.
    ``graphs`` lists every graph used so far; ``sigma`` indexes it (the schedule's own graphs
    first, with their indices, then graphs made during the run).
    """

    def __init__(self, scenario: Scenario, lead: int | None = None) -> None:
        self.scenario = scenario
        self.n_steps = scenario.n_steps
        self.lead = scenario.max_delay_steps() if lead is None else lead
        self.radio = scenario.radio
        self.graphs: list[Graph] = list(scenario.graphs)
        self.rewires: list[Rewire] = []
        self._faults: list[Fault] = list(scenario.faults)
        self._up: frozenset[radio_mod.Pair] | None = None  # radio links up (hysteresis)
        self._base: Graph | None = None  # the last radio graph
        every = self.radio.update_steps(scenario.h) if self.radio else 0
        self._radio_steps = set(range(every, self.n_steps, every)) if every else set()
        self._hold_of: dict[int, list[int]] = {}  # hold step -> the breakpoints announced there
        self._plan_holds()

    # --- the fixed part ---------------------------------------------------------------------------

    def breakpoints(self) -> list[int]:
        """Every step ``0 < s < n`` at which the graph may change."""
        steps = set(self._radio_steps)
        if self.radio is None:
            steps |= set(self.scenario.schedule.switch_steps(self.n_steps))
        steps |= self._fault_steps()
        return sorted(s for s in steps if 0 < s < self.n_steps)

    def _fault_steps(self) -> set[int]:
        return fault_breakpoints(self._faults, self.n_steps)

    def _plan_holds(self, since: int = 0) -> None:
        """The hold of every breakpoint; those of holds before ``since`` (the past) are kept."""
        kept = {h: bs for h, bs in self._hold_of.items() if h < since}
        self._hold_of = kept
        done = {s for bs in kept.values() for s in bs}
        back = {f.end for f in self._faults if f.end is not None}  # an agent comes (back) in
        previous = 0
        for s in self.breakpoints():
            if s not in done:
                hold = s if s in back else max(s - self.lead, previous, since)
                self._hold_of.setdefault(hold, []).append(s)
            previous = s
        changes = {c.step for c in self.scenario.network.changes if 0 < c.step < self.n_steps}
        self._holds = sorted(set(self._hold_of) | changes | self._fault_steps())

    def hold_steps(self) -> list[int]:
        """Every step at which the swarm is held (sorted, without 0 and the end)."""
        return list(self._holds)

    def next_stop(self, k: int) -> int:
        """The first hold after step ``k``, or the end of the run."""
        pos = bisect.bisect_right(self._holds, k)
        return self._holds[pos] if pos < len(self._holds) else self.n_steps

    def static_changes_at(self, step: int) -> list[NetworkChange]:
        """The scenario's own impairment changes at ``step``."""
        return [c for c in self.scenario.network.changes if c.step == step]

    # --- deciding at holds ------------------------------------------------------------------------

    def out_at(self, k: int) -> frozenset[int]:
        """The agents out of the swarm at step ``k`` (faults)."""
        return frozenset(f.agent for f in self._faults if f.out_at(k))

    @property
    def faults(self) -> tuple[Fault, ...]:
        """Every fault of the run so far: the scenario's and those added during it."""
        return tuple(self._faults)

    def add_fault(self, fault: Fault, k: int) -> None:
        """A fault decided during the run while held at ``k`` (before :meth:`at_hold` of ``k``):
        it begins at ``fault.start >= k``; FaultError if the agent is out then already."""
        if fault.start < k:
            raise ValueError(f"agent {fault.agent}: a fault from step {fault.start} is in the past (held at {k})")
        check_added(self._faults, fault)
        self._faults.append(fault)
        self._plan_holds(since=k)

    def end_fault(self, agent: int, k: int) -> Fault | None:
        """Bring ``agent`` back at step ``k`` (held there, before :meth:`at_hold`): the fault that has
        it out then ends at ``k``; that fault as it is now, or None if the agent is not out."""
        return self._set_end(agent, k, k, lambda f: f.out_at(k) and f.start < k)

    def keep_out(self, agent: int, k: int) -> Fault | None:
        """The fault of ``agent`` that ends at ``k`` lasts on (to the end, until :meth:`end_fault`),
        decided before :meth:`at_hold` of ``k``; that fault as it is now, or None if none ends there."""
        return self._set_end(agent, None, k, lambda f: f.end == k)

    def _set_end(self, agent: int, end: int | None, k: int, which: Callable[[Fault], bool]) -> Fault | None:
        """The first fault of ``agent`` that ``which`` picks ends at ``end`` now, re-planned from ``k``."""
        for n, f in enumerate(self._faults):
            if f.agent == agent and which(f):
                self._faults[n] = replace(f, end=end)
                self._plan_holds(since=k)
                return self._faults[n]
        return None

    def start(self, z: Mapping[int, Sequence[float]] | None = None) -> Held:
        """The initial wiring (epoch 1, from step 0); ``z`` defaults to :func:`initial_z`."""
        held = Held(0, network_update=True)
        z = initial_z(self.scenario) if z is None else z
        first = self._rewire(0, 0, z, held)
        self.rewires.append(first)
        held.rewires.append(first)
        return held

    def at_hold(self, k: int, z: Mapping[int, Sequence[float]]) -> Held:
        """What to announce while held at ``k``, given every present agent's ``z_k``."""
        held = Held(k, faults=events_at(self._faults, k))
        self._again(k, held)
        for s in sorted(self._hold_of.get(k, [])):
            rewire = self._rewire(k, s, z, held)
            last = self.rewires[-1]
            if rewire.sigma != last.sigma or rewire.out != last.out:  # a graph of its own index, or new faults
                self.rewires.append(rewire)
                held.rewires.append(rewire)
        held.network_update = bool(held.changes or self.static_changes_at(k))
        return held

    def _again(self, k: int, held: Held) -> None:
        """Announce again, from ``k``, a graph announced earlier for a later step whose agents out
        have changed since (a fault added or ended during the run)."""
        latest = {r.step: r for r in self.rewires if r.step > k}  # the last one announced for each step
        for step, r in sorted(latest.items()):
            out = self.out_at(step)
            if out != r.out and r.base is not None:
                graph, sigma = self._indexed(r.base.without(out))
                again = Rewire(len(self.rewires) + 1, k, step, graph, sigma, out, r.base)
                self.rewires.append(again)
                held.rewires.append(again)

    def _rewire(self, hold: int, step: int, z: Mapping[int, Sequence[float]], held: Held) -> Rewire:
        out = self.out_at(step)
        if self.radio is not None:
            if step == 0 or step in self._radio_steps:
                self._radio_update(hold, {i: radio_mod.position(zi) for i, zi in z.items() if i not in out}, held)
            assert self._base is not None
            base, sigma = self._base, -1
        else:
            sigma = self.scenario.schedule.graph_at(step)
            base = self.scenario.graphs[sigma]
        graph = base.without(out)
        if out or sigma < 0:
            graph, sigma = self._indexed(graph)
        return Rewire(len(self.rewires) + 1, hold, step, graph, sigma, out, base)

    def _radio_update(self, hold: int, positions: Mapping[int, radio_mod.Position], held: Held) -> None:
        """The radio links from the positions at ``hold``, and their quality from ``hold`` on."""
        assert self.radio is not None
        self._up = radio_mod.links_up(self.radio, positions, self._up)
        self._base = radio_mod.graph_of(self._up, len(self.scenario.agents), "radio")
        net = self.scenario.network
        pairs = [(i, j) for i, j in self._up] + [(j, i) for i, j in self._up]
        base = {p: net.params_at(p[0], p[1], hold) for p in pairs}
        links = radio_mod.link_changes(self.radio, positions, self._up, base)
        if links:
            held.changes.append(NetworkChange(hold, None, links))

    def _indexed(self, graph: Graph) -> tuple[Graph, int]:
        """``graph`` as listed in :attr:`graphs` (added, and named by its index, when new)."""
        for n, known in enumerate(self.graphs):
            if known.same_edges(graph):
                return known, n
        named = Graph(f"{graph.name}#{len(self.graphs) + 1}", graph.adjacency)
        self.graphs.append(named)
        return named, len(self.graphs) - 1

    # --- after the run ----------------------------------------------------------------------------

    def segments(self) -> list[tuple[int, int, Rewire]]:
        """``[(start, stop, rewire)]``: which announced graph was in force over ``[start, stop)``
        (none when the run ended before its first graph was announced)."""
        in_force = sorted({r.step: r for r in self.rewires}.values(), key=lambda r: r.step)  # the last for a step
        if not in_force:
            return []
        stops = [r.step for r in in_force[1:]] + [self.n_steps]
        return [(r.step, stop, r) for r, stop in zip(in_force, stops, strict=True)]


def without_spanning_tree(segments: Iterable[tuple[int, int, Rewire]]) -> list[tuple[int, int, list[int]]]:
    """``[(start, stop, unreached followers)]`` wherever Assumption 6 failed among the present agents."""
    return [(start, stop, r.unreached()) for start, stop, r in segments if r.unreached()]


def topology_report(planner: Planner, h: float) -> dict[str, object]:
    """For ``metrics.json``: how many graphs and rewires the run used, and when Assumption 6 failed."""
    gaps = without_spanning_tree(planner.segments())
    return {
        "source": "radio" if planner.radio is not None else "schedule",
        "rewires": len(planner.rewires),
        "graphs": len(planner.graphs),
        "without_spanning_tree_s": sum(stop - start for start, stop, _ in gaps) * h,
        "without_spanning_tree": [
            {"from_s": start * h, "to_s": stop * h, "unreached": unreached} for start, stop, unreached in gaps
        ],
    }


@dataclass(frozen=True)
class Plan:
    """The whole event plan of a scenario whose graphs do not depend on the run (no radio)."""

    rewires: tuple[Rewire, ...]
    changes: tuple[NetworkChange, ...]
    n_steps: int


def plan(scenario: Scenario, lead: int | None = None) -> Plan:
    """The events of a run without radio links: the initial wiring (epoch 1, at step 0), every
    switch, every change. ``lead`` (steps) defaults to the largest delay of the scenario's
    network; a run whose impairments were changed live keeps the lead it started with."""
    if scenario.radio is not None:
        raise ValueError(f"{scenario.source}: a radio scenario's graphs depend on the run; use Planner")
    planner = Planner(scenario, lead)
    planner.start()
    for k in planner.hold_steps():
        planner.at_hold(k, {})
    changes = tuple(c for c in scenario.network.changes if 0 < c.step < scenario.n_steps)
    return Plan(tuple(planner.rewires), changes, scenario.n_steps)
