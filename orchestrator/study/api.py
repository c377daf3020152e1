"""The delay study as a function: :func:`sweep` runs a :class:`SweepOptions`' grid (and critical search).

    >>> import orchestrator as sw
    >>> res = sw.sweep(sw.SweepOptions(delay="0:20ms:10ms", loss="0,0.1", duration=2.0, out="runs/study"))
    >>> res.rows[0]["consensus"]

The points run on local processes (``jobs``), on a Dask cluster (``cluster="local:2"`` or a scheduler's
address) and, with ``runner="swarm"``, as real swarm runs; rows stream into ``OUT/sweep.csv`` as they
finish, and a sweep with the same options resumes there (see :mod:`orchestrator.study.sweep`).
"""

from __future__ import annotations

import contextlib
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from orchestrator.launch import guards
from orchestrator.study import cluster, sweep_plots
from orchestrator.study.sweep import (
    ProbeFailed,
    Runner,
    Study,
    SweepOptions,
    critical_document,
    default_jobs,
    pending_tasks,
    run_critical,
    runner_settings,
    task_runner,
)
from orchestrator.study.sweep_grid import Task
from orchestrator.study.sweep_store import FAILED, ResultFile, check_settings, row_key
from plant_fmu import resolve_fmu
from swarm.exit_codes import ExitCode
from swarm.scenario.model import ScenarioError


@dataclass
class SweepResult:
    """A finished sweep: its rows (one per run, as in ``sweep.csv``), the critical search and the exit code."""

    exit_code: int
    rows: list[dict[str, str]] = field(default_factory=list)
    critical: dict[str, Any] | None = None  # critical.json, with ``critical=True``
    out: Path | None = None

    @property
    def ok(self) -> bool:
        return self.exit_code == ExitCode.OK


def sweep(options: SweepOptions) -> SweepResult:
    """Run the sweep of ``options`` and print its summary (and critical delays), as ``sweep`` does.

    Bad input raises (:class:`~swarm.scenario.ScenarioError`, ``StoreError``, ``ClusterError``, ...)
    before any point runs; points without a result give exit code 3 (their rows say why); Ctrl-C keeps
    the rows written so far (the same options resume) and is raised again.
    """
    args = options
    if args.seeds < 1 or not args.band > 0:
        raise ValueError("--seeds must be >= 1 and --band > 0")
    out = Path(args.out) if args.out else None
    study = Study(args)
    run_point = task_runner(args.runner, args.clock, out, args.point_timeout, args.force)
    spec = cluster.parse(args.cluster) if args.cluster else None
    if spec is not None and args.jobs is not None:
        raise cluster.ClusterError(
            f"--jobs {args.jobs}: the local pool's size; on --cluster the workers' threads count"
        )
    for sc in study.bases.values():  # every point has its base's agents, h and duration
        guards.warn_forced(guards.check_work(guards.Work(len(sc.agents), sc.h, sc.duration), force=args.force))
        for fmu in sorted({a.plant.fmu for a in sc.agents}):
            resolve_fmu(fmu)  # build once here, not in every worker at the same time
    grid = study.grid()
    if out is not None:
        check_settings(out, {**study.settings(), **runner_settings(args.runner, study.probe.clock)})
    store = ResultFile(out / "sweep.csv" if out else None)
    crit_store = ResultFile(out / "critical.csv" if out else None)
    todo = pending_tasks(grid, store)
    print(
        f"sweep {study.probe.name}: {len(grid)} runs ({len(grid) - len(todo)} already in {out / 'sweep.csv'})"
        if out
        else f"sweep {study.probe.name}: {len(grid)} runs",
        flush=True,
    )
    result = SweepResult(ExitCode.OK, out=out)
    with contextlib.ExitStack() as stack:
        executor, jobs, where = None, args.jobs or default_jobs(), "local processes"
        if spec is not None:
            pool = stack.enter_context(cluster.open_cluster(spec))
            executor, jobs, where = pool.executor, pool.workers, pool.describe()
            print(f"running on {where}", flush=True)
        runner = Runner(jobs, sys.stderr.isatty(), run_point, executor)
        stack.callback(runner.close)
        try:
            result = _run_study(study, runner, grid, todo, store, crit_store, out)
            if runner.runs:
                print(
                    f"{runner.runs} runs ({runner.failed} failed) in {runner.seconds:.1f} s on {jobs} workers "
                    f"({where}) = {runner.runs / max(runner.seconds, 1e-9):.2f} runs/s",
                    file=sys.stderr,
                )
        except KeyboardInterrupt:
            print(f"interrupted: {len(store.rows)} rows kept; the same command resumes", file=sys.stderr)
            raise
        except ProbeFailed as exc:
            print(f"error: {exc}", file=sys.stderr)
            result = SweepResult(ExitCode.FAULT, store.current(), out=out)
    return result


def _run_study(
    study: Study,
    runner: Runner,
    grid: Sequence[Task],
    todo: Sequence[Task],
    store: ResultFile,
    crit_store: ResultFile,
    out: Path | None,
) -> SweepResult:
    """The grid, its summary, the critical search and the plots; exit code 3 when some run failed."""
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
        return SweepResult(ExitCode.FAULT, rows, doc, out)
    return SweepResult(ExitCode.OK, rows, doc, out)


__all__ = ["ScenarioError", "SweepOptions", "SweepResult", "sweep"]
