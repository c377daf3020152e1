"""Shared helpers of the tests, plain functions: run the real CLI in a subprocess (`up` to completion or
in the background), find and kill the processes of a run, wait for observable events (a process,
recorded states), the reference trajectory of a run and bit-for-bit comparison.

What holds a resource across a test (a router and its sessions, a swarm in the background, the
image) is a fixture in the ``conftest.py`` of the tests that use it, and is released there."""

from __future__ import annotations

import contextlib
import copy
import os
import signal
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.conduct import reference
from swarm.analysis.trajectory import Trajectory
from swarm.scenario.model import Scenario, load

REPO = Path(__file__).resolve().parents[2]


def up(*args: str, timeout: float = 240.0, **popen: Any) -> subprocess.CompletedProcess[str]:
    """``python -m orchestrator up ARGS`` to completion (``popen``: more of :func:`subprocess.run`)."""
    return subprocess.run(
        [sys.executable, "-m", "orchestrator", "up", *args],
        cwd=REPO,
        text=True,
        capture_output=True,
        timeout=timeout,
        **popen,
    )


def up_background(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "orchestrator", "up", *args],
        cwd=REPO,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )


class Drained:
    """The rest of a child's stdout, read by a thread once its first line said ``prefix`` (a child's
    pipe nobody reads fills at 64 KiB and then blocks it: Zenoh logs to stdout, and a router blocked
    in a log line never ends on SIGTERM). ``text()``: what it printed after that line, once it ended."""

    def __init__(self, proc: subprocess.Popen[str], prefix: str) -> None:
        assert proc.stdout is not None
        first = proc.stdout.readline()
        assert first.startswith(prefix), f"{proc.args!r} printed {first!r}, not {prefix!r}..."
        self._lines: list[str] = []
        self._thread = threading.Thread(target=self._lines.extend, args=(proc.stdout,), daemon=True)
        self._thread.start()

    def text(self, timeout: float = 30.0) -> str:
        self._thread.join(timeout)
        return "".join(self._lines)


SESSION_ENV = "SWARM_TEST_SESSION"
"""Set once per test session and inherited by every process the tests start: the process helpers
below see only this session's processes, so two suites on one machine (the run ids of the tests are
fixed names) never find, count or kill each other's."""
SESSION = os.environ.setdefault(SESSION_ENV, uuid.uuid4().hex[:12])


def _of_this_session(pid: int) -> bool:
    try:
        environ = Path(f"/proc/{pid}/environ").read_bytes()
    except OSError:  # gone meanwhile, or not ours to read
        return False
    return f"{SESSION_ENV}={SESSION}".encode() in environ.split(b"\0")


def pgrep(pattern: str) -> list[int]:
    """PIDs of this test session (:data:`SESSION_ENV`) whose full command line matches ``pattern``
    (``--`` first: a pattern may start with a dash); a pgrep that fails (exit 2 or more) is an error,
    never "no process"."""
    done = subprocess.run(["pgrep", "-f", "--", pattern], text=True, capture_output=True)
    if done.returncode > 1:
        raise RuntimeError(f"pgrep {pattern!r} failed: {done.stderr.strip()}")
    pids = [int(p) for p in done.stdout.split() if int(p) != os.getpid()]
    return [pid for pid in pids if _of_this_session(pid)]


def processes_of(run: str) -> list[int]:
    """PIDs of every process whose command line names the run id (agents, recorder) or its router."""
    return pgrep(f"--run {run}( |$)")  # the whole id: t-rec must not match t-recdir


def wait_for_pid(pattern: str, timeout: float = 60.0) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        out = pgrep(pattern)
        if out:
            return int(out[0])
        time.sleep(0.1)
    raise AssertionError(f"no process matching {pattern!r} within {timeout} s")


