"""The public Python API: everything the command line does, as typed functions and dataclasses.

    >>> import orchestrator as sw
    >>> sc = sw.load("scenarios/paper.toml", set={"controller.alpha": 3})
    >>> res = sw.run(sc, out="runs/a")                    # a real swarm: one process per robot
    >>> assert res.trajectory.equals(sw.reference(sc).trajectory)   # lockstep: the same to the bit

- :func:`load` chooses a scenario (a file or a built-in topology) with variants, ``--set`` style
  settings and overrides, and validates it;
- :func:`run` runs it as a swarm of processes on Zenoh (``up``) and returns a :class:`RunResult`;
- :func:`reference` runs it in one process (the yardstick), :func:`open_recording` reads a run's MCAP
  file back, :func:`sweep` runs the delay study (see :mod:`orchestrator.study.sweep`).

Bad input raises an exception whose message is the command line's one-line error
(:class:`~swarm.scenario.ScenarioError`, :class:`~plant_fmu.errors.PlantError`, :class:`ValueError`);
a run that faults or whose result is invalid returns a :class:`RunResult` that says so
(``ok`` false, ``outcome``, ``exit_code``), with its recording and outputs written as far as they go.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

from orchestrator.conduct import reference as reference_runner
from orchestrator.conduct.conductor import RunFault
from orchestrator.conduct.options import RunOptions
from orchestrator.conduct.progress import RunProgress
from orchestrator.conduct.swarm_run import SwarmRun
from orchestrator.launch import guards, output_paths, scenario_choice, security, signals
from orchestrator.launch.scenario_choice import ScenarioChoice
from orchestrator.record import recording as recording_io
from orchestrator.results import fault_report
from orchestrator.results.outcome import Outcome
from plant_fmu.check import check_plants
from plant_fmu.errors import PlantError
from swarm.analysis.trajectory import Trajectory
from swarm.exit_codes import ExitCode
from swarm.proto import swarm_pb2 as pb
from swarm.scenario.model import Scenario

ReferenceResult = reference_runner.ReferenceResult


def load(
    source: str | Path = "paper",
    *,
    agents: int | None = None,
    variants: Sequence[str] = (),
    set: Mapping[str, Any] | None = None,
    **overrides: Any,
) -> Scenario:
    """A validated scenario: ``source`` is a scenario file or a built-in topology (``paper``, ``line``,
    ``ring``, ``star``, ``random``; ``agents`` followers for a generated one).

    ``set`` sets any scenario value by its key path (``{"controller.alpha": 3, "run.on_agent_loss":
    "continue"}``); ``overrides`` are the command line's overrides by name (``duration=1.0``, ``h=1e-3``,
    ``seed``, ``controller``, ``clock``, ``rtf``, ``delay="20ms"``, ``jitter``, ``loss=0.1``, ``burst``,
    ``self_delay``, ``link=["0:1:50ms"]``).
    """
    text = str(source)
    is_file = text.endswith(".toml") or Path(text).is_file()
    unknown = sorted(name for name in overrides if name not in _OVERRIDES)
    if unknown:
        raise TypeError(f"load(): unknown override {unknown[0]!r}; known: {', '.join(sorted(_OVERRIDES))}")
    fields: dict[str, Any] = dict(overrides)
    for name in ("link", "variant"):
        if name in fields:
            fields[name] = tuple(fields[name])
    choice = ScenarioChoice(
        topology=None if is_file else text,
        scenario=text if is_file else None,
        agents=agents,
        variant=tuple(variants),
        settings=tuple((set or {}).items()),
        **fields,
    )
    return scenario_choice.resolve(choice)


_OVERRIDES = frozenset(
    f for f in ScenarioChoice.__dataclass_fields__ if f not in ("topology", "scenario", "agents", "variant", "settings")
)


def reference(scenario: Scenario) -> ReferenceResult:
    """The whole leader-follower loop in one process: the same per-step code as the swarm's agents."""
    return reference_runner.run(scenario)


