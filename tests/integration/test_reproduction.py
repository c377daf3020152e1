"""The paper's section 6, reproduced by the in-process reference runner with the real FMUs.

The acceptance criteria of the reproduction (docs/recipes/reproduce-the-paper.md): every follower's
X and Y errors enter and stay within ±0.05 by 0.8 s with a steady amplitude ≤ 0.03 over [3, 10] s;
velocity and yaw errors settle into their steady bands within 1 s; the sliding variables reach
their band; the formation holds its offsets; ref. [30]'s protocol is slower and worse.
"""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator.conduct import reference
from orchestrator.launch.scenario_choice import paper_path
from swarm.analysis import metrics
from swarm.scenario.model import load

pytestmark = pytest.mark.slow  # multi-process runs or module fixtures of several seconds each


@pytest.fixture(scope="module")
def runs() -> dict[str, dict]:
    out = {}
    for name, variants in {"smc": [], "formation": ["formation"], "pt30": ["pt30"], "sat": ["smc-sat"]}.items():
        traj = reference.run(load(paper_path(), variants)).trajectory
        out[name] = {"traj": traj, "summary": metrics.summarize(traj)}
    return out


@pytest.mark.parametrize("name", ["smc", "formation", "sat"])
def test_smcp_meets_the_papers_figures(runs: dict, name: str) -> None:
    summary = runs[name]["summary"]
    for i in ("1", "2", "3"):
        f = summary["followers"][i]
        assert f["position"]["settle_time"] <= 0.8, (i, f["position"])
        assert f["position"]["steady_max"] <= 0.03, (i, f["position"])
        assert f["ev"]["settle_time"] <= 1.0 and f["ephi"]["settle_time"] <= 1.0, (i, f["ev"], f["ephi"])
        assert f["S"]["reach_time"] is not None and f["S"]["reach_time"] <= 1.0, (i, f["S"])
        assert f["consensus_reached"]


def test_formation_holds_the_offsets(runs: dict) -> None:
    traj = runs["formation"]["traj"]
    late = traj.t >= 3.0
    for i, p in zip((1, 2, 3), ([3.0, 3.0], [0.0, 4.24], [-3.0, 3.0]), strict=True):
        rel = traj.pose(i)[late, :2] - traj.pose(0)[late, :2]
        assert np.max(np.abs(rel - p)) < 0.03, i


def test_reference_30_is_slower_and_worse_in_steady_state(runs: dict) -> None:
    smc, pt30 = runs["smc"]["summary"]["swarm"], runs["pt30"]["summary"]["swarm"]
    assert pt30["position"]["steady_max"] > 2 * smc["position"]["steady_max"]
    assert pt30["position"]["iae"] > 2 * smc["position"]["iae"]
    slow = pt30["position"]["settle_time"]
    assert slow is None or slow > 2 * smc["position"]["settle_time"]


def test_boundary_layer_removes_the_chattering(runs: dict) -> None:
    sgn, sat = runs["smc"]["summary"]["swarm"]["chattering"], runs["sat"]["summary"]["swarm"]["chattering"]
    assert all(b < a / 100 for a, b in zip(sgn, sat, strict=True))
