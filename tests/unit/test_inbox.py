"""A follower's receive side (agents.wire.inbox): wiring, the lockstep hand-over and the realtime release."""

from __future__ import annotations

from agents.wire.inbox import Inbox
from orchestrator.launch.scenario_choice import paper_path
from swarm.scenario.model import load

Z0, Z2 = (1.0, 2.0, 3.0, 4.0), (0.5, 0.5, 0.0, 0.0)


def test_wire_opens_each_link_once_and_unwire_keeps_only_the_given_senders() -> None:
    box = Inbox(load(paper_path()), 1)
    assert box.wire([2, 0], start=0) == [0, 2]
    assert box.wire([0, 3], start=5) == [3]  # 0 is wired already: its buffer (and start) stays
    assert box.links[0].start == 0 and box.links[3].start == 5
    assert box.unwire([0, 2]) == [3]
    assert sorted(box.links) == [0, 2]


def test_lockstep_neighbours_carry_the_states_weights_and_static_facts() -> None:
    sc = load(paper_path())  # no impairment: each step uses the sample of the same step
    box = Inbox(sc, 1)
    box.wire([0, 2], start=0)
    box.push(0, 0, Z0)
    box.push(2, 0, Z2)
    leader, other = box.neighbours(0, [(0, 1.0), (2, 0.5)])
    assert (leader.id, leader.weight, leader.z, leader.is_leader) == (0, 1.0, Z0, True)
    assert (other.id, other.weight, other.z, other.is_leader) == (2, 0.5, Z2, False)
    assert other.offset == sc.agents[2].offset and other.d_bound == sc.agents[2].disturbance_bound()


def test_realtime_release_leaves_out_and_counts_a_neighbour_with_nothing_yet() -> None:
    box = Inbox(load(paper_path()), 1)
    box.wire([0, 2], start=0)
    box.arrive(0, 0, Z0, now=10.0)
    got, absent = box.released(0, [(0, 1.0), (2, 1.0)], now=10.0)
    assert [n.id for n in got] == [0] and got[0].z == Z0 and absent == 1
    assert box.links[0].stats.received == 1 and box.links[2].stats.received == 0
