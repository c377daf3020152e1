"""Honest reports: an override error names its flag; outcomes and counts (see also test_swarm)."""

from __future__ import annotations

from pathlib import Path

from orchestrator.run.outcome import Outcome, existing, realtime_check
from tests.conftest import up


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
    assert Outcome.fault("agent 3 stopped", [3]).as_json() == {"outcome": "fault", "outcome_reason": "agent 3 stopped",
                                                              "outcome_agents": [3]}


def test_the_file_list_is_what_exists(tmp_path: Path) -> None:
    (tmp_path / "run.mcap.part").write_bytes(b"x")
    (tmp_path / "metrics.json").write_text("{}")
    listed = existing([tmp_path / "run.mcap", tmp_path / "metrics.json", tmp_path / "gone.csv"])
    assert listed == [f"{tmp_path / 'run.mcap.part'} (not finalized; readable up to its last chunk)",
                      str(tmp_path / "metrics.json")]
