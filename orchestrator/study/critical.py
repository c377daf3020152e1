"""The critical delay beyond which consensus is lost, by bisection on the step grid.

For each group (controller, loss, jitter, radio range) the delay is searched in whole steps ``d`` of ``h``
(the emulator applies ``round(delay / h)`` steps, so nothing finer exists). Consensus at ``d``
means consensus for *every* seed of the sweep, by the chosen criterion (``band``: practical
consensus of the metrics; ``decay``: the error envelope decays, :mod:`orchestrator.study.theory`).

1. The bracket ``[lo, hi]`` starts at the sweep's smallest and largest delay. If consensus already
   fails at ``lo`` the critical delay is below the range; while it holds at ``hi``, ``hi`` is
   doubled (up to ``max_doublings`` times), else it is beyond the range.
2. Each round probes ``p`` evenly spaced interior delays (``p`` = the free workers per active
   group, so ``--jobs 2`` trisects) and keeps the sub-interval where consensus is first lost,
   until ``hi - lo <= tol`` steps. The estimate is ``(lo + hi) / 2 * h``.

Consensus is assumed to be lost for good beyond the critical delay; a probe that contradicts it
(consensus at a larger delay than a failure) is reported as ``non_monotone``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

Group = tuple[str, float, float, float | None]  # controller, loss, jitter, radio range (None: no radio)
Evaluate = Callable[[list[tuple[Group, int]]], Mapping[tuple[Group, int], bool]]


@dataclass
class Search:
    """The state and the result of one group's search (delays in steps)."""

    group: Group
    lo: int
    hi: int
    tol: int
    ok_lo: bool | None = None  # consensus at the initial lo
    ok_hi: bool | None = None  # consensus at the current hi
    doublings: int = 0
    non_monotone: bool = False
    probes: dict[int, bool] = field(default_factory=dict)
    outcome: str = "searching"  # "found", "below_range", "beyond_range", "searching"

    @property
    def active(self) -> bool:
        return self.outcome == "searching"

    def estimate(self, h: float) -> float | None:
        """The critical delay (s): the middle of the final bracket."""
        return 0.5 * (self.lo + self.hi) * h if self.outcome == "found" else None


def _interior(lo: int, hi: int, p: int) -> list[int]:
    pts = {lo + round((hi - lo) * n / (p + 1)) for n in range(1, p + 1)}
    return sorted(d for d in pts if lo < d < hi)


def _update(s: Search, results: Mapping[int, bool], tol: int, max_doublings: int) -> None:
    s.probes.update(results)
    if s.ok_lo is None:
        s.ok_lo = s.probes[s.lo]
        s.ok_hi = s.probes[s.hi]
        if not s.ok_lo:
            s.outcome = "below_range"
            return
    elif s.ok_hi and s.hi in results:
        s.ok_hi = results[s.hi]
    if s.ok_hi:
        if s.doublings >= max_doublings:
            s.outcome = "beyond_range"
            return
        s.lo, s.hi = s.hi, 2 * s.hi if s.hi > 0 else max(1, s.tol)
        s.doublings += 1
        return
    inside = sorted(d for d in s.probes if s.lo <= d <= s.hi)
    first_lost = next(d for d in inside if not s.probes[d])
    new_lo = max(d for d in inside if d < first_lost and s.probes[d]) if first_lost > s.lo else s.lo
    if any(s.probes[d] for d in inside if d > first_lost):
        s.non_monotone = True
    s.lo, s.hi = new_lo, first_lost
    if s.hi - s.lo <= tol:
        s.outcome = "found"


def search(
    groups: Sequence[Group],
    lo: int,
    hi: int,
    evaluate: Evaluate,
    workers: int = 1,
    tol: int = 1,
    max_doublings: int = 3,
) -> list[Search]:
    """Bisect (k-sect, with ``workers`` probes in flight) every group; see the module docstring."""
    if hi <= lo:
        raise ValueError(f"the delay range must have hi > lo (got {lo}..{hi} steps)")
    searches = [Search(g, lo, hi, max(1, tol)) for g in groups]
    pending: dict[Group, list[int]] = {s.group: [lo, hi] for s in searches}
    while pending:
        asked = [(g, d) for g, ds in pending.items() for d in ds]
        answers = evaluate(asked)
        by_group: dict[Group, dict[int, bool]] = {}
        for (g, d), ok in answers.items():
            by_group.setdefault(g, {})[d] = ok
        for s in searches:
            if s.group in pending:
                _update(s, by_group.get(s.group, {}), s.tol, max_doublings)
        active = [s for s in searches if s.active]
        per_group = max(1, workers // max(1, len(active)))
        pending = {}
        for s in active:
            if s.ok_hi:  # the bracket was just doubled: probe the new hi
                pending[s.group] = [s.hi]
            else:
                pts = _interior(s.lo, s.hi, per_group)
                if not pts:
                    s.outcome = "found"
                    continue
                pending[s.group] = pts
    return searches


def relative_error(found: float | None, predicted: float) -> float | None:
    """``(found - predicted) / predicted``."""
    if found is None or not math.isfinite(predicted) or predicted == 0:
        return None
    return (found - predicted) / predicted
