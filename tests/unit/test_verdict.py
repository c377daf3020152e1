"""Verdicts that cannot mislead: a robot driving backwards is named, a run too short to tell says so.

Trajectories are built in memory (no processes): a leader driving straight at 1 m/s and WMR followers
exactly in place in the consensus coordinates of eq. (31), either driving forwards or backwards
(speed -v, heading phi + pi: the same z). A real swarm that backs into place: tests/test_verdict_runs.py.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from orchestrator.view import figures
from swarm import wmr
from swarm.analysis import metrics, verdict
from swarm.analysis.trajectory import Trajectory

OFFSETS = {1: [-1.0, 1.0, 0.0, 0.0], 2: [-1.0, -1.0, 0.0, 0.0]}


def straight_run(duration: float, backwards: tuple[int, ...] = (), h: float = 0.01) -> Trajectory:
    """Leader along x at 1 m/s; followers at their offsets with a decaying position error; the
    followers in ``backwards`` drive backwards (v = -1, phi = pi) from t = 0.5 s on."""
    n = round(duration / h)
    agents = (0, 1, 2)
    tr = Trajectory.allocate(h, n, agents, dict.fromkeys(agents, "wmr"), OFFSETS, dict.fromkeys(agents, 4), 4, 2)
    t = tr.t
    tr.x[0][:] = np.column_stack([t, np.zeros_like(t), np.ones_like(t), np.zeros_like(t)])
    for i in (1, 2):
        tr.x[i][:] = tr.x[0]
        tr.x[i][:, 0] += OFFSETS[i][0] + 0.5 * np.exp(-8.0 * t)
        tr.x[i][:, 1] += OFFSETS[i][1]
        if i in backwards:
            late = t >= 0.5
            tr.x[i][late, 2] = -1.0
            tr.x[i][late, 3] = math.pi
        tr.u[i][:] = 0.0
        tr.s[i][:] = 0.0
    for i in agents:
        tr.z[i][:] = [wmr.z_from_x(x) for x in tr.x[i]]  # eq. (31)
    tr.sigma[:] = 0
    return tr


def test_the_backwards_robot_is_in_place_in_z_but_reversed_in_the_verdict() -> None:
    tr = straight_run(10.0, backwards=(2,))
    np.testing.assert_allclose(tr.z_errors(2)[-1], 0.0, atol=1e-12)  # eq. (31) cannot tell
    summary = metrics.summarize(tr)
    f1, f2 = summary["followers"]["1"], summary["followers"]["2"]
    assert f1["verdict"] == "yes" and f1["consensus_reached"] and not f1["reversed"]
    assert f2["position_consensus"] and f2["reversed"] and f2["backwards_fraction"] == 1.0
    assert f2["verdict"] == "reversed" and not f2["consensus_reached"]
    assert summary["swarm"]["verdict"] == "reversed" and summary["swarm"]["reversed"] == ["2"]
    assert summary["swarm"]["position_consensus"] and not summary["swarm"]["consensus_reached"]
    assert not summary["steady_window"]["short"]
    table = metrics.format_table(summary)
    rows = {line.split("|")[1].strip(): line.split("|")[-2].strip() for line in table.splitlines() if "|" in line}
    assert rows["1"] == "yes" and rows["2"] == "REVERSED" and rows["swarm"] == "REVERSED"
    assert "note: reversed: follower 2 drives backwards" in table
    assert json.loads(json.dumps(summary, allow_nan=False)) == summary


def test_a_three_second_run_says_its_steady_window_is_short() -> None:
    summary = metrics.summarize(straight_run(3.0))
    window = summary["steady_window"]
    assert window["short"] and window["clipped"] and window["nominal"] == [3.0, 10.0]
    assert window["used"] == pytest.approx([1.495, 2.99]) and window["min_duration"] == 4.0
    assert "run too short: it ends at 3 s" in window["note"] and summary["notes"][0] == window["note"]
    table = metrics.format_table(summary)
    assert "SHORT RUN" in table and "note: run too short" in table
    # the errors settled and stayed for the hold: a yes, but the short window is said next to it
    assert summary["swarm"]["verdict"] == "yes"
    # a 4 s run (4000 steps, last one at 3.99 s) is long enough
    assert not metrics.summarize(straight_run(4.0))["steady_window"]["short"]


def test_an_unsettled_follower_of_a_short_run_is_too_short_not_no() -> None:
    for duration, expected in ((3.0, "too short"), (6.0, "no")):
        tr = straight_run(duration)
        tr.x[1][:, 1] += 0.3  # never in the 0.05 m band
        summary = metrics.summarize(tr)
        assert summary["followers"]["1"]["verdict"] == expected
        assert summary["swarm"]["verdict"] == expected and not summary["swarm"]["consensus_reached"]


def test_speed_and_heading_must_settle_too() -> None:
    tr = straight_run(10.0)
    tr.x[1][:, 2] += 0.5  # in place, but 0.5 m/s too fast (a velocity band of 0.3)
    summary = metrics.summarize(tr)
    f1 = summary["followers"]["1"]
    assert f1["position_consensus"] and f1["ev"]["settle_time"] is None and f1["verdict"] == "no"


def test_swarm_verdict_order_and_out() -> None:
    assert verdict.swarm_verdict(["yes", "too short", "no", "reversed"]) == "reversed"
    assert verdict.swarm_verdict(["yes", "too short", "no"]) == "no"
    assert verdict.swarm_verdict(["yes", "too short", "out"]) == "too short"
    assert verdict.swarm_verdict(["yes", "out"]) == "yes"
    assert verdict.swarm_verdict(["out", "out"]) == "out"


def test_integrator_followers_are_never_reversed() -> None:
    """An integrator's speed and heading are derived from z (|(z3, z4)|, atan2): nothing to reverse."""
    tr = Trajectory.allocate(0.01, 600, (0, 1), dict.fromkeys((0, 1), "integrator"), {}, {0: 4, 1: 4}, 4, 2)
    tr.z[0][:] = np.column_stack([tr.t, 0 * tr.t, 1 + 0 * tr.t, 0 * tr.t])
    tr.z[1][:] = tr.z[0]
    tr.x[0][:], tr.x[1][:] = tr.z[0], tr.z[1]
    f = metrics.summarize(tr)["followers"]["1"]
    assert f["backwards_fraction"] is None and not f["reversed"] and f["verdict"] == "yes"


def test_the_figures_name_the_reversed_robot_and_do_not_wrap() -> None:
    tr = straight_run(10.0, backwards=(2,))
    tr.x[2][tr.t >= 5.0, 3] = -math.pi + 1e-3  # across the wrap: wrapped, ephi jumps by ~2 pi
    (panel,) = figures.yaw_errors(tr).panels
    assert [s.label for s in panel.series] == ["i = 1", "i = 2 (reversed)"]
    late = panel.series[1].y[panel.series[1].t >= 1.0]
    assert np.all(np.abs(np.abs(late) - math.pi) < 1e-2) and np.ptp(late) < 1e-2  # one line, no blocks
    assert [label for _, label in panel.levels] == ["±π: heading reversed (driving backwards)", ""]
    assert figures.paths(tr).paths[2].label == "i = 2 (reversed)"
    assert figures.paths(tr).headings[2] == pytest.approx(-math.pi + 1e-3)
    styles = [s.style for s in figures.position_errors(tr).panels[0].series]
    assert styles[0] != styles[1]  # followers whose errors coincide stay distinguishable
