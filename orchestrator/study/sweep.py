"""``python -m orchestrator sweep``: the delay study, a grid of lockstep runs in parallel.

Example (the paper's scenario, the SMCP, its boundary-layer variant and ref. [30])::

    python -m orchestrator sweep --delay 0:50ms:5ms --loss 0,0.05,0.1 --seeds 5 \\
        --controller smc,smc-sat,pt30 --out runs/delay-study --critical

Every run is a lockstep run of the in-process reference runner, which is bit-identical to the
multi-process lockstep swarm (``up``) for the same scenario and impairments, and much cheaper;
``--jobs`` of them run at a time (default: every core). ``pt30`` runs the scenario's ``pt30``
variant when it has one (the paper's: double-integrator followers). The seeds vary ``run.seed``,
i.e. the loss and jitter draws; a grid point without random impairments runs once.

``--range`` sweeps the radio range (metres) of a scenario with radio links, as the other axes
(``--scenario scenarios/radio.toml --range 2:4:0.5 --delay 0,10ms``); each row also records the
time the run spent without a spanning tree rooted at the leader (Assumption 6). The plots'
x-axis is the delay when several delays are swept (one curve per range), and the range when only
the range is; when both are swept, ``*_vs_range.png`` (one curve per delay) are written as well
(:mod:`orchestrator.study.sweep_plots`). ``--critical`` bisects the delay per range too.

``--cluster local:N`` or ``--cluster tcp://HOST:8786`` runs the points and the critical search on a
Dask cluster (:mod:`orchestrator.study.cluster`) instead of the local pool: :class:`Runner` takes
any :class:`concurrent.futures.Executor`. ``--runner swarm`` makes each point a real swarm run
(``up``, in ``DIR/runs/<point>``; :mod:`orchestrator.study.sweep_swarm`), lockstep or realtime
(``--clock``). A point that gives no result is a ``failed`` row, run again by a re-run.

With ``--out DIR``: ``DIR/sweep.csv`` (one row per run, appended as runs finish; a re-run of the
same command skips the rows already there), ``DIR/sweep.json`` (the shared settings),
``DIR/plots/*.png`` (metrics against delay: median and min..max over seeds, one curve per
controller and loss level) and, with ``--critical``, ``DIR/critical.csv`` (the probes) and
``DIR/critical.json``. See :mod:`orchestrator.study.sweep_store` for the columns.

``--critical`` finds, per controller, loss and jitter, the delay beyond which consensus is lost,
by bisection on the step grid (:mod:`orchestrator.study.critical`) between the smallest and the largest
``--delay``, to ``--tol``. ``--criterion band`` (practical consensus: the position errors enter
the ``--band``, 0.05 m by default, and stay) or ``decay`` (asymptotic consensus: the error
envelope decays). For a single-integrator,
linear-consensus scenario (``scenarios/delay-study.toml``) it also prints the classical bound
tau* = pi / (2 lambda_max(L1)) of Olfati-Saber & Murray (2004) next to the delay found.
"""

from __future__ import annotations

import functools
import multiprocessing
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from orchestrator.launch import scenario_choice
from orchestrator.launch.scenario_choice import ScenarioChoice
from orchestrator.study import critical, sweep_grid, theory
from orchestrator.study.sweep_grid import Point, Task
from orchestrator.study.sweep_run import failed_row, run_task
from orchestrator.study.sweep_store import FAILED, ResultFile, as_bool, row_key
from orchestrator.study.sweep_swarm import DEFAULT_TIMEOUT_S, SwarmPoints, run_swarm_task
from swarm import host
from swarm.analysis import metrics, verdict
from swarm.scenario.model import Clock, Scenario, ScenarioError, from_dict


def default_jobs() -> int:
    """Local worker processes by default: one per core this process may use."""
    return host.cores()


# --- running tasks -------------------------------------------------------------------------------------


TaskRunner = Callable[[Task], dict[str, Any]]
"""What runs one task in a worker and returns its row (a picklable, module-level function)."""


