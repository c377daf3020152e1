"""The distributed swarm for real: one OS process per robot, Zenoh on loopback, FMUs, MCAP.

Every test starts the real command line (``python -m orchestrator up``) in a subprocess and
checks what it left: exit code, messages, the recording, the outputs — and that no process of
the run is left behind.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from orchestrator.record import recording
from orchestrator.record.replay import from_recording
from swarm import rewiring
from swarm.generate import generated
from swarm.proto import swarm_pb2 as pb
from swarm.scenario import load
from swarm.trajectory import Trajectory
from tests.conftest import (
    REPO,
    assert_same,
    kill_run,
    processes_of,
    reference_of,
    up,
    up_background,
    wait_for_pid,
    wait_for_recorded_states,
)

pytestmark = pytest.mark.slow


def _no_orphans(run: str, within: float = 3.0) -> None:
    deadline = time.monotonic() + within
    while processes_of(run) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = processes_of(run)
    kill_run(run)
    assert not left, f"processes of run {run} left behind: {left}"


def test_paper_lockstep_equals_reference_bit_for_bit(tmp_path: Path) -> None:
    out = tmp_path / "paper"
    res = up("--topology", "paper", "--agents", "3", "--duration", "2.5", "--run", "t-paper", "--out", str(out),
             "--no-figures")
    assert res.returncode == 0, res.stdout + res.stderr
    _no_orphans("t-paper")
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
    res = up("--network", "mesh", "--duration", "1.7", "--delay", "5ms", "--loss", "0.05", "--run", "t-mesh",
             "--out", str(out), "--no-figures")
    assert res.returncode == 0, res.stdout + res.stderr
    _no_orphans("t-mesh")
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
    _no_orphans("t-ring")
    assert_same(Trajectory.from_csv(out / "trajectories.csv"), reference_of(out))


def test_delay_jitter_and_loss_equal_reference_with_same_link_model(tmp_path: Path) -> None:
    out = tmp_path / "impaired"
    res = up("--duration", "2.0", "--delay", "20ms", "--jitter", "5ms", "--loss", "0.1", "--seed", "7",
             "--run", "t-impaired", "--out", str(out), "--no-figures")
    assert res.returncode == 0, res.stdout + res.stderr
    _no_orphans("t-impaired")
    swarm = Trajectory.from_csv(out / "trajectories.csv")
    assert_same(swarm, reference_of(out))
    # Every link delays by at least 20 steps: followers sent batches of 21 states (lookahead),
    # and the recording still holds every state.
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["recorded_states"] == {str(i): 2000 for i in range(4)}
    assert all(doc["profile"][str(i)]["messages_published"] <= 2000 / 21 + 2 * 8 for i in (1, 2, 3))
    # The impairment did something: the trajectory differs from the ideal network's.
    ideal = load(out / "scenario.toml").with_overrides(network={"delay": 0.0, "jitter": 0.0, "loss": 0.0})
    from orchestrator.run import reference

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
    _no_orphans("t-subs")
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
                expected |= {j for j, _ in sc.graphs[r.graph].neighbours(i)}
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
    assert {"StateSample", "Telemetry", "AgentStatus", "Event", "Grant", "Topology", "NetworkUpdate",
            "Stop"} <= names
    assert not any(m.malformed for m in recording.iter_messages(path))
    assert b"[controller]" in recording.read_attachments(path)["scenario.toml"]


def test_realtime_clock_runs_and_reports_deadline_misses(tmp_path: Path) -> None:
    out = tmp_path / "rt"
    # --max-late 1: this test is about the clock running, whatever the load (the validity is tested below).
    res = up("--clock", "realtime", "--duration", "1.0", "--max-late", "1", "--run", "t-rt", "--out", str(out),
             "--no-figures")
    assert res.returncode == 0, res.stdout + res.stderr
    _no_orphans("t-rt")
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
    res = up("--clock", "realtime", "--rtf", "20", "--duration", "1.0", "--run", "t-late", "--out", str(out),
             "--no-figures")
    assert res.returncode == 4, res.stdout + res.stderr
    _no_orphans("t-late")
    assert "INVALID RESULT" in res.stdout and "--max-late" in res.stderr
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["outcome"] == "invalid" and "deadlines missed" in doc["outcome_reason"], doc["outcome_reason"]
    assert doc["outcome_agents"] and (out / "metrics.txt").read_text().startswith("INVALID RESULT")


def _signal_mid_run(run: str, target: str, sig: int, tmp_path: Path) -> tuple[int, str, float, Path]:
    """Start a long run, send ``sig`` to ``target`` ("up" or an agent's command line pattern) once
    every agent's states are in the recording, and return (exit code, output, seconds from the
    signal to the exit, output folder)."""
    out = tmp_path / run
    proc = up_background("--duration", "60", "--run", run, "--out", str(out), "--no-figures")
    try:
        pid = wait_for_pid(f"agents follower --id 3 --run {run}")
        if target != "up":
            pid = wait_for_pid(f"{target} --run {run}")
        wait_for_recorded_states(out / "run.mcap", agents=4, steps=200)
        sent = time.monotonic()
        (proc.send_signal if target == "up" else lambda s: os.kill(pid, s))(sig)
        text, _ = proc.communicate(timeout=60)
        took = time.monotonic() - sent
        _no_orphans(run, within=5.0)  # they end by themselves (before the clean-up below kills them)
    finally:
        if proc.poll() is None:
            proc.kill()
        kill_run(run)
    assert recording.is_finished(out / "run.mcap")
    return proc.returncode, text, took, out


def test_kill_9_of_a_follower_stops_the_run_naming_it(tmp_path: Path) -> None:
    code, text, took, out = _signal_mid_run("t-kill", "agents follower --id 2", signal.SIGKILL, tmp_path)
    assert code == 3, text
    assert "agent2" in text or "agent 2" in text, text
    assert took < 30, f"took {took:.1f} s to stop"  # the report included; the run would last 60 s
    assert any(m.message_name == "StateSample" for m in recording.iter_messages(out / "run.mcap"))


def test_ctrl_c_stops_everything_cleanly(tmp_path: Path) -> None:
    code, text, took, _ = _signal_mid_run("t-int", "up", signal.SIGINT, tmp_path)
    assert code == 130, text
    assert "interrupted" in text
    assert took < 10, f"Ctrl-C took {took:.1f} s"


def test_sigterm_of_up_is_a_clean_stop(tmp_path: Path) -> None:
    """What `timeout`, `docker stop`, systemd and CI send: handled like Ctrl-C (recording finalized)."""
    code, text, took, _ = _signal_mid_run("t-term", "up", signal.SIGTERM, tmp_path)
    assert code == 143, text
    assert "terminated" in text
    assert took < 10, f"SIGTERM took {took:.1f} s"


def test_sigkill_of_up_leaves_no_process_and_a_finished_recording(tmp_path: Path) -> None:
    """up killed outright: every child ends itself (parent-death signal, lifeline pipe); the
    recorder's clean stop still finalizes the file (checked by the helper)."""
    code, text, _, _ = _signal_mid_run("t-kill-up", "up", signal.SIGKILL, tmp_path)
    assert code == -signal.SIGKILL, text


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_a_signal_while_the_agents_start_leaks_nothing(tmp_path: Path, sig: int) -> None:
    run = f"t-launch-{sig}"
    proc = up_background("--topology", "ring", "--agents", "6", "--duration", "30", "--run", run,
                         "--out", str(tmp_path / "launch"), "--no-figures")
    try:
        wait_for_pid(f"agents follower --id 1 --run {run}")  # the launch is under way
        proc.send_signal(sig)
        text, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    _no_orphans(run, within=5.0)
    assert proc.returncode == (130 if sig == signal.SIGINT else -sig), text


