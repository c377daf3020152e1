"""The tidy, resumable result files of a sweep.

``DIR/sweep.csv`` (grid runs) and ``DIR/critical.csv`` (the bisection's probes) have one row per
run and the columns :data:`COLUMNS`; rows are appended (and flushed) as runs finish, so a killed
sweep keeps everything it finished and a re-run of the same command skips those rows (all but
the ``failed`` ones, which it runs again and appends; the last row of a run is the one that
counts, :meth:`ResultFile.current`). A partly written last line is dropped on resume. Empty
fields are undefined metrics (e.g. the settling time of a run that never settles).

A CSV written by an earlier version, without some of the columns :data:`ADDED` (``range_m``,
``without_spanning_tree_s``; later ``verdict``, ``short_run``), still loads (those cells empty);
when rows are appended to it, it is first rewritten with the current header.

``DIR/sweep.json`` records the settings that every row shares (the scenario and the overrides that
are not grid axes); resuming into a directory made with other settings is refused, since the rows
would not be comparable.

Columns (metrics of the swarm, i.e. of its worst follower, from :func:`swarm.analysis.metrics.summarize`,
steady window 3-10 s clipped to the run):

==================== ===============================================================================
scenario, controller  scenario name, controller kind
delay_ms, jitter_ms   constant delay and jitter on every link (ms)
loss                  Bernoulli loss probability on every link
range_m               radio range ``network.radio.range`` (m; empty without radio links)
self_delay_ms         delay of each agent's own measurement (= delay_ms for a uniform-delay study)
seed                  ``run.seed`` (loss and jitter draws)
h, duration           step and simulated time (s)
band                  position band of ``consensus`` and ``settling_time`` (m; ``--band``, default 0.05)
status                ``ok``; ``error`` (the run itself failed, e.g. diverged: a result) or ``failed``
                      (no result: a swarm run's fault, an invalid realtime run, a lost worker;
                      ``error`` says why, and a re-run of the sweep runs the point again)
consensus             position errors enter the band and stay for >= 1 s (practical consensus in
                      position; the criterion of ``--critical --criterion band``)
verdict               the run's consensus verdict (:mod:`swarm.analysis.verdict`): ``yes`` (position, speed
                      and heading in their bands for >= 1 s), ``no``, ``reversed`` (a robot drives
                      backwards), ``too short`` (see ``short_run``), ``out``
short_run             ``true`` when the run ends before the steady window's start plus the hold
                      (3 + 1 s): its steady numbers come from the transient, its verdict is ``too short``
decaying              the error envelope decays over the last half (asymptotic consensus, theory.py)
growth_rate           that envelope's growth rate gamma (1/s)
settling_time         time to enter the band for good (s)
steady_state_error    max position error over the steady window (m)
rms                   RMS of the position error over the steady window (m)
iae                   integral of the absolute position error over the whole run (m s)
max_abs_s             max |S_i| over the steady window (eq. 9)
chattering            mean |u_{k+1} - u_k| per step over the window, worst input component
final_error           max position error at the last step (m)
without_spanning_tree_s  time the graph had no spanning tree rooted at the leader (s, Assumption 6;
                      ``without_spanning_tree_s`` of the run's topology report)
wall_time_s           seconds the run took (reference runner: one process; ``--runner swarm``: the whole
                      ``up``, start-up and report included)
==================== ===============================================================================
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

COLUMNS = (
    "scenario",
    "controller",
    "delay_ms",
    "jitter_ms",
    "loss",
    "range_m",
    "self_delay_ms",
    "seed",
    "h",
    "duration",
    "band",
    "status",
    "consensus",
    "verdict",
    "short_run",
    "decaying",
    "growth_rate",
    "settling_time",
    "steady_state_error",
    "rms",
    "iae",
    "max_abs_s",
    "chattering",
    "final_error",
    "without_spanning_tree_s",
    "wall_time_s",
    "error",
)
ADDED_BY_VERSION = (("range_m", "without_spanning_tree_s"), ("verdict", "short_run"))  # columns each version added
ADDED = tuple(c for added in ADDED_BY_VERSION for c in added)  # the columns the first version did not write
EARLIER_HEADERS = tuple(  # the headers of the earlier versions, oldest first
    tuple(c for c in COLUMNS if c not in {c for later in ADDED_BY_VERSION[n:] for c in later})
    for n in range(len(ADDED_BY_VERSION))
)
KEY_COLUMNS = ("controller", "delay_ms", "jitter_ms", "loss", "seed", "range_m")
SETTINGS = "sweep.json"
FAILED = "failed"
"""``status`` of a run that gave no result (run again by a re-run of the sweep)."""


class StoreError(ValueError):
    """A results directory that cannot be resumed; the message says why."""


def row_key(row: Mapping[str, Any]) -> tuple[str, ...]:
    return tuple(str(row.get(c, "")) for c in KEY_COLUMNS)


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)  # infinities as inf / -inf
    return str(value)


class ResultFile:
    """One CSV of run rows: read what is there, append new rows (``path`` None: in memory only)."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self.rows: list[dict[str, str]] = []
        self._legacy = False  # the file has an earlier version's columns (rewritten on the first append)
        if path is not None and path.exists():
            self._load()

    def _load(self) -> None:
        assert self.path is not None
        text = self.path.read_text(encoding="utf-8")
        if text and not text.endswith("\n"):  # a run killed in the middle of a line
            text = text[: text.rfind("\n") + 1]
            self.path.write_text(text, encoding="utf-8")
        if not text:
            return
        reader = csv.DictReader(io.StringIO(text))
        found = tuple(reader.fieldnames or ())
        self._legacy = found in EARLIER_HEADERS
        if found != COLUMNS and not self._legacy:
            raise StoreError(
                f"{self.path}: its columns {reader.fieldnames} are not those of this version; use another --out"
            )
        self.rows = [{c: r.get(c) or "" for c in COLUMNS} for r in reader]

    def done(self) -> set[tuple[str, ...]]:
        """The runs with a result (every row but the ``failed`` ones)."""
        return {row_key(r) for r in self.current() if r.get("status") != FAILED}

    def current(self) -> list[dict[str, str]]:
        """The last row of each run (a ``failed`` row is superseded by the retry appended after it)."""
        return list({row_key(r): r for r in self.rows}.values())

    def append(self, row: Mapping[str, Any]) -> None:
        cells = {c: _cell(row.get(c)) for c in COLUMNS}
        self.rows.append(cells)
        if self.path is None:
            return
        if self._legacy:
            self._rewrite()
            return
        new = not self.path.exists() or self.path.stat().st_size == 0
        with open(self.path, "a", encoding="utf-8", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=COLUMNS, lineterminator="\n")
            if new:
                writer.writeheader()
            writer.writerow(cells)
            f.flush()
            os.fsync(f.fileno())

    def _rewrite(self) -> None:
        """Write every row with the current header (temporary file + rename)."""
        assert self.path is not None
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=COLUMNS, lineterminator="\n")
            writer.writeheader()
            writer.writerows(self.rows)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)
        self._legacy = False


def check_settings(out: Path, settings: Mapping[str, Any]) -> None:
    """Write ``sweep.json``, or check that the existing one has the same settings."""
    path = out / SETTINGS
    clean = json.loads(json.dumps(settings, default=str))
    if path.exists():
        old = json.loads(path.read_text(encoding="utf-8"))
        if old != clean:
            diff = sorted(k for k in set(old) | set(clean) if old.get(k) != clean.get(k))
            raise StoreError(f"{out} holds a sweep with other settings ({', '.join(diff)}); use another --out")
        return
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(clean, indent=2) + "\n", encoding="utf-8")


def read_rows(path: Path) -> list[dict[str, str]]:
    """The rows of a result CSV (empty if the file does not exist)."""
    return ResultFile(path).current() if path.exists() else []


def as_float(value: str | None) -> float | None:
    """A CSV cell as a number (None when empty)."""
    if value is None or value == "":
        return None
    return float(value)


def as_bool(value: str | None) -> bool | None:
    if value is None or value == "":
        return None
    return value == "true"
