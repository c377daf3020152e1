"""Sweeps on a real Dask cluster of worker processes (``sweep --cluster``): the rows and the
critical-delay search of the local pool, resuming, and one-line errors for a cluster that cannot
be used (the swarm runner on a cluster: tests/e2e/test_sweep_swarm.py)."""

import json
import shutil
import sys

import pytest

from orchestrator.commands.study import sweep
from orchestrator.study import cluster
from tests.support import csv_rows, sweep_rows_by_run

pytestmark = pytest.mark.slow

GRID = ["--duration", "0.3", "--delay", "0,40ms", "--loss", "0,0.1", "--seeds", "2", "--no-plots"]
CRITICAL = ["--critical", "--criterion", "decay", "--tol", "5ms", "--max-doublings", "1"]


def test_local_cluster_gives_the_rows_of_the_local_pool_and_resumes(tmp_path, capsys):
    """The grid and the critical-delay search on ``local:2`` give the local pool's rows and bisection."""
    pool, dask_dir = tmp_path / "pool", tmp_path / "dask"
    assert sweep.main([*GRID, *CRITICAL, "--out", str(pool), "--jobs", "2"]) == 0
    expected = csv_rows(pool / "sweep.csv")
    assert len(expected) == 6 and all(r["status"] == "ok" for r in expected)
    # the cluster's sweep resumes a store holding two of the rows: it runs the four others
    dask_dir.mkdir()
    shutil.copy(pool / "sweep.json", dask_dir / "sweep.json")
    lines = (pool / "sweep.csv").read_text().splitlines(keepends=True)
    (dask_dir / "sweep.csv").write_text("".join(lines[:3]))
    capsys.readouterr()
    assert sweep.main([*GRID, *CRITICAL, "--out", str(dask_dir), "--cluster", "local:2"]) == 0
    out = capsys.readouterr()
    assert "6 runs (2 already in" in out.out and "Dask cluster local:2 (2 worker threads)" in out.out
    got = csv_rows(dask_dir / "sweep.csv")
    assert len(got) == 6
    assert sweep_rows_by_run(got) == sweep_rows_by_run(expected)  # every value, to the last digit
    probes = csv_rows(pool / "critical.csv")
    assert len(probes) > 4 and sweep_rows_by_run(csv_rows(dask_dir / "critical.csv")) == sweep_rows_by_run(probes)
    found = json.loads((dask_dir / "critical.json").read_text())
    assert found == json.loads((pool / "critical.json").read_text())
    assert {g["outcome"] for g in found["groups"]} == {"found"}
    assert f"{4 + len(probes)} runs (0 failed)" in out.err


def test_cluster_errors_are_one_line_naming_the_address(monkeypatch):
    with (
        pytest.raises(
            cluster.ClusterError, match=r"--cluster tcp://127.0.0.1:9: no Dask scheduler answered within 1 s"
        ),
        cluster.open_cluster(cluster.parse("tcp://127.0.0.1:9"), timeout=1.0),
    ):
        pass
    with pytest.raises(cluster.ClusterError, match="give local:N or a scheduler address"):
        cluster.parse("my laptop")
    with pytest.raises(cluster.ClusterError, match="at least one worker"):
        cluster.parse("local:0")
    assert cluster.parse("local:3") == cluster.ClusterSpec(local=3)
    assert cluster.parse("tcp://10.0.0.5:8786").address == "tcp://10.0.0.5:8786"
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if Dask were not installed
    with (
        pytest.raises(cluster.ClusterError, match=r"pip install 'swarm-emulator\[cluster\]'"),
        cluster.open_cluster(cluster.parse("local:1")),
    ):
        pass


def test_runner_flags_are_checked_before_anything_runs(tmp_path, capsys):
    assert sweep.main(["--runner", "swarm", "--duration", "0.2"]) == 2
    assert "--runner swarm: needs --out DIR" in capsys.readouterr().err
    assert sweep.main(["--clock", "realtime", "--duration", "0.2"]) == 2
    assert "--clock realtime: needs --runner swarm" in capsys.readouterr().err
    assert sweep.main(["--cluster", "nowhere", "--duration", "0.2"]) == 2
    assert "--cluster 'nowhere': give local:N" in capsys.readouterr().err
    assert sweep.main(["--cluster", "local:2", "--jobs", "2", "--duration", "0.2"]) == 2
    assert "--jobs 2: the local pool's size; on --cluster the workers' threads count" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())