class Runner:
    """Runs tasks on an executor, ``workers`` at a time, with a progress bar: its own pool of
    ``workers`` processes (inline for one) unless ``executor`` is given (a Dask cluster's,
    :mod:`orchestrator.study.cluster`), which its owner closes."""

    def __init__(
        self,
        workers: int,
        progress: bool,
        run: TaskRunner = run_task,
        executor: Executor | None = None,
    ) -> None:
        self.jobs = workers
        self.progress = progress
        self.task_runner = run
        self._executor_given = executor
        self._pool: ProcessPoolExecutor | None = None
        self.runs = 0
        self.failed = 0
        self.seconds = 0.0

    def _executor(self) -> Executor:
        if self._executor_given is not None:
            return self._executor_given
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.jobs, mp_context=multiprocessing.get_context("spawn"))
        return self._pool

    def run(self, tasks: Sequence[Task], store: ResultFile, label: str) -> list[dict[str, Any]]:
        """Run ``tasks``, append each row to ``store`` as it finishes; return the rows."""
        rows: list[dict[str, Any]] = []
        if not tasks:
            return rows
        started = time.perf_counter()
        columns = (
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[rate]:.2f} runs/s"),
            TextColumn("{task.fields[failed]} failed"),
            TimeElapsedColumn(),
            TextColumn("eta"),
            TimeRemainingColumn(),
        )
        with Progress(*columns, console=Console(stderr=True), disable=not self.progress, transient=False) as bar:
            tid = bar.add_task(label, total=len(tasks), rate=0.0, failed=0)

            def done(row: dict[str, Any]) -> None:
                store.append(row)
                rows.append(row)
                self.failed += row.get("status") == FAILED
                rate = len(rows) / max(time.perf_counter() - started, 1e-9)
                bar.update(tid, advance=1, rate=rate, failed=self.failed)

            if self.jobs == 1 and self._executor_given is None:
                for t in tasks:
                    done(self.task_runner(t))
            else:
                pool = self._executor()
                queue = list(tasks)
                running: dict[Future[dict[str, Any]], Task] = {}
                while queue or running:
                    while queue and len(running) < 2 * self.jobs:
                        task = queue.pop(0)
                        running[pool.submit(self.task_runner, task)] = task
                    finished, _ = wait(running, return_when=FIRST_COMPLETED)
                    for f in finished:
                        done(_row(f, running.pop(f)))
        self.runs += len(rows)
        self.seconds += time.perf_counter() - started
        return rows

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def _row(future: Future[dict[str, Any]], task: Task) -> dict[str, Any]:
    """A finished future's row; a worker lost or broken under the task makes it a ``failed`` row."""
    try:
        return future.result()
    except Exception as exc:
        return failed_row(task, f"the worker failed: {type(exc).__name__}: {exc}")


# --- the study -----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepOptions(ScenarioChoice):
    """A sweep: the scenario chosen as for any run, whose ``delay``, ``jitter``, ``loss``, ``controller``
    and ``seed`` are the grid's axes (lists and ``START:STOP:STEP`` ranges as text, e.g. ``"0:50ms:5ms"``),
    and how the study runs (the flags of ``sweep``, field for flag)."""

    radio_range: str | None = None  # radio ranges, metres, e.g. "2:4:0.5"
    seeds: int = 1  # seeds per grid point
    out: str | Path | None = None  # results directory (sweep.csv, plots); resumable
    jobs: int | None = None  # local worker processes (default: the cores)
    force: bool = False  # past the resource guards
    uniform_delay: bool | None = None  # own-measurement delay = link delay (default: the scenario's)
    band: float = metrics.DEFAULT_BANDS["position"]  # practical consensus band, m
    no_plots: bool = False
    cluster: str | None = None  # local:N or a Dask scheduler's address
    runner: str = "reference"  # or "swarm": a real swarm run per point
    point_timeout: float = DEFAULT_TIMEOUT_S  # --runner swarm: seconds a point may take
    critical: bool = False  # bisect the critical delay
    tol: str = "1ms"  # bisection tolerance
    max_doublings: int = 2  # times the range is doubled while consensus holds at its top
    criterion: str | None = None  # "band" (default) or "decay"


