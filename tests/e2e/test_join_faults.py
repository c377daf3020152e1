"""Robots that fail and join in a real swarm (router, recorder, one process per robot): scheduled
crash, freeze, isolate and join bit-identical with the reference runner, an unplanned SIGKILL with
``on_agent_loss = "continue"``, ``python -m orchestrator fault`` on a running swarm, and every kind
(scheduled and live) in the realtime clock."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tomllib
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomli_w

from orchestrator.conduct import reference
from orchestrator.record import recording
from orchestrator.view import radio_data, view_data
from swarm.analysis.trajectory import Trajectory
from swarm.proto import swarm_pb2 as pb
from swarm.scenario.faults import Fault
from swarm.scenario.model import load
from tests import support
from tests.support import REPO, assert_same, changed_table, no_orphans, reference_of, up

# The realtime clock paces by the wall clock: on a 2-core machine busy with other work a run can miss
# what this test checks by chance, so two reruns are allowed; the first failures are still reported
# (a fresh-clone CI run on 2 cores saw the freeze/restart/join test miss twice in a row).
REALTIME_RERUN = pytest.mark.flaky(reruns=2)

pytestmark = pytest.mark.slow

FOUR = tomllib.loads((REPO / "scenarios" / "four.toml").read_text())
BAND = 0.05  # the position band of the paper's Fig. 3


def scenario(tmp_path: Path, name: str, duration: float, formation: bool = False, **changes: Any) -> Path:
    """The four-follower scenario as a file, ``duration`` long, with ``changes`` merged in."""
    table = changed_table(FOUR, run={"duration": duration})
    if formation:
        for follower, offset in zip(table["followers"], FOUR["variants"]["formation"]["followers"], strict=True):
            follower.update(offset)
    table = changed_table(table, **changes)
    path = tmp_path / f"{name}.toml"
    path.write_text(tomli_w.dumps(table))
    return path


def final_error(traj: Trajectory, agent: int, last: float = 0.5) -> float:
    """The largest position error (to the formation offset) of ``agent`` over the last ``last`` s."""
    e = traj.errors(agent)[-int(round(last / traj.h)) :, :2]
    assert np.isfinite(e).all(), f"agent {agent} has no state at the end"
    return float(np.abs(e).max())


def median_error(traj: Trajectory, agent: int, since: float) -> float:
    """The median position error (to the formation offset) of ``agent`` from ``since`` s to the end."""
    e = traj.errors(agent)[int(round(since / traj.h)) :, :2]
    return float(np.median(np.abs(e).max(axis=1)))


def run_up(path: Path, run: str, out: Path, *flags: str) -> subprocess.CompletedProcess[str]:
    res = up("--scenario", str(path), "--run", run, "--out", str(out), "--no-figures", *flags)
    assert res.returncode == 0, res.stdout + res.stderr
    no_orphans(run)
    return res


def test_a_scheduled_crash_leaves_the_others_converging_bit_identically(tmp_path: Path) -> None:
    path = scenario(
        tmp_path, "crash", 5.0, run={"on_agent_loss": "continue"}, faults=[{"at": 3.0, "agent": 4, "kind": "crash"}]
    )
    out = tmp_path / "crash"
    res = run_up(path, "tf-crash", out)
    assert "out of the swarm: agent 4 crash 3-end s" in res.stdout
    traj = Trajectory.from_csv(out / "trajectories.csv")
    assert_same(traj, reference_of(out))
    assert np.isnan(traj.x[4][3000:]).all() and np.isfinite(traj.x[4][:3000]).all()
    assert all(final_error(traj, i) < BAND for i in (1, 2, 3))
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["faults"]["out"]["4"] == [
        {"kind": "crash", "from_step": 3000, "until_step": None, "from_s": 3.0, "until_s": None}
    ]
    assert doc["followers"]["4"]["out_at_end"] and doc["swarm"]["consensus_reached"]
    assert doc["topology"]["without_spanning_tree_s"] == 0.0
    events = [(e.kind, e.step) for e in recording.events(out / "run.mcap") if e.sender == 65535 and e.kind == "out"]
    assert events == [("out", 3000)]
    # What the figures and the Rerun view shade as "out" comes from those recorded events.
    run = view_data.from_recording(out / "run.mcap")
    assert [(iv.start, iv.stop) for iv in radio_data.out_intervals(run.events, 5000)[4]] == [(3000, 5000)]


def test_an_unplanned_kill_with_continue_takes_the_agent_out_and_the_run_goes_on(
    tmp_path: Path, swarm_in_background
) -> None:
    path = scenario(tmp_path, "lost", 8.0, run={"on_agent_loss": "continue"})
    out, run = tmp_path / "lost", "tf-lost"
    proc = swarm_in_background("--scenario", str(path), "--run", run, "--out", str(out), "--no-figures")
    pid = support.wait_for_pid(f"agents follower --id 4 --run {run}")
    support.wait_for_recorded_states(out / "run.mcap", agents=5, steps=3000)  # about t = 3 s
    os.kill(pid, signal.SIGKILL)
    text, _ = proc.communicate(timeout=240)
    no_orphans(run)
    assert proc.returncode == 0, text
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["outcome"] == "ok"
    (lost,) = doc["faults"]["out"]["4"]
    assert lost["kind"] == "lost" and lost["until_step"] is None and 3000 <= lost["from_step"] < 8000
    # its out event is when the orchestrator saw the loss; the agent had computed ahead of the swarm until then
    (seen,) = [e for e in doc["faults"]["events"] if e["event"] == "out" and e["agent"] == 4]
    assert lost["seen_step"] == seen["step"] <= lost["from_step"] and lost["seen_s"] == seen["t"]
    assert all(not doc["faults"]["out"][str(i)] for i in range(4))
    traj = Trajectory.from_csv(out / "trajectories.csv")
    assert np.isnan(traj.x[4][lost["from_step"] :]).all()
    assert all(final_error(traj, i) < BAND for i in (1, 2, 3))
    assert f"agent 4 lost {lost['from_s']:g}-end s" in text
    texts = [e.text for e in recording.events(out / "run.mcap") if e.kind == "out"]
    assert any("agent 4 lost" in t for t in texts), texts


@REALTIME_RERUN
def test_an_unplanned_kill_in_the_realtime_clock_takes_the_agent_out_of_the_graph(
    tmp_path: Path, swarm_in_background
) -> None:
    """Realtime, on_agent_loss = "continue": follower 4 killed by the test is out of the graph from a
    step shortly after its loss (its neighbours stop using its last sample), the others converge."""
    path = scenario(tmp_path, "rtlost", 8.0, run={"on_agent_loss": "continue"})
    out, run = tmp_path / "rtlost", "tf-rtlost"
    proc = swarm_in_background(
        "--scenario",
        str(path),
        "--run",
        run,
        "--out",
        str(out),
        "--no-figures",
        "--clock",
        "realtime",
        "--rtf",
        "0.25",  # 4 ms of wall time a step: at 0.5 it missed its band in 2 of 3 tries beside a second suite
        "--max-late",
        "1",
    )
    pid = support.wait_for_pid(f"agents follower --id 4 --run {run}")
    support.wait_for_recorded_states(out / "run.mcap", agents=5, steps=1500)
    os.kill(pid, signal.SIGKILL)
    text, _ = proc.communicate(timeout=240)
    no_orphans(run)
    assert proc.returncode == 0, text
    doc = json.loads((out / "metrics.json").read_text())
    (lost,) = doc["faults"]["out"]["4"]
    assert lost["kind"] == "lost" and lost["until_step"] is None
    # Graphs decided before its loss was seen may still hold it; from one on, none does.
    topology = view_data.from_recording(out / "run.mcap").topology
    last_with = max(t.step for t in topology if any(4 in (i, j) for i, j, _ in t.edges))
    without = [t for t in topology if t.step > last_with]
    assert without, f"agent 4 stays in the graph to the end (lost from step {lost['from_step']})"
    assert without[0].step - lost["from_step"] < 3000, (without[0].step, lost)  # seconds of wall time at most
    traj = Trajectory.from_csv(out / "trajectories.csv")
    # Judged from 2 s after the loss: the recording (which the kill waits on) lags the run on a loaded
    # machine, so the loss comes at 1.5-3.7 s of run time (seen beside a second suite).
    since = max(4.0, lost["from_s"] + 2.0)
    assert since <= 7.0, f"lost at {lost['from_s']} s: too late in the run to judge the convergence after it"
    assert all(median_error(traj, i, since=since) < BAND for i in (1, 2, 3)), [
        median_error(traj, i, since=since) for i in (1, 2, 3)
    ]


def test_a_follower_that_joins_takes_its_place_in_the_formation(tmp_path: Path) -> None:
    path = scenario(tmp_path, "join", 5.0, formation=True, follower4={"join": 3.0})
    out = tmp_path / "join"
    run_up(path, "tf-join", out)
    traj = Trajectory.from_csv(out / "trajectories.csv")
    assert_same(traj, reference_of(out))
    assert np.isnan(traj.x[4][:3000]).all()
    assert np.array_equal(traj.x[4][3000], FOUR["followers"][3]["initial"])  # from its initial state at 3 s
    assert abs(traj.errors(4)[3000, 1]) > 1.0  # far from its place when it joins
    assert all(final_error(traj, i) < BAND for i in (1, 2, 3, 4))
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["faults"]["out"]["4"][0]["kind"] == "join" and doc["faults"]["out"]["4"][0]["until_s"] == 3.0
    assert [e["event"] for e in doc["faults"]["events"]] == ["back"]


def test_isolate_freeze_and_a_restart_with_until_are_bit_identical_with_delays(tmp_path: Path) -> None:
    """Every kind that comes back, with 20 ms delay, jitter and loss (links wired early by 20 steps)."""
    path = scenario(
        tmp_path,
        "back",
        4.0,
        faults=[
            {"at": 1.0, "agent": 2, "kind": "freeze", "until": 1.5},
            {"at": 2.0, "agent": 4, "kind": "crash", "until": 3.0},
            {"at": 2.5, "agent": 3, "kind": "isolate", "until": 3.5},
            {"at": 0.5, "agent": 0, "kind": "isolate", "until": 0.7},
        ],
    )
    out = tmp_path / "back"
    run_up(path, "tf-back", out, "--delay", "20ms", "--jitter", "5ms", "--loss", "0.05")
    traj = Trajectory.from_csv(out / "trajectories.csv")
    assert_same(traj, reference_of(out))
    assert np.isnan(traj.x[2][1000:1500]).all() and np.isnan(traj.x[4][2000:3000]).all()
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["faults"]["out"]["3"] == [
        {"kind": "isolate", "from_step": 2500, "until_step": 3500, "from_s": 2.5, "until_s": 3.5}
    ]
    assert doc["topology"]["without_spanning_tree_s"] == pytest.approx(0.2)  # while the leader was isolated
    restarted = sorted(p.name for p in (out / "logs").glob("agent4*.log"))
    assert restarted == ["agent4.1.log", "agent4.log"]


def test_orchestrator_fault_on_a_running_swarm(tmp_path: Path, swarm_in_background) -> None:
    # 20 s: on a loaded machine the four requests (each a process opening a secure session) can take
    # seconds of wall time while the swarm runs on; the recovery must still land inside the run.
    path = scenario(tmp_path, "live", 20.0)
    out, run = tmp_path / "live", "tf-live"
    proc = swarm_in_background("--scenario", str(path), "--run", run, "--out", str(out), "--no-figures")
    live_faults(run, out, freeze_until=15.0)
    text, _ = proc.communicate(timeout=240)
    no_orphans(run)
    assert proc.returncode == 0, text
    doc = json.loads((out / "metrics.json").read_text())
    check_live_faults(out, doc, freeze_until=15000, n_steps=20000)
    # Applied at a window boundary as a fault from there: the reference with that fault is the same run.
    sc = load(out / "scenario.toml")
    applied = tuple(
        Fault(int(a), o["kind"], o["from_step"], o["until_step"])
        for a, spans in doc["faults"]["out"].items()
        for o in spans
    )
    assert_same(Trajectory.from_csv(out / "trajectories.csv"), reference.run(replace(sc, faults=applied)).trajectory)


def live_faults(run: str, out: Path, freeze_until: float) -> None:
    """While ``run`` runs: ``orchestrator fault`` asks to freeze agent 2 until ``freeze_until`` s, to
    crash agent 9 (none such) and agent 4, then to recover agent 4."""
    support.wait_for_pid(f"agents follower --id 4 --run {run}")
    endpoint = support.router_endpoint(run)
    support.wait_for_recorded_states(out / "run.mcap", agents=5, steps=100)
    ask = [
        sys.executable,
        "-m",
        "orchestrator",
        "fault",
        "--run",
        run,
        "--connect",
        endpoint,
        "--credentials",
        str(out / "secrets"),
    ]

    def request(*flags: str) -> None:
        asked = subprocess.run([*ask, *flags], cwd=REPO, text=True, capture_output=True, timeout=60)
        assert asked.returncode == 0, asked.stdout + asked.stderr

    request("--agent", "2", "--kind", "freeze", "--until", f"{freeze_until:g}")
    request("--agent", "9", "--kind", "crash")
    request("--agent", "4", "--kind", "crash")
    support.wait_for_recorded_event(out / "run.mcap", "out", "agent 4 out (crash)")
    request("--agent", "4", "--recover")  # a new process, from the state it had


def check_live_faults(out: Path, doc: dict[str, Any], freeze_until: int, n_steps: int) -> dict[str, Any]:
    """What :func:`live_faults` asked for was applied (a freeze, a crash and its recovery; agent 9
    refused); the crash's out interval."""
    (frozen,) = doc["faults"]["out"]["2"]
    assert frozen["kind"] == "freeze" and 0 < frozen["from_step"] < frozen["until_step"] == freeze_until
    (crashed,) = doc["faults"]["out"]["4"]
    events = [(e.kind, e.step, e.text) for e in orchestrator_events(out / "run.mcap")]
    assert crashed["kind"] == "crash" and crashed["until_step"] is not None, (crashed, events)
    assert crashed["from_step"] < crashed["until_step"] < n_steps
    assert (out / "logs" / "agent4.1.log").exists()  # restarted
    refused = [text for kind, _, text in events if kind == "rejected"]
    assert any("agent 9: no such agent" in t for t in refused), refused
    return crashed