def test_roles_that_are_not_children_of_up_end_when_it_is_killed(tmp_path: Path) -> None:
    """The compose layout on loopback: router, recorder and agents started by hand, `up --join`
    killed outright. They watch the orchestrator's liveliness token and end by themselves."""
    from orchestrator.run.router import free_port

    run, out = "t-gone", tmp_path / "gone"
    out.mkdir()
    scenario = out / "scenario-in.toml"
    scenario.write_text((REPO / "scenarios" / "paper.toml").read_text().replace("duration = 10.0", "duration = 60.0"))
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    py = [sys.executable, "-m"]
    roles = [subprocess.Popen([*py, "orchestrator", "router", "--listen", endpoint, "--run", run,
                               "--exit-after-stop", "1"], cwd=REPO)]
    orchestrator = None
    try:
        roles.append(subprocess.Popen([*py, "orchestrator", "record", "--run", run, "--connect", endpoint,
                                       "--out", str(out / "run.mcap"), "--scenario", str(scenario)], cwd=REPO))
        roles += [subprocess.Popen([*py, "agents", "leader" if i == 0 else "follower", "--id", str(i), "--run", run,
                                    "--scenario", str(scenario), "--connect", endpoint], cwd=REPO) for i in range(4)]
        orchestrator = up_background("--join", "--connect", endpoint, "--run", run, "--scenario", str(scenario),
                                     "--no-record", "--record", str(out / "run.mcap"), "--out", str(out),
                                     "--no-figures", "--insecure")
        wait_for_recorded_states(out / "run.mcap", agents=4, steps=200)
        orchestrator.kill()
        orchestrator.wait(10)
        deadline = time.monotonic() + 5.0
        while any(p.poll() is None for p in roles) and time.monotonic() < deadline:
            time.sleep(0.1)
        alive = [p.args[3:5] for p in roles if p.poll() is None]
        assert not alive, f"still running 5 s after the orchestrator was killed: {alive}"
    finally:
        for p in [*roles, orchestrator]:
            if p is not None and p.poll() is None:
                p.kill()
        kill_run(run)
    assert recording.is_finished(out / "run.mcap")


