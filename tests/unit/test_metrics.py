"""Metrics against values computed by hand from closed-form signals."""

import json
import math

import numpy as np
import pytest

from swarm.analysis import metrics
from swarm.analysis.trajectory import Trajectory

H = 1e-3
K = 10_001  # 10 s at 1 kHz

# The closed forms below were worked out for these bands (narrower than the defaults).
OLD_BANDS = {"position": 0.05, "velocity": 0.1, "yaw": 0.1, "sliding": 0.05}


def first_step_below(amplitude, rate, band, h=H):
    """Settle time of amplitude*exp(-rate*t) sampled every h: the first k*h with the sample <= band."""
    return math.ceil(math.log(amplitude / band) / (rate * h)) * h


def closed_form_swarm(stuck_follower=None):
    """Leader: speed 1, heading just below pi. Follower i (1..3):
    ex = 0.5 i e^{-2t}, ey = 0.01 sin(2 pi t), ev = 0.2 i e^{-3t}, ephi = 0.3 e^{-4t} (across +-pi),
    S = i e^{-10t} [1, 0.5], u = [i (-1)^k, 0.5]."""
    offsets = {1: [3.0, 3.0], 2: [0.0, 4.24], 3: [-3.0, 3.0]}
    tr = Trajectory.allocate(H, K, range(4), dict.fromkeys(range(4), "wmr"), offsets, dict.fromkeys(range(4), 4), 4, 2)
    t = tr.t
    heading0 = math.pi - 0.05
    tr.x[0][:] = np.column_stack([t, 0.5 * t, np.ones(K), np.full(K, heading0)])
    alt = (-1.0) ** np.arange(K)
    for i in tr.followers:
        ex = 0.5 * i * np.exp(-2 * t) if i != stuck_follower else np.full(K, 0.3)
        ey = 0.01 * np.sin(2 * np.pi * t)
        ev = 0.2 * i * np.exp(-3 * t)
        phi = heading0 + 0.3 * np.exp(-4 * t)
        phi = np.where(phi > math.pi, phi - 2 * math.pi, phi)  # the plant reports a wrapped heading
        tr.x[i][:] = np.column_stack([t + offsets[i][0] + ex, 0.5 * t + offsets[i][1] + ey, 1 + ev, phi])
        tr.s[i][:] = i * np.exp(-10 * t)[:, None] * [1.0, 0.5]
        tr.u[i][:] = np.column_stack([i * alt, np.full(K, 0.5)])
    return tr


# ---------------------------------------------------------------------- signal metrics


def test_settle_time_of_an_exponential():
    t = np.arange(501) * 0.01
    assert metrics.settle_time(t, np.exp(-t), 0.05) == pytest.approx(3.0)  # ln 20 = 2.996 -> step 300


def test_settle_time_waits_for_the_last_entry():
    t = np.arange(6.0)
    assert metrics.settle_time(t, [1, 0.01, 0.01, 0.2, 0.01, 0.01], 0.05) == 4.0
    assert metrics.settle_time(t, [0.01] * 6, 0.05) == 0.0
    assert metrics.settle_time(t, [0.01] * 5 + [0.06], 0.05) is None
    assert metrics.settle_time(t, [1, 0.01, np.nan, 0.01, 0.0, 0.0], 0.05) == 3.0  # NaN counts as outside
    assert metrics.settle_time(t, np.full(6, np.nan), 0.05) is None


def test_settle_time_of_a_vector_uses_the_largest_component():
    t = np.arange(4.0)
    e = np.array([[0.0, 1.0], [0.0, -0.06], [-0.2, 0.0], [0.01, -0.04]])
    assert metrics.settle_time(t, e, 0.05) == 3.0
    np.testing.assert_array_equal(metrics.magnitude(e), [1.0, 0.06, 0.2, 0.04])


def test_steady_max_and_rms_of_a_sinusoid():
    t = np.arange(K) * H
    e = 0.01 * np.sin(2 * np.pi * t)
    assert metrics.steady_max(t, e, (3.0, 10.0)) == pytest.approx(0.01, rel=1e-12)
    # 7 whole periods of 1000 samples (sum of sin^2 = 3500) plus the sample at t = 10 (sin = 0)
    assert metrics.rms(t, e, (3.0, 10.0)) == pytest.approx(0.01 * math.sqrt(3500 / 7001), rel=1e-9)
    assert metrics.steady_max(t, e, (20.0, 30.0)) is None


def test_iae():
    t = np.arange(K) * H
    assert metrics.iae(t, np.exp(-2 * t)) == pytest.approx(0.5 * (1 - math.exp(-20)), rel=1e-6)
    assert metrics.iae(t, np.full(K, -0.25)) == pytest.approx(2.5, rel=1e-12)
    assert metrics.iae(t[:1], [1.0]) is None


def test_reach_time_of_the_sliding_variable():
    t = np.arange(K) * H
    s = np.exp(-10 * t)[:, None] * [2.0, -1.0]
    assert metrics.reach_time(t, s, 0.05) == pytest.approx(first_step_below(2.0, 10, 0.05))


def test_chattering_is_mean_step_change_in_the_window():
    t = np.arange(11.0)
    u = np.column_stack([(-1.0) ** np.arange(11), np.arange(11.0) * 0.5])
    assert metrics.chattering(u, t, (2.0, 6.0)) == pytest.approx([2.0, 0.5])
    u[3, 0] = np.nan  # pairs (2,3) and (3,4) are skipped
    assert metrics.chattering(u, t, (2.0, 6.0)) == pytest.approx([2.0, 0.5])