def test_bad_fault_requests_and_runs_that_cannot_apply_faults(tmp_path: Path) -> None:
    ask = [sys.executable, "-m", "orchestrator", "fault", "--run", "nobody", "--connect", "tcp/127.0.0.1:9"]
    for flags, problem in (
        (["--agent", "1"], "--kind crash|freeze|isolate is needed"),
        (["--agent", "1", "--recover", "--until", "3"], "--recover and --until: give one"),
    ):
        res = subprocess.run([*ask, *flags], cwd=REPO, text=True, capture_output=True, timeout=60)
        assert res.returncode == 2 and problem in res.stderr, res.stderr
    for name, changes in (
        ("crash", {"faults": [{"at": 0.5, "agent": 1, "kind": "crash"}]}),
        ("join", {"follower2": {"join": 0.5}}),
    ):
        path = scenario(tmp_path, f"join-{name}", 1.0, **changes)
        res = up("--scenario", str(path), "--join", "--out", str(tmp_path / name), "--no-figures")
        assert res.returncode == 2 and "up --join cannot start or kill agent processes" in res.stderr, res.stderr


@REALTIME_RERUN
def test_isolate_and_crash_in_the_realtime_clock(tmp_path: Path) -> None:
    """Realtime: the graph without the agent is announced ahead; the crash is a SIGKILL when the wall
    clock reaches its step; an isolated follower hears nobody and comes back at its end."""
    path = scenario(
        tmp_path,
        "rt-faults",
        3.0,
        faults=[{"at": 1.0, "agent": 2, "kind": "isolate", "until": 2.0}, {"at": 1.5, "agent": 4, "kind": "crash"}],
    )
    out = tmp_path / "rt-faults"
    run_up(path, "tf-rtfaults", out, "--clock", "realtime", "--rtf", "0.25", "--max-late", "1")
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["faults"]["out"]["2"] == [
        {"kind": "isolate", "from_step": 1000, "until_step": 2000, "from_s": 1.0, "until_s": 2.0}
    ]
    assert doc["faults"]["out"]["4"][0]["from_step"] == 1500
    assert [(e["event"], e["agent"], e["step"]) for e in doc["faults"]["events"]] == [
        ("out", 2, 1000),
        ("out", 4, 1500),
        ("back", 2, 2000),
    ]
    states = recording.per_agent_states(out / "run.mcap")
    assert 1000 <= len(states[4]) <= 1600 and all(len(states[i]) == 3000 for i in (0, 1, 2, 3))
    # While isolated, follower 2 is in no edge of the graph announced for its time out.
    topologies = [m.msg for m in recording.control(out / "run.mcap") if isinstance(m.msg, pb.Topology)]
    during = [t for t in topologies if 1000 <= t.step < 2000]
    assert during and all(2 not in (e.dst, e.src) for t in during for e in t.edges)


