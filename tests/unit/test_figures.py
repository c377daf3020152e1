"""Figures and run outputs: the data behind each figure, and the files written."""

import json

import numpy as np
import pytest

from orchestrator.results.outputs import write_run_outputs
from orchestrator.view import figures
from swarm.analysis import metrics
from swarm.analysis.trajectory import Trajectory

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
OFFSETS = {1: [3.0, 3.0], 2: [0.0, 4.24], 3: [-3.0, 3.0]}


def formation_run(n_steps=10_001, h=1e-3, rate=5.0, followers=(1, 2, 3)):
    """A leader turning on a circle; followers at their offsets with decaying errors, a small
    sinusoid and one spike (to check that decimation keeps peaks); chattering sliding variables."""
    agents = (0, *followers)
    tr = Trajectory.allocate(h, n_steps, agents, dict.fromkeys(agents, "wmr"), OFFSETS, dict.fromkeys(agents, 4), 4, 2)
    t = tr.t
    tr.x[0][:] = np.column_stack(
        [6 + 3 * np.cos(0.3 * t), 1 + 3 * np.sin(0.3 * t), np.ones_like(t), 0.5 * np.pi + 0.3 * t]
    )
    chatter = np.sign(np.sin(300 * t))
    for i in followers:
        err = np.exp(-rate * t)[:, None] * np.array([0.9, -1.4, 0.25, 0.4]) * i + 0.01 * np.sin(5 * t)[:, None]
        err[n_steps // 2, 0] += 0.05 * i  # a one-sample spike in ex
        tr.x[i][:] = tr.x[0] + [*OFFSETS[i], 0, 0] + err
        tr.s[i][:] = np.exp(-8 * t)[:, None] * [1.0, -2.0] * i + 0.005 * chatter[:, None]
        tr.u[i][:] = chatter[:, None] * [1.0, 2.0]
    tr.sigma[:] = (np.arange(n_steps) * h // 0.8).astype(int) % 4 + 1
    return tr


@pytest.fixture(scope="module")
def run():
    return formation_run()


def check_series(s, t, y):
    """A plotted series is exactly the trajectory's samples at the kept indices."""
    np.testing.assert_array_equal(s.t, t[s.index])
    np.testing.assert_array_equal(s.y, y[s.index])


# ---------------------------------------------------------------------- what is plotted


def test_position_errors_plot_traj_errors_with_paper_band(run):
    data = figures.position_errors(run)
    assert [p.bands for p in data.panels] == [(0.02,), (0.02,)]
    for col, panel in enumerate(data.panels):
        assert [s.label for s in panel.series] == ["i = 1", "i = 2", "i = 3"]
        for i, s in zip(run.followers, panel.series, strict=True):
            check_series(s, run.t, run.errors(i)[:, col])
        assert panel.zoom == pytest.approx((3.0, 10.0, 0.06))


def test_decimation_keeps_peaks_and_ends(run):
    s = figures.position_errors(run).panels[0].series[2]
    full = run.errors(3)[:, 0]
    assert len(s.index) <= figures.MAX_POINTS + 2
    assert {0, run.n_steps - 1, int(full.argmax()), int(full.argmin()), run.n_steps // 2} <= set(s.index.tolist())
    assert np.all(np.diff(s.index) > 0)
    np.testing.assert_array_equal(figures.envelope_indices(np.arange(5.0), 10), np.arange(5))


def test_velocity_yaw_and_sliding_data(run):
    (ev,) = figures.velocity_errors(run).panels
    (ephi,) = figures.yaw_errors(run).panels
    for i, s_v, s_phi in zip(run.followers, ev.series, ephi.series, strict=True):
        check_series(s_v, run.t, run.errors(i)[:, 2])
        check_series(s_phi, run.t, run.errors(i)[:, 3])
    sliding = figures.sliding_variables(run)
    assert [p.ylabel for p in sliding.panels] == ["S_1", "S_2"]
    for j, panel in enumerate(sliding.panels):
        for i, s in zip(run.followers, panel.series, strict=True):
            check_series(s, run.t, run.s[i][:, j])


def test_topology_keeps_every_switch(run):
    (line,) = figures.topology(run).panels[0].series
    assert line.step
    assert line.index.size == 1 + 12 + 1  # first sample, a switch every 0.8 s up to 9.6 s, last sample
    # the staircase through the kept points reproduces sigma at every step
    held = line.y[np.searchsorted(line.index, np.arange(run.n_steps), side="right") - 1]
    np.testing.assert_array_equal(held, run.sigma)


def test_paths_and_formation_snapshots(run):
    data = figures.paths(run)
    assert sorted(data.paths) == [0, 1, 2, 3] and data.paths[0].label == "leader"
    for i, s in data.paths.items():
        check_series(s, run.pose(i)[:, 0], run.pose(i)[:, 1])  # Series.t holds px, Series.y holds py
        np.testing.assert_array_equal(data.starts[i], run.pose(i)[0, :2])
        np.testing.assert_array_equal(data.ends[i], run.pose(i)[-1, :2])
    assert [shot.k for shot in data.snapshots] == [0, 3333, 6667, 10_000]
    last = data.snapshots[-1]
    assert last.t == run.t[-1]
    for i, point in last.points.items():
        np.testing.assert_array_equal(point, run.pose(i)[last.k, :2])


def test_comparison_uses_each_runs_own_errors_and_clock():
    a, b = formation_run(), formation_run(n_steps=5001, h=2e-3, rate=1.5, followers=(1, 2))
    data = figures.comparison_data(a, "SMCP", b, "[30]")
    assert [d.name for d in data] == ["fig8_compare_agent1", "fig9_compare_agent2"]  # common followers
    for d, i in zip(data, (1, 2), strict=True):
        for col, panel in enumerate(d.panels):
            sa, sb = panel.series
            assert (sa.label, sb.label, panel.bands) == ("SMCP", "[30]", (0.02,))
            check_series(sa, a.t, a.errors(i)[:, col])
            check_series(sb, b.t, b.errors(i)[:, col])


# ---------------------------------------------------------------------- files


def test_write_figures_and_comparison(tmp_path):
    a, b = formation_run(2001), formation_run(2001, rate=2.0, followers=(1,))
    written = figures.write_figures(a, tmp_path, prefix="paper_", dpi=40)
    assert [p.name for p in written] == [
        "paper_fig2_topology.png",
        "paper_fig3_position_errors.png",
        "paper_fig4_velocity_errors.png",
        "paper_fig5_yaw_errors.png",
        "paper_fig6_paths.png",
        "paper_fig7_sliding.png",
    ]
    compared = figures.write_comparison(a, "SMCP", b, "[30]", tmp_path / "cmp", dpi=40)
    assert [p.name for p in compared] == ["fig8_compare_agent1.png"]
    assert all(p.read_bytes()[:8] == PNG_MAGIC for p in written + compared)


def test_figures_without_speed_or_heading_are_skipped(tmp_path):
    tr = Trajectory.allocate(
        0.01, 101, [0, 1], dict.fromkeys((0, 1), "integrator"), {1: [1.0, 0.0]}, {0: 2, 1: 2}, 2, 2
    )
    tr.z[0][:] = np.column_stack([tr.t, tr.t])
    tr.z[1][:] = tr.z[0] + [1.0, 0.0] + np.exp(-tr.t)[:, None]
    tr.s[1][:] = 0.0
    tr.sigma[:] = 1
    names = [p.stem for p in figures.write_figures(tr, tmp_path, dpi=40)]
    assert names == ["fig2_topology", "fig3_position_errors", "fig6_paths", "fig7_sliding"]


@pytest.mark.slow  # 3.1 s: every output file of a run
def test_write_run_outputs(tmp_path):
    tr = formation_run(2001)
    summary = metrics.summarize(tr)
    written = write_run_outputs(tmp_path / "run", tr, summary, {"scenario": "paper", "seed": 7, "h": tr.h}, dpi=40)
    assert {"trajectories", "trajectory_meta", "metrics", "table", "fig3_position_errors"} <= set(written)

    def no_nan(name):
        raise AssertionError(f"metrics.json holds {name}")

    doc = json.loads(written["metrics"].read_text(), parse_constant=no_nan)
    assert doc["scenario"] == "paper" and doc["seed"] == 7 and "numpy" in doc["versions"]
    assert doc["swarm"] == summary["swarm"] and doc["trajectory"] == tr.meta()
    written["trajectory_meta"].unlink()  # metrics.json alone is enough to read the CSV back
    assert Trajectory.from_csv(written["trajectories"], meta=written["metrics"]).equals(tr)
    assert written["table"].read_text() == metrics.format_table(summary)
    assert written["fig6_paths"].parent.name == "figures"
    with pytest.raises(ValueError, match="overwrite"):
        write_run_outputs(tmp_path / "bad", tr, summary, {"swarm": 1})
