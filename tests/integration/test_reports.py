"""Honest reports: an override error names its flag; outcomes and counts (see also test_swarm)."""

from __future__ import annotations

from pathlib import Path

from orchestrator.record.replay import process_misses
from orchestrator.results.fault_report import kills
from orchestrator.results.outcome import Outcome, existing, realtime_check
from tests.support import up


def test_an_override_error_names_its_flag_not_the_scenario_file(tmp_path: Path) -> None:
    res = up("--h", "0", "--run", "t-h0", "--out", str(tmp_path / "h0"), timeout=60)
    assert res.returncode == 2
    assert res.stderr.strip() == "error: --h 0: must be > 0 (got 0.0)", res.stderr


def test_two_overrides_that_clash_are_both_named(tmp_path: Path) -> None:
    res = up("--h", "0.002", "--duration", "0.001", "--run", "t-clash", "--out", str(tmp_path / "c"), timeout=60)
    assert res.returncode == 2
    assert "--h 0.002, --duration 0.001 together" in res.stderr and "paper.toml" not in res.stderr, res.stderr


def test_realtime_validity_names_the_worst_agent() -> None:
    assert realtime_check({0: 5, 1: 10}, {0: 1000, 1: 1000}, 0.01) is None
    bad = realtime_check({0: 5, 1: 300, 2: 20}, {0: 1000, 1: 1000, 2: 1000}, 0.01)
    assert bad is not None and bad.status == "invalid" and bad.exit_code == 4 and bad.agents == (1, 2)
    assert "agent 1 was late on 300 of 1000 steps (30.0%)" in bad.reason and "--max-late 0.01" in bad.reason
    assert Outcome.fault("agent 3 stopped", [3]).as_json() == {
        "outcome": "fault",
        "outcome_reason": "agent 3 stopped",
        "outcome_agents": [3],
    }


def test_deadline_misses_add_up_over_the_processes_of_a_restarted_robot() -> None:
    """Each process counts its late steps from 0: a robot killed at step 300 and restarted later
    was late on what its first process and its second counted, not on the second's count only."""
    batches = [(1100, 4), (0, 3), (100, 5), (200, 9), (1000, 1)]  # (first step, cumulative misses)
    assert process_misses(batches) == 9  # one process: its last count
    assert process_misses(batches, [300]) == 9 + 4
    assert process_misses(batches, [300, 2000]) == 9 + 4  # a kill without a restart adds nothing
    assert process_misses([(0, 3), (100, 5), (600, 6)]) == 6  # a freeze's gap: the same process
    assert kills(
        [
            {"event": "out", "kind": "crash", "agent": 2, "step": 300},
            {"event": "back", "kind": "crash", "agent": 2, "step": 1000},
            {"event": "out", "kind": "freeze", "agent": 3, "step": 400},
        ]
    ) == {2: [300]}


def test_the_file_list_is_what_exists(tmp_path: Path) -> None:
    (tmp_path / "run.mcap.part").write_bytes(b"x")
    (tmp_path / "metrics.json").write_text("{}")
    listed = existing([tmp_path / "run.mcap", tmp_path / "metrics.json", tmp_path / "gone.csv"])
    assert listed == [
        f"{tmp_path / 'run.mcap.part'} (not finalized; readable up to its last chunk)",
        str(tmp_path / "metrics.json"),
    ]
