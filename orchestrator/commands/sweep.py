"""``python -m orchestrator sweep``: the delay study (see :mod:`orchestrator.study.sweep`)."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from orchestrator.launch import guards, scenario_flags
from orchestrator.study import cluster, sweep, sweep_plots
from orchestrator.study.cluster import ClusterError
from orchestrator.study.sweep import (
    ProbeFailed,
    Runner,
    Study,
    _pending,
    critical_document,
    default_jobs,
    run_critical,
    runner_settings,
    task_runner,
)
from orchestrator.study.sweep_grid import Task
from orchestrator.study.sweep_store import FAILED, ResultFile, StoreError, check_settings, row_key
from orchestrator.study.sweep_swarm import DEFAULT_TIMEOUT_S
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
    w = p.add_argument_group("where and how the points run")
    w.add_argument(
        "--cluster",
        default=None,
        metavar="ADDRESS",
        help="run the points on a Dask cluster instead of local processes: local:N (a local cluster of N "
        "worker processes) or a scheduler's address, e.g. tcp://HOST:8786 (needs the extra 'cluster')",
    )
    w.add_argument(
        "--runner",
        choices=["reference", "swarm"],
        default="reference",
        help="reference: the in-process reference runner (default); swarm: a real swarm run (`up`: router, "
        "agents, recorder as processes) per point, in DIR/runs/<point>",
    )
    w.add_argument(
        "--clock", choices=["lockstep", "realtime"], default=None, help="of --runner swarm (default: the scenario's)"
    )
    w.add_argument(
        "--point-timeout",
        type=float,
        default=DEFAULT_TIMEOUT_S,
        metavar="S",
        help=f"--runner swarm: seconds a point may take before it is stopped (default {DEFAULT_TIMEOUT_S:g})",
    )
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
        run_point = task_runner(args.runner, args.clock, out, args.point_timeout, args.force)
        spec = cluster.parse(args.cluster) if args.cluster else None
        if spec is not None and args.jobs is not None:
            raise ClusterError(f"--jobs {args.jobs}: the local pool's size; on --cluster the workers' threads count")
        for sc in study.bases.values():  # every point has its base's agents, h and duration
            guards.warn_forced(guards.check_work(guards.Work(len(sc.agents), sc.h, sc.duration), force=args.force))
            for fmu in sorted({a.plant.fmu for a in sc.agents}):
                resolve_fmu(fmu)  # build once here, not in every worker at the same time
        grid = study.grid()
        if out is not None:
            check_settings(out, {**study.settings(), **runner_settings(args.runner, study.probe.clock)})
        store = ResultFile(out / "sweep.csv" if out else None)
        crit_store = ResultFile(out / "critical.csv" if out else None)
    except (ScenarioError, StoreError, PlantError, ValueError, ClusterError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    todo = _pending(grid, store)
    print(
        f"sweep {study.probe.name}: {len(grid)} runs ({len(grid) - len(todo)} already in {out / 'sweep.csv'})"
        if out
        else f"sweep {study.probe.name}: {len(grid)} runs",
        flush=True,
    )
    code = 0
    with contextlib.ExitStack() as stack:
        executor, jobs, where = None, args.jobs or default_jobs(), "local processes"
        if spec is not None:
            try:
                pool = stack.enter_context(cluster.open_cluster(spec))
            except ClusterError as exc:
                print(f"error: {exc}", file=sys.stderr)
                return 2
            executor, jobs, where = pool.executor, pool.workers, pool.describe()
            print(f"running on {where}", flush=True)
        runner = Runner(jobs, sys.stderr.isatty(), run_point, executor)
        stack.callback(runner.close)
        try:
            code = _run_study(study, runner, grid, todo, store, crit_store, out)
            if runner.runs:
                print(
                    f"{runner.runs} runs ({runner.failed} failed) in {runner.seconds:.1f} s on {jobs} workers "
                    f"({where}) = {runner.runs / max(runner.seconds, 1e-9):.2f} runs/s",
                    file=sys.stderr,
                )
        except KeyboardInterrupt:
            print(f"interrupted: {len(store.rows)} rows kept; the same command resumes", file=sys.stderr)
            code = 130
        except ScenarioError as exc:
            print(f"error: {exc}", file=sys.stderr)
            code = 2
        except ProbeFailed as exc:
            print(f"error: {exc}", file=sys.stderr)
            code = 3
    return code


def _run_study(
    study: Study,
    runner: Runner,
    grid: Sequence[Task],
    todo: Sequence[Task],
    store: ResultFile,
    crit_store: ResultFile,
    out: Path | None,
) -> int:
    """The grid, its summary, the critical search and the plots; 0, or 3 when some run failed."""
    args = study.args
    runner.run(todo, store, "grid")
    wanted = {t.point.key for t in grid}
    rows = [r for r in store.current() if row_key(r) in wanted]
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
    failed = [r for r in rows if r.get("status") == FAILED]
    if failed:
        print(
            f"error: {len(failed)} of {len(rows)} runs gave no result (status failed, reason in the error column), "
            f"e.g. {', '.join(row_key(failed[0]))}: {failed[0].get('error')}; the same command runs them again",
            file=sys.stderr,
        )
        return 3
    return 0
