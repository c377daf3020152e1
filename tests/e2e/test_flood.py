"""A flood on a neighbour's key by a second holder of that neighbour's credential (issue 16), against
real secure runs: a router with access control, real agent processes, ``tests/support/flood.py`` with agent
2's credential putting well-formed state samples on ``state/2`` (congestion control BLOCK) from the
first ``state/1`` sample on.

Before the agents took their neighbours' samples with callbacks that never block
(:mod:`agents.wire.state_intake`), a burst of 30,000 such puts wedged the run every time (exit 3 "no
progress", nobody named; router RSS ~190 MB, followers 160-270 MB). Now the run must finish equal
to the reference, the agents that read ``state/2`` (1 and 3) must have rejected and counted the
flood, every process of the run must stay under ``RSS_BOUND_MB`` and nothing may be left behind; or,
the only other acceptable end, the run stops with exit 3 naming agent 2's role and key.

``RSS_BOUND_MB``: measured peaks on this 2-core machine, paper scenario, 3 s, credentials on —
without a flood router 66 MB, agents 76-77 MB; with the 30,000 burst router 89 MB, agents at most
87 MB; with 30,000 puts at ~1,700/s router 72 MB, agents at most 87 MB. 150 MB is about twice the
flood-free peak and below every follower's figure before the fix.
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
    wait_for_pid,
)

pytestmark = pytest.mark.slow

RSS_BOUND_MB = 150.0
FLOOD_AS_LIMIT = 4 << 30  # bytes of address space for the flooding process (prlimit --as)


def _flooded_run(tmp_path: Path, run: str, count: int, rate: float | None) -> None:
    out = tmp_path / run
    proc = up_background("--duration", "3.0", "--run", run, "--out", str(out), "--no-figures")
    rogue = None
    try:
        with PeakRss(run) as rss:
            endpoint = router_endpoint(run)
            wait_for_pid(f"agents follower --id 3 --run {run}( |$)")
            rate_arg = [str(rate)] if rate else []
            rogue = subprocess.Popen(
                [
                    *("prlimit", f"--as={FLOOD_AS_LIMIT}", "--"),
                    *(sys.executable, "tests/support/flood.py", run, endpoint, str(out / "secrets"), "agent-2", "2"),
                    *(str(count), *rate_arg),
                ],
                cwd=REPO,
                stdout=subprocess.PIPE,
                text=True,
            )
            assert rogue.stdout is not None and rogue.stdout.readline().startswith("connected")
            text, _ = proc.communicate(timeout=240)
            flood_out, _ = rogue.communicate(timeout=120)
    except BaseException:
        kill_run(run)
        raise
    finally:
        for p in (proc, rogue):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
    no_orphans(run)
    assert "flooding" in flood_out and f"sent {count}" in flood_out, flood_out
    over = {role: mb for role, mb in rss.peak.items() if mb > RSS_BOUND_MB}
    assert not over, f"peak RSS above {RSS_BOUND_MB} MB: {over} (all: {rss.peak})"
    assert {"router", "agent-0", "agent-3"} <= set(rss.peak), rss.peak
    if proc.returncode == 3:  # the other acceptable end: at once, naming the flooded role and key
        assert "agent-2" in text and f"swarm/{run}/state/2" in text, text
        return
    assert proc.returncode == 0, text
    assert_same(Trajectory.from_csv(out / "trajectories.csv"), reference_of(out))
    rejected = json.loads((out / "metrics.json").read_text())["rejected"]
    counted = {
        r["agent"]: r["count"] for r in rejected if r["key"].endswith("/state/2") and r["reason"] == "no-source-info"
    }
    assert set(counted) == {1, 3} and min(counted.values()) > count // 10, rejected


def test_a_burst_on_a_neighbours_key_neither_wedges_nor_bloats_a_lockstep_run(tmp_path: Path) -> None:
    _flooded_run(tmp_path, "t-flood-burst", 30_000, None)


def test_a_sustained_flood_on_a_neighbours_key_neither_wedges_nor_bloats_a_lockstep_run(tmp_path: Path) -> None:
    _flooded_run(tmp_path, "t-flood-rate", 10_000, 2_000.0)
