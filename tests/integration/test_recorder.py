"""The recorder and the recording reader with real parts: a Zenoh router on loopback, publishers and
recorders in separate processes, MCAP files read back (also by mcap's own protobuf decoder)."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from agents.session import config
from orchestrator.commands.run.record import main
from orchestrator.launch.router import free_port
from orchestrator.record import recorder as recorder_mod
from orchestrator.record import recording
from orchestrator.record.recorder import Recorder
from orchestrator.record.recording import part_path
from swarm.proto import swarm_pb2 as pb
from swarm.wire import keys

ROOT = Path(__file__).resolve().parents[2]
PUBLISHER = ROOT / "tests" / "support" / "recorder_pub.py"
SCENARIO = b'[run]\nname = "recorder-test"\nh = 0.01\n'


@pytest.fixture(scope="module")
def router() -> Iterator[tuple[zenoh.Session, str]]:
    """A Zenoh router session in this process (the orchestrator's role), on a fresh loopback port."""
    session = None
    for _ in range(5):
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        try:
            session = zenoh.open(config("router", listen=[endpoint]))
            break
        except zenoh.ZError:
            continue
    assert session is not None, "could not open a router"
    try:
        yield session, endpoint
    finally:
        session.close()


@pytest.fixture
def procs() -> Iterator[list[subprocess.Popen[str]]]:
    """Child processes of a test; whatever is still running at the end is killed."""
    children: list[subprocess.Popen[str]] = []
    try:
        yield children
    finally:
        for p in children:
            if p.poll() is None:
                p.kill()
            with contextlib.suppress(Exception):
                p.communicate(timeout=5)


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _publisher(procs: list[subprocess.Popen[str]], endpoint: str, run: str, *args: str) -> subprocess.Popen[str]:
    p = subprocess.Popen(
        [sys.executable, str(PUBLISHER), "--connect", endpoint, "--run", run, *args],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(),
    )
    procs.append(p)
    return p


def _recorder_process(procs: list[subprocess.Popen[str]], endpoint: str, run: str, out: Path, *args: str):
    scenario = out.with_name("scenario.toml")
    scenario.write_bytes(SCENARIO)
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "orchestrator.commands.run.record",
            "--run",
            run,
            "--connect",
            endpoint,
            "--out",
            str(out),
            "--scenario",
            str(scenario),
            *args,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        env=_env(),
    )
    procs.append(p)
    assert p.stdout is not None
    line = p.stdout.readline()
    assert "recording" in line, line + (p.stderr.read() if p.stderr else "")
    return p


def _wait_for(pred, timeout: float = 15.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.02)
    return pred()


def _published(p: subprocess.Popen[str]) -> int:
    assert p.stdout is not None
    line = p.stdout.readline()
    assert line.startswith("published"), line + (p.stderr.read() if p.stderr else "")
    return int(line.split()[1])


