"""Faults of a real swarm run: killed, interrupted, terminated, hung or forged processes, NaN states.

Each is named, stops the run with its exit code, and leaves no process of the run behind.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import tomli_w

from orchestrator.record import recording
from orchestrator.record.replay import from_recording
from swarm.scenario.model import load
from tests.support import (
    REPO,
    assert_same,
    kill_run,
    no_orphans,
    reference_of,
    router_endpoint,
    up,
    up_background,
    wait_for_pid,
    wait_for_recorded_states,
)

pytestmark = pytest.mark.slow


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
        no_orphans(run, within=5.0)  # they end by themselves (before the clean-up below kills them)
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
    proc = up_background(
        "--topology",
        "ring",
        "--agents",
        "6",
        "--duration",
        "30",
        "--run",
        run,
        "--out",
        str(tmp_path / "launch"),
        "--no-figures",
    )
    try:
        wait_for_pid(f"agents follower --id 1 --run {run}")  # the launch is under way
        proc.send_signal(sig)
        text, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    no_orphans(run, within=5.0)
    assert proc.returncode == (130 if sig == signal.SIGINT else -sig), text


def test_roles_that_are_not_children_of_up_end_when_it_is_killed(tmp_path: Path) -> None:
    """The compose layout on loopback: router, recorder and agents started by hand, `up --join`
    killed outright. They watch the orchestrator's liveliness token and end by themselves."""
    from orchestrator.launch.router import free_port

    run, out = "t-gone", tmp_path / "gone"
    out.mkdir()
    scenario = out / "scenario-in.toml"
    scenario.write_text((REPO / "scenarios" / "paper.toml").read_text().replace("duration = 10.0", "duration = 60.0"))
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    py = [sys.executable, "-m"]
    roles = [
        subprocess.Popen(
            [*py, "orchestrator", "router", "--listen", endpoint, "--run", run, "--exit-after-stop", "1"], cwd=REPO
        )
    ]
    orchestrator = None
    try:
        roles.append(
            subprocess.Popen(
                [
                    *py,
                    "orchestrator",
                    "record",
                    "--run",
                    run,
                    "--connect",
                    endpoint,
                    "--out",
                    str(out / "run.mcap"),
                    "--scenario",
                    str(scenario),
                ],
                cwd=REPO,
            )
        )
        roles += [
            subprocess.Popen(
                [
                    *py,
                    "agents",
                    "leader" if i == 0 else "follower",
                    "--id",
                    str(i),
                    "--run",
                    run,
                    "--scenario",
                    str(scenario),
                    "--connect",
                    endpoint,
                ],
                cwd=REPO,
            )
            for i in range(4)
        ]
        orchestrator = up_background(
            "--join",
            "--connect",
            endpoint,
            "--run",
            run,
            "--scenario",
            str(scenario),
            "--no-record",
            "--record",
            str(out / "run.mcap"),
            "--out",
            str(out),
            "--no-figures",
            "--insecure",
        )
        wait_for_recorded_states(out / "run.mcap", agents=4, steps=200)
        orchestrator.kill()
        orchestrator.wait(10)
        # its lease (1 s) runs out at the router, its token then stays away for the watch's grace
        # (agents/run_watch.py: 3 s), then each role ends by itself (the router 1 s after)
        deadline = time.monotonic() + 10.0
        while any(p.poll() is None for p in roles) and time.monotonic() < deadline:
            time.sleep(0.1)
        alive = [p.args[3:5] for p in roles if p.poll() is None]
        assert not alive, f"still running 10 s after the orchestrator was killed: {alive}"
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
        endpoint = router_endpoint("t-rogue")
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
    no_orphans("t-nan")
    assert recording.is_finished(tmp_path / "nan" / "run.mcap")
    doc = json.loads((tmp_path / "nan" / "metrics.json").read_text())
    assert doc["outcome"] == "fault" and doc["outcome_agents"] == [2] and "non-finite" in doc["outcome_reason"]
    assert "FAULTED RUN" in res.stdout
    # What was really published: nobody got far past the blow-up at 0.2 s of 1 s.
    assert all(n < 1000 for n in doc["published_states"].values()), doc["published_states"]
    assert all(doc["recorded_states"][i] <= n for i, n in doc["published_states"].items())