def test_a_hung_follower_is_noticed_and_named(tmp_path: Path) -> None:
    code, text, took, _ = _signal_mid_run("t-hang", "agents follower --id 1", signal.SIGSTOP, tmp_path)
    assert code == 3, text
    assert "agent 1" in text, text
    assert took < 20, f"stopped {took:.1f} s after the hang (the report included)"


ROGUE = """
import sys, time, zenoh
from agents.session import config
run, endpoint = sys.argv[1], sys.argv[2]
with zenoh.open(config("client", connect=[endpoint])) as s:
    pubs = [s.declare_publisher(f"swarm/{run}/{k}") for k in ("state/1", "state/0", "ctl/grant", "status/2", "zz/x")]
    end = time.monotonic() + float(sys.argv[3])
    while time.monotonic() < end:
        for p in pubs:
            p.put(b"\\xff\\x00 garbage \\x13")
        time.sleep(0.01)
"""


def test_rogue_publisher_garbage_is_counted_and_dropped(tmp_path: Path) -> None:
    out = tmp_path / "rogue"
    proc = up_background("--duration", "3.0", "--run", "t-rogue", "--out", str(out), "--no-figures", "--insecure")
    rogue = None
    try:
        wait_for_pid("orchestrator router --listen .* --run t-rogue")
        router = subprocess.run(["pgrep", "-af", "orchestrator router --listen .* --run t-rogue"], text=True,
                                capture_output=True).stdout
        endpoint = next(w for w in router.split() if w.startswith("tcp/"))
        wait_for_pid("agents follower --id 1 --run t-rogue")
        rogue = subprocess.Popen([sys.executable, "-c", ROGUE, "t-rogue", endpoint, "6"], cwd=REPO)
        text, _ = proc.communicate(timeout=120)
    finally:
        for p in (proc, rogue):
            if p is not None and p.poll() is None:
                p.kill()
        kill_run("t-rogue")
    assert proc.returncode == 0, text
    sc = load(out / "scenario.toml")
    rep = from_recording(out / "run.mcap", sc)
    assert_same(rep.trajectory, reference_of(out))
    tele = recording.telemetry(out / "run.mcap")
    assert max(t.malformed for i in (1, 2, 3) for t in tele[i]) > 0  # followers counted garbage
    assert any(m.malformed for m in recording.iter_messages(out / "run.mcap"))
    doc = json.loads((out / "metrics.json").read_text())
    rejected = sum(doc["malformed"]["rejected_by_agents"].values())
    assert rejected > 0 and doc["malformed"]["in_recording"] > 0
    assert doc["malformed_recorded"] == doc["malformed"]["in_recording"] + rejected


