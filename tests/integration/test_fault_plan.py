"""Robots that fail and join, in one process: the scenario's [[faults]] and join fields (every bad
case named by field and value), the planner's holds and graphs around faults, the reference runner's
held state, the agent's late-start flags, and the realtime fault desk's late return."""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh

from agents.cli import _late_start, parse
from agents.session import config as session_config
from orchestrator.conduct import reference
from orchestrator.conduct.fault_desk import FaultDesk
from orchestrator.launch import child_commands
from swarm.network import rewiring
from swarm.network.impairments import LinkParams, NetworkChange
from swarm.proto import swarm_pb2 as pb
from swarm.scenario import faults
from swarm.scenario.faults import Fault, FaultError
from swarm.scenario.model import Scenario, ScenarioError, from_dict
from tests.support import changed_table

FOUR = tomllib.loads((Path(__file__).resolve().parents[2] / "scenarios" / "four.toml").read_text())


def four(**changes: Any) -> dict[str, Any]:
    """The four-follower scenario table, 2 s long, with ``changes`` (:func:`changed_table`)."""
    return changed_table(changed_table(FOUR, run={"duration": 2.0}), **changes)


def fails(table: dict[str, Any]) -> str:
    with pytest.raises(ScenarioError) as err:
        from_dict(table, "four.toml")
    return str(err.value)


@pytest.mark.parametrize(
    ("changes", "expected"),
    [
        (
            {"faults": [{"at": 1.0, "agent": 5, "kind": "crash"}]},
            "four.toml: faults[0].agent: must be an agent id 0..4 (got 5)",
        ),
        (
            {"faults": [{"at": 1.0, "agent": 2, "kind": "explode"}]},
            "four.toml: faults[0].kind: must be one of crash, freeze, isolate (got 'explode')",
        ),
        ({"faults": [{"at": 1.0, "agent": 2, "kind": "join"}]}, "faults[0].kind: a follower that joins late says so"),
        (
            {"faults": [{"at": 1.0, "agent": 2, "kind": "freeze", "until": 0.5}]},
            "four.toml: faults[0].until: must be after at = 1.0 s (got 0.5)",
        ),
        ({"faults": [{"at": 1.0, "agent": 2, "kind": "freeze", "until": 1.0}]}, "faults[0].until: must be after"),
        (
            {"faults": [{"at": 1.0, "agent": 2, "kind": "freeze", "until": 2.0}]},
            "faults[0].until: must be before the end of the run (2 s)",
        ),
        ({"faults": [{"at": 0.0, "agent": 2, "kind": "crash"}]}, "faults[0].at: must be inside the run"),
        (
            {"faults": [{"at": 1.0005, "agent": 2, "kind": "crash"}]},
            "faults[0].at: must lie on the step grid (a multiple of h = 0.001 s) (got 1.0005)",
        ),
        ({"faults": [{"agent": 2, "kind": "crash"}]}, "faults[0].at: missing field"),
        ({"faults": [{"at": 1.0, "agent": 2, "kind": "crash", "when": 3}]}, "faults[0].when: unknown key"),
        ({"faults": {"at": 1.0}}, "faults: must be an array of tables [[faults]]"),
        (
            {
                "faults": [
                    {"at": 0.5, "agent": 3, "kind": "freeze", "until": 1.5},
                    {"at": 1.0, "agent": 3, "kind": "isolate"},
                ]
            },
            "faults[1]: overlaps faults[0] (agent 3 freeze at t = 0.5 s until t = 1.5 s): "
            "one fault of agent 3 at a time",
        ),
        (
            {"follower4": {"join": 1.0}, "faults": [{"at": 0.5, "agent": 4, "kind": "isolate"}]},
            "faults[0]: overlaps followers[3].join (agent 4 joins at t = 1 s)",
        ),
        ({"leader": {**FOUR["leader"], "join": 1.0}}, "four.toml: leader.join: the leader cannot join late"),
        ({"follower2": {"join": 0.0}}, "followers[1].join: must be inside the run, 0 < join < 2 s (got 0.0)"),
        ({"follower2": {"join": "soon"}}, "followers[1].join: must be a finite number of seconds (got 'soon')"),
        (
            {"run": {"on_agent_loss": "ignore"}},
            "four.toml: run.on_agent_loss: must be one of 'stop', 'continue' (got 'ignore')",
        ),
    ],
)
def test_bad_faults_are_named_by_field_and_value(changes: dict[str, Any], expected: str) -> None:
    assert expected in fails(four(**changes))


def test_faults_and_joins_parse_onto_the_step_grid() -> None:
    sc = from_dict(
        four(
            faults=[{"at": 1.5, "agent": 4, "kind": "crash"}, {"at": 0.5, "agent": 0, "kind": "freeze", "until": 0.75}],
            follower2={"join": 1.0},
            run={"on_agent_loss": "continue"},
        ),
        "four.toml",
    )
    assert sc.faults == (Fault(2, "join", 0, 1000), Fault(0, "freeze", 500, 750), Fault(4, "crash", 1500, None))
    assert sc.on_agent_loss == "continue"
    assert from_dict(four(), "four.toml").on_agent_loss == "stop"
    assert faults.out_at(sc.faults, 0) == {2} and faults.out_at(sc.faults, 600) == {0, 2}
    assert faults.out_at(sc.faults, 1000) == set() and faults.out_at(sc.faults, 1999) == {4}
    assert [(e.kind, e.fault.agent) for e in faults.events_at(sc.faults, 1000)] == [("back", 2)]
    with pytest.raises(FaultError, match="agent 4: a freeze at steps 1600..end overlaps its crash"):
        faults.check_added(sc.faults, Fault(4, "freeze", 1600))


