"""Radio links from positions: the model, the scenario table, and a swarm whose rewiring follows
the robots (lockstep bit-identical with the reference, checked against the recorded positions)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from orchestrator.conduct import reference
from orchestrator.record import recording
from orchestrator.view import planned_data, radio_data, view_data
from swarm.analysis import metrics
from swarm.analysis.trajectory import Trajectory
from swarm.network import radio, rewiring
from swarm.network.impairments import LinkParams
from swarm.proto import swarm_pb2 as pb
from swarm.scenario.model import ScenarioError, from_dict, load
from tests.support import REPO, assert_same, no_orphans, reference_of, up

# The realtime clock paces by the wall clock: on a 2-core machine busy with other work a run can miss
# what this test checks by chance, so two reruns are allowed; the first failures are still reported.
REALTIME_RERUN = pytest.mark.flaky(reruns=2)

RADIO = REPO / "scenarios" / "radio.toml"


def test_links_come_up_within_range_and_go_down_beyond_the_hysteresis() -> None:
    spec = radio.RadioSpec(range=2.0, hysteresis=0.5)
    at = {0: (0.0, 0.0), 1: (2.2, 0.0), 2: (1.0, 0.0)}
    up = radio.links_up(spec, at, None)
    assert up == {(0, 2), (1, 2)}  # 0-1 at 2.2 m is beyond the range
    closer = radio.links_up(spec, {**at, 1: (1.9, 0.0)}, up)
    assert (0, 1) in closer
    assert (0, 1) in radio.links_up(spec, {**at, 1: (2.4, 0.0)}, closer)  # inside range + hysteresis: kept
    assert (0, 1) not in radio.links_up(spec, {**at, 1: (2.6, 0.0)}, closer)
    g = radio.graph_of(frozenset({(0, 2), (1, 2)}), 3, "r")
    assert g.neighbours(2) == ((0, 1.0), (1, 1.0)) and g.neighbours(1) == ((2, 1.0),) and g.neighbours(0) == ()


def test_packet_error_rate_grows_with_distance_in_both_models() -> None:
    soft = radio.RadioSpec(range=3.0, loss_max=0.8, softness=0.3)
    assert soft.error_rate(3.0) == pytest.approx(0.4)
    assert soft.error_rate(1.0) < 0.01 < soft.error_rate(3.5)
    log = radio.RadioSpec(
        range=50.0,
        model="log-distance",
        tx_power=0.0,
        pl0=40.0,
        exponent=3.0,
        noise_floor=-95.0,
        snr50=8.0,
        snr_width=1.5,
    )
    rates = [log.error_rate(d) for d in (5.0, 20.0, 40.0, 60.0)]
    assert rates == sorted(rates) and rates[0] < 0.01 and rates[-1] > 0.5
    # SNR at 50 % loss: 0 - (40 + 30 log10 d) + 95 = 8  ->  d = 10 ** (47 / 30)
    assert log.error_rate(10 ** (47 / 30)) == pytest.approx(0.5)
    combined = soft.link_params(LinkParams(delay=0.01, loss=0.5), 3.0)
    assert combined.loss == pytest.approx(1 - 0.5 * 0.6) and combined.delay == 0.01
    slow = radio.RadioSpec(range=3.0, delay_per_m=0.002)
    assert slow.link_params(LinkParams(), 2.0).delay == pytest.approx(0.004)


def _table() -> dict:
    import tomllib

    return tomllib.loads(RADIO.read_text())


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda t: t["network"]["radio"].pop("range"), r"network\.radio\.range: missing field"),
        (lambda t: t["network"]["radio"].update(range=-1.0), r"network\.radio\.range: must be > 0"),
        (lambda t: t["network"]["radio"].update(model="free-space"), r"network\.radio\.model: must be one of"),
        (lambda t: t["network"]["radio"].update(rng=3), r"network\.radio\.rng: unknown key"),
        (lambda t: t["network"]["radio"].update(update=0.0105), r"network\.radio\.update.*not a multiple"),
        (
            lambda t: t.update(graphs=[{"name": "G", "edges": [[1, 0]]}]),
            r"graphs: cannot be given with \[network\.radio\]",
        ),
    ],
)
def test_radio_table_errors_name_the_field(change, message: str) -> None:
    table = _table()
    change(table)
    with pytest.raises(ScenarioError, match=message):
        from_dict(table, "radio.toml")


@pytest.mark.slow
def test_radio_reference_rewires_from_positions_and_converges() -> None:
    sc = load(RADIO)
    res = reference.run(sc)
    planner, traj = res.planner, res.trajectory
    assert len(planner.rewires) >= 4  # the V opens: links stretch and break
    assert planner.rewires[0].graph.n_agents == 8 and len(planner.rewires[0].graph.edges()) > len(
        planner.rewires[-1].graph.edges()
    )
    for i in sc.agents[1:]:
        assert np.linalg.norm(traj.z_errors(i.id)[-1, :2]) < 0.05  # in place in the formation
    # ... and driving forward, every robot at every step (the coordinates of eq. (31) would take a robot
    # backing into its place for one in consensus): the table calls each converged, none reversed.
    summary = metrics.summarize(traj)
    for i in sc.agents[1:]:
        assert np.all(traj.pose(i.id)[:, 2] > 0), f"follower {i.id} drives backwards"
        assert summary["followers"][str(i.id)]["verdict"] == "yes", i.id
    assert summary["swarm"]["verdict"] == "yes" and summary["swarm"]["reversed"] == []
    assert "REVERSED" not in metrics.format_table(summary)
    # The same run from the same planner is the same (the planner is deterministic).
    assert reference.run(sc).trajectory.equals(traj)


def _recorded_z(path: Path) -> dict[int, dict[int, tuple[float, ...]]]:
    """step -> agent -> z, from every recorded state sample."""
    out: dict[int, dict[int, tuple[float, ...]]] = {}
    for agent, samples in recording.per_agent_states(path).items():
        for s in samples:
            out.setdefault(int(s.step), {})[agent] = tuple(s.z)
    return out


@pytest.mark.slow
def test_radio_swarm_rewires_as_the_recorded_positions_say_and_equals_reference(tmp_path: Path) -> None:
    out = tmp_path / "radio"
    res = up("--scenario", str(RADIO), "--duration", "1.5", "--run", "t-radio", "--out", str(out), "--no-figures")
    assert res.returncode == 0, res.stdout + res.stderr
    no_orphans("t-radio")
    sc = load(out / "scenario.toml")
    assert_same(Trajectory.from_csv(out / "trajectories.csv"), reference_of(out))
    # Recompute the graphs from the positions the agents published at each hold, as an outsider
    # would, and compare with the topologies the orchestrator announced.
    path = out / "run.mcap"
    z = _recorded_z(path)
    planner = rewiring.Planner(sc)
    expected = [planner.start(z[0]).rewires[0]]
    for k in planner.hold_steps():
        expected += planner.at_hold(k, z[k]).rewires
    announced = [m.msg for m in recording.control(path) if isinstance(m.msg, pb.Topology)]
    assert len(announced) == len(expected) >= 3
    for msg, r in zip(announced, expected, strict=True):
        assert (msg.epoch, msg.step, msg.hold_step) == (r.epoch, r.step, r.hold)
        assert sorted((e.dst, e.src) for e in msg.edges) == sorted((i, j) for i, j, _ in r.graph.edges())
    # Each follower's subscriptions, from its own subscribe/unsubscribe events, are at every step
    # exactly its neighbours in the graph recomputed from the positions.
    events = [e for e in recording.events(path) if e.kind in ("subscribe", "unsubscribe")]
    segments = planner.segments()
    for i in range(1, len(sc.agents)):
        changes: dict[int, list[tuple[str, int]]] = {}
        for e in events:
            if e.sender == i:
                changes.setdefault(int(e.step), []).extend((e.kind, int(j)) for j in e.agents)
        subscribed: set[int] = set()
        for start, stop, r in segments:
            for k in range(start, stop):
                for kind, j in changes.get(k, []):
                    subscribed = subscribed | {j} if kind == "subscribe" else subscribed - {j}
                assert subscribed == {j for j, _ in r.graph.neighbours(i)}, f"follower {i} at step {k}"
    # The link quality followed the distance: the announced loss of every link in force is p(d).
    spec = sc.radio
    assert spec is not None
    updates = [m.msg for m in recording.control(path) if isinstance(m.msg, pb.NetworkUpdate)]
    assert len(updates) == len(planner.hold_steps()) + 1
    last = updates[-1]
    k = int(last.step)
    for link in last.links:
        pair = (min(link.src, link.dst), max(link.src, link.dst))
        if pair in planner._up and link.dst != 0:  # noqa: SLF001 - the links up at the last hold
            d = math.dist(z[k][link.src][:2], z[k][link.dst][:2])
            assert link.loss == pytest.approx(spec.error_rate(d), rel=1e-12)
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["topology"]["source"] == "radio" and doc["topology"]["rewires"] == len(expected)


def test_a_short_range_breaks_assumption_6_and_the_run_says_for_how_long(tmp_path: Path) -> None:
    table = _table()
    table["network"]["radio"].update(range=1.5, hysteresis=0.1)
    table["run"]["duration"] = 2.0
    path = tmp_path / "short.toml"
    path.write_text(tomli_w.dumps(table))
    planner = reference.run(load(path)).planner
    report = rewiring.topology_report(planner, 0.001)
    assert report["without_spanning_tree_s"] > 0.5
    assert all(gap["unreached"] for gap in report["without_spanning_tree"])


@pytest.mark.slow
@REALTIME_RERUN
def test_radio_links_in_the_realtime_clock_follow_the_reported_positions(tmp_path: Path) -> None:
    """Realtime: the graph follows the positions the agents' telemetry reports (not reproducible,
    so checked for what it must be: radio graphs, announced ahead, rewired as the V opens)."""
    out = tmp_path / "radio-rt"
    res = up(
        "--scenario",
        str(RADIO),
        "--duration",
        "3.0",  # lockstep rewires 4 times by 1.5 s; realtime sees the positions late (one rewire, seen)
        "--rt-priority",
        "0",  # no SCHED_FIFO loops: 8 of them on 2 cores starved the router until its leases ran out
        "--clock",
        "realtime",
        "--rtf",
        "0.5",
        "--max-late",
        "1",
        "--run",
        "t-radio-rt",
        "--out",
        str(out),
        "--no-figures",
    )
    assert res.returncode == 0, res.stdout + res.stderr
    no_orphans("t-radio-rt")
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["topology"]["source"] == "radio" and doc["topology"]["rewires"] >= 2
    path = out / "run.mcap"
    announced = [m.msg for m in recording.control(path) if isinstance(m.msg, pb.Topology)]
    assert announced[0].graph_name.startswith("radio") and len(announced) == doc["topology"]["rewires"]
    assert len(announced[0].edges) > len(announced[-1].edges)  # bunched up at first, a V at the end
    # Every agent switched to every announced graph that came into force before its end: its last
    # subscriptions are the neighbours of the graph in force at its last step, plus those of a graph
    # announced for a later step (a loaded machine's planner can announce one near the end: its new
    # neighbours are subscribed at once, its switch never comes).
    subs = recording.statuses(path)
    for i in range(1, 8):
        done = [s for s in subs[i] if s.kind == pb.AgentStatus.DONE]
        assert done, i
        end = int(done[-1].step)
        in_force = [t for t in announced if t.step <= end][-1]
        needed = {e.src for e in in_force.edges if e.dst == i}
        later = {e.src for t in announced if t.step > end for e in t.edges if e.dst == i}
        assert needed <= set(done[-1].subscriptions) <= needed | later, (i, end, list(done[-1].subscriptions))


@pytest.mark.slow
def test_radio_with_a_distance_delay_wires_early_and_equals_reference(tmp_path: Path) -> None:
    """5 ms on every link plus 4 ms per metre: the lead D covers the longest link a radio keeps up,
    new radio links are wired D steps before they count, and the run is still the reference's."""
    table = _table()
    table["network"]["radio"]["delay_per_m"] = 0.004
    path = tmp_path / "radio-delay.toml"
    path.write_text(tomli_w.dumps(table))
    out = tmp_path / "radio-delay"
    res = up(
        "--scenario",
        str(path),
        "--duration",
        "1.5",
        "--delay",
        "5ms",
        "--run",
        "t-radio-delay",
        "--out",
        str(out),
        "--no-figures",
    )
    assert res.returncode == 0, res.stdout + res.stderr
    no_orphans("t-radio-delay")
    assert_same(Trajectory.from_csv(out / "trajectories.csv"), reference_of(out))
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["lead_steps"] == 5 + math.ceil(0.004 * 3.6 / 0.001) + 1
    delays = {
        round(lk.delay, 6)
        for m in recording.control(out / "run.mcap")
        if isinstance(m.msg, pb.NetworkUpdate)
        for lk in m.msg.links
    }
    assert len(delays) > 10 and min(delays) >= 0.005  # the distance shows in every link's delay


