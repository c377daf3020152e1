"""A progress bar for a run: simulated time, steps per second and the real-time factor."""

from __future__ import annotations

import time
from types import TracebackType

from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from swarm.scenario.model import Scenario


class RunProgress:
    """``update(step)`` from any thread; a no-op when disabled (no terminal)."""

    def __init__(self, scenario: Scenario, enabled: bool = True) -> None:
        self.h = scenario.h
        self.n = scenario.n_steps
        self.enabled = enabled
        self._started = 0.0
        self._progress = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            TextColumn("t = {task.fields[sim]:.2f} s"),
            TextColumn("{task.fields[rate]:,.0f} steps/s"),
            TextColumn("{task.fields[rtf]:.2f}x real time"),
            TimeElapsedColumn(),
            transient=False,
            disable=not enabled,
        )
        self._task = self._progress.add_task(scenario.name, total=self.n, sim=0.0, rate=0.0, rtf=0.0)

    def __enter__(self) -> RunProgress:
        self._started = time.perf_counter()
        self._progress.start()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self._progress.stop()

    def update(self, step: int) -> None:
        if not self.enabled:
            return
        wall = max(time.perf_counter() - self._started, 1e-9)
        self._progress.update(
            self._task, completed=min(step, self.n), sim=step * self.h, rate=step / wall, rtf=step * self.h / wall
        )