def test_mask_takes_every_edge_of_the_out_agents() -> None:
    g = from_dict(four(), "four.toml").graphs[0]
    m = g.without({4})  # the graph in force while follower 4 is out
    assert m.neighbours(4) == () and all(j != 4 for i in range(5) for j, _ in m.neighbours(i))
    assert m.neighbours(2) == ((1, 1.0),) and g.without(()) is g
    assert m.unreached_present({4}) == []  # F1 keeps a spanning tree without follower 4


def test_planner_holds_at_faults_and_wires_a_return_at_its_step() -> None:
    """With 20 steps of lead, the graph without agent 4 is announced early, but the one that brings
    it back only at its step (it sends nothing before), and the fault steps are holds."""
    sc = from_dict(
        four(faults=[{"at": 0.5, "agent": 4, "kind": "crash", "until": 0.9}], network={"delay": 0.02}), "four.toml"
    )
    planner = rewiring.Planner(sc)
    planner.start()
    assert {500, 900} <= set(planner.hold_steps())
    announced = {k: planner.at_hold(k, {}) for k in planner.hold_steps()}
    out = next(r for held in announced.values() for r in held.rewires if r.step == 500)
    back = next(r for held in announced.values() for r in held.rewires if r.step == 900)
    assert out.hold == 480 and out.out == {4} and out.graph.neighbours(4) == ()
    assert back.hold == 900 and back.out == frozenset()
    assert [(e.kind, e.step) for e in announced[500].faults] == [("out", 500)]
    assert [(e.kind, e.step) for e in announced[900].faults] == [("back", 900)]
    # the switch at 1.6 s (after the return) is not wired before the return either
    assert all(r.hold >= 900 for held in announced.values() for r in held.rewires if r.step > 900)


def test_a_fault_added_during_the_run_is_announced_again_for_a_graph_wired_early() -> None:
    sc = from_dict(four(network={"delay": 0.02}), "four.toml")
    planner = rewiring.Planner(sc)
    planner.start()
    held = planner.at_hold(780, {})  # the switch at 800 is wired early
    assert [r.step for r in held.rewires] == [800]
    planner.add_fault(Fault(3, "isolate", 790, 1200), 790)
    assert {790, 1200} <= set(planner.hold_steps())
    held = planner.at_hold(790, {})
    steps = [(r.step, r.out) for r in held.rewires]
    assert steps == [(800, {3}), (790, {3})]  # the early-wired 800 again without agent 3, and from 790
    in_force = {start: r.out for start, _, r in planner.segments()}
    assert in_force[790] == {3} and in_force[800] == {3}
    assert planner.end_fault(3, 1000) == Fault(3, "isolate", 790, 1000)
    assert planner.end_fault(3, 1100) is None


def test_reference_runner_holds_a_frozen_robot_still_and_restarts_a_crashed_one() -> None:
    sc = from_dict(
        four(
            faults=[
                {"at": 0.5, "agent": 2, "kind": "freeze", "until": 0.8},
                {"at": 0.6, "agent": 3, "kind": "crash", "until": 1.0},
                {"at": 0.7, "agent": 1, "kind": "isolate", "until": 0.9},
            ],
            follower4={"join": 1.2},
        ),
        "four.toml",
    )
    traj = reference.run(sc).trajectory
    assert np.isnan(traj.x[2][500:800]).all() and np.isfinite(traj.x[2][800:]).all()
    assert np.isnan(traj.x[3][600:1000]).all() and np.isfinite(traj.x[3][1000:]).all()
    assert np.isfinite(traj.x[1]).all()  # isolated: it keeps stepping
    assert np.isnan(traj.x[4][:1200]).all() and np.array_equal(traj.x[4][1200], sc.agents[4].initial)
    held = reference.run(
        from_dict(four(faults=[{"at": 0.5, "agent": 2, "kind": "freeze", "until": 0.8}]), "four.toml")
    ).trajectory
    # a frozen robot goes on from where it stopped: x at 0.8 s is the state it reached at 0.5 s
    free = reference.run(from_dict(four(), "four.toml")).trajectory
    assert np.array_equal(held.x[2][800], free.x[2][500])


