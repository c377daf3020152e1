"""``python -m orchestrator view RUN.mcap``: a recording as a Rerun recording with a designed layout.

Writes ``RUN.rrd`` next to the recording (or ``--out``) with the blueprint of
:mod:`orchestrator.view.rerun_layout`: the 2D map (robots with headings, trails, the leader's path,
the desired formation, the links in force), the communication graph at every switch, the
followers' errors with the paper's +-0.02 band (Figs. 3-5), sliding variables (Fig. 7) and
inputs, sigma(t) (Fig. 2), the impairments applied and measured, and the event log. Timelines:
``sim`` (simulation time) and ``step``.

Then, ``--open`` starts the native viewer (needs a display), ``--serve`` the web viewer bound to
127.0.0.1 (until Ctrl-C); otherwise the command to open the file is printed.

Rerun can also open the MCAP file itself (``rerun RUN.mcap``): every Zenoh key becomes an entity
whose protobuf messages are decoded into Arrow structs (sender, step, x, z, ...) on the wall-clock
``message_log_time`` / ``message_publish_time`` timelines, inspectable in the selection panel and
a dataframe view but not plotted; this command is what turns them into plots and a map.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orchestrator.view import view_data
from swarm.scenario import model as scenario_mod


@dataclass
class Conversion:
    rrd: Path
    seconds: float  # reading the recording + logging + writing the file
    counts: dict[str, Any]


def default_output(recording: Path) -> Path:
    return recording.with_suffix(".rrd")


def convert(
    recording: str | Path,
    out: str | Path | None = None,
    scenario_file: str | Path | None = None,
    map_rate: float = 50.0,
    trail: float = 2.0,
) -> Conversion:
    """Read ``recording`` and write the ``.rrd`` (with the blueprint as its default)."""
    import rerun as rr  # the optional "view" extra: imported only when converting

    from orchestrator.view import rerun_log
    from orchestrator.view.rerun_layout import APP_ID, blueprint

    started = time.perf_counter()
    recording = Path(recording)
    rrd = Path(out) if out else default_output(recording)
    scenario = scenario_mod.load(scenario_file) if scenario_file else None
    data = view_data.from_recording(recording, scenario)
    rec = rr.RecordingStream(APP_ID, recording_id=uuid.uuid4(), send_properties=True)
    try:
        rrd.parent.mkdir(parents=True, exist_ok=True)
        rec.save(rrd, default_blueprint=blueprint(rerun_log.view_spec(data.scenario, data.trajectory, data.events)))
        counts = rerun_log.log_run(rec, data, map_rate=map_rate, trail=trail)
        rec.flush()
    finally:
        rec.disconnect()
    return Conversion(rrd, time.perf_counter() - started, counts)


def rerun_executable() -> list[str]:
    """The ``rerun`` CLI shipped in the rerun-sdk wheel (``RERUN_CLI_PATH`` overrides it)."""
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return [override]
    try:
        import rerun_cli

        bundled = Path(rerun_cli.__file__).parent / ("rerun.exe" if sys.platform.startswith("win") else "rerun")
        if bundled.exists():
            return [str(bundled)]
    except ImportError:
        pass
    found = shutil.which("rerun")
    if found:
        return [found]
    raise FileNotFoundError("the rerun CLI was not found: pip install 'rerun-sdk>=0.41,<0.42'")


def has_display() -> bool:
    """Whether a native viewer window can open here."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def open_native(rrd: Path) -> subprocess.Popen[bytes]:
    """Start the native viewer on ``rrd``, detached (it outlives this command)."""
    return subprocess.Popen(
        [*rerun_executable(), str(rrd)], start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )


def web_url(web_port: int, grpc_port: int) -> str:
    return f"http://127.0.0.1:{web_port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc_port}%2Fproxy"


def serve(rrd: Path, web_port: int, grpc_port: int) -> int:
    """Serve the web viewer on 127.0.0.1 until Ctrl-C (or until the server exits)."""
    cmd = [
        *rerun_executable(),
        "--serve-web",
        "--bind",
        "127.0.0.1",
        "--web-viewer-port",
        str(web_port),
        "--port",
        str(grpc_port),
        str(rrd),
    ]
    proc = subprocess.Popen(cmd, start_new_session=True)
    print(f"serving {rrd} at {web_url(web_port, grpc_port)}  (Ctrl-C to stop)", flush=True)
    try:
        return proc.wait()
    except KeyboardInterrupt:
        return 0
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(5.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