def wait_for_line(path: Path, prefix: str, timeout: float = 60.0) -> None:
    """Wait until the file ``path`` (a child's log) has a line starting with ``prefix``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and any(line.startswith(prefix) for line in path.read_text(errors="replace").splitlines()):
            return
        time.sleep(0.05)
    raise AssertionError(f"no line starting with {prefix!r} in {path} within {timeout:g} s")


def router_endpoint(run: str, timeout: float = 60.0) -> str:
    """The endpoint the router of ``run`` (started by ``up``) listens on, once it runs."""
    pattern = f"orchestrator router --listen .* --run {run}( |$)"
    pid = wait_for_pid(pattern, timeout)
    words = Path(f"/proc/{pid}/cmdline").read_text().split("\0")
    return next(w for w in words if w.startswith(("tcp/", "tls/")))


class PeakRss:
    """The peak resident memory (MiB) of each process of ``run`` (``router``, ``agent-<i>``), sampled
    from ``/proc`` every 0.1 s by a thread from ``with`` to its end (a monitor, not a wait)."""

    def __init__(self, run: str) -> None:
        self.run = run
        self.peak: dict[str, float] = {}
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True, name=f"rss-{run}")

    def __enter__(self) -> PeakRss:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._done.set()
        self._thread.join()

    def _sample(self) -> None:
        while not self._done.wait(0.1):
            for pid in processes_of(self.run):
                with contextlib.suppress(OSError, ValueError, IndexError, StopIteration):  # gone meanwhile
                    role = _role_of(Path(f"/proc/{pid}/cmdline").read_text().split("\0"))
                    status = Path(f"/proc/{pid}/status").read_text()
                    kb = int(next(line for line in status.splitlines() if line.startswith("VmRSS:")).split()[1])
                    if role:
                        self.peak[role] = max(self.peak.get(role, 0.0), kb / 1024)


def _role_of(argv: list[str]) -> str | None:
    """``router`` or ``agent-<i>`` for a run's router or agent process, from its command line."""
    if "router" in argv and "orchestrator" in argv:
        return "router"
    if "agents" in argv and "--id" in argv:
        return f"agent-{argv[argv.index('--id') + 1]}"
    return None


def wait_for_recorded_states(record: Path, agents: int, steps: int = 1, timeout: float = 120.0) -> None:
    """Wait until the recording (``PATH`` or its ``PATH.part`` while it is written) holds at least
    ``steps`` state samples of each of ``agents`` agents: the run has really started stepping."""
    from orchestrator.record import recording

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            states = recording.per_agent_states(record)
        except FileNotFoundError:
            states = {}
        if len(states) >= agents and all(len(v) >= steps for v in states.values()):
            return
        time.sleep(0.2)
    raise AssertionError(f"{record}: fewer than {steps} state samples of {agents} agents within {timeout} s")


def wait_for_recorded_event(record: Path, kind: str, text: str, timeout: float = 120.0) -> None:
    """Wait until the recording (or its ``.part``) holds an Event of ``kind`` whose text has ``text``."""
    from orchestrator.record import recording

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if any(e.kind == kind and text in e.text for e in recording.events(record)):
                return
        except FileNotFoundError:
            pass
        time.sleep(0.2)
    raise AssertionError(f"{record}: no {kind} event with {text!r} within {timeout} s")


def no_orphans(run: str, within: float = 3.0) -> None:
    """Assert that no process of ``run`` is left ``within`` seconds from now (and kill any that is)."""
    deadline = time.monotonic() + within
    while processes_of(run) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = processes_of(run)
    kill_run(run)
    assert not left, f"processes of run {run} left behind: {left}"


def kill_run(run: str) -> None:
    for pid in processes_of(run):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)


def rk4(
    f: Callable[[Sequence[float], float], Sequence[float]], x: Sequence[float], t: float, h: float
) -> tuple[float, ...]:
    """One classical RK4 step of ``x' = f(x, t)``: the tests' own, written apart from the FMU's C."""
    k1 = f(x, t)
    k2 = f(tuple(a + 0.5 * h * b for a, b in zip(x, k1, strict=True)), t + 0.5 * h)
    k3 = f(tuple(a + 0.5 * h * b for a, b in zip(x, k2, strict=True)), t + 0.5 * h)
    k4 = f(tuple(a + h * b for a, b in zip(x, k3, strict=True)), t + h)
    return tuple(a + h / 6.0 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4, strict=True))


