"""The sweep: grid rows, resuming, settings, plot data, parallel workers, bisection."""

import csv

import numpy as np
import pytest

from orchestrator.commands.study import sweep
from orchestrator.study import critical, sweep_grid, sweep_plots
from orchestrator.study.sweep import SweepOptions
from orchestrator.study.sweep_store import COLUMNS, ResultFile, row_key
from swarm.scenario.model import ScenarioError

pytestmark = pytest.mark.slow  # multi-process runs or module fixtures of several seconds each

SHORT = ["--duration", "0.3"]
GRID = [*SHORT, "--delay", "0,10ms", "--loss", "0,0.1", "--seeds", "2", "--controller", "smc,pt30"]


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def keys_of(rows):
    return {(r["controller"], r["delay_ms"], r["loss"], r["seed"]) for r in rows}


def expected_keys(delays):
    out = set()
    for c in ("smc", "pt30"):
        for d in delays:
            out.add((c, d, "0", "1"))  # no random impairment: one seed
            out |= {(c, d, "0.1", "1"), (c, d, "0.1", "2")}
    return out


@pytest.fixture(scope="module")
def grid_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    assert sweep.main([*GRID, "--out", str(out), "--jobs", "1"]) == 0
    return out


def test_grid_writes_one_row_per_run(grid_dir):
    rows = read(grid_dir / "sweep.csv")
    assert tuple(rows[0]) == COLUMNS
    assert len(rows) == 12 and keys_of(rows) == expected_keys(["0", "10"])
    assert all(r["status"] == "ok" for r in rows), [r["error"] for r in rows]
    assert {r["scenario"] for r in rows} == {"paper", "paper-pt30"}  # pt30 runs the paper's pt30 variant
    assert all(r["self_delay_ms"] == "0" and r["h"] == "0.001" and r["duration"] == "0.3" for r in rows)
    for r in rows:
        assert float(r["steady_state_error"]) > 0 and float(r["iae"]) > 0 and float(r["wall_time_s"]) > 0
        assert r["consensus"] in ("true", "false") and r["decaying"] in ("true", "false")
    # loss draws differ between seeds: the two seeds of a lossy point give different metrics
    lossy = [r for r in rows if r["controller"] == "smc" and r["loss"] == "0.1" and r["delay_ms"] == "10"]
    assert lossy[0]["iae"] != lossy[1]["iae"]


def test_plots_exist_and_their_data_is_the_csv(grid_dir):
    rows = read(grid_dir / "sweep.csv")
    for metric in sweep_plots.plotted_metrics(rows):  # a metric undefined in every run (no settling) has no plot
        png = grid_dir / "plots" / f"{metric}_vs_delay.png"
        assert png.exists() == sweep_plots.metric_plot(rows, metric).has_data()
    for metric in ("consensus", "steady_state_error", "rms", "iae", "max_abs_s", "chattering"):
        assert (grid_dir / "plots" / f"{metric}_vs_delay.png").stat().st_size > 1000
    assert (grid_dir / "plots" / "overview.png").exists()
    plot = sweep_plots.metric_plot(rows, "steady_state_error")
    assert {c.label for c in plot.curves} == {"smc, loss 0", "smc, loss 0.1", "pt30, loss 0", "pt30, loss 0.1"}
    for curve in plot.curves:
        ctrl, loss = curve.label.replace(", loss", "").split()
        assert list(curve.x) == [0.0, 10.0]
        for n, d in enumerate(curve.x):
            vals = [
                float(r["steady_state_error"])
                for r in rows
                if r["controller"] == ctrl and float(r["loss"]) == float(loss) and float(r["delay_ms"]) == d
            ]
            assert curve.median[n] == pytest.approx(np.median(vals))
            assert (curve.lo[n], curve.hi[n]) == (min(vals), max(vals))
            assert curve.n[n] == len(vals)
    consensus = sweep_plots.metric_plot(rows, "consensus")
    assert all(((c.median >= 0) & (c.median <= 1)).all() for c in consensus.curves)


def test_summary_table_has_one_line_per_point(grid_dir):
    rows = read(grid_dir / "sweep.csv")
    lines = sweep_plots.summary_rows(rows)
    assert len(lines) == 8  # 2 controllers x 2 losses x 2 delays
    assert {line[4] for line in lines if line[1] == "0"} <= {"0/1", "1/1"}
    assert all(line[4].endswith("/2") for line in lines if line[1] == "0.1")
    assert "steady |e| m" in sweep_plots.format_summary(rows)


def test_resume_skips_done_rows_and_extends_the_grid(tmp_path):
    out = tmp_path / "s"
    assert sweep.main([*GRID, "--out", str(out), "--jobs", "1", "--no-plots"]) == 0
    first = (out / "sweep.csv").read_text()
    assert sweep.main([*GRID, "--out", str(out), "--jobs", "1", "--no-plots"]) == 0
    assert (out / "sweep.csv").read_text() == first  # nothing re-run
    wider = [*SHORT, "--delay", "0,10ms,20ms", "--loss", "0,0.1", "--seeds", "2", "--controller", "smc,pt30"]
    assert sweep.main([*wider, "--out", str(out), "--jobs", "1", "--no-plots"]) == 0
    text = (out / "sweep.csv").read_text()
    assert text.startswith(first)
    assert keys_of(read(out / "sweep.csv")) == expected_keys(["0", "10", "20"])
    assert len(read(out / "sweep.csv")) == 18