@dataclass
class RunResult:
    """What one swarm run gave: its outcome, and its outputs (read from ``out`` on first use)."""

    run_id: str
    scenario: Scenario
    out: Path
    record: Path | None
    exit_code: int
    outcome: Outcome
    reason: str = "finished"

    @property
    def ok(self) -> bool:
        """True for a finished run whose numbers are a result (exit code 0)."""
        return self.exit_code == ExitCode.OK

    @cached_property
    def trajectory(self) -> Trajectory:
        """The trajectory rebuilt from the recording (what crossed the wire): ``OUT/trajectories.csv``."""
        path = self.out / "trajectories.csv"
        if not path.is_file():
            raise FileNotFoundError(f"{path}: the run wrote no trajectory ({self.outcome.status}: {self.reason})")
        return Trajectory.from_csv(path, meta=self.out / "metrics.json")

    @cached_property
    def metrics(self) -> dict[str, Any]:
        """``OUT/metrics.json``: the per-follower metrics, the outcome and the run's measurements."""
        return dict(json.loads((self.out / "metrics.json").read_text(encoding="utf-8")))

    def recording(self) -> Recording:
        """The run's MCAP recording, opened."""
        if self.record is None:
            raise FileNotFoundError(f"run {self.run_id} was recorded elsewhere (no_record)")
        return open_recording(self.record, scenario=self.scenario)


def run(scenario: Scenario, out: str | Path | None = None, options: RunOptions | None = None, **kw: Any) -> RunResult:
    """Run ``scenario`` as a real swarm (router, recorder and one process per robot on Zenoh), as ``up`` does.

    ``out`` is the output folder (default ``runs/<run id>``); ``options`` (or keyword arguments of the
    same names, e.g. ``network="mesh"``, ``insecure=True``) say how it runs. Printing: the run's
    header, the summary table and the files written, as ``up`` prints them (``quiet=True``: none).
    Ctrl-C (or SIGTERM, where the caller made it an exception) stops the swarm, keeps the recording
    readable and is raised again.
    """
    quiet = bool(kw.pop("quiet", False))
    opts = (options or RunOptions()).replace(**kw)
    if out is not None:
        opts = opts.replace(out=out)
    run_ = prepare(scenario, opts)
    return conduct(run_, quiet=quiet)


def prepare(scenario: Scenario, options: RunOptions, *, plants_checked: bool = False) -> SwarmRun:
    """Everything that can be refused is refused here, before a single process starts; the run, secured.

    ``plants_checked``: the caller already checked the scenario's plants (:func:`plant_fmu.check.check_plants`).
    """
    fault_report.check_runnable(scenario, bool(options.join))
    if not 0.0 <= options.max_late <= 1.0:
        raise ValueError(f"--max-late {options.max_late:g}: must be a share of the steps between 0 and 1")
    run_ = SwarmRun(scenario, options)
    security.given_folder(options.security, run_.run_id, external=options.external)  # another run's: refused first
    if not plants_checked:
        check_plants(scenario)
    _guard(run_)  # before the output checks, which create the folders: a refused run writes nothing
    output_paths.check_folder(run_.out, "--out")
    if run_.record is not None and run_.own_recorder:
        output_paths.check_file(run_.record, "--record" if options.record else "--out")
    run_.secure()
    return run_


def _guard(run_: SwarmRun) -> None:
    """Refuse (GuardError) a launch this machine cannot hold, unless ``force``."""
    options, n = run_.options, len(run_.scenario.agents)
    launch = guards.Launch(
        agents=0 if options.join else n,
        run_agents=n,
        router=options.connect is None and not options.mesh,
        recorder=run_.own_recorder,
        view=options.view,
        mesh=options.mesh,
    )
    sc = run_.scenario
    work = guards.Work(n, sc.h, sc.duration, run_.record if run_.own_recorder else None, run_.out)
    guards.warn_forced(guards.check_work(work, force=options.force) + guards.check(launch, force=options.force))


