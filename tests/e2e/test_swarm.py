"""The distributed swarm for real: one OS process per robot, Zenoh on loopback, FMUs, MCAP.

Every test starts the real command line (``python -m orchestrator up``) in a subprocess and
checks what it left: exit code, messages, the recording, the outputs — and that no process of
the run is left behind. This file: runs equal to the reference, the recording, the clocks.
(Faults: test_faults.py; impairment changes: test_impairment_changes.py; join and live view: test_join.py.)
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from orchestrator.record import recording
from orchestrator.record.replay import from_recording
from swarm.analysis.trajectory import Trajectory
from swarm.network import rewiring
from swarm.proto import swarm_pb2 as pb
from swarm.scenario.generate import generated
from swarm.scenario.model import load
from tests.support import REPO, assert_same, no_orphans, reference_of, up

pytestmark = pytest.mark.slow


def test_paper_lockstep_equals_reference_bit_for_bit(tmp_path: Path) -> None:
    out = tmp_path / "paper"
    res = up(
        "--topology",
        "paper",
        "--agents",
        "3",
        "--duration",
        "2.5",
        "--run",
        "t-paper",
        "--out",
        str(out),
        "--no-figures",
    )
    assert res.returncode == 0, res.stdout + res.stderr
    no_orphans("t-paper")
    swarm = Trajectory.from_csv(out / "trajectories.csv")
    assert_same(swarm, reference_of(out))
    # Several switches happened (0.8 s period), as the schedule says.
    assert set(np.unique(swarm.sigma)) == {0, 1, 2, 3}
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["recorded_states"] == doc["published_states"] == {str(i): 2500 for i in range(4)}
    # Every agent reports where its time went; the shares add up to its loop's wall time, which
    # lies inside the run's wall time (measured by the orchestrator).
    for agent in map(str, range(4)):
        prof = doc["profile"][agent]
        assert prof["steps"] == 2500
        assert abs(sum(prof["share_pct"].values()) - 100.0) < 5.0
        assert 0 < prof["wall_s"] <= 1.05 * doc["wall_time_s"]
        assert prof["cpu_s"] > 0 and prof["messages_published"] > 0
    # Without delay a follower sends every state on its own; the leader, who waits for nobody, batches.
    assert doc["profile"]["1"]["messages_published"] == 2500
    assert doc["profile"]["0"]["messages_published"] < 2500 / 10


def test_full_mesh_of_peers_equals_reference(tmp_path: Path) -> None:
    out = tmp_path / "mesh"
    res = up(
        "--network",
        "mesh",
        "--duration",
        "1.7",
        "--delay",
        "5ms",
        "--loss",
        "0.05",
        "--run",
        "t-mesh",
        "--out",
        str(out),
        "--no-figures",
    )
    assert res.returncode == 0, res.stdout + res.stderr
    no_orphans("t-mesh")
    assert_same(Trajectory.from_csv(out / "trajectories.csv"), reference_of(out))
    assert not (out / "logs" / "router.log").exists()  # no router: peers only


def _switch_every_step_scenario(tmp_path: Path) -> Path:
    import tomllib

    paper = tomllib.loads((REPO / "scenarios" / "paper.toml").read_text())
    table = generated(paper, "ring", 4, seed=3, period=0.001)
    table["run"]["duration"] = 0.3
    path = tmp_path / "ring-every-step.toml"
    path.write_text(tomli_w.dumps(table))
    return path


def test_generated_topology_switching_every_step_equals_reference(tmp_path: Path) -> None:
    scenario_file = _switch_every_step_scenario(tmp_path)
    sc = load(scenario_file)
    assert len(rewiring.plan(sc).rewires) == sc.n_steps  # a new graph at every step
    out = tmp_path / "ring"
    res = up("--scenario", str(scenario_file), "--run", "t-ring", "--out", str(out), "--no-figures")
    assert res.returncode == 0, res.stdout + res.stderr
    no_orphans("t-ring")
    assert_same(Trajectory.from_csv(out / "trajectories.csv"), reference_of(out))


def test_delay_jitter_and_loss_equal_reference_with_same_link_model(tmp_path: Path) -> None:
    out = tmp_path / "impaired"
    res = up(
        "--duration",
        "2.0",
        "--delay",
        "20ms",
        "--jitter",
        "5ms",
        "--loss",
        "0.1",
        "--seed",
        "7",
        "--run",
        "t-impaired",
        "--out",
        str(out),
        "--no-figures",
    )
    assert res.returncode == 0, res.stdout + res.stderr
    no_orphans("t-impaired")
    swarm = Trajectory.from_csv(out / "trajectories.csv")
    assert_same(swarm, reference_of(out))
    # Every link delays by at least 20 steps: followers sent batches of 21 states (lookahead),
    # and the recording still holds every state.
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["recorded_states"] == {str(i): 2000 for i in range(4)}
    assert all(doc["profile"][str(i)]["messages_published"] <= 2000 / 21 + 2 * 8 for i in (1, 2, 3))
    # The impairment did something: the trajectory differs from the ideal network's.
    ideal = load(out / "scenario.toml").with_overrides(network={"delay": 0.0, "jitter": 0.0, "loss": 0.0})
    from orchestrator.conduct import reference

    assert not np.array_equal(swarm.x[1], reference.run(ideal).trajectory.x[1])
    # Followers reported emulated losses near 10 % on their links.
    rep = from_recording(out / "run.mcap", load(out / "scenario.toml"))
    lost = sum(s.lost for stats in rep.links.values() for s in stats)
    got = sum(s.received for stats in rep.links.values() for s in stats)
    assert 0.05 < lost / got < 0.15


def test_subscriptions_follow_the_schedule_exactly(tmp_path: Path) -> None:
    """Each follower's subscriptions, reconstructed from its rewiring events, are at every step
    exactly the neighbours the schedule gives (plus, with delay, the next graph's from its hold)."""
    out = tmp_path / "subs"
    res = up("--duration", "3.3", "--delay", "10ms", "--run", "t-subs", "--out", str(out), "--no-figures")
    assert res.returncode == 0, res.stdout + res.stderr
    no_orphans("t-subs")
    sc = load(out / "scenario.toml")
    plan = rewiring.plan(sc)
    events = [e for e in recording.events(out / "run.mcap") if e.kind in ("subscribe", "unsubscribe")]
    for agent in sc.followers:
        i = agent.id
        changes: dict[int, list[tuple[str, int]]] = {}
        for e in events:
            if e.sender == i:
                changes.setdefault(int(e.step), []).extend((e.kind, int(j)) for j in e.agents)
        subscribed: set[int] = set()
        for k in range(sc.n_steps):
            for kind, j in changes.get(k, []):
                subscribed = subscribed | {j} if kind == "subscribe" else subscribed - {j}
            graph = sc.graph_at(k)
            expected = {j for j, _ in graph.neighbours(i)}
            upcoming = [r for r in plan.rewires if r.hold <= k < r.step]
            for r in upcoming:
                expected |= {j for j, _ in r.graph.neighbours(i)}
            assert subscribed == expected, f"follower {i} at step {k}: subscribed {subscribed}, expected {expected}"
    # And what the followers computed with is exactly what those neighbours sent (bit for bit).
    assert_same(Trajectory.from_csv(out / "trajectories.csv"), reference_of(out))


def test_recording_holds_every_published_sample(tmp_path: Path) -> None:
    out = tmp_path / "rec"
    res = up("--duration", "1.0", "--run", "t-rec", "--out", str(out), "--no-figures")
    assert res.returncode == 0, res.stdout + res.stderr
    path = out / "run.mcap"
    assert recording.is_finished(path)
    states = recording.per_agent_states(path)
    tele = recording.telemetry(path)
    for i in range(4):
        assert [s.step for s in states[i]] == list(range(1000)), f"agent {i}: steps missing"
        assert sum(t.count for t in tele[i]) == 1000
    names = {m.message_name for m in recording.iter_messages(path)}
    assert {"StateSample", "Telemetry", "AgentStatus", "Event", "Grant", "Topology", "NetworkUpdate", "Stop"} <= names
    assert not any(m.malformed for m in recording.iter_messages(path))
    assert b"[controller]" in recording.read_attachments(path)["scenario.toml"]


def test_realtime_clock_runs_and_reports_deadline_misses(tmp_path: Path) -> None:
    out = tmp_path / "rt"
    # --max-late 1: this test is about the clock running, whatever the load (the validity is tested below).
    res = up(
        "--clock",
        "realtime",
        "--duration",
        "1.0",
        "--max-late",
        "1",
        "--run",
        "t-rt",
        "--out",
        str(out),
        "--no-figures",
    )
    assert res.returncode == 0, res.stdout + res.stderr
    no_orphans("t-rt")
    doc = json.loads((out / "metrics.json").read_text())
    misses = doc["deadline_misses"]
    assert set(misses) == {"0", "1", "2", "3"} and all(isinstance(v, int) and v >= 0 for v in misses.values())
    assert "deadline misses" in res.stdout
    traj = Trajectory.from_csv(out / "trajectories.csv")
    assert np.isfinite(traj.x[1]).all()  # every step was computed
    assert doc["outcome"] == "ok" and doc["max_late"] == 1.0


def test_a_realtime_run_that_misses_its_deadlines_is_invalid(tmp_path: Path) -> None:
    """20x real time at h = 1 ms (a 50 us period): nearly every step is late, whatever the machine."""
    out = tmp_path / "late"
    res = up(
        "--clock", "realtime", "--rtf", "20", "--duration", "1.0", "--run", "t-late", "--out", str(out), "--no-figures"
    )
    assert res.returncode == 4, res.stdout + res.stderr
    no_orphans("t-late")
    assert "INVALID RESULT" in res.stdout and "--max-late" in res.stderr
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["outcome"] == "invalid" and "deadlines missed" in doc["outcome_reason"], doc["outcome_reason"]
    assert doc["outcome_agents"] and (out / "metrics.txt").read_text().startswith("INVALID RESULT")


def test_readme_main_command(tmp_path: Path) -> None:
    """``python -m orchestrator up --agents 3 --topology paper`` as the README gives it (10 s)."""
    out = tmp_path / "main"
    res = up("--agents", "3", "--topology", "paper", "--run", "t-main", "--out", str(out), timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    no_orphans("t-main")
    doc = json.loads((out / "metrics.json").read_text())
    for i in ("1", "2", "3"):
        f = doc["followers"][i]
        assert f["position"]["settle_time"] is not None and f["position"]["settle_time"] <= 0.8
        assert f["position"]["steady_max"] <= 0.03
        assert f["ev"]["settle_time"] <= 1.0 and f["ephi"]["settle_time"] <= 1.0
        assert f["S"]["reach_time"] is not None
    assert (out / "figures" / "fig3_position_errors.png").exists()
    assert "steps/s" in res.stdout and math.isfinite(doc["steps_per_s"])


def test_states_decode_with_the_recorded_schema_alone(tmp_path: Path) -> None:
    """The MCAP's schema is a FileDescriptorSet any protobuf tool can use without this project."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    from mcap.reader import make_reader

    out = tmp_path / "schema"
    assert up("--duration", "0.3", "--run", "t-schema", "--out", str(out), "--no-figures").returncode == 0
    with open(out / "run.mcap", "rb") as f:
        reader = make_reader(f)
        decoded = 0
        for schema, _channel, message in reader.iter_messages(topics=["swarm/t-schema/state/1"]):
            fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
            pool = descriptor_pool.DescriptorPool()
            for fd in fds.file:
                pool.Add(fd)
            cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
            msg = cls.FromString(message.data)
            assert msg.sender == 1 and len(msg.z) == 4
            decoded += 1
    assert decoded == 300
    assert pb.StateSample.DESCRIPTOR.full_name == "swarm.v1.StateSample"
