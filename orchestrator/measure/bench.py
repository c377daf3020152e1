"""``python -m orchestrator bench``: how fast the swarm runs, measured, each case beside its baseline.

Every case runs, in the same invocation:

1. the in-process reference runner on the same scenario (the baseline: same maths, same FMUs, no
   network), timed and its CPU time counted;
2. the real multi-process swarm (``python -m orchestrator up``, recording on), while the resident
   memory (RSS, and PSS for the agents) of each of its processes is sampled from ``/proc``.

The default cases: the paper scenario in lockstep with the recorder inside the router (the
default), the same scenario as a HELICS federation (``paper helics-tcpss``: a general-purpose
co-simulation framework doing the same exchange with the same robots, :mod:`orchestrator.measure.
helics_swarm`; its trajectory is checked against the reference's; skipped without the ``helics``
package), with the recorder as a process of its own (the layout it replaced), and as a full mesh
of peers; the paper with 20 ms of delay on every link (lookahead batching; compared with the
paper without delay); a ring of 30 followers; the paper in the realtime clock at h = 1 ms
(late steps per agent); and ``scenarios/radio.toml`` (8 robots whose graph follows their positions,
a hold every 0.1 s). For each it prints steps per second, the ratio to the reference, CPU per
step of the whole swarm against the reference's, memory per role, where the agents' time went
(mean over the followers of each share of the loop, from their telemetry profiles) and, for
realtime, the share of late steps. Figures drift with machine load: compare rows of one
invocation (running it under ``nice -n -10`` as root keeps other load from distorting them).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import scenarios
from orchestrator.conduct import reference
from orchestrator.launch import procfs
from orchestrator.measure import helics_swarm
from orchestrator.measure.memory import RunMemory
from swarm.analysis.trajectory import Trajectory
from swarm.exit_codes import ExitCode
from swarm.scenario.model import Clock, Scenario

SHARE_GROUPS = (
    ("compute", ("controller", "plant")),
    ("enc+pub", ("encode", "publish")),
    ("decode", ("decode",)),
    ("wait nbr", ("wait_neighbours",)),
    ("wait grant", ("wait_grant",)),
    ("rest", ("control", "telemetry", "other")),
    ("sleep", ("sleep",)),
)


@dataclass
class Case:
    label: str
    flags: list[str]  # scenario and up flags
    duration: float
    compare_with: str = ""  # label of the case whose steps/s this one is divided by
    runner: str = "up"  # or "helics": the same scenario as a HELICS federation (orchestrator.measure.helics_swarm)
    helics_core: str = "tcpss"
    memory_vs: str = ""  # label of the (lockstep) case whose agents' RSS this one's is divided by


@dataclass
class Result:
    case: Case
    agents: int
    steps: int
    ref_steps_per_s: float
    ref_cpu_us: float  # reference CPU per step
    swarm_steps_per_s: float
    swarm_cpu_us: float  # CPU per step of every process of the run
    memory: RunMemory  # peaks per role and per agent process
    recorded: str
    shares: dict[str, float]  # mean over the followers, % of loop wall time
    loop_over_run: float  # mean agent loop wall time / the run's wall time
    late_pct_max: float | None
    profile_cpu_us: float  # mean agent process CPU per step

    @property
    def ratio(self) -> float:
        return self.swarm_steps_per_s / self.ref_steps_per_s


def _reference(sc: Scenario) -> tuple[float, float, Trajectory]:
    """The reference's steps/s, its CPU µs per step, and its trajectory."""
    cpu = time.process_time()
    ref = reference.run(sc)
    return sc.n_steps / ref.wall_time, 1e6 * (time.process_time() - cpu) / sc.n_steps, ref.trajectory


