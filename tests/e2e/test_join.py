"""`up --join` of agents started by hand, and the live Rerun view of `up --view`."""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from swarm.analysis.trajectory import Trajectory
from tests.support import REPO, Drained, assert_same, kill_run, no_orphans, reference_of, up, wait_for_pid

pytestmark = pytest.mark.slow


@contextlib.contextmanager
def _hand_started(
    run: str, scenario: Path, secrets: Path, recorder_out: Path | None = None, exit_code: int = 0
) -> Iterator[list[str]]:
    """A router, optionally a recorder, and the four agents of ``scenario`` started by hand (as
    containers would be) with credentials made by ``orchestrator credentials`` in ``secrets``;
    yields the flags that reach them (``--connect EP --credentials DIR``), checks that they exit
    with ``exit_code`` and stops whatever is left at the end."""
    from orchestrator.launch.router import free_port

    endpoint = f"tls/127.0.0.1:{free_port()}"
    py = [sys.executable, "-m"]
    made = subprocess.run(
        [*py, "orchestrator", "credentials", "--run", run, "--agents", "3", "--out", str(secrets)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert made.returncode == 0, made.stderr
    creds = ["--credentials", str(secrets)]
    router_cmd = [*py, "orchestrator", "router", "--listen", endpoint, "--run", run, *creds]
    started = [subprocess.Popen(router_cmd, cwd=REPO, stdout=subprocess.PIPE, text=True)]
    try:
        Drained(started[0], "ready")
        if recorder_out is not None:
            started.append(
                subprocess.Popen(
                    [
                        *py,
                        "orchestrator",
                        "record",
                        "--run",
                        run,
                        "--connect",
                        endpoint,
                        "--out",
                        str(recorder_out),
                        "--scenario",
                        str(scenario),
                        *creds,
                    ],
                    cwd=REPO,
                )
            )
        for i in range(4):
            started.append(
                subprocess.Popen(
                    [
                        *py,
                        "agents",
                        "leader" if i == 0 else "follower",
                        "--id",
                        str(i),
                        "--run",
                        run,
                        "--scenario",
                        str(scenario),
                        "--connect",
                        endpoint,
                        *creds,
                    ],
                    cwd=REPO,
                )
            )
        yield ["--connect", endpoint, *creds]
        for p in started[1:]:
            assert p.wait(timeout=20) == exit_code
    finally:
        for p in started:
            if p.poll() is None:
                p.terminate()
                p.wait(5)
        kill_run(run)


def test_up_joins_agents_already_running_with_an_external_recorder(tmp_path: Path) -> None:
    """The container setup on loopback: router, recorder and agents started by hand, then up --join."""
    out = tmp_path / "join"
    out.mkdir()
    scenario = out / "scenario-in.toml"
    scenario.write_text((REPO / "scenarios" / "paper.toml").read_text().replace("duration = 10.0", "duration = 1.0"))
    with _hand_started("t-join", scenario, out / "secrets", recorder_out=out / "run.mcap") as net:
        for i in range(4):  # the agents run (and soon announce READY) before the orchestrator starts
            wait_for_pid(f"agents (leader|follower) --id {i} --run t-join( |$)")
        res = up(
            "--join",
            *net,
            "--run",
            "t-join",
            "--scenario",
            str(scenario),
            "--no-record",
            "--record",
            str(out / "run.mcap"),
            "--out",
            str(out),
            "--no-figures",
        )
        assert res.returncode == 0, res.stdout + res.stderr
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["recorded_states"] == {str(i): 1000 for i in range(4)}
    assert_same(Trajectory.from_csv(out / "trajectories.csv"), reference_of(out))


def test_join_refuses_agents_running_another_scenario(tmp_path: Path) -> None:
    with _hand_started(
        "t-mismatch", REPO / "scenarios" / "paper.toml", tmp_path / "secrets", exit_code=1
    ) as net:  # stopped on error
        res = up(
            "--join",
            *net,
            "--run",
            "t-mismatch",
            "--duration",
            "2",
            "--out",
            str(tmp_path / "mm"),
            "--no-figures",
            timeout=120,
        )
    assert res.returncode == 3
    assert "run a different scenario" in res.stderr


def test_up_view_streams_a_live_rerun_recording(tmp_path: Path) -> None:
    from tests.support.rrd import rows_per_entity

    out = tmp_path / "view"
    env_display = os.environ.pop("DISPLAY", None)
    try:
        res = up("--duration", "1.5", "--view", "--run", "t-view", "--out", str(out), "--no-figures")
    finally:
        if env_display is not None:
            os.environ["DISPLAY"] = env_display
    assert res.returncode == 0, res.stdout + res.stderr
    assert "rerun " in res.stdout  # how to open it
    no_orphans("t-view")
    rows, _ = rows_per_entity(out / "live.rrd")
    assert rows and sum(rows.values()) > 0
    assert any("follower" in e or "agent" in e or "map" in e for e in rows), sorted(rows)
