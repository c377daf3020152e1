"""A flood on a neighbour's key (issue 16), against real runs: ``tests/support/flood.py`` puts well-formed
state samples of agent 2 on ``state/2`` (a declared publisher, congestion control BLOCK) from the
first ``state/1`` sample on, as a burst (30,000 as fast as the router takes them) or a sustained
flood (a bounded rate).

Before the agents took their neighbours' samples with callbacks that never block
(:mod:`agents.wire.state_intake`), the burst wedged the run every time (exit 3 "no progress", nobody
named; router RSS ~190 MB, followers 160-270 MB). With ``--insecure`` nothing stops the flooder at
the router, so the agents' intake takes the whole flood: the run must finish equal to the
reference, the agents that read ``state/2`` (1 and 3) must have rejected and counted it, every
process of the run must stay under ``RSS_BOUND_MB`` and nothing may be left behind. With
credentials the flooder holds agent 2's: it is a second session of agent 2's role, and the run
stops at once, exit 3, naming agent 2 (:mod:`orchestrator.launch.impostors`).

``RSS_BOUND_MB``: measured peaks on this 2-core machine, paper scenario, 3 s — without a flood
router 66 MB, agents 76-77 MB; with the 30,000 burst router 89 MB, agents at most 87 MB; with
30,000 puts at ~1,700/s router 72 MB, agents at most 87 MB. 150 MB is about twice the flood-free
peak and below every follower's figure before the fix. The router holds the recorder, which records
the whole flood, so its peak follows how far the writer falls behind on a loaded machine: 76-130 MB
in 12 burst runs here with 2-4 CPU burners beside the test, and 153 MB once in CI on a fresh 2-core
machine; ``ROUTER_RSS_BOUND_MB`` (200 MB) bounds that. Beside a second suite it once reached 396 MB:
the recorder's drain thread starved while Zenoh's channel of 65,536 samples held each one's receive
buffer; the channel now holds 1,024 and the backlog is bounded (:mod:`orchestrator.record.intake`).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from swarm.analysis.trajectory import Trajectory
from tests.support import (
    REPO,
    PeakRss,
    assert_same,
    kill_run,
    no_orphans,
    reference_of,
    router_endpoint,
    up_background,
    wait_for_line,
    wait_for_pid,
)

pytestmark = pytest.mark.slow

RSS_BOUND_MB = 150.0
ROUTER_RSS_BOUND_MB = 200.0
FLOOD_AS_LIMIT = 4 << 30  # bytes of address space for the flooding process (prlimit --as)


def _flooded_run(tmp_path: Path, run: str, count: int, rate: float | None, secure: bool = False) -> None:
    out = tmp_path / run
    proc = up_background(
        "--duration", "3.0", "--run", run, "--out", str(out), "--no-figures", *(() if secure else ("--insecure",))
    )
    rogue = None
    try:
        with PeakRss(run) as rss:
            endpoint = router_endpoint(run)
            wait_for_pid(f"agents follower --id 3 --run {run}( |$)")
            wait_for_line(out / "logs" / "router.log", "ready")  # its link watch is up (test_security)
            creds = str(out / "secrets") if secure else "-"
            rogue = subprocess.Popen(
                [
                    "prlimit",
                    f"--as={FLOOD_AS_LIMIT}",
                    "--",
                    sys.executable,
                    "tests/support/flood.py",
                    run,
                    endpoint,
                    creds,
                ]
                + ["agent-2", "2", str(count), *([str(rate)] if rate else [])],
                cwd=REPO,
                stdout=subprocess.PIPE,
                text=True,
            )
            assert rogue.stdout is not None and rogue.stdout.readline().startswith("connected")
            text, _ = proc.communicate(timeout=240)
            if rogue.poll() is None:  # still flooding (a run's router gone under it)
                rogue.kill()
            rogue.wait(timeout=30)
            # read(), not communicate(): readline() above may hold "flooding" in its buffer, which
            # communicate() would bypass (it reads the pipe's descriptor directly)
            flood_out = rogue.stdout.read()
    except BaseException:
        kill_run(run)
        raise
    finally:
        for p in (proc, rogue):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
    no_orphans(run)
    over = {
        role: mb for role, mb in rss.peak.items() if mb > (ROUTER_RSS_BOUND_MB if role == "router" else RSS_BOUND_MB)
    }
    assert not over, f"peak RSS above {RSS_BOUND_MB} MB (router {ROUTER_RSS_BOUND_MB} MB): {over} (all: {rss.peak})"
    assert {"router", "agent-0", "agent-3"} <= set(rss.peak), rss.peak
    if secure:  # a second session of agent 2's role: the run stops at once, naming it
        assert proc.returncode == 3 and "error: a second session authenticated as agent-2" in text, text
        return
    assert "flooding" in flood_out, flood_out
    if proc.returncode == 3:  # the other acceptable end: at once, naming the flooded role and key
        assert "agent-2" in text and f"swarm/{run}/state/2" in text, text
        return
    assert proc.returncode == 0, text
    assert_same(Trajectory.from_csv(out / "trajectories.csv"), reference_of(out))
    rejected = json.loads((out / "metrics.json").read_text())["rejected"]
    counted = {
        r["agent"]: r["count"] for r in rejected if r["key"].endswith("/state/2") and r["reason"] == "no-source-info"
    }
    # Counted as they came (what came after an agent's last report is not in the recording).
    assert set(counted) == {1, 3} and min(counted.values()) > 0, rejected


def test_a_burst_on_a_neighbours_key_neither_wedges_nor_bloats_a_lockstep_run(tmp_path: Path) -> None:
    _flooded_run(tmp_path, "t-flood-burst", 30_000, None)


def test_a_flooder_holding_agent_2s_credential_stops_a_secure_run_naming_agent_2(tmp_path: Path) -> None:
    _flooded_run(tmp_path, "t-flood-secure", 30_000, None, secure=True)


def test_a_sustained_flood_on_a_neighbours_key_neither_wedges_nor_bloats_a_lockstep_run(tmp_path: Path) -> None:
    _flooded_run(tmp_path, "t-flood-rate", 10_000, 2_000.0)
