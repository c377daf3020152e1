"""A run's progress when its output is not a terminal: a plain line every few seconds and one at the end."""

from __future__ import annotations

import io

from orchestrator.conduct.progress import RunProgress
from swarm.scenario.model import load
from tests.support import REPO


class _Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_a_logged_run_gets_a_line_every_few_seconds_and_one_at_the_end() -> None:
    scenario = load(REPO / "scenarios" / "paper.toml")  # 10 s at h = 1 ms: 10,000 steps
    log, clock = io.StringIO(), _Clock()
    with RunProgress(scenario, stream=log, every=5.0, clock=clock) as progress:
        for wall, step in ((1.0, 1000), (4.9, 4000), (5.0, 5000), (6.0, 6000), (10.0, 8000), (12.0, 10000)):
            clock.now = 100.0 + wall
            progress.update(step)
    lines = log.getvalue().splitlines()
    assert lines == [
        "progress: t = 5.00 of 10 s (50 %), 1,000 steps/s, 1.00x real time, 5.0 s",
        "progress: t = 8.00 of 10 s (80 %), 800 steps/s, 0.80x real time, 10.0 s",
        "progress: t = 10.00 of 10 s (100 %), 833 steps/s, 0.83x real time, 12.0 s",
    ]


def test_steps_reported_out_of_order_by_threads_never_go_back_and_disabled_prints_nothing() -> None:
    scenario = load(REPO / "scenarios" / "paper.toml")
    log, clock = io.StringIO(), _Clock()
    with RunProgress(scenario, stream=log, every=1.0, clock=clock) as progress:
        progress.update(3000)
        clock.now += 2.0
        progress.update(2000)  # a slower thread's older step
    assert log.getvalue().splitlines()[0].startswith("progress: t = 3.00 of 10 s (30 %)")
    quiet = io.StringIO()
    with RunProgress(scenario, enabled=False, stream=quiet, clock=clock) as progress:
        progress.update(5000)
    assert quiet.getvalue() == ""
