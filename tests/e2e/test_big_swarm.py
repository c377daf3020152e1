"""A swarm of tens of robot processes on one host: started a window at a time, run to the end,
equal to the reference; and a run that fails during the start-up says what is missing.

The 100-robot figures come from ``python -m orchestrator bench`` (``ring-100``), not from here: a
ring of 30 followers (31 processes) is what fits the suite's budget on 2 loaded cores.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from swarm.analysis.trajectory import Trajectory
from tests.support import assert_same, no_orphans, reference_of, up

pytestmark = pytest.mark.slow


def test_a_ring_of_30_starts_paced_runs_to_the_end_and_equals_the_reference(tmp_path: Path) -> None:
    out = tmp_path / "ring30"
    # A window of 8 makes the launch wait for agents to be ready (31 processes, 8 starting at once).
    res = up(
        *("--topology", "ring", "--agents", "30", "--duration", "0.1", "--launch-window", "8"),
        *("--run", "t-ring30", "--out", str(out), "--no-figures"),
    )
    assert res.returncode == 0, res.stdout + res.stderr
    no_orphans("t-ring30")
    assert "31 agents ready in" in res.stdout, res.stdout
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["recorded_states"] == doc["published_states"] == {str(i): 100 for i in range(31)}
    assert_same(Trajectory.from_csv(out / "trajectories.csv"), reference_of(out))


def test_a_fault_during_the_start_up_is_one_line_naming_the_agents_not_ready(tmp_path: Path) -> None:
    out = tmp_path / "early"
    # One agent at a time (the leader starts beside the router, the rest one by one once the conductor
    # is there): no follower can import, open its session and announce READY within 50 ms, so the run
    # stops before step 0 with the last agents not ready. Which ones depends on the machine's load: the
    # leader may have been ready by then, and an orchestrator starved for longer than an agent's
    # start-up finds that agent's READY waiting for it, which is progress (beside a second suite,
    # agents 0 and 1 were ready and 2-3 not).
    res = up(
        *("--topology", "paper", "--duration", "0.2", "--ready-timeout", "0.05", "--launch-window", "1"),
        *("--run", "t-early", "--out", str(out), "--no-figures"),
    )
    text = res.stdout + res.stderr
    assert res.returncode == 3, text
    no_orphans("t-early")
    assert "no progress for 0.05 s while waiting for " in text, text
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["started"] is False and doc["outcome"] == "fault", doc
    not_ready = doc["agents_not_ready"]
    assert not_ready and not_ready == list(range(not_ready[0], 4)), not_ready  # launched in order
    named = f"agents {not_ready[0]}-3" if len(not_ready) > 1 else "agent 3"
    said = f"({4 - len(not_ready)} of 4 agents ready; not ready: {named})"
    assert f"no results: the run stopped during start-up, before step 0 {said}" in text, text
    assert "could not build the report" not in text and "zip()" not in text, text
    assert not (out / "trajectories.csv").exists()
