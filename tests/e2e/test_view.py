"""Rerun views of real runs: a recording made by ``up`` -> ``.rrd``, read back; Rerun's own MCAP
loader on the same file; ``--serve`` and Ctrl-C; the live view of a running swarm."""

import collections
import os
import re
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import SeekingReader
from rerun.chunk import RrdReader

from orchestrator.commands.results import view as view_cli
from orchestrator.launch import scenario_choice
from orchestrator.launch.router import free_port
from orchestrator.record import recording
from orchestrator.view import rerun_file as view
from orchestrator.view import rerun_log, view_data
from orchestrator.view.rerun_layout import ERROR_NAMES
from swarm.scenario.model import load
from tests.support import blueprint_names, live_view_of, up
from tests.support.rrd import rows_per_entity

pytestmark = pytest.mark.slow  # multi-process runs or module fixtures of several seconds each

REPO = Path(__file__).resolve().parents[2]
H, STEPS = 0.001, 500  # up --duration 0.5 of the paper's scenario


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    done = up(
        "--variant",
        "formation",
        "--duration",
        "0.5",
        "--delay",
        "5ms",
        "--loss",
        "0.1",
        "--out",
        str(out),
        "--no-figures",
        timeout=180,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return out


@pytest.fixture(scope="module")
def converted(run_dir):
    assert view_cli.main([str(run_dir / "run.mcap")]) == 0
    return run_dir / "run.rrd"


def test_conversion_writes_every_entity_with_its_sample_count(run_dir, converted):
    rows, comps = rows_per_entity(converted)
    for i in (1, 2, 3):
        for name in ERROR_NAMES:
            assert rows[f"/errors/{name}/{i}"] == STEPS  # every step, on both timelines
        for c in (1, 2):
            assert rows[f"/sliding/S{c}/{i}"] == STEPS and rows[f"/inputs/u{c}/{i}"] == STEPS
        assert "Scalars:scalars" in comps[f"/errors/ex/{i}"]
    frames = len(rerun_log.frame_steps(STEPS, H, 50.0))
    assert frames == 26
    for entity in ("/map/robots", "/map/headings", "/map/trails", "/map/links", "/map/targets", "/map/formation"):
        assert rows[entity] == frames, entity
    assert rows["/bands/upper"] == rows["/bands/lower"] == 2
    assert rows["/topology/sigma"] == 2  # G1 for the whole 0.5 s: its start and the last step
    data = view_data.from_recording(run_dir / "run.mcap")
    assert rows["/graph"] == len(data.topology) == 1
    recorded = recording.events(run_dir / "run.mcap")
    assert sum(n for e, n in rows.items() if e.startswith("/events/")) == len(recorded) > 0
    assert rows["/network/delay_ms/all"] == rows["/network/loss/all"] == 2
    assert any(e.startswith("/links/loss/") for e in rows) and any(e.startswith("/links/age_ms/") for e in rows)
    # The Profile tab: each agent's shares and CPU, one row per telemetry batch.
    batches = len(recording.telemetry(run_dir / "run.mcap")[1])
    for i in range(4):
        assert rows[f"/profile/wait_neighbours/{i}"] == rows[f"/profile/cpu/{i}"] == batches


def test_the_rrd_values_are_the_recordings(run_dir, converted):
    """e_x of follower 2 in the .rrd equals the errors of the trajectory rebuilt from the MCAP."""
    data = view_data.from_recording(run_dir / "run.mcap")
    want = data.trajectory.errors(2)[:, 0]
    got, steps = [], []
    for chunk in RrdReader(converted).stream().to_chunks():
        if chunk.entity_path == "/errors/ex/2" and not chunk.is_static:
            batch = chunk.to_record_batch()
            got += [v[0] for v in batch.column("Scalars:scalars").to_pylist()]
            steps += batch.column("step").to_pylist()
    order = np.argsort(steps)
    assert np.array_equal(np.array(steps)[order], np.arange(STEPS))
    assert np.array_equal(np.array(got)[order], want)


def test_the_rrd_carries_the_blueprint(converted):
    names = blueprint_names(converted)
    assert {
        "Errors",
        "Sliding variables & inputs",
        "Network",
        "Communication graph G_sigma",
        "Events",
        "e_x near the +-0.02 band",
        "X position error e_x (m)",
        "topology index sigma(t)",
        "Profile",
        "waiting for neighbours (% of wall time)",
    } <= names
    assert any(n.startswith("Map") for n in names)


def test_view_prints_how_to_open_the_file(run_dir, capsys, tmp_path):
    out = tmp_path / "elsewhere.rrd"
    assert view_cli.main([str(run_dir / "run.mcap"), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert f"rerun {out}" in text and out.stat().st_size > 0


def test_rerun_reads_our_mcap_by_itself(run_dir, tmp_path):
    """`rerun mcap convert`: one entity per Zenoh key, our protobuf decoded into Arrow structs."""
    out = tmp_path / "native.rrd"
    done = subprocess.run(
        [*view.rerun_executable(), "mcap", "convert", str(run_dir / "run.mcap"), "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    rows, comps = rows_per_entity(out)
    states = [e for e in rows if re.fullmatch(r"/swarm/[^/]+/state/\d", e)]
    # One row per message: with 5 ms of delay every agent sends lookahead batches (schema v2).
    per_key = collections.Counter(m.topic for m in recording.iter_messages(run_dir / "run.mcap", kinds=("state",)))
    assert len(states) == 4 and all(rows[e] == per_key[e.lstrip("/")] < STEPS / 5 for e in states)
    assert "swarm.v1.StateSample:message" in comps[states[0]]
    assert {"message_log_time", "message_publish_time"} <= comps[states[0]]
    assert not any("Scalars" in c for cs in comps.values() for c in cs)  # nothing plottable without a lens


def test_serve_binds_localhost_and_stops_on_ctrl_c(converted):
    web, grpc = free_port(), free_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "orchestrator",
            "view",
            str(converted.with_suffix(".mcap")),
            "--serve",
            "--port",
            str(web),
            "--grpc-port",
            str(grpc),
        ],
        cwd=REPO,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=2) as r:
                    assert r.status == 200
                    break
            except OSError:
                time.sleep(0.3)
        else:
            pytest.fail("the web viewer did not answer")
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C reaches the whole foreground group
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert f"http://127.0.0.1:{web}/" in out
    with pytest.raises(OSError):
        urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=2)


def test_live_view_streams_a_running_swarm_and_ends_with_it(tmp_path):
    scenario = tmp_path / "scenario.toml"
    scenario_choice.write_resolved(load(scenario_choice.paper_path()).with_overrides(duration=1.0), scenario)
    rrd = live_view_of("lv", scenario, tmp_path)
    rows, _ = rows_per_entity(rrd)
    assert 0 < rows["/map/robots"] <= 1000 and rows["/map/trails"] == rows["/map/robots"]
    assert 0 < rows["/errors/ex/1"] <= 100  # thinned: at most one sample per 10 ms of the 1 s run
    assert rows["/sliding/S1/1"] == 100 and rows["/inputs/u2/3"] == 100  # from telemetry, every 10th step
    assert rows["/graph"] >= 1 and rows["/topology/sigma"] >= 2
    assert sum(n for e, n in rows.items() if e.startswith("/events/")) > 0


def test_a_cut_recording_converts_up_to_its_last_chunk(run_dir, tmp_path):
    """A recording killed mid-run (only run.mcap.part, no summary) still converts."""
    # The run is short and fast (its states travel in lookahead batches), so it may fit into one
    # chunk: write its messages again into small chunks, as a longer run would have them.
    rechunked = tmp_path / "rechunked.mcap"
    _rechunk(run_dir / "run.mcap", rechunked, chunk_size=32 * 1024)
    data = rechunked.read_bytes()
    with open(rechunked, "rb") as f:
        chunks = sorted(SeekingReader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(chunks) >= 2
    # Killed halfway through the run, while writing a chunk (the chunks after it were never written).
    mid = chunks[len(chunks) // 2]
    cut = mid.chunk_start_offset + mid.chunk_length // 2
    (tmp_path / "run.mcap.part").write_bytes(data[:cut])
    conv = view.convert(tmp_path / "run.mcap")
    assert conv.rrd == tmp_path / "run.rrd"
    rows, _ = rows_per_entity(conv.rrd)
    traj = view_data.from_recording(tmp_path / "run.mcap").trajectory
    finite = np.isfinite(traj.errors(1)[:, 0]).sum()
    assert 0 < rows["/errors/ex/1"] == finite < STEPS
    assert 0 < rows["/map/robots"] <= len(rerun_log.frame_steps(STEPS, H, 50.0))


def _rechunk(src: Path, dst: Path, chunk_size: int) -> None:
    """Copy an MCAP file's attachments, metadata and messages into one with ``chunk_size`` chunks."""
    from mcap.writer import CompressionType, Writer

    with open(src, "rb") as f, open(dst, "wb") as out:
        reader = SeekingReader(f)
        writer = Writer(out, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        writer.start()
        for meta in reader.iter_metadata():
            writer.add_metadata(meta.name, meta.metadata)
        for att in reader.iter_attachments():
            writer.add_attachment(att.create_time, att.log_time, att.name, att.media_type, att.data)
        schemas: dict[int, int] = {0: 0}
        channels: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if schema is not None and schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schemas[channel.schema_id], channel.metadata
                )
            writer.add_message(
                channels[channel.id], message.log_time, message.data, message.publish_time, message.sequence
            )
        writer.finish()
