"""A recording router told to exit after the run's stop (compose's router container) ends as soon as
its recording is final and the orchestrator has left, with status 0 — it used to wait out its whole
``--exit-after-stop`` countdown past compose's 10 s grace and be killed (issue 16)."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
import zenoh

from agents import session as session_mod
from orchestrator.launch.router import free_port
from orchestrator.record import recording
from swarm.proto import swarm_pb2 as pb
from swarm.security import acl
from swarm.wire import keys
from tests.support import REPO


@pytest.mark.slow
def test_a_recording_router_exits_0_once_the_recording_is_finished(tmp_path: Path) -> None:
    run, record = "t-router-ends", tmp_path / "run.mcap"
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    countdown = "600"  # far longer than the test may take: only the finished recording can end it
    router = subprocess.Popen(
        [sys.executable, "-m", "orchestrator", "router", "--listen", endpoint, "--run", run]
        + ["--exit-after-stop", countdown, "--record", str(record)],
        cwd=REPO,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert router.stdout is not None and router.stdout.readline().startswith("ready")
        # the orchestrator's own session (the recorder records what the run's roles send)
        with zenoh.open(session_mod.for_role(acl.ORCHESTRATOR, run, None, "client", [endpoint])[0]) as session:
            pub = session.declare_publisher(keys.ctl(run, "stop"))
            deadline = time.monotonic() + 60
            while not pub.matching_status.matching:  # the recorder inside the router subscribes
                assert time.monotonic() < deadline, "the router's recorder did not subscribe"
                time.sleep(0.01)
            token = session.liveliness().declare_token(keys.orchestrator_alive(run))
            pub.put(
                pb.Stop(sender=keys.ORCHESTRATOR_ID, reason="finished").SerializeToString(),
                source_info=zenoh.SourceInfo(pub.id, 1),
            )
            # the router waits for the recording to be final AND for the orchestrator to leave
            assert router.stdout.readline().startswith("recording finished: ")
            assert router.poll() is None
            token.undeclare()
        out, _ = router.communicate(timeout=120)
    finally:
        if router.poll() is None:
            router.kill()
            router.wait()
    assert router.returncode == 0, out
    assert out.strip().splitlines()[-1] == f"run {run} is over and its recording is finished: exiting", out
    assert recording.is_finished(record)
