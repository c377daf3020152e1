"""Verdicts of real runs: a swarm of FMUs (the in-process reference runner, bit-identical to ``up``)
whose follower starts ahead of its place and backs into it is named reversed in the table and in
``metrics.json``; the radio scenario's robots all drive forward (tests/test_radio.py checks its verdicts).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import tomli_w

from tests.support import REPO


def _backing_scenario(tmp_path: Path) -> Path:
    """The paper's swarm with follower 1 starting 3.5 m ahead of the leader (the paper's consensus has no
    offsets), for 1.5 s: on the sliding surface its speed error must be about -8 * 3.5 m/s, it backs in."""
    table = tomllib.loads((REPO / "scenarios" / "paper.toml").read_text())
    table.pop("variants", None)
    table["run"]["duration"] = 1.5
    table["followers"][0]["initial"] = [6.0, 4.5, 1.0, 0.5 * math.pi]  # the leader is at (6, 1), heading +y
    path = tmp_path / "backing.toml"
    path.write_text(tomli_w.dumps(table))
    return path


@pytest.mark.slow
def test_a_real_swarm_that_backs_into_place_is_named_reversed(tmp_path: Path) -> None:
    out = tmp_path / "run"
    done = subprocess.run(
        [sys.executable, "-m", "orchestrator", "reference", "--scenario", str(_backing_scenario(tmp_path))]
        + ["--out", str(out), "--no-figures"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=REPO,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["followers"]["1"]["verdict"] == "reversed" and doc["swarm"]["verdict"] == "reversed"
    assert doc["steady_window"]["short"]
    assert "REVERSED" in done.stdout and "run too short" in done.stdout
    assert (out / "metrics.txt").read_text().count("REVERSED") == 2  # follower 1 and the swarm