def test_a_cut_last_line_is_redone(tmp_path):
    out = tmp_path / "s"
    args = [*SHORT, "--delay", "0,10ms", "--controller", "smc", "--out", str(out), "--jobs", "1", "--no-plots"]
    assert sweep.main(args) == 0
    text = (out / "sweep.csv").read_text()
    cut = text[: text.rstrip("\n").rfind("\n") + 1] + "paper,smc,10,0,0,0,1,0.00"  # killed mid-line
    (out / "sweep.csv").write_text(cut)
    assert sweep.main(args) == 0
    rows = read(out / "sweep.csv")
    assert len(rows) == 2 and {r["delay_ms"] for r in rows} == {"0", "10"} and all(r["status"] == "ok" for r in rows)


def test_other_settings_are_refused(tmp_path, capsys):
    out = tmp_path / "s"
    assert sweep.main([*SHORT, "--controller", "smc", "--out", str(out), "--jobs", "1", "--no-plots"]) == 0
    assert sweep.main(["--duration", "0.4", "--controller", "smc", "--out", str(out), "--jobs", "1"]) == 2
    assert "other settings (duration)" in capsys.readouterr().err


def test_parallel_workers_give_the_same_rows(tmp_path, grid_dir):
    out = tmp_path / "p"
    assert sweep.main([*GRID, "--out", str(out), "--jobs", "2", "--no-plots"]) == 0
    inline = {row_key(r): r for r in read(grid_dir / "sweep.csv")}
    for r in read(out / "sweep.csv"):
        ref = inline[row_key(r)]
        assert {k: v for k, v in r.items() if k != "wall_time_s"} == {
            k: v for k, v in ref.items() if k != "wall_time_s"
        }


def test_pt30_selects_the_double_integrator_variant():
    options = SweepOptions(controller="smc,pt30")
    pt30, smc = sweep_grid.base_scenario(options, "pt30"), sweep_grid.base_scenario(options, "smc")
    assert {a.plant.name for a in pt30.followers} == {"double-integrator"} and pt30.controller.kind == "pt30"
    assert {a.plant.name for a in smc.followers} == {"wmr"} and smc.controller.kind == "smc"


def test_axis_parsing():
    assert sweep_grid.delays("0:50ms:5ms") == pytest.approx([k * 0.005 for k in range(11)])
    assert sweep_grid.delays("0:20ms:10ms,50ms,10ms") == pytest.approx([0.0, 0.01, 0.02, 0.05])
    assert sweep_grid.losses("0,5%,0.1") == pytest.approx([0.0, 0.05, 0.1])
    assert sweep_grid.controllers("smc, smc-sat,smc") == ["smc", "smc-sat"]
    for bad in ("0:10ms", "10ms:0:1ms", "0:10ms:0", "-5ms", "x"):
        with pytest.raises(ScenarioError):
            sweep_grid.delays(bad)
    with pytest.raises(ScenarioError):
        sweep_grid.losses("0,1.5")


def test_result_file_round_trip(tmp_path):
    f = ResultFile(tmp_path / "r.csv")
    f.append(
        {
            "controller": "smc",
            "delay_ms": "5",
            "jitter_ms": "0",
            "loss": "0",
            "seed": "1",
            "consensus": True,
            "settling_time": None,
            "growth_rate": float("-inf"),
            "rms": 0.125,
        }
    )
    (row,) = ResultFile(tmp_path / "r.csv").rows
    assert (row["consensus"], row["settling_time"], row["growth_rate"], row["rms"]) == ("true", "", "-inf", "0.125")


@pytest.mark.parametrize("workers", [1, 2, 3])
def test_bisection_on_a_known_threshold(workers):
    calls = []

    def evaluate(asked):
        calls.append(len(asked))
        return {(g, d): d <= {"a": 37, "b": 5}[g[0]] for g, d in asked}

    groups = [("a", 0.0, 0.0), ("b", 0.0, 0.0)]
    a, b = critical.search(groups, 0, 50, evaluate, workers=workers)
    assert (a.outcome, a.lo, a.hi) == ("found", 37, 38) and a.estimate(0.001) == pytest.approx(0.0375)
    assert (b.outcome, b.lo, b.hi) == ("found", 5, 6)
    assert not a.non_monotone


def test_bisection_outside_the_range():
    def evaluate(asked):
        return {(g, d): d <= {"low": -1, "high": 10_000}[g[0]] for g, d in asked}

    low, high = critical.search([("low", 0.0, 0.0), ("high", 0.0, 0.0)], 10, 50, evaluate, max_doublings=2)
    assert low.outcome == "below_range"
    assert high.outcome == "beyond_range" and high.hi == 200 and high.estimate(0.001) is None


def test_jitter_is_an_axis_and_makes_seeds_matter(tmp_path):
    out = tmp_path / "j"
    assert (
        sweep.main(
            [
                "--duration",
                "0.2",
                "--delay",
                "5ms",
                "--jitter",
                "0,3ms",
                "--seeds",
                "2",
                "--controller",
                "smc",
                "--out",
                str(out),
                "--jobs",
                "1",
                "--no-plots",
            ]
        )
        == 0
    )
    rows = read(out / "sweep.csv")
    assert sorted((r["jitter_ms"], r["seed"]) for r in rows) == [("0", "1"), ("3", "1"), ("3", "2")]
    assert len(sweep_plots.metric_plot(rows, "iae").curves) == 2  # one curve per jitter level
    assert {c.label for c in sweep_plots.metric_plot(rows, "iae").curves} == {
        "smc, loss 0, jitter 0 ms",
        "smc, loss 0, jitter 3 ms",
    }
