"""How long ``up`` takes from the command to its metrics table, and to its exit.

Runs ``python -m orchestrator up --duration 0.1`` (plus any ``--flag``s given after ``--``) several
times from each checkout named by ``--repo`` (default: this one), in turn A B A B ... so that the
machine's drift hits every version alike, and prints per version the median, minimum and maximum of
three wall times: to the run's header line, to the table (its ``| swarm |`` row) and to the exit, plus
the load average before and after. Each run writes into a fresh temporary folder.

    python benchmarks/startup.py [--runs 5] [--repo PATH ...] [-- UP_FLAGS ...]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TABLE_ROW = "| swarm |"
HEADER = "run "


def one_run(repo: Path, flags: list[str], out: Path) -> dict[str, float]:
    """Wall seconds from the start to the header, to the table and to the exit of one ``up``."""
    cmd = [sys.executable, "-m", "orchestrator", "up", "--duration", "0.1", "--out", str(out), *flags]
    start = time.monotonic()
    marks: dict[str, float] = {}
    proc = subprocess.Popen(cmd, cwd=repo, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert proc.stdout is not None
    for line in proc.stdout:
        now = time.monotonic() - start
        if line.startswith(HEADER):
            marks.setdefault("header", now)
        if TABLE_ROW in line:
            marks.setdefault("table", now)
    code = proc.wait()
    marks["exit"] = time.monotonic() - start
    if code != 0 or "table" not in marks:
        raise SystemExit(f"{repo}: up exited {code} without its table: {' '.join(cmd)}")
    return marks


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=int, default=5, help="counted runs per version (after one warm-up each)")
    p.add_argument("--repo", type=Path, action="append", default=[], help="a checkout to time (repeatable)")
    p.add_argument("flags", nargs="*", help="more flags of up (after --)")
    args = p.parse_args()
    repos = [r.resolve() for r in args.repo] or [Path(__file__).resolve().parents[1]]
    load_before = os.getloadavg()[0]
    times: dict[Path, list[dict[str, float]]] = {r: [] for r in repos}
    with tempfile.TemporaryDirectory(prefix="startup-") as tmp:
        for i in range(args.runs + 1):
            for j, repo in enumerate(repos):
                marks = one_run(repo, args.flags, Path(tmp) / f"r{i}-{j}")
                if i > 0:  # the first round warms the page cache and the bytecode
                    times[repo].append(marks)
    print(
        f"up --duration 0.1 {' '.join(args.flags)}; {args.runs} runs each after a warm-up; load average "
        f"{load_before:.1f} -> {os.getloadavg()[0]:.1f}; wall s: median (min-max)"
    )
    for repo, runs in times.items():
        cells = []
        for what in ("header", "table", "exit"):
            values = [r[what] for r in runs]
            cells.append(f"to {what} {statistics.median(values):.2f} ({min(values):.2f}-{max(values):.2f})")
        print(f"{repo.name}: " + ", ".join(cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