class Study:
    """The grid (and the critical search) of one sweep."""

    def __init__(self, args: SweepOptions) -> None:
        self.args = args
        probe = sweep_grid.base_scenario(args, None)
        study = sweep_grid.study_settings(probe)
        self.ctrls = sweep_grid.controllers(args.controller) if args.controller else [probe.controller.kind]
        self.bases: dict[str, Scenario] = {c: sweep_grid.base_scenario(args, c) for c in self.ctrls}
        self.h = probe.h
        self.uniform = bool(study.get("uniform_delay", False)) if args.uniform_delay is None else args.uniform_delay
        self.criterion = args.criterion or str(study.get("criterion", "band"))
        if self.criterion not in ("band", "decay"):
            raise ScenarioError(f"{probe.source}: study.criterion must be 'band' or 'decay'")
        net = probe.network.default
        delay_text = args.delay or study.get("delays")
        self.delays = sweep_grid.delays(str(delay_text)) if delay_text else [net.delay]
        self.jitters = sweep_grid.jitters(str(args.jitter)) if args.jitter else [net.jitter]
        self.losses = sweep_grid.losses(str(args.loss)) if args.loss else [net.loss]
        own_range = sweep_grid.radio_range(probe, swept=bool(args.radio_range))
        self.ranges: list[float | None] = [*sweep_grid.ranges(args.radio_range)] if args.radio_range else [own_range]
        self.base_seed = probe.seed
        self.seeds = sweep_grid.seeds_for(self.base_seed, args.seeds)
        self.probe = probe

    def settings(self) -> dict[str, Any]:
        """What every row shares (sweep.json)."""
        a = self.args
        return {
            "scenario": self.probe.name,
            "source": self.probe.source,
            "topology": a.topology,
            "agents": a.agents,
            "variants": list(a.variant),
            "h": self.h,
            "duration": self.probe.duration,
            "burst": a.burst,
            "self_delay": "= delay" if self.uniform else self.probe.network.self_delay,
            "links": list(a.link),
            "band": a.band,
        }

    def task(self, point: Point, study: str = "grid") -> Task | None:
        """The task of ``point``; None for a repeated seed of a point without random impairments."""
        base = self.bases[point.controller]
        table = sweep_grid.point_table(base, point, self.uniform)
        scenario = from_dict(table, base.source)  # bad overrides fail here, with the culprit named
        if point.seed != self.base_seed and not sweep_grid.is_random(scenario):
            return None
        return Task(point, table, base.source, study, self.args.band)

    def tasks(self, points: Iterable[Point], study: str = "grid") -> list[Task]:
        out = [self.task(p, study) for p in points]
        return [t for t in out if t is not None]

    def grid(self) -> list[Task]:
        return self.tasks(
            sweep_grid.grid_points(self.ctrls, self.delays, self.jitters, self.losses, self.seeds, self.ranges)
        )

    def consensus(self, row: Mapping[str, str]) -> bool:
        return bool(as_bool(row.get("decaying" if self.criterion == "decay" else "consensus")))


class ProbeFailed(RuntimeError):
    """A probe of the critical-delay search gave no result: the search cannot go on."""


def task_runner(runner: str, clock: str | None, folder: Path | None, timeout: float, force: bool = False) -> TaskRunner:
    """What runs a point: the reference runner, or a swarm run under ``folder`` (``--runner swarm``)."""
    if runner == "reference":
        if clock == Clock.REALTIME:
            raise ScenarioError("--clock realtime: needs --runner swarm (the reference runner steps in lockstep)")
        return run_task
    if folder is None:
        raise ScenarioError("--runner swarm: needs --out DIR (each point's run goes into DIR/runs/<point>)")
    if not timeout > 0:
        raise ScenarioError(f"--point-timeout {timeout:g}: must be > 0 seconds")
    return functools.partial(run_swarm_task, points=SwarmPoints(folder.resolve(), timeout, force))


def runner_settings(runner: str, clock: Clock) -> dict[str, Any]:
    """What ``sweep.json`` records of the runner: nothing for the reference (as before), else its clock."""
    return {} if runner == "reference" else {"runner": runner, "clock": clock}