def conduct(run_: SwarmRun, quiet: bool = False) -> RunResult:
    """Start a prepared run's processes, conduct it, close it leaving nothing behind, and report."""
    scenario = run_.scenario
    run_.quiet = quiet
    code, reason, wall = ExitCode.OK, "finished", None
    outcome = Outcome("ok")
    progress = RunProgress(scenario, enabled=not quiet)  # a bar on a terminal, else a line every few seconds
    interrupted: KeyboardInterrupt | None = None
    try:
        if not quiet:
            print(
                f"run {run_.run_id}: {scenario.name}, {len(scenario.agents)} agents, {scenario.clock}, "
                f"{scenario.duration:g} s at h = {scenario.h:g} s; output in {run_.out}",
                flush=True,
            )
        run_.start()
        with progress:
            wall = run_.conduct(progress)
    except RunFault as fault:
        code, reason, outcome = ExitCode.FAULT, str(fault), Outcome.fault(str(fault), fault.agents)
        print(f"error: {fault}", file=sys.stderr)
    except PlantError as exc:
        code, reason = ExitCode.BAD_INPUT, str(exc)
        print(f"error: {exc}", file=sys.stderr)
    except KeyboardInterrupt as exc:
        interrupted = exc
        code = signals.exit_code(exc)
        reason = "terminated (SIGTERM)" if isinstance(exc, signals.Terminated) else "interrupted (Ctrl-C)"
        print(f"{reason.split()[0]}: stopping the swarm", file=sys.stderr)
    finally:
        with signals.deferred(deliver=False):  # a second signal does not cut the clean-up short
            run_.close(reason, error=code != ExitCode.OK)
    if interrupted is not None:
        print(f"stopped; the recording is {run_.record}" if run_.record else "stopped", file=sys.stderr)
        raise interrupted
    if run_.record is not None and not run_.own_recorder:
        _wait_finished(run_.record, 30.0)
    if run_.record is not None and (run_.record.exists() or recording_io.part_path(run_.record).exists()):
        # imported here: the report's figures (matplotlib) are not loaded to refuse bad input
        from orchestrator.results import summary as up_report

        try:
            outcome = up_report.report(run_, wall if code == ExitCode.OK else None, outcome, quiet=quiet)
        except OSError as exc:  # e.g. the output folder's disk is full
            print(f"error: cannot write {exc.filename or run_.out}: {exc.strerror or exc}", file=sys.stderr)
            code = code or ExitCode.FAULT
        except Exception as exc:  # the run's own error matters more than a failed report
            print(f"error: could not build the report from {run_.record}: {exc}", file=sys.stderr)
            code = code or ExitCode.FAULT
        if code == ExitCode.OK and outcome.status == "invalid":
            print(f"error: {outcome.reason}", file=sys.stderr)
            code, reason = outcome.exit_code, outcome.reason
    elif code == ExitCode.OK and run_.record is not None:
        print(f"error: the recording {run_.record} is missing", file=sys.stderr)
        code, reason = ExitCode.FAULT, f"the recording {run_.record} is missing"
    return RunResult(run_.run_id, scenario, run_.out, run_.record, code, outcome, reason)


def _wait_finished(path: Path, timeout: float) -> None:
    """Wait for an external recorder to finish ``path`` (it renames PATH.part when done)."""
    deadline = time.monotonic() + timeout
    while not path.exists() and time.monotonic() < deadline:
        time.sleep(0.1)


@dataclass
class Recording:
    """A run's MCAP recording read back: its scenario, trajectory (rebuilt from the wire), events, metadata."""

    path: Path
    scenario: Scenario

    @cached_property
    def trajectory(self) -> Trajectory:
        from orchestrator.record import replay

        return replay.from_recording(self.path, self.scenario).trajectory

    @cached_property
    def events(self) -> list[pb.Event]:
        """The run's events in order (switches, faults, impairments applied, rejections, the stop)."""
        return recording_io.events(self.path)

    @cached_property
    def metadata(self) -> dict[str, dict[str, str]]:
        """The recording's metadata records (versions, security, host, ...)."""
        return recording_io.read_metadata(self.path)

    def summary(self) -> dict[str, Any]:
        """Messages per key, sizes and times (what ``python -m orchestrator record --summary`` prints)."""
        return recording_io.summary(self.path)

    def metrics(self) -> dict[str, Any]:
        """The convergence metrics of the recorded trajectory (:func:`swarm.analysis.metrics.summarize`)."""
        from swarm.analysis import metrics

        return metrics.summarize(self.trajectory)


def open_recording(path: str | Path, scenario: Scenario | None = None) -> Recording:
    """Open a run's MCAP recording; its scenario is the recording's own ``scenario.toml`` unless given."""
    resolved = recording_io.resolve(path)
    if scenario is None:
        from orchestrator.view import view_data

        scenario = view_data.scenario_from_recording(resolved)
    return Recording(resolved, scenario)


__all__ = [
    "Recording",
    "ReferenceResult",
    "RunOptions",
    "RunResult",
    "ScenarioChoice",
    "conduct",
    "load",
    "open_recording",
    "prepare",
    "reference",
    "run",
]
