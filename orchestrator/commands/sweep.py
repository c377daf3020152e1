"""``python -m orchestrator sweep``: the delay study (see :mod:`orchestrator.study.sweep`)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from orchestrator.launch import guards, scenario_flags
from orchestrator.study import sweep, sweep_plots
from orchestrator.study.sweep import Runner, Study, _pending, critical_document, default_jobs, run_critical
from orchestrator.study.sweep_store import ResultFile, StoreError, check_settings, row_key
from plant_fmu import resolve_fmu
from plant_fmu.errors import PlantError
from swarm import command_line
from swarm.analysis import metrics
from swarm.scenario.model import ScenarioError

GRID_HELP = {
    "delay": "delays on every link: values and START:STOP:STEP ranges, e.g. 0:50ms:5ms (default: the scenario's)",
    "jitter": "jitters: e.g. 0,5ms (default: the scenario's)",
    "loss": "loss probabilities: e.g. 0,0.05,0.1 (default: the scenario's)",
    "controller": "controllers: e.g. smc,smc-sat,pt30 (default: the scenario's)",
    "seed": "first seed (default: the scenario's run.seed)",
}


def build_parser() -> argparse.ArgumentParser:
    p = command_line.ArgumentParser(
        prog="python -m orchestrator sweep",
        description=sweep.__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    scenario_flags.add_arguments(p)
    for action in p._actions:  # the shared flags become grid axes here
        if action.dest in GRID_HELP:
            action.help = GRID_HELP[action.dest]
    g = p.add_argument_group("sweep")
    g.add_argument(
        "--range",
        default=None,
        dest="radio_range",
        metavar="METRES",
        help="radio ranges of a scenario with [network.radio], metres: e.g. 2:4:0.5 or 2.5,3.2 "
        "(default: the scenario's)",
    )
    g.add_argument("--seeds", type=int, default=1, help="seeds per grid point (default 1)")
    g.add_argument("--out", default=None, help="results directory (sweep.csv, plots); resumable")
    g.add_argument("--jobs", type=int, default=None, help="worker processes (default: the number of cores)")
    g.add_argument("--force", action="store_true", help=guards.FORCE_HELP)
    g.add_argument(
        "--uniform-delay",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="own-measurement delay = link delay (default: the scenario's [study] uniform_delay)",
    )
    g.add_argument(
        "--band",
        type=float,
        default=metrics.DEFAULT_BANDS["position"],
        help="position band of practical consensus and of the settling time, m (default 0.05)",
    )
    g.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    c = p.add_argument_group("critical delay")
    c.add_argument("--critical", action="store_true", help="find the critical delay by bisection")
    c.add_argument("--tol", default="1ms", help="bisection tolerance (default 1ms, at least one step)")
    c.add_argument(
        "--max-doublings",
        type=int,
        default=2,
        help="times the range is doubled while consensus still holds at its top (default 2)",
    )
    c.add_argument(
        "--criterion",
        choices=["band", "decay"],
        default=None,
        help="consensus = errors in the band (default) or a decaying envelope (theory)",
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.seeds < 1 or not args.band > 0:
        print("error: --seeds must be >= 1 and --band > 0", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else None
    try:
        study = Study(args)
        for sc in study.bases.values():  # every point has its base's agents, h and duration
            guards.warn_forced(guards.check_work(guards.Work(len(sc.agents), sc.h, sc.duration), force=args.force))
            for fmu in sorted({a.plant.fmu for a in sc.agents}):
                resolve_fmu(fmu)  # build once here, not in every worker at the same time
        grid = study.grid()
        if out is not None:
            check_settings(out, study.settings())
        store = ResultFile(out / "sweep.csv" if out else None)
        crit_store = ResultFile(out / "critical.csv" if out else None)
    except (ScenarioError, StoreError, PlantError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    jobs = args.jobs or default_jobs()
    todo = _pending(grid, store)
    print(
        f"sweep {study.probe.name}: {len(grid)} runs ({len(grid) - len(todo)} already in {out / 'sweep.csv'})"
        if out
        else f"sweep {study.probe.name}: {len(grid)} runs",
        flush=True,
    )
    runner = Runner(jobs, progress=sys.stderr.isatty())
    code = 0
    try:
        runner.run(todo, store, "grid")
        wanted = {t.point.key for t in grid}
        rows = [r for r in store.rows if row_key(r) in wanted]
        print(sweep_plots.format_summary(rows))
        doc = None
        if args.critical:
            doc = critical_document(study, run_critical(study, runner, crit_store))
            print(sweep_plots.format_critical(doc), flush=True)
            if out is not None:
                (out / "critical.json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
        if out is not None and not args.no_plots:
            written = sweep_plots.write_plots(rows, out / "plots", doc)
            print(f"files: {out / 'sweep.csv'}, {len(written)} plots in {out / 'plots'}", flush=True)
        if runner.runs:
            print(
                f"{runner.runs} runs in {runner.seconds:.1f} s on {jobs} workers = "
                f"{runner.runs / max(runner.seconds, 1e-9):.2f} runs/s",
                file=sys.stderr,
            )
    except KeyboardInterrupt:
        print(f"interrupted: {len(store.rows)} rows kept; the same command resumes", file=sys.stderr)
        code = 130
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = 2
    finally:
        runner.close()
    return code