def test_consensus_reached_needs_the_hold():
    t = np.arange(11.0)
    ex = np.array([1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0.0])
    ey = np.zeros(11)
    assert metrics.consensus_reached(t, ex, ey, 0.05, hold=2.0)
    assert not metrics.consensus_reached(t, ex, ey, 0.05, hold=2.5)
    assert not metrics.consensus_reached(t, ex[::-1], ey, 0.05, hold=0.0)  # leaves the band at the end


def test_effective_window():
    t = np.arange(2001) * H
    assert metrics.effective_window(t, (3.0, 10.0)) == (1.0, 2.0)  # run ends first: second half
    assert metrics.effective_window(np.arange(101) * 0.1, (3.0, 20.0)) == (3.0, 10.0)


# ---------------------------------------------------------------------- summary


def test_summary_matches_the_closed_forms():
    summary = metrics.summarize(closed_form_swarm(), bands=OLD_BANDS)
    for i in (1, 2, 3):
        f = summary["followers"][str(i)]
        assert f["ex"]["settle_time"] == pytest.approx(first_step_below(0.5 * i, 2, 0.05))
        assert f["position"]["settle_time"] == pytest.approx(first_step_below(0.5 * i, 2, 0.05))
        assert f["ex"]["iae"] == pytest.approx(0.25 * i * (1 - math.exp(-20)), rel=1e-6)
        assert f["ey"]["settle_time"] == 0.0
        assert f["ey"]["steady_max"] == pytest.approx(0.01, rel=1e-9)
        assert f["ey"]["rms"] == pytest.approx(0.01 * math.sqrt(3500 / 7001), rel=1e-6)
        assert f["ev"]["settle_time"] == pytest.approx(first_step_below(0.2 * i, 3, 0.1))
        assert f["ephi"]["settle_time"] == pytest.approx(first_step_below(0.3, 4, 0.1))  # across +-pi
        assert f["ephi"]["steady_max"] == pytest.approx(0.3 * math.exp(-12), rel=1e-6)  # at t_a = 3 s
        assert f["S"]["reach_time"] == pytest.approx(first_step_below(i, 10, 0.05))
        assert f["S"]["settle_time"] == f["S"]["reach_time"]
        assert f["chattering"] == pytest.approx([2.0 * i, 0.0])
        assert f["consensus_reached"] is True
    swarm = summary["swarm"]
    assert swarm["position"]["settle_time"] == summary["followers"]["3"]["position"]["settle_time"]
    assert swarm["ev"]["settle_time"] == pytest.approx(first_step_below(0.6, 3, 0.1))
    assert swarm["chattering"] == pytest.approx([6.0, 0.0])
    assert swarm["consensus_reached"] is True
    assert summary["bands"] == OLD_BANDS and summary["window"] == [3.0, 10.0]


def test_a_follower_that_never_settles_spoils_the_swarm():
    summary = metrics.summarize(closed_form_swarm(stuck_follower=2), bands=OLD_BANDS)
    f2 = summary["followers"]["2"]
    assert f2["ex"]["settle_time"] is None and f2["consensus_reached"] is False
    assert f2["ex"]["steady_max"] == pytest.approx(0.3)
    assert summary["swarm"]["ex"]["settle_time"] is None
    assert summary["swarm"]["ex"]["steady_max"] == pytest.approx(0.3)
    assert summary["swarm"]["consensus_reached"] is False


def test_bands_and_window_are_parameters():
    summary = metrics.summarize(closed_form_swarm(), bands={**OLD_BANDS, "position": 0.2}, window=(5.0, 50.0))
    assert summary["bands"]["position"] == 0.2 and summary["bands"]["velocity"] == 0.1
    assert summary["followers"]["1"]["ex"]["settle_time"] == pytest.approx(first_step_below(0.5, 2, 0.2))
    assert summary["window"] == [5.0, 10.0]


def test_summary_is_strict_json_with_nulls_for_undefined():
    tr = Trajectory.allocate(
        0.01, 201, [0, 1], dict.fromkeys((0, 1), "integrator"), {1: [1.0, 0.0]}, {0: 2, 1: 2}, 2, 2
    )
    tr.z[0][:] = 0.0
    tr.z[1][:] = np.column_stack([1 + np.exp(-tr.t), np.zeros(201)])
    tr.u[1][:] = 0.0
    summary = metrics.summarize(tr)
    text = json.dumps(summary, allow_nan=False)
    assert summary["followers"]["1"]["ev"] == {
        "settle_time": None,
        "steady_max": None,
        "rms": None,
        "iae": None,
    }
    assert summary["followers"]["1"]["S"]["reach_time"] is None  # never recorded
    assert summary["window"] == [1.0, 2.0]
    assert json.loads(text) == summary


def test_format_table_is_plain_text():
    summary = metrics.summarize(closed_form_swarm(stuck_follower=3))
    text = metrics.format_table(summary)
    assert "\x1b" not in text
    lines = text.splitlines()
    assert any(line.startswith("| swarm") for line in lines)
    assert any("| 1 " in line and f"{first_step_below(0.5, 2, 0.05):.3f}" in line for line in lines)
    assert any("| 3 " in line and " NO " in line for line in lines)
    assert [row[0] for row in metrics.table_rows(summary)] == ["1", "2", "3", "swarm"]
