"""A run's progress: simulated time, steps per second and the real-time factor.

On a terminal it is a progress bar (rich); when the stream is not a terminal (a log file, a pipe, a
container's log) it is a plain line every ``every`` seconds and one at the end, so a logged run says
how far it got instead of nothing between its header and its table.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from types import TracebackType
from typing import TextIO

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from swarm.scenario.model import Scenario

LOG_EVERY_S = 5.0


class RunProgress:
    """``update(step)`` from any thread; a no-op when disabled.

    ``stream`` (default stderr) decides the form: a bar on a terminal, else plain lines."""

    def __init__(
        self,
        scenario: Scenario,
        enabled: bool = True,
        stream: TextIO | None = None,
        every: float = LOG_EVERY_S,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.h = scenario.h
        self.n = scenario.n_steps
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self.every = every
        self._clock = clock
        self._started = 0.0
        self._logged_at = 0.0
        self._last = 0
        self._lock = threading.Lock()
        self._bar: Progress | None = None
        if enabled and self.stream.isatty():
            self._bar = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                TextColumn("t = {task.fields[sim]:.2f} s"),
                TextColumn("{task.fields[rate]:,.0f} steps/s"),
                TextColumn("{task.fields[rtf]:.2f}x real time"),
                TimeElapsedColumn(),
                transient=False,
                console=Console(file=self.stream),
            )
            self._task = self._bar.add_task(scenario.name, total=self.n, sim=0.0, rate=0.0, rtf=0.0)

    def __enter__(self) -> RunProgress:
        self._started = self._logged_at = self._clock()
        if self._bar is not None:
            self._bar.start()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._bar is not None:
            self._bar.stop()
        elif self.enabled:
            self._line(self._last, self._clock())

    def update(self, step: int) -> None:
        if not self.enabled:
            return
        now = self._clock()
        step = min(step, self.n)
        if self._bar is not None:
            wall = max(now - self._started, 1e-9)
            self._bar.update(self._task, completed=step, sim=step * self.h, rate=step / wall, rtf=step * self.h / wall)
            return
        with self._lock:
            self._last = max(self._last, step)
            if now - self._logged_at >= self.every:
                self._logged_at = now
                self._line(self._last, now)

    def _line(self, step: int, now: float) -> None:
        wall = max(now - self._started, 1e-9)
        share = 100.0 * step / self.n if self.n else 100.0
        print(
            f"progress: t = {step * self.h:.2f} of {self.n * self.h:g} s ({share:.0f} %), "
            f"{step / wall:,.0f} steps/s, {step * self.h / wall:.2f}x real time, {wall:.1f} s",
            file=self.stream,
            flush=True,
        )