def changed_table(table: dict[str, Any], **changes: Any) -> dict[str, Any]:
    """A deep copy of a scenario table with ``changes``: ``run={...}`` updates ``[run]``,
    ``followerN={...}`` updates the N-th ``[[followers]]`` table, any other key replaces that table."""
    out = copy.deepcopy(table)
    for key, value in changes.items():
        if key == "run":
            out["run"].update(value)
        elif key.startswith("follower"):
            out["followers"][int(key.removeprefix("follower")) - 1].update(value)
        else:
            out[key] = value
    return out


def reference_of(out_dir: Path) -> Trajectory:
    """The in-process reference trajectory of the scenario a run actually used (its resolved copy)."""
    scenario: Scenario = load(out_dir / "scenario.toml")
    return reference.run(scenario).trajectory


def assert_same(a: Trajectory, b: Trajectory) -> None:
    """Bit-for-bit equality of two trajectories, with a message naming the first difference."""
    assert a.n_steps == b.n_steps, (a.n_steps, b.n_steps)
    assert np.array_equal(a.sigma, b.sigma), "sigma differs"
    for i in a.agents:
        for name in ("x", "z", "u", "s", "v", "gain"):
            x, y = getattr(a, name)[i], getattr(b, name)[i]
            same = np.array_equal(x, y, equal_nan=True)
            if not same:
                k = int(np.argwhere(~((x == y) | (np.isnan(x) & np.isnan(y))))[0][0])
                raise AssertionError(f"agent {i}: {name} differs first at step {k}: {x[k]} vs {y[k]}")


def live_view_of(run: str, scenario: Path, out: Path, *up_args: str) -> Path:
    """A run of ``scenario`` on its own router with a live view saving to ``out/live.rrd`` (started
    before ``up``, ended by the run's stop); returns the ``.rrd``. ``up_args``: more ``up`` flags."""
    from orchestrator.launch.router import free_port

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = subprocess.Popen(
        [sys.executable, "-m", "orchestrator", "router", "--listen", endpoint],
        cwd=REPO,
        stdout=subprocess.PIPE,
        text=True,
    )
    live = None
    rrd = out / "live.rrd"
    try:
        Drained(router, "ready")
        live = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "orchestrator.commands.results.live_view",
                "--run",
                run,
                "--connect",
                endpoint,
                "--scenario",
                str(scenario),
                "--save",
                str(rrd),
            ],
            cwd=REPO,
            text=True,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
        )
        live_out = Drained(live, "ready")
        done = up(
            "--scenario",
            str(scenario),
            "--connect",
            endpoint,
            "--run",
            run,
            "--out",
            str(out / "run"),
            "--no-figures",
            "--insecure",
            *up_args,
            timeout=180,
        )
        assert done.returncode == 0, done.stdout + done.stderr
        live.wait(30)
        rest = live_out.text()
        assert live.returncode == 0 and "stopped (finished)" in rest, rest
    finally:
        for proc in (live, router):
            if proc is not None and proc.poll() is None:
                proc.terminate()
                proc.wait(10)
    return rrd


def blueprint_names(rrd: Path) -> set[str]:
    """Every display name in the default blueprint of an ``.rrd`` (views, tabs)."""
    from rerun.chunk import RrdReader

    reader = RrdReader(rrd)
    (bp,) = reader.blueprints()
    names: set[str] = set()
    for chunk in reader.stream(store=bp).to_chunks():
        batch = chunk.to_record_batch()
        for field in batch.schema:
            if field.name.endswith(":display_name"):
                names |= {v[0] for v in batch.column(field.name).to_pylist() if v}
    return names


def csv_rows(path: Path) -> list[dict[str, str]]:
    """The rows of a CSV file (e.g. a sweep's ``sweep.csv``) as dicts of strings."""
    import csv

    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def sweep_rows_by_run(rows: Sequence[dict[str, str]]) -> dict[tuple[str, ...], dict[str, str]]:
    """A sweep's rows by run, every column but the wall time (the one that differs between two
    sweeps of the same runs)."""
    from orchestrator.study.sweep_store import row_key

    return {row_key(r): {k: v for k, v in r.items() if k != "wall_time_s"} for r in rows}