def measure(case: Case, sc: Scenario, workdir: Path) -> Result:
    """Time ``case`` (its flags run ``up``) beside the reference run of ``sc``, the scenario of those flags."""
    ref_rate, ref_cpu, ref = _reference(sc)
    if case.runner == "helics":
        return _measure_helics(case, sc, ref_rate, ref_cpu, ref, workdir)
    run_id = f"bench-{case.label}-{int(time.time() * 1000) % 10**8}".replace(" ", "-")
    out = workdir / run_id
    cmd = [
        sys.executable,
        "-m",
        "orchestrator",
        "up",
        *case.flags,
        "--duration",
        str(case.duration),
        "--run",
        run_id,
        "--out",
        str(out),
        "--no-figures",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    memory = RunMemory()
    while proc.poll() is None:
        memory.sample({proc.pid: "orchestrator", **procfs.run_processes(run_id)})
        time.sleep(0.25)
    text = proc.communicate()[0]
    doc_path = out / "metrics.json"
    if not doc_path.exists():
        raise RuntimeError(f"{case.label}: up failed ({proc.returncode}): {text[-800:]}")
    doc = json.loads(doc_path.read_text())
    # A realtime run may be invalid (late steps, exit 4) and still measured; not one that faulted.
    if (
        doc.get("started") is False
        or doc.get("steps_per_s") is None
        or proc.returncode not in (ExitCode.OK, ExitCode.INVALID)
    ):
        raise RuntimeError(f"{case.label}: up failed ({proc.returncode}): {_up_error(text)}")
    rec, pub = sum(doc["recorded_states"].values()), sum(doc["published_states"].values())
    return Result(
        case,
        len(sc.agents),
        sc.n_steps,
        ref_rate,
        ref_cpu,
        float(doc["steps_per_s"]),
        float(doc["cpu_per_step_us"] or 0.0),
        memory,
        f"{rec}/{pub}",
        *_profile_figures(doc, sc),
    )


def _up_error(text: str) -> str:
    """What ``up`` said went wrong (its ``error:`` lines), else the end of its output."""
    errors = [line for line in text.splitlines() if line.startswith("error:")]
    return " | ".join(errors)[:800] if errors else text[-800:]


def _measure_helics(
    case: Case, sc: Scenario, ref_rate: float, ref_cpu: float, ref: Trajectory, workdir: Path
) -> Result:
    """The HELICS federation of the case's scenario, its trajectory checked against the reference's."""
    res = helics_swarm.run(sc, workdir / f"helics-{int(time.time() * 1000) % 10**8}", core=case.helics_core)
    same = all(np.array_equal(z, ref.z[a][: sc.n_steps]) for a, z in res.z.items())
    if not same:
        raise RuntimeError(f"{case.label}: the HELICS federation's trajectory differs from the reference's")
    return Result(
        case,
        len(sc.agents),
        sc.n_steps,
        ref_rate,
        ref_cpu,
        res.steps_per_s,
        res.cpu_us,
        RunMemory(),
        "not recorded (= reference)",
        {},
        0.0,
        None,
        0.0,
    )


def _profile_figures(doc: dict[str, Any], sc: Scenario) -> tuple[dict[str, float], float, float | None, float]:
    """Mean follower shares (grouped), mean loop wall / run wall, max late %, mean agent CPU µs/step."""
    profiles = doc.get("profile") or {}
    followers = [p for a, p in profiles.items() if a != "0"] or list(profiles.values())
    shares = {
        group: sum(sum(p["share_pct"][name] for name in names) for p in followers) / max(1, len(followers))
        for group, names in SHARE_GROUPS
    }
    wall = float(doc["wall_time_s"] or 0.0)
    loop = sum(p["wall_s"] for p in profiles.values()) / max(1, len(profiles))
    misses = doc.get("deadline_misses") or {}
    late = 100.0 * max(misses.values()) / sc.n_steps if doc.get("clock") == Clock.REALTIME and misses else None
    cpu = sum(p["cpu_per_step_us"] for p in profiles.values()) / max(1, len(profiles))
    return shares, (loop / wall if wall else 0.0), late, cpu


def _table(head: Sequence[str], rows: list[list[str]]) -> str:
    widths = [max([len(h), *(len(row[c]) for row in rows)]) for c, h in enumerate(head)]
    line = "| " + " | ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)) + " |"
    sep = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    body = ["| " + " | ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)) + " |" for row in rows]
    return "\n".join([line, sep, *body])


MEMORY_HEAD = (
    "case",
    "max RSS MB (process)",
    "agent RSS MB (peak)",
    "agent RSS MB (mean)",
    "agent PSS MB (mean)",
    "agents' PSS MB (sum)",
    "router RSS MB",
    "recorder RSS MB",
    "agent RSS vs lockstep",
)
"""The memory table: peaks per process; an agent's mean is over the agents of its peak each."""


def _memory_row(r: Result, lockstep: Result | None) -> list[str]:
    m = r.memory
    vs = f"{m.agent_rss_mean / lockstep.memory.agent_rss_mean:.2f}x {lockstep.case.label}" if lockstep else ""
    return [
        r.case.label,
        f"{m.max_rss:.0f} ({m.max_rss_of})",
        f"{m.rss['agent']:.0f}",
        f"{m.agent_rss_mean:.0f}",
        f"{m.agent_pss_mean:.0f}",
        f"{m.agent_pss_sum:,.0f}",
        f"{m.rss['router']:.0f}",
        f"{m.rss['recorder']:.0f}" if m.rss["recorder"] else "in router",
        vs,
    ]


def format_results(results: list[Result]) -> str:
    by_label = {r.case.label: r for r in results}
    speed = []
    for r in results:
        base = by_label.get(r.case.compare_with)
        vs = f"{r.swarm_steps_per_s / base.swarm_steps_per_s:.2f}x {base.case.label}" if base else ""
        late = f"{r.late_pct_max:.1f} %" if r.late_pct_max is not None else ""
        speed.append(
            [
                r.case.label,
                str(r.agents),
                str(r.steps),
                f"{r.ref_steps_per_s:,.0f}",
                f"{r.swarm_steps_per_s:,.0f}",
                f"{r.ratio:.2f}",
                vs,
                f"{r.ref_cpu_us:,.0f}",
                f"{r.swarm_cpu_us:,.0f}",
                late,
                r.recorded,
            ]
        )
    ours = [r for r in results if r.case.runner == "up"]  # HELICS federates have no profile, their RSS no sample
    memory = [_memory_row(r, by_label.get(r.case.memory_vs)) for r in ours]
    profile = [
        [
            r.case.label,
            *(f"{r.shares[g]:.1f}" for g, _ in SHARE_GROUPS),
            f"{100 * r.loop_over_run:.1f}",
            f"{r.profile_cpu_us:,.0f}",
        ]
        for r in ours
    ]
    return "\n\n".join(
        [
            _table(
                (
                    "case",
                    "agents",
                    "steps",
                    "ref steps/s",
                    "swarm steps/s",
                    "swarm/ref",
                    "vs",
                    "ref CPU µs/step",
                    "swarm CPU µs/step",
                    "late (worst agent)",
                    "states recorded",
                ),
                speed,
            ),
            _table(MEMORY_HEAD, memory),
            "where the followers' time went (% of their loop wall time, mean over followers):\n"
            + _table(("case", *(g for g, _ in SHARE_GROUPS), "loop wall / run wall %", "agent CPU µs/step"), profile),
        ]
    )


BIG_RING_DURATION = 0.3
"""Simulated seconds of the big ring (300 steps: its start-up of 101 processes dominates anyway)."""
BIG_RING_RTF = 0.05
"""Real-time factor of the big ring's realtime case: 101 agents on 2 cores step at tens of steps/s."""


def default_cases(
    duration: float,
    realtime_duration: float,
    ring: int,
    helics_cores: Sequence[str] = ("tcpss",),
    big_ring: int = 100,
) -> list[Case]:
    paper = ["--topology", "paper"]
    big = ["--topology", "ring", "--agents", str(big_ring)]
    return [
        Case("paper", paper, duration),
        *(
            Case(f"paper helics-{core}", paper, duration, "paper", runner="helics", helics_core=core)
            for core in helics_cores
        ),
        Case("paper recorder-process", [*paper, "--recorder", "process"], duration, "paper"),
        Case("paper mesh", [*paper, "--network", "mesh"], duration, "paper"),
        Case("paper delay-20ms", [*paper, "--delay", "20ms"], duration, "paper"),
        Case(f"ring-{ring}", ["--topology", "ring", "--agents", str(ring)], max(0.5, duration / 3)),
        Case("paper realtime", [*paper, "--clock", "realtime"], realtime_duration, memory_vs="paper"),
        *(
            [
                Case(f"ring-{big_ring}", big, BIG_RING_DURATION),
                Case(
                    f"ring-{big_ring} realtime",
                    [*big, "--clock", "realtime", "--rtf", str(BIG_RING_RTF)],
                    BIG_RING_DURATION,
                    memory_vs=f"ring-{big_ring}",
                ),
            ]
            if big_ring
            else []
        ),
        Case("radio-8", ["--scenario", str(Path(scenarios.__file__).parent / "radio.toml")], duration),
    ]


def select_cases(cases: list[Case], texts: list[str]) -> list[Case]:
    """The cases ``--only`` names: every case whose label contains one of ``texts`` (``paper`` picks
    every paper case, ``"paper realtime"`` one); a text that picks none is an error naming the labels."""
    for text in texts:
        if not any(text in c.label for c in cases):
            raise ValueError(f"{text!r} is in no case's label: {', '.join(c.label for c in cases)}")
    return [c for c in cases if any(text in c.label for text in texts)]