def test_nan_state_stops_the_run_with_a_clear_message(tmp_path: Path) -> None:
    import tomllib

    table = tomllib.loads((REPO / "scenarios" / "paper.toml").read_text())
    table["run"]["duration"] = 1.0
    table["followers"][1]["disturbance"][2] = {"steps": [[0.2, 1e308]]}  # v' = ua + 1e308: inf, then NaN
    path = tmp_path / "blowup.toml"
    path.write_text(tomli_w.dumps(table))
    res = up("--scenario", str(path), "--run", "t-nan", "--out", str(tmp_path / "nan"), "--no-figures")
    assert res.returncode == 3, res.stdout + res.stderr
    assert "agent 2" in res.stderr and ("non-finite" in res.stderr or "plant" in res.stderr.lower()), res.stderr
    assert "agent 2: agent 2" not in res.stderr, res.stderr
    _no_orphans("t-nan")
    assert recording.is_finished(tmp_path / "nan" / "run.mcap")
    doc = json.loads((tmp_path / "nan" / "metrics.json").read_text())
    assert doc["outcome"] == "fault" and doc["outcome_agents"] == [2] and "non-finite" in doc["outcome_reason"]
    assert "FAULTED RUN" in res.stdout
    # What was really published: nobody got far past the blow-up at 0.2 s of 1 s.
    assert all(n < 1000 for n in doc["published_states"].values()), doc["published_states"]
    assert all(doc["recorded_states"][i] <= n for i, n in doc["published_states"].items())


