"""``python -m orchestrator bench --soak SECONDS``: a long realtime run, watched for leaks and losses.

Runs ``up`` with a ring of ``--soak-agents`` followers (default 10) in the realtime clock at
h = 10 ms for SECONDS of simulated (= wall) time, recording on, and samples every process's RSS
from ``/proc`` once a second. It prints, per process, the RSS after the first minute (or after a
sixth of the run if it is shorter), at the end and the largest value in between, its growth
against the first-minute value, and the run's own verdict: states published and recorded, late
steps, outcome. A process whose RSS grew by more than ``--soak-growth`` (default 10 %) or a lost
state makes the command exit 1. Not part of the test suite (it takes minutes).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from orchestrator.launch import procfs
from swarm.exit_codes import ExitCode


@dataclass
class Trace:
    """One process's RSS samples: (seconds since the run began, MB)."""

    samples: list[tuple[float, float]] = field(default_factory=list)

    def at(self, t: float) -> float:
        """The first sample at or after ``t`` (the last one if none)."""
        return next((mb for s, mb in self.samples if s >= t), self.samples[-1][1])


def soak(seconds: float, followers: int, max_growth: float, extra: Sequence[str] = ()) -> int:
    """The soak; ``extra``: more flags for ``up`` (e.g. ``--recorder process``)."""
    run_id = f"soak-{int(time.time()) % 10**6}"
    settle = min(60.0, seconds / 6)
    with tempfile.TemporaryDirectory(prefix="swarm-soak-") as tmp:
        out = Path(tmp) / run_id
        cmd = [
            sys.executable,
            "-m",
            "orchestrator",
            "up",
            "--topology",
            "ring",
            "--agents",
            str(followers),
            "--h",
            "0.01",
            "--duration",
            str(seconds),
            "--clock",
            "realtime",
            "--run",
            run_id,
            "--out",
            str(out),
            "--no-figures",
            *extra,
        ]
        print(f"soak: {' '.join(cmd[1:])}", file=sys.stderr, flush=True)
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        traces: dict[str, Trace] = {}
        began: float | None = None
        while proc.poll() is None:
            found = procfs.run_processes(run_id)
            if found and all(name.startswith("agent") or name in ("router", "recorder") for name in found.values()):
                began = began or time.monotonic()
                for pid, name in found.items():
                    mb = procfs.memory_mb(pid)
                    if mb:
                        traces.setdefault(name, Trace()).samples.append((time.monotonic() - began, mb))
            time.sleep(1.0)
        text = proc.communicate()[0]
        doc_path = out / "metrics.json"
        if not doc_path.exists():
            print(f"soak: up failed ({proc.returncode}): {text[-1500:]}", file=sys.stderr)
            return ExitCode.ERROR
        doc = json.loads(doc_path.read_text())
    rows, worst = [], 0.0
    for name in sorted(traces, key=lambda n: (not n.startswith("router"), len(n), n)):
        tr = traces[name]
        first, last, peak = tr.at(settle), tr.samples[-1][1], max(mb for _, mb in tr.samples)
        growth = 100.0 * (max(last, peak) - first) / first if first else 0.0
        worst = max(worst, growth)
        rows.append(f"| {name} | {first:.1f} | {last:.1f} | {peak:.1f} | {growth:+.1f} % |")
    pub, rec = sum(doc["published_states"].values()), sum(doc["recorded_states"].values())
    late = max(doc["deadline_misses"].values()) / doc["n_steps"] if doc.get("deadline_misses") else 0.0
    print(
        f"soak: {seconds:g} s realtime, ring of {followers} followers, h = 10 ms; RSS after {settle:g} s, "
        "at the end, peak (MB):"
    )
    print("| process | RSS at settle | RSS at end | peak | growth |\n|---|---|---|---|---|\n" + "\n".join(rows))
    print(
        f"states: {rec} recorded of {pub} published; worst agent late on {100 * late:.2f} % of steps; "
        f"outcome {doc.get('outcome')}{': ' + doc['outcome_reason'] if doc.get('outcome_reason') else ''}; "
        f"worst RSS growth {worst:+.1f} %"
    )
    return ExitCode.OK if worst <= 100.0 * max_growth and rec == pub else ExitCode.ERROR