def test_records_every_sample_decodes_and_counts_malformed(router, procs, tmp_path):
    session, endpoint = router
    run, out = "rec-all", tmp_path / "run.mcap"
    rec = Recorder(
        session, run, out, attachments={"scenario.toml": SCENARIO}, metadata={"scenario": {"name": "recorder-test"}}
    )
    rec.start()
    agents, states, batches = 3, 400, 5
    pub = _publisher(
        procs,
        endpoint,
        run,
        "--agents",
        str(agents),
        "--states",
        str(states),
        "--telemetry",
        str(batches),
        "--garbage",
        "3",
        "--foreign",
        "2",
        "--stop",
        "--hold",
    )
    total = _published(pub)
    assert total == agents * states + agents * batches + 3 + 2 + 1
    assert _wait_for(lambda: sum(rec.counts().values()) >= total), rec.counts()
    pub.stdin.close()
    stats = rec.stop()
    assert rec.stop() is stats  # idempotent

    state_keys = [keys.state(run, i) for i in range(agents)]
    assert stats.received == {
        **{k: states for k in state_keys[1:]},
        state_keys[0]: states + 3,
        **{keys.telemetry(run, i): batches for i in range(agents)},
        f"swarm/{run}/foreign/x": 2,
        keys.ctl(run, "stop"): 1,
    }
    assert stats.malformed == {state_keys[0]: 3, f"swarm/{run}/foreign/x": 2}
    assert out.exists() and not part_path(out).exists()
    assert recording.is_finished(out)

    # Everything reads back, in receive order, and the protobuf channels decode.
    msgs = list(recording.iter_messages(out))
    assert len(msgs) == total
    assert all(a.log_time_ns <= b.log_time_ns for a, b in zip(msgs, msgs[1:], strict=False))
    bad = [m for m in msgs if m.malformed]
    assert sorted((m.topic, m.message_name, m.raw) for m in bad) == sorted(
        [(state_keys[0], "StateSample", b"\xff\xff\xff\xff")] * 3
        + [(f"swarm/{run}/foreign/x", None, b"not a swarm message")] * 2
    )
    per_agent = recording.per_agent_states(out)
    assert sorted(per_agent) == list(range(agents))
    for agent, samples in per_agent.items():
        assert [s.step for s in samples] == list(range(states))
        assert all(s.sender == agent for s in samples)
    first_state = next(m for m in msgs if m.message_name == "StateSample" and m.msg is not None)
    assert first_state.publish_time_ns == int(first_state.msg.wall_time * 1e9)
    assert first_state.publish_time_ns <= first_state.log_time_ns + 5_000_000_000
    tele = recording.telemetry(out)
    assert {a: [t.first_step for t in ts] for a, ts in tele.items()} == {
        i: [10 * b for b in range(batches)] for i in range(agents)
    }
    stop = recording.control(out)
    assert [(m.message_name, m.msg.reason) for m in stop] == [("Stop", "done")]
    assert recording.events(out) == [] and recording.statuses(out) == {}

    # Attachments and metadata.
    assert recording.read_attachments(out) == {"scenario.toml": SCENARIO}
    meta = recording.read_metadata(out)
    assert meta["run"]["run"] == run and int(meta["run"]["start_time_ns"]) == stats.start_ns
    assert {"python", "zenoh", "fmpy", "numpy", "mcap", "swarm-emulator"} <= set(meta["versions"])
    assert meta["scenario"] == {"name": "recorder-test"}
    received, malformed = recording.recorder_stats(out)
    assert received == stats.received and malformed == stats.malformed

    summ = recording.summary(out)
    assert summ["finished"] and summ["messages"] == total
    assert summ["per_message"] == {
        "StateSample": agents * states + 3,
        "Telemetry": agents * batches,
        "Stop": 1,
        "<foreign>": 2,
    }
    assert summ["malformed"] == stats.malformed
    assert summ["time_span_ns"][0] <= summ["time_span_ns"][1]

    # An independent decoder (mcap's protobuf support, from the file's own FileDescriptorSet).
    with open(out, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        decoded = list(reader.iter_decoded_messages(topics=[state_keys[1]]))
    assert len(decoded) == states
    schema, channel, _message, value = decoded[-1]
    assert schema.name == "swarm.v1.StateSample" and schema.encoding == "protobuf"
    assert channel.message_encoding == "protobuf" and value.step == states - 1


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_process_finalizes_on_signal(router, procs, tmp_path, sig):
    _session, endpoint = router
    run, out = f"rec-{sig.name}", tmp_path / "term.mcap"
    rec = _recorder_process(procs, endpoint, run, out)
    pub = _publisher(procs, endpoint, run, "--agents", "2", "--states", "200", "--hold")
    total = _published(pub)
    # Signalled once the states are in its file (it flushes a chunk every 0.5 s): all of them counted.
    assert _wait_for(lambda: sum(map(len, recording.per_agent_states(out).values())) >= 400, timeout=60)
    rec.send_signal(sig)
    stdout, stderr = rec.communicate(timeout=15)
    pub.stdin.close()
    assert rec.returncode == 0, stderr
    assert sig.name in stdout and f"recorded {total} messages" in stdout
    assert out.exists() and not part_path(out).exists() and recording.is_finished(out)
    assert {a: len(s) for a, s in recording.per_agent_states(out).items()} == {0: 200, 1: 200}
    assert recording.read_attachments(out) == {"scenario.toml": SCENARIO}
    meta = recording.read_metadata(out)
    assert meta["recording"]["scenario_file"] == "scenario.toml"
    assert recording.recorder_stats(out)[0] == {keys.state(run, 0): 200, keys.state(run, 1): 200}


def test_process_ends_after_stop_message(router, procs, tmp_path):
    _session, endpoint = router
    run, out = "rec-stop", tmp_path / "stop.mcap"
    rec = _recorder_process(procs, endpoint, run, out)
    pub = _publisher(procs, endpoint, run, "--agents", "1", "--states", "50", "--stop", "--hold")
    total = _published(pub)
    stdout, stderr = rec.communicate(timeout=15)  # ends on its own: Stop + 0.5 s of quiet
    pub.stdin.close()
    assert rec.returncode == 0, stderr
    assert "stop message" in stdout
    assert recording.summary(out)["messages"] == total


@pytest.mark.slow
def test_sigkilled_recording_is_readable_up_to_the_last_flush(router, procs, tmp_path):
    _session, endpoint = router
    run, out = "rec-kill", tmp_path / "kill.mcap"
    rec = _recorder_process(procs, endpoint, run, out)
    pub = _publisher(procs, endpoint, run, "--agents", "2", "--forever", "--rate", "1000")
    assert pub.stdout.readline().strip() == "publishing"
    started = time.monotonic()
    time.sleep(1.8)  # deliberate: the recording runs a while (several 0.5 s flushes) before the kill
    rec.kill()
    rec.wait(timeout=5)
    lived = time.monotonic() - started
    pub.kill()

    assert not out.exists() and part_path(out).exists()
    assert not recording.is_finished(out)
    states = recording.per_agent_states(out)  # resolves to PATH.part, reads every complete chunk
    assert sorted(states) == [0, 1]
    for samples in states.values():
        steps = [s.step for s in samples]
        assert steps == list(range(len(steps)))  # a gap-free prefix of what was sent
        # Flushed at least every 0.5 s: at most ~0.5 s (+ start-up slack) of the run is missing.
        assert len(steps) >= 1000 * (lived - 0.5 - 0.6), (len(steps), lived)
    meta = recording.read_metadata(out)
    assert meta["run"]["run"] == run and "recorder_stats" not in meta
    assert recording.read_attachments(out) == {"scenario.toml": SCENARIO}
    summ = recording.summary(out)
    assert not summ["finished"] and summ["messages"] == sum(len(s) for s in states.values())


def test_two_runs_on_one_router_do_not_see_each_other(router, procs, tmp_path):
    session, endpoint = router
    recs = {run: Recorder(session, run, tmp_path / f"{run}.mcap") for run in ("iso-a", "iso-b")}
    for r in recs.values():
        r.start()
    pubs = {
        "iso-a": _publisher(procs, endpoint, "iso-a", "--agents", "2", "--states", "100", "--hold"),
        "iso-b": _publisher(procs, endpoint, "iso-b", "--agents", "3", "--states", "70", "--hold"),
    }
    totals = {run: _published(p) for run, p in pubs.items()}
    for run, r in recs.items():
        assert _wait_for(lambda r=r, run=run: sum(r.counts().values()) >= totals[run])
    time.sleep(0.2)  # deliberate: a sample of the other run, if one were routed here, would arrive meanwhile
    for p in pubs.values():
        p.stdin.close()
    stats = {run: r.stop() for run, r in recs.items()}
    assert stats["iso-a"].received == {keys.state("iso-a", i): 100 for i in range(2)}
    assert stats["iso-b"].received == {keys.state("iso-b", i): 70 for i in range(3)}
    for run in recs:
        topics = recording.summary(tmp_path / f"{run}.mcap")["per_topic"]
        assert all(t.startswith(f"swarm/{run}/") for t in topics)


def test_a_writer_behind_holds_the_backlog_at_its_bound_and_loses_nothing(router, procs, tmp_path, monkeypatch):
    """A writer slower than the stream (a slow disk: 1 ms a sample here): the backlog stops at
    MAX_BACKLOG, the intake waits for the writer (back-pressure through Zenoh's channel) and every
    sample is still recorded."""
    monkeypatch.setattr(recorder_mod, "MAX_BACKLOG", 16)
    session, endpoint = router
    run, out = "rec-bounded", tmp_path / "bounded.mcap"
    rec = Recorder(session, run, out)
    slow = rec._file.record

    def record(*item) -> None:  # the real writer, behind
        time.sleep(0.001)
        slow(*item)

    rec._file.record = record  # type: ignore[method-assign]
    rec.start()
    pub = _publisher(procs, endpoint, run, "--agents", "2", "--states", "400", "--hold")
    total = _published(pub)
    assert _wait_for(lambda: sum(rec.counts().values()) >= total, timeout=60)
    pub.stdin.close()
    stats = rec.stop()
    assert stats.messages == total == 800
    assert 0 < stats.max_backlog <= 16, stats.max_backlog
    assert recording.summary(out)["messages"] == total


@pytest.mark.slow
def test_truncated_files_read_as_a_prefix(router, tmp_path):
    """Cut a finished recording at many points: the reader never raises and yields a prefix."""
    session, _endpoint = router
    run, out = "rec-cut", tmp_path / "cut.mcap"
    rec = Recorder(session, run, out, attachments={"scenario.toml": SCENARIO})
    rec.start()
    pub = session.declare_publisher(keys.state(run, 7))
    sample = pb.StateSample(sender=7, x=[1.0, 2.0, 3.0, 4.0])
    for k in range(3000):
        sample.step = k
        pub.put(sample.SerializeToString())
        if k % 1000 == 999:  # force several chunks
            _wait_for(lambda k=k: rec.counts().get(keys.state(run, 7), 0) > k)
            time.sleep(0.6)  # deliberate: past the 0.5 s flush, so the next states start a new chunk
    _wait_for(lambda: rec.counts().get(keys.state(run, 7), 0) >= 3000)
    pub.undeclare()
    rec.stop()
    full = [m.msg.step for m in recording.iter_messages(out)]
    assert full == list(range(3000))
    data = out.read_bytes()
    previous = -1
    for cut in sorted(
        {8, 100, len(data) // 4, len(data) // 2, len(data) - 200, len(data) - 1, *range(0, len(data), 7919)}
    ):
        piece = tmp_path / f"piece-{cut}.mcap"
        piece.write_bytes(data[:cut])
        got = [m.msg.step for m in recording.iter_messages(piece)]
        assert got == list(range(len(got)))
        assert len(got) >= previous  # a longer piece never yields fewer messages
        previous = len(got)
        recording.read_metadata(piece)
        recording.read_attachments(piece)
    assert previous >= 2000  # everything but the last chunk survives a cut just before the footer


def test_reserved_metadata_names_are_refused(router, tmp_path):
    with pytest.raises(ValueError, match="recorder_stats"):
        Recorder(router[0], "r", tmp_path / "x.mcap", metadata={"recorder_stats": {}})


def test_main_rejects_bad_arguments(tmp_path, capsys):
    assert main(["--run", "bad id", "--out", str(tmp_path / "x.mcap")]) == 2
    assert "run id" in capsys.readouterr().err
    missing = tmp_path / "missing.toml"
    assert main(["record", "--run", "ok", "--out", str(tmp_path / "x.mcap"), "--scenario", str(missing)]) == 2
    assert "missing.toml: cannot read the scenario file" in capsys.readouterr().err
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    assert main(["--run", "ok", "--mode", "peer", "--out", str(blocker / "x.mcap")]) == 1
    assert "cannot write" in capsys.readouterr().err
    with pytest.raises(FileNotFoundError):
        list(recording.iter_messages(tmp_path / "nothing.mcap"))
