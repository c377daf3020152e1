"""report: the paper-style figures of a real recording (with the [30] comparison) and of a sweep."""

import tomllib
from pathlib import Path

import numpy as np
import pytest

from orchestrator.commands.results import report
from orchestrator.commands.study import sweep
from orchestrator.conduct import reference
from orchestrator.launch import scenario_choice
from orchestrator.record import replay
from orchestrator.record.recording import read_attachments
from orchestrator.study import comparison
from orchestrator.view import figures, view_data
from swarm.analysis import metrics
from swarm.scenario import model as scenario_mod
from tests.support import up

pytestmark = pytest.mark.slow  # multi-process runs or module fixtures of several seconds each

REPO = Path(__file__).resolve().parents[2]
FIGS = [
    "fig2_topology",
    "fig3_position_errors",
    "fig4_velocity_errors",
    "fig5_yaw_errors",
    "fig6_paths",
    "fig7_sliding",
    "fig8_compare_agent1",
    "fig9_compare_agent2",
    "fig10_compare_agent3",
]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    done = up("--duration", "0.4", "--out", str(out), "--no-figures", timeout=180)
    assert done.returncode == 0, done.stdout + done.stderr
    return out / "run.mcap"


def test_report_of_a_recording_writes_figures_3_to_10(recorded, tmp_path, capsys):
    out = tmp_path / "report"
    assert report.main([str(recorded), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "ref. [30] on the same scenario (paper-pt30)" in text and "reference runner" in text
    for name in FIGS:
        assert (out / f"{name}.png").stat().st_size > 5000, name
    scenario = view_data.scenario_from_recording(recorded)
    traj = replay.from_recording(recorded, scenario).trajectory
    assert (out / "metrics.txt").read_text() == metrics.format_table(metrics.summarize(traj))
    # the data behind Figs. 8-10: the recorded errors against a reference run of the [30] counterpart
    other = reference.run(comparison.counterpart(scenario)).trajectory
    for data in figures.comparison_data(traj, "a", other, "b"):
        i = int(data.name.rsplit("agent", 1)[1])
        ex_recorded, ex_pt30 = data.panels[0].series
        assert np.array_equal(ex_recorded.y, traj.errors(i)[ex_recorded.index, 0])
        assert np.array_equal(ex_pt30.y, other.errors(i)[ex_pt30.index, 0])
    assert (out / "metrics_pt30.txt").read_text() == metrics.format_table(metrics.summarize(other))


def test_the_counterpart_of_a_recorded_paper_run_is_the_pt30_variant(recorded):
    """The recorded table has no variants left: the counterpart rebuilds paper.toml's pt30 variant."""
    table = tomllib.loads(recording_scenario_text(recorded))
    assert "variants" not in table
    rebuilt = comparison.counterpart_table(table)
    paper = tomllib.loads(scenario_choice.paper_path().read_text())
    variant = scenario_mod.apply_variants(paper, ["pt30"], "paper.toml")
    for got, want in zip(rebuilt["followers"], variant["followers"], strict=True):
        assert got["plant"] == want["plant"] == "double-integrator"
        assert got["initial"] == pytest.approx(want["initial"], abs=1e-15)
        assert got["disturbance"] == want["disturbance"]
    assert rebuilt["controller"]["kind"] == "pt30" and rebuilt["run"]["name"] == "paper-pt30"
    assert comparison.counterpart_table(paper)["followers"] == variant["followers"]  # a file: its own variant


def recording_scenario_text(path):
    return read_attachments(path)["scenario.toml"].decode()


def test_report_of_a_sweep_prints_the_table_and_writes_the_plots(tmp_path, capsys):
    run = tmp_path / "sweep"
    assert (
        sweep.main(
            [
                "--duration",
                "0.2",
                "--delay",
                "0,10ms",
                "--controller",
                "smc",
                "--out",
                str(run),
                "--jobs",
                "1",
                "--no-plots",
            ]
        )
        == 0
    )
    capsys.readouterr()
    plots = tmp_path / "plots"
    assert report.main([str(run), "--out", str(plots)]) == 0
    text = capsys.readouterr().out
    assert "sweep: medians over seeds" in text and "smc" in text
    assert (plots / "steady_state_error_vs_delay.png").stat().st_size > 1000 and (plots / "overview.png").exists()


def test_report_errors_are_clear(tmp_path, capsys):
    assert report.main([str(tmp_path / "missing.mcap")]) == 2
    assert "no recording" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert report.main([str(tmp_path / "empty")]) == 2