def test_readme_main_command(tmp_path: Path) -> None:
    """``python -m orchestrator up --agents 3 --topology paper`` as the README gives it (10 s)."""
    out = tmp_path / "main"
    res = up("--agents", "3", "--topology", "paper", "--run", "t-main", "--out", str(out), timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    _no_orphans("t-main")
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


def test_scheduled_impairment_change_is_applied_recorded_and_reproducible(tmp_path: Path) -> None:
    import tomllib

    table = tomllib.loads((REPO / "scenarios" / "paper.toml").read_text())
    table["run"]["duration"] = 2.0
    table["network"]["changes"] = [{"at": 1.0, "delay": 0.03, "loss": 0.2},
                                   {"at": 1.5, "links": [{"from": 0, "to": 1, "delay": 0.0}]}]
    path = tmp_path / "changes.toml"
    path.write_text(tomli_w.dumps(table))
    out = tmp_path / "changes"
    res = up("--scenario", str(path), "--run", "t-change", "--out", str(out), "--no-figures")
    assert res.returncode == 0, res.stdout + res.stderr
    _no_orphans("t-change")
    assert_same(Trajectory.from_csv(out / "trajectories.csv"), reference_of(out))
    updates = [m.msg for m in recording.iter_messages(out / "run.mcap", kinds=("network",))]
    assert [u.step for u in updates] == [0, 1000, 1500]
    by_link = {(link.src, link.dst): link for link in updates[2].links}
    assert by_link[(0, 1)].delay == 0.0 and by_link[(2, 1)].delay == 0.03 and by_link[(2, 1)].loss == 0.2
    applied = [e for e in recording.events(out / "run.mcap") if e.kind == "network"]
    assert {e.sender for e in applied} >= {1, 2, 3, 65535}


def test_live_impairment_change_is_applied_recorded_and_replayable(tmp_path: Path) -> None:
    from dataclasses import replace

    from orchestrator.record.replay import network_from_recording
    from orchestrator.run import reference

    out = tmp_path / "live"
    proc = up_background("--duration", "4.0", "--run", "t-live", "--out", str(out), "--no-figures")
    try:
        wait_for_pid("agents follower --id 3 --run t-live")
        router = subprocess.run(["pgrep", "-af", "orchestrator router --listen .* --run t-live"], text=True,
                                capture_output=True).stdout
        endpoint = next(w for w in router.split() if w.startswith("tls/"))
        time.sleep(1.0)
        asked = subprocess.run([sys.executable, "-m", "orchestrator", "impair", "--run", "t-live", "--connect",
                                endpoint, "--credentials", str(out / "secrets"), "--delay", "30ms", "--loss", "0.2"],
                               cwd=REPO, text=True,
                               capture_output=True, timeout=60)
        assert asked.returncode == 0, asked.stdout + asked.stderr
        text, _ = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
        kill_run("t-live")
    assert proc.returncode == 0, text
    doc = json.loads((out / "metrics.json").read_text())
    assert len(doc["live_network_changes"]) == 1
    step = doc["live_network_changes"][0]
    assert 0 < step < 4000
    sc = load(out / "scenario.toml")
    net = network_from_recording(out / "run.mcap", sc)
    assert net.params_at(0, 1, step).delay == 0.03 and net.params_at(0, 1, step - 1).delay == 0.0
    replayed = reference.run(replace(sc, network=net), lead=doc["lead_steps"]).trajectory
    assert_same(Trajectory.from_csv(out / "trajectories.csv"), replayed)


@contextlib.contextmanager
def _hand_started(run: str, scenario: Path, secrets: Path, recorder_out: Path | None = None,
                  exit_code: int = 0) -> Iterator[list[str]]:
    """A router, optionally a recorder, and the four agents of ``scenario`` started by hand (as
    containers would be) with credentials made by ``orchestrator credentials`` in ``secrets``;
    yields the flags that reach them (``--connect EP --credentials DIR``), checks that they exit
    with ``exit_code`` and stops whatever is left at the end."""
    from orchestrator.run.router import free_port

    endpoint = f"tls/127.0.0.1:{free_port()}"
    py = [sys.executable, "-m"]
    made = subprocess.run([*py, "orchestrator", "credentials", "--run", run, "--agents", "3", "--out", str(secrets)],
                          cwd=REPO, capture_output=True, text=True, timeout=60)
    assert made.returncode == 0, made.stderr
    creds = ["--credentials", str(secrets)]
    started = [subprocess.Popen([*py, "orchestrator", "router", "--listen", endpoint, "--run", run, *creds], cwd=REPO)]
    try:
        time.sleep(1.0)
        if recorder_out is not None:
            started.append(subprocess.Popen([*py, "orchestrator", "record", "--run", run, "--connect", endpoint,
                                             "--out", str(recorder_out), "--scenario", str(scenario), *creds],
                                            cwd=REPO))
        for i in range(4):
            started.append(subprocess.Popen([*py, "agents", "leader" if i == 0 else "follower", "--id", str(i),
                                             "--run", run, "--scenario", str(scenario), "--connect", endpoint,
                                             *creds], cwd=REPO))
        yield ["--connect", endpoint, *creds]
        for p in started[1:]:
            assert p.wait(timeout=20) == exit_code
    finally:
        for p in started:
            if p.poll() is None:
                p.terminate()
                p.wait(5)
        kill_run(run)


def test_up_joins_agents_already_running_with_an_external_recorder(tmp_path: Path) -> None:
    """The container setup on loopback: router, recorder and agents started by hand, then up --join."""
    out = tmp_path / "join"
    out.mkdir()
    scenario = out / "scenario-in.toml"
    scenario.write_text((REPO / "scenarios" / "paper.toml").read_text().replace("duration = 10.0", "duration = 1.0"))
    with _hand_started("t-join", scenario, out / "secrets", recorder_out=out / "run.mcap") as net:
        time.sleep(2.0)  # the agents are up (and announcing READY) before the orchestrator
        res = up("--join", *net, "--run", "t-join", "--scenario", str(scenario), "--no-record",
                 "--record", str(out / "run.mcap"), "--out", str(out), "--no-figures")
        assert res.returncode == 0, res.stdout + res.stderr
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["recorded_states"] == {str(i): 1000 for i in range(4)}
    assert_same(Trajectory.from_csv(out / "trajectories.csv"), reference_of(out))


def test_join_refuses_agents_running_another_scenario(tmp_path: Path) -> None:
    with _hand_started("t-mismatch", REPO / "scenarios" / "paper.toml", tmp_path / "secrets",
                       exit_code=1) as net:  # stopped on error
        res = up("--join", *net, "--run", "t-mismatch", "--duration", "2", "--out",
                 str(tmp_path / "mm"), "--no-figures", timeout=120)
    assert res.returncode == 3
    assert "run a different scenario" in res.stderr


def test_up_view_streams_a_live_rerun_recording(tmp_path: Path) -> None:
    from tests.test_view import rows_per_entity

    out = tmp_path / "view"
    env_display = os.environ.pop("DISPLAY", None)
    try:
        res = up("--duration", "1.5", "--view", "--run", "t-view", "--out", str(out), "--no-figures")
    finally:
        if env_display is not None:
            os.environ["DISPLAY"] = env_display
    assert res.returncode == 0, res.stdout + res.stderr
    assert "rerun " in res.stdout  # how to open it
    _no_orphans("t-view")
    rows, _ = rows_per_entity(out / "live.rrd")
    assert rows and sum(rows.values()) > 0
    assert any("follower" in e or "agent" in e or "map" in e for e in rows), sorted(rows)
