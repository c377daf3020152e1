"""Sweep points as real swarm runs (``sweep --runner swarm``) on a real Dask cluster of worker
processes: the reference runner's rows to the bit (lockstep, no impairment), a folder and a run id
per point, a point that times out is a failed row run again on resume, and a worker killed under a
point leaves a failed row and no process of the run."""

import functools
import json
import logging
import os
import signal
import threading
import time
from pathlib import Path

import dask
import pytest
from distributed import LocalCluster

from orchestrator.commands.study import sweep
from orchestrator.study import cluster
from orchestrator.study.sweep import Runner, Study, SweepOptions
from orchestrator.study.sweep_grid import Point
from orchestrator.study.sweep_store import FAILED, ResultFile, row_key
from orchestrator.study.sweep_swarm import SwarmPoints, point_name, run_id, run_swarm_task
from tests.support import csv_rows, no_orphans, pgrep, sweep_rows_by_run

pytestmark = pytest.mark.slow

SWARM = ["--duration", "0.3", "--delay", "0,10ms", "--no-plots"]


@pytest.fixture(scope="module")
def scheduler():
    """A LocalCluster of two worker processes, reached by its address (as a real scheduler would be);
    a task whose worker dies is not run again (allowed-failures 0), so a killed point stays killed."""
    with (
        dask.config.set({"distributed.scheduler.allowed-failures": 0}),
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=logging.ERROR
        ) as local,
    ):
        yield local.scheduler_address


def test_swarm_runner_on_a_cluster_gives_the_reference_rows(tmp_path, scheduler):
    """Each point is a real lockstep swarm (router, agents, recorder) on a worker; without random
    impairments its row equals the reference runner's, to the bit."""
    ref, out = tmp_path / "ref", tmp_path / "swarm"
    assert sweep.main([*SWARM, "--out", str(ref), "--jobs", "1"]) == 0
    assert sweep.main([*SWARM, "--out", str(out), "--cluster", scheduler, "--runner", "swarm"]) == 0
    rows = csv_rows(out / "sweep.csv")
    assert len(rows) == 2 and all(r["status"] == "ok" for r in rows), [r["error"] for r in rows]
    assert sweep_rows_by_run(rows) == sweep_rows_by_run(csv_rows(ref / "sweep.csv"))
    points = sorted(p.name for p in (out / "runs").iterdir())
    assert points == ["smc-d0ms-j0ms-l0-s1", "smc-d10ms-j0ms-l0-s1"]
    ids = set()
    for name in points:
        metrics = json.loads((out / "runs" / name / "metrics.json").read_text())
        assert metrics["clock"] == "lockstep" and metrics["outcome"] == "ok"
        assert (out / "runs" / name / "run.mcap").stat().st_size > 0
        ids.add(metrics["run"])
    assert len(ids) == 2
    assert json.loads((out / "sweep.json").read_text())["runner"] == "swarm"


def test_a_point_that_times_out_is_a_failed_row_and_runs_again_on_resume(tmp_path, capsys):
    out = tmp_path / "s"
    one = ["--duration", "0.2", "--delay", "0", "--no-plots", "--runner", "swarm", "--out", str(out), "--jobs", "1"]
    assert sweep.main([*one, "--point-timeout", "0.5"]) == 3
    (row,) = csv_rows(out / "sweep.csv")
    assert row["status"] == FAILED and "timed out after 0.5 s" in row["error"]
    assert "1 of 1 runs gave no result" in capsys.readouterr().err
    assert sweep.main(one) == 0
    failed, ok = csv_rows(out / "sweep.csv")  # the retry is appended; the last row of the run counts
    assert failed["status"] == FAILED and ok["status"] == "ok" and row_key(failed) == row_key(ok)
    assert [r["status"] for r in ResultFile(out / "sweep.csv").current()] == ["ok"]
    assert "1 runs (1 already in" not in capsys.readouterr().out


def test_a_worker_that_dies_under_a_swarm_point_leaves_a_failed_row_and_no_process(tmp_path, scheduler):
    """SIGKILL the worker while its point's swarm runs: the sweep records a failed row, and `up`
    (its lifeline from the worker cut) stops the swarm: no process of the run is left."""
    s = Study(SweepOptions(duration=60.0))
    point = Point(s.ctrls[0], 0.0, 0.0, 0.0, s.base_seed)
    task = s.task(point)
    run = run_id(point)
    folder = tmp_path / "k"

    def kill_the_worker() -> None:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            agents = pgrep(f"agents follower --id 3 --run {run}")
            ups = pgrep(f"orchestrator up --scenario {folder}")
            if agents and ups:
                worker = int(Path(f"/proc/{ups[0]}/stat").read_text().rsplit(")", 1)[1].split()[1])
                os.kill(worker, signal.SIGKILL)
                return
            time.sleep(0.1)

    with cluster.open_cluster(cluster.parse(scheduler)) as pool:
        killer = threading.Thread(target=kill_the_worker)
        killer.start()
        runner = Runner(
            pool.workers, False, functools.partial(run_swarm_task, points=SwarmPoints(folder)), pool.executor
        )
        (row,) = runner.run([task], ResultFile(None), "killed")
        killer.join()
    assert row["status"] == FAILED and "the worker failed: KilledWorker" in row["error"]
    assert (folder / "runs" / point_name(point) / "up.log").exists()
    no_orphans(run, within=10.0)
