"""What the views draw of a run that recorded nothing: its planner's decisions.

The in-process reference runner (``python -m orchestrator reference --out DIR``) decides at every
hold what ``up``'s conductor decides (:class:`swarm.network.rewiring.Planner`): the graph from a step on,
the impairment of every link, the faults that begin or end. :func:`from_decisions` turns them into
the :class:`~orchestrator.view.view_data.RunData` a recording of the same run gives, in the same
form the conductor announces them (``Topology`` and ``NetworkUpdate`` messages, ``out`` / ``back``
and ``assumption-6`` events naming their agents), so the radio figures of a reference run and of
its lockstep swarm are drawn from the same data.
"""

from __future__ import annotations

from collections.abc import Sequence

from orchestrator.view.view_data import EventRow, NetworkChange, RunData, TopologyChange, network_change
from swarm.analysis.trajectory import Trajectory
from swarm.network.graphs import Graph
from swarm.network.impairments import NetworkSpec
from swarm.network.rewiring import Held
from swarm.scenario.faults import LOST
from swarm.scenario.model import Scenario
from swarm.wire import codec as wire
from swarm.wire import keys

ORCH = keys.ORCHESTRATOR_ID


def _network(step: int, net: NetworkSpec, n_agents: int) -> NetworkChange:
    """Every directed link's impairment in force from ``step``, as a ``NetworkUpdate`` carries it."""
    return network_change(wire.network_update(net, n_agents, step, 0.0, ORCH))


def _edges(graph: Graph) -> tuple[tuple[int, int, float], ...]:
    """``(i, j, a_ij)``, i receiving from j, in the order a recorded ``Topology`` gives them."""
    return tuple(sorted((int(i), int(j), float(w)) for i, j, w in graph.edges()))


def from_decisions(
    scenario: Scenario, trajectory: Trajectory, decisions: Sequence[tuple[Held, NetworkSpec]], run_id: str = "reference"
) -> RunData:
    """The run data of ``decisions`` (every hold's :class:`Held`, with the impairments in force after it)."""
    data = RunData(scenario, trajectory, run_id=run_id)
    n = len(scenario.agents)
    unreached: list[int] = []
    for held, net in decisions:
        if held.network_update:
            data.network.append(_network(held.step, net, n))
        data.events += [
            EventRow(ev.step, ORCH, ev.kind, "", (ev.fault.agent,)) for ev in held.faults if ev.fault.kind != LOST
        ]
        for rewire in held.rewires:
            graph = rewire.graph
            data.topology.append(TopologyChange(rewire.step, rewire.sigma, graph.name, _edges(graph)))
            if rewire.unreached() != unreached:  # the followers cut off (none: the tree is back)
                unreached = rewire.unreached()
                data.events.append(EventRow(rewire.step, ORCH, "assumption-6", "", tuple(unreached)))
    data.topology.sort(key=lambda t: t.step)
    data.events.sort(key=lambda e: e.step)
    return data