def orchestrator_events(record: Path) -> list[pb.Event]:
    return [e for e in recording.events(record) if e.sender == 65535]


def agent_events(record: Path, agent: int, kind: str) -> list[pb.Event]:
    return [e for e in recording.events(record) if e.sender == agent and e.kind == kind]


def assert_held_still(out: Path, agent: int, planned: tuple[int, int | None]) -> tuple[int, int]:
    """Agent ``agent`` held still from its ``frozen`` event to its ``resumed`` one, and sent nothing
    in between; both at the planned steps unless the agent's event names the step it was told."""
    (frozen,), (resumed,) = (
        agent_events(out / "run.mcap", agent, "frozen"),
        agent_events(out / "run.mcap", agent, "resumed"),
    )
    for event, step in ((frozen, planned[0]), (resumed, planned[1])):
        assert event.step == step or f"(told step {step})" in event.text, (event, planned)
    steps = {s.step for s in recording.per_agent_states(out / "run.mcap")[agent]}
    assert not steps & set(range(frozen.step, resumed.step)), "states sent while frozen"
    assert {frozen.step - 1, resumed.step} <= steps
    return frozen.step, resumed.step


@REALTIME_RERUN
def test_freeze_a_restart_with_until_and_a_join_in_the_realtime_clock(tmp_path: Path) -> None:
    """Realtime: the commands go out ahead naming their step; a restarted robot is back at its step
    if its new process was ready in time (else later, and the events say so); the others converge."""
    path = scenario(
        tmp_path,
        "rt-back",
        8.0,
        follower3={"join": 1.0},
        faults=[
            {"at": 1.5, "agent": 2, "kind": "freeze", "until": 2.5},
            {"at": 2.0, "agent": 4, "kind": "crash", "until": 3.0},
        ],
    )
    out = tmp_path / "rt-back"
    res = run_up(path, "tf-rtback", out, "--clock", "realtime", "--rtf", "0.25", "--max-late", "1")
    doc = json.loads((out / "metrics.json").read_text())
    spans = doc["faults"]["out"]
    assert spans["2"] == [{"kind": "freeze", "from_step": 1500, "until_step": 2500, "from_s": 1.5, "until_s": 2.5}]
    assert spans["3"] == [{"kind": "join", "from_step": 0, "until_step": 1000, "from_s": 0.0, "until_s": 1.0}]
    (crashed,) = spans["4"]
    # back at its step, or later if its new process was not ready then: on a machine loaded beyond its
    # cores the new process may not even be ready before the run ends (it then stays out, and says so)
    back = crashed["until_step"]
    assert crashed["kind"] == "crash" and crashed["from_step"] == 2000, crashed
    assert back is None or 3000 <= back < 8000, crashed
    assert [(e["event"], e["agent"], e["step"]) for e in doc["faults"]["events"]] == [
        ("back", 3, 1000),
        ("out", 2, 1500),
        ("out", 4, 2000),
        ("back", 2, 2500),
    ] + ([("back", 4, back)] if back is not None else [])
    events = orchestrator_events(out / "run.mcap")
    late = [e for e in events if e.kind == "late"]
    if back is None:
        assert [e.agents for e in late] == [[4]] and "agent 4 crash 2-end s" in res.stdout, res.stdout
    else:
        (came_back,) = [e for e in events if e.kind == "back" and e.agents == [4]]
        assert came_back.step == back and (back > 3000) == bool(late) == ("planned for step 3000" in came_back.text)
        assert f"agent 4 crash 2-{back / 1000:g} s" in res.stdout
    held, resumed = assert_held_still(out, 2, (1500, 2500))
    (started,) = agent_events(out / "run.mcap", 3, "resumed")
    assert started.step == 1000 or "(told step 1000)" in started.text, started
    traj = Trajectory.from_csv(out / "trajectories.csv")
    # Frozen, it went on from the state of its freeze step (one step from the last it sent), while the
    # others moved on.
    moved = [np.abs(traj.x[i][resumed] - traj.x[i][held - 1]).max() for i in (2, 1)]
    assert moved[0] < 0.1 < moved[1], moved
    first = int(np.flatnonzero(np.isfinite(traj.x[3]).all(axis=1))[0])
    assert first == started.step and np.array_equal(traj.x[3][first], FOUR["followers"][2]["initial"])
    # The restart goes on from the plant outputs the crashed robot reported last (named in the event).
    (crash,) = [e for e in events if e.kind == "out" and e.agents == [4]]
    since = int(crash.text.rsplit("at step ", 1)[1].rstrip(")"))
    (reported,) = [
        st.x for st in recording.statuses(out / "run.mcap")[4] if st.kind == pb.AgentStatus.REACHED and st.step == since
    ]
    assert since <= 2000 and (back is None or np.array_equal(traj.x[4][back], reported))
    # Killed when the wall clock reached step 2000 (give or take a loaded machine's 0.5 s).
    end = back if back is not None else len(traj.x[4])
    lived = np.flatnonzero(np.isfinite(traj.x[4][:end]).all(axis=1))
    assert since - 1 <= lived[-1] < 2250 and np.isnan(traj.x[4][lived[-1] + 1 : end]).all(), (since, lived[-1])
    # Converging: within twice the band most of the last 2 s (the realtime data flow can stall for a
    # few hundred ms on a loaded machine, seen as stale links and deadline misses in the telemetry: a
    # median, not the maximum; a fresh-clone CI run on 2 cores ended at 0.067-0.100 m, lockstep < 0.05).
    settled = [median_error(traj, i, 6.0) for i in (1, 2, 3, 4)]
    assert all(e < 2 * BAND for e in settled[:3]), settled


