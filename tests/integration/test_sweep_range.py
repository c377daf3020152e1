"""The delay study sweeps the radio range as it sweeps delay: the axis, the rows, resuming, plots, report."""

from __future__ import annotations

import csv
import tomllib
from pathlib import Path

import pytest
import tomli_w

from orchestrator.commands.results import report
from orchestrator.commands.study import sweep
from orchestrator.study import sweep_grid, sweep_plots
from orchestrator.study.sweep_grid import Point
from orchestrator.study.sweep_store import ADDED, COLUMNS, ResultFile, row_key
from swarm.scenario.model import ScenarioError
from tests.support import REPO

pytestmark = pytest.mark.slow  # multi-process runs or module fixtures of several seconds each

RANGES = ["--range", "1,3.2"]


def read(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def small_radio(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """scenarios/radio.toml with three followers and 0.5 s: within 3.2 m all hear each other, within 1 m nobody."""
    table = tomllib.loads((REPO / "scenarios" / "radio.toml").read_text())
    table["followers"] = table["followers"][:3]
    table["run"]["duration"] = 0.5
    path = tmp_path_factory.mktemp("scenario") / "small-radio.toml"
    path.write_text(tomli_w.dumps(table))
    return path


@pytest.fixture(scope="module")
def range_dir(small_radio: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("range-sweep")
    assert sweep.main(["--scenario", str(small_radio), *RANGES, "--out", str(out), "--jobs", "1"]) == 0
    return out


def test_range_axis_parsing() -> None:
    assert sweep_grid.ranges("2:4:0.5") == pytest.approx([2.0, 2.5, 3.0, 3.5, 4.0])
    assert sweep_grid.ranges("3.2m, 2.5,2:3:1") == pytest.approx([2.0, 2.5, 3.0, 3.2])
    for bad, message in (
        ("0", "must be > 0"),
        ("-1", ">= 0"),
        ("x", "not a distance in metres"),
        ("1:2", "START:STOP:STEP"),
        ("3:2:0.5", "STOP is smaller"),
        ("", "no values"),
    ):
        with pytest.raises(ScenarioError, match=message):
            sweep_grid.ranges(bad)


def test_the_range_of_a_scenario_without_radio_links_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    assert sweep.main(["--duration", "0.1", "--range", "3", "--controller", "smc", "--jobs", "1"]) == 2
    err = capsys.readouterr().err
    assert "--range" in err and "[network.radio]" in err and "paper.toml" in err


def test_a_range_sweep_writes_the_range_and_the_time_without_spanning_tree(range_dir: Path) -> None:
    rows = read(range_dir / "sweep.csv")
    assert tuple(rows[0]) == COLUMNS
    assert sorted(r["range_m"] for r in rows) == ["1", "3.2"]  # the radio loses packets: seeds matter, one seed
    assert all(r["status"] == "ok" for r in rows), [r["error"] for r in rows]
    by_range = {r["range_m"]: r for r in rows}
    assert float(by_range["1"]["without_spanning_tree_s"]) == pytest.approx(0.5)  # nobody within 1 m, all run
    assert float(by_range["3.2"]["without_spanning_tree_s"]) == 0.0
    assert by_range["1"]["iae"] != by_range["3.2"]["iae"]


def test_range_plots_have_the_range_on_the_x_axis(range_dir: Path) -> None:
    rows = read(range_dir / "sweep.csv")
    assert sweep_plots.plot_axes(rows) == ["range"]
    plots = range_dir / "plots"
    for metric in ("iae", "steady_state_error", "without_spanning_tree_s"):
        assert (plots / f"{metric}_vs_range.png").stat().st_size > 1000
    assert (plots / "overview.png").exists() and not list(plots.glob("*_vs_delay.png"))
    (curve,) = sweep_plots.metric_plot(rows, "without_spanning_tree_s", axis="range").curves
    assert list(curve.x) == [1.0, 3.2] and list(curve.median) == [pytest.approx(0.5), 0.0]


def test_the_report_shows_the_range_and_the_time_without_spanning_tree(
    range_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert report.main([str(range_dir), "--out", str(tmp_path / "plots")]) == 0
    text = capsys.readouterr().out
    assert "range m" in text and "no tree s" in text
    header = sweep_plots.summary_headers(read(range_dir / "sweep.csv"))
    lines = sweep_plots.summary_rows(read(range_dir / "sweep.csv"))
    at = {line[header.index("range m")]: line[header.index("no tree s")] for line in lines}
    assert at == {"1": "0.500", "3.2": "0"}
    assert (tmp_path / "plots" / "iae_vs_range.png").exists()


def test_resuming_a_range_sweep_and_adding_delays(small_radio: Path, tmp_path: Path) -> None:
    out = tmp_path / "s"
    args = ["--scenario", str(small_radio), *RANGES, "--out", str(out), "--jobs", "1"]
    assert sweep.main([*args, "--no-plots"]) == 0
    first = (out / "sweep.csv").read_text()
    assert sweep.main([*args, "--no-plots"]) == 0
    assert (out / "sweep.csv").read_text() == first  # nothing re-run
    assert sweep.main([*args, "--delay", "0,10ms", "--critical"]) == 0  # both axes: 2 more runs, + probes
    rows = read(out / "sweep.csv")
    assert (out / "sweep.csv").read_text().startswith(first)
    assert sorted((r["range_m"], r["delay_ms"]) for r in rows) == [("1", "0"), ("1", "10"), ("3.2", "0"), ("3.2", "10")]
    assert sweep_plots.plot_axes(rows) == ["delay", "range"]
    plots = out / "plots"
    assert (plots / "iae_vs_delay.png").exists() and (plots / "iae_vs_range.png").exists()
    against_delay = sweep_plots.metric_plot(rows, "iae", axis="delay")
    assert {c.label for c in against_delay.curves} == {"smc, loss 0, range 1 m", "smc, loss 0, range 3.2 m"}
    against_range = sweep_plots.metric_plot(rows, "iae", axis="range")
    assert {c.label for c in against_range.curves} == {"smc, loss 0, delay 0 ms", "smc, loss 0, delay 10 ms"}
    import json

    groups = json.loads((out / "critical.json").read_text())["groups"]
    assert sorted(g["range_m"] for g in groups) == [1.0, 3.2]  # one bisection per range


def test_an_earlier_versions_csv_loads_and_is_rewritten_with_the_new_columns(tmp_path: Path) -> None:
    path = tmp_path / "sweep.csv"
    old = [c for c in COLUMNS if c not in ADDED]
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=old, lineterminator="\n")
        writer.writeheader()
        writer.writerow(
            {
                **dict.fromkeys(old, ""),
                "controller": "smc",
                "delay_ms": "5",
                "jitter_ms": "0",
                "loss": "0",
                "seed": "1",
                "status": "ok",
                "iae": "0.5",
            }
        )
    store = ResultFile(path)
    (row,) = store.rows
    assert row["range_m"] == row["without_spanning_tree_s"] == "" and row["iae"] == "0.5"
    assert row_key(row) == Point("smc", 0.005, 0.0, 0.0, 1).key  # a run without radio links: done already
    store.append(
        {
            "controller": "smc",
            "delay_ms": "10",
            "jitter_ms": "0",
            "loss": "0",
            "seed": "1",
            "without_spanning_tree_s": 0.0,
        }
    )
    rows = read(path)
    assert tuple(rows[0]) == COLUMNS and [r["delay_ms"] for r in rows] == ["5", "10"]
    assert rows[0]["iae"] == "0.5" and rows[1]["without_spanning_tree_s"] == "0.0"