def test_agent_late_start_flags() -> None:
    sc = from_dict(four(), "four.toml")
    args = parse(
        [
            "follower",
            "--id",
            "4",
            "--run",
            "r",
            "--scenario",
            "x",
            "--start-step",
            "1200",
            "--initial",
            "5.2,2.4,1.05,0.1",
        ]
    )
    assert _late_start(args, sc) == (1200, (5.2, 2.4, 1.05, 0.1))
    # What up passes to a restarted robot, a held state with negative numbers included.
    held = (-5.25, -0.1, 1.05, -3.0)
    args = parse(["follower", "--id", "4", "--run", "r", "--scenario", "x", *child_commands.late_start(1200, held)])
    assert _late_start(args, sc) == (1200, held)
    for flags, problem in (
        (["--start-step", "2000"], "--start-step 2000: must be a step of the run, 0..1999"),
        (["--initial", "1,2"], "--initial 1,2: must be 4 finite numbers"),
        (["--initial", "a,b,c,d"], "--initial a,b,c,d: must be 4 numbers"),
        (["--initial", f"1,2,3,{math.nan}"], "must be 4 finite numbers"),
    ):
        with pytest.raises(ValueError, match=problem.replace("(", r"\(").replace(".", r"\.")):
            _late_start(parse(["follower", "--id", "4", "--run", "r", "--scenario", "x", *flags]), sc)


@dataclass
class _Agent:
    ready: bool = True
    alive: bool = True
    x: tuple[float, ...] = (1.0, 2.0, 3.0, 4.0)
    reached: int = 900


class _Conductor:
    """What a :class:`FaultDesk` uses of a realtime conductor: a planner, the agents' reports, and a
    record of what it was made to publish."""

    def __init__(self, session: zenoh.Session, scenario: Scenario) -> None:
        self.session, self.scenario, self.run = session, scenario, "desk-test"
        self.n_agents, self.progress_step = len(scenario.agents), 0
        self.planner = rewiring.Planner(scenario)
        self.planner.start()
        self.agents = {i: _Agent() for i in range(self.n_agents)}
        self.told: list[tuple[str, int, int]] = []  # (kind, agent, step) of each FaultCommand
        self.events: list[tuple[str, int, str]] = []
        self.grants = 0
        self.live_changes: list[NetworkChange] = []
        self.networks: list[int] = []  # steps a NetworkUpdate of every link was announced from

    def announce_network(self, step: int, live: bool = False) -> None:
        self.networks.append(step)

    def put(self, what: str, msg: pb.FaultCommand) -> None:
        self.told.append((msg.kind, msg.agent, msg.step))

    def regrant(self) -> None:
        self.grants += 1

    def event(self, kind: str, step: int, text: str, agents: Sequence[int] = ()) -> None:
        self.events.append((kind, step, text))

    def reset_agent(self, agent: int) -> None:
        self.agents[agent] = _Agent(ready=False, alive=False, x=(), reached=0)

    def wait_for(self, what: str, done: Callable[[], bool], timeout: float | None = None) -> None:
        raise AssertionError("the realtime clock waits for nobody")


class _Processes:
    def __init__(self) -> None:
        self.launched: list[tuple[int, int, Sequence[float] | None]] = []
        self.killed: list[int] = []

    def launch_agent(self, agent_id: int, start_step: int = 0, initial: Sequence[float] | None = None) -> None:
        self.launched.append((agent_id, start_step, initial))

    def kill_agent(self, agent_id: int) -> None:
        self.killed.append(agent_id)


def test_realtime_a_restart_not_ready_in_time_stays_out_until_it_is() -> None:
    """A crash shorter than the commands' lead: its return is told before the kill, when no new
    process can be READY; it restarts all the same (from the state reported last) and comes back
    from the first step it is told after its process is READY, and the records say so."""
    sc = from_dict(four(faults=[{"at": 1.0, "agent": 4, "kind": "crash", "until": 1.1}]), "four.toml")
    with zenoh.open(session_config("peer")) as session:
        c = _Conductor(session, sc)
        desk, procs = FaultDesk(c), _Processes()  # type: ignore[arg-type]
        desk.processes = procs
        desk.announce(1000)
        desk.announce(1100)  # 250 ms ahead: before the kill at 1000
        assert c.planner.faults == (Fault(4, "crash", 1000, None),) and c.told == []
        desk.act(c.planner.at_hold(1000, {}).faults, 1000)
        assert procs.killed == [4] and procs.launched == [(4, 1100, (1.0, 2.0, 3.0, 4.0))]
        desk.returns(1300)  # its new process is not READY yet
        assert c.planner.faults[0].end is None and c.grants == 0
        c.agents[4] = _Agent()
        desk.returns(1300)
        assert c.grants == 1 and c.planner.faults == (Fault(4, "crash", 1000, 1300),)
        assert desk.next_change(1100) == 1300
        c.live_changes.append(NetworkChange(500, LinkParams(loss=0.2)))  # made live, unknown to a new process
        desk.announce(1300)
        assert c.told == [("recover", 4, 1300)] and c.networks == [1300]  # every link's, from its step
        desk.act(c.planner.at_hold(1300, {}).faults, 1300)
        desk.close()
    assert [(e["event"], e["step"]) for e in desk.events] == [("out", 1000), ("back", 1300)]
    texts = [text for _, _, text in c.events]
    assert "agent 4: its process is not ready to come back at step 1100" in texts[0]
    assert "restarts from its state at step 900" in texts[1] and "planned for step 1100" in texts[2], texts
    assert 4 not in desk.absent