def _radio_run_with_faults(tmp_path: Path, run: str, faults: list[dict], **run_table: str) -> Path:
    """1.5 s of ``scenarios/radio.toml`` in a lockstep swarm with ``faults``: it ends well, leaves no
    process and equals the reference to the bit; its output folder."""
    table = _table()
    table["run"].update(run_table)
    table["faults"] = faults
    path = tmp_path / f"{run}.toml"
    path.write_text(tomli_w.dumps(table))
    out = tmp_path / run
    res = up("--scenario", str(path), "--duration", "1.5", "--run", run, "--out", str(out), "--no-figures")
    assert res.returncode == 0, res.stdout + res.stderr
    no_orphans(run)
    assert_same(Trajectory.from_csv(out / "trajectories.csv"), reference_of(out))
    return out


@pytest.mark.slow
def test_radio_with_faults_leaves_the_out_robots_off_the_air(tmp_path: Path) -> None:
    """A crash and an isolation in a radio swarm: an out robot has no radio (no link in any graph
    while out), the follower that heard the others only through them is cut off (Assumption 6,
    reported), and the run is still the reference's, bit for bit."""
    out = _radio_run_with_faults(
        tmp_path,
        "t-radio-faults",
        [{"at": 0.6, "agent": 5, "kind": "crash"}, {"at": 0.8, "agent": 3, "kind": "isolate", "until": 1.2}],
        on_agent_loss="continue",
    )
    sc = load(out / "scenario.toml")
    result = reference.run(sc)
    planner = result.planner
    # What reference --out draws (its planner's decisions) is what the swarm recorded.
    planned = planned_data.from_decisions(sc, result.trajectory, result.decisions)
    recorded = view_data.from_recording(out / "run.mcap", sc)
    for gaps in (radio_data.out_intervals, radio_data.spanning_tree_gaps):
        assert gaps(planned.events, sc.n_steps) == gaps(recorded.events, sc.n_steps)
        assert gaps(planned.events, sc.n_steps)  # agents out, a follower cut off
    assert [o.start for o in radio_data.out_intervals(planned.events, sc.n_steps)[5]] == [600]
    for start, stop, r in planner.segments():
        for agent, (t0, t1) in ((5, (600, None)), (3, (800, 1200))):
            if start >= t0 and (t1 is None or stop <= t1):
                assert agent in r.out and not any(agent in (i, j) for i, j, _ in r.graph.edges())
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["topology"]["without_spanning_tree_s"] > 0
    assert {u for gap in doc["topology"]["without_spanning_tree"] for u in gap["unreached"]} == {6}


@pytest.mark.slow
def test_a_robot_restarted_in_the_v_comes_back_where_it_was(tmp_path: Path) -> None:
    """A crash with until in a radio swarm: the new process starts from the held state, whose
    coordinates are negative in the V (its flags must not read as options), back on the air at its
    step, and the run is the reference's, bit for bit."""
    crash = {"at": 0.55, "agent": 3, "kind": "crash", "until": 0.95}
    out = _radio_run_with_faults(tmp_path, "t-radio-restart", [crash])
    traj = Trajectory.from_csv(out / "trajectories.csv")
    assert (traj.z[3][549, :2] < 0).any()  # a held state with a negative coordinate
    out_of = json.loads((out / "metrics.json").read_text())["faults"]["out"]
    assert [(o["kind"], o["from_step"], o["until_step"]) for o in out_of["3"]] == [("crash", 550, 950)]