@REALTIME_RERUN
def test_orchestrator_fault_on_a_running_realtime_swarm(tmp_path: Path, swarm_in_background) -> None:
    """Realtime: each request is applied from a step ~250 ms of wall time ahead, as a scheduled fault
    beginning there; the recovered robot's new process comes in from the first step after it is READY."""
    path = scenario(tmp_path, "rt-live", 14.0)
    out, run = tmp_path / "rt-live", "tf-rtlive"
    proc = swarm_in_background(
        "--scenario",
        str(path),
        "--run",
        run,
        "--out",
        str(out),
        "--no-figures",
        "--clock",
        "realtime",
        "--rtf",
        "0.25",  # 4 ms a step: at 0.5, beside a second suite, its fault requests could not connect in time
        "--max-late",
        "1",
    )
    live_faults(run, out, freeze_until=10.0)
    text, _ = proc.communicate(timeout=240)
    no_orphans(run)
    assert proc.returncode == 0, text
    doc = json.loads((out / "metrics.json").read_text())
    crashed = check_live_faults(out, doc, freeze_until=10000, n_steps=14000)
    frozen = doc["faults"]["out"]["2"][0]
    assert_held_still(out, 2, (frozen["from_step"], 10000))
    events = orchestrator_events(out / "run.mcap")
    assert [(e.kind, e.step) for e in events if e.kind in ("out", "back") and e.agents == [4]] == [
        ("out", crashed["from_step"]),
        ("back", crashed["until_step"]),
    ]
    # Recovered ~250 ms after the request: too soon for a new process, which comes in once READY.
    (late,) = [e for e in events if e.kind == "late"]
    assert crashed["from_step"] < late.step < crashed["until_step"] and late.agents == [4]
    (started,) = agent_events(out / "run.mcap", 4, "resumed")
    assert started.step == crashed["until_step"] or f"(told step {crashed['until_step']})" in started.text