def pending_tasks(tasks: Sequence[Task], store: ResultFile) -> list[Task]:
    """The tasks whose points have no result in ``store`` yet (what a resumed study still runs)."""
    done = store.done()
    return [t for t in tasks if t.point.key not in done]


def run_critical(study: Study, runner: Runner, store: ResultFile) -> list[critical.Search]:
    """Bisect every (controller, loss, jitter, range) group between the smallest and largest delay."""
    h = study.h
    lo, hi = round(min(study.delays) / h), round(max(study.delays) / h)
    if hi <= lo:
        raise ScenarioError("--critical needs a delay range: give --delay with at least two values, e.g. 0:50ms:5ms")
    tol = max(1, round(scenario_choice.parse_seconds(study.args.tol, "--tol") / h))
    groups = [(c, ls, j, r) for c in study.ctrls for r in study.ranges for ls in study.losses for j in study.jitters]

    def evaluate(asked: list[tuple[critical.Group, int]]) -> dict[tuple[critical.Group, int], bool]:
        wanted = {
            (g, d): study.tasks([Point(g[0], d * h, g[2], g[1], s, g[3]) for s in study.seeds], "critical")
            for g, d in asked
        }
        todo = pending_tasks([t for ts in wanted.values() for t in ts], store)
        runner.run(todo, store, f"critical delay ({len(asked)} probes)")
        by_key = {row_key(r): r for r in store.rows}
        for ts in wanted.values():
            for t in ts:
                if by_key[t.point.key].get("status") == FAILED:
                    raise ProbeFailed(
                        f"critical delay: the run {', '.join(t.point.key)} gave no result "
                        f"({by_key[t.point.key].get('error')}); the same command runs it again"
                    )
        return {gd: all(study.consensus(by_key[t.point.key]) for t in ts) for gd, ts in wanted.items()}

    return critical.search(
        groups, lo, hi, evaluate, workers=runner.jobs, tol=tol, max_doublings=study.args.max_doublings
    )


def critical_document(study: Study, searches: Sequence[critical.Search]) -> dict[str, Any]:
    """``critical.json``: per group the bracket found, and the theory's prediction when it applies."""
    h = study.h
    try:
        pred: theory.Prediction | None = theory.predict(study.bases[study.ctrls[0]])
    except theory.TheoryError:
        pred = None
    groups = []
    for s in searches:
        ctrl, loss, jitter, radio_range = s.group
        est = s.estimate(h)
        rec: dict[str, Any] = {
            "controller": ctrl,
            "loss": loss,
            "jitter_ms": jitter * 1e3,
            "range_m": radio_range,
            "outcome": s.outcome,
            "last_consensus_ms": s.lo * h * 1e3,
            "first_lost_ms": s.hi * h * 1e3,
            "critical_ms": None if est is None else est * 1e3,
            "non_monotone": s.non_monotone,
        }
        if pred is not None and study.uniform:
            rec.update(
                tau_star_ms=pred.tau_star * 1e3,
                tau_discrete_ms=[x * 1e3 for x in pred.tau_discrete],
                lambda_max=pred.lambda_max,
                relative_error=critical.relative_error(est, pred.tau_star),
            )
        groups.append(rec)
    duration = max(sc.duration for sc in study.bases.values())
    need = verdict.min_duration(metrics.DEFAULT_WINDOW, metrics.DEFAULT_HOLD)
    doc: dict[str, Any] = {
        "criterion": study.criterion,
        "uniform_delay": study.uniform,
        "h": h,
        "duration_s": duration,
        # a criterion judged on the transient: the steady window (3-10 s) starts after the run's end, or
        # nearly so; the band criterion only asks the errors to stay in for the hold (1 s) to the end
        "short_run": (
            f"the runs last {duration:g} s, less than the steady window's start plus the hold ({need:g} s)"
            if duration < need
            else None
        ),
        "groups": groups,
    }
    if pred is not None:
        doc["theory"] = {
            "tau_star_ms": pred.tau_star * 1e3,
            "lambda_max": pred.lambda_max,
            "eigenvalues": [float(v) for v in pred.eigenvalues],
        }
    return doc
