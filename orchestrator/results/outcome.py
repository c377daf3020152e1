"""What a run's numbers are worth: ``ok``, ``fault`` (which agent, why) or ``invalid`` (why).

A realtime run is only a result when its agents kept their deadlines: one whose late steps exceed
``max_late`` (default 1 %) of the steps of any agent is ``invalid``, because its neighbours' states
were older than the model assumes. The outcome goes into ``metrics.json`` (``outcome``,
``outcome_reason``, ``outcome_agents``: the agents it names), above the printed table and ``metrics.txt``, and into the
exit code of ``up`` (:data:`EXIT_CODES`: ``ok`` 0, ``fault`` 3, ``invalid`` 4; every code of ``up``, bad
input and signals included, is in :class:`swarm.exit_codes.ExitCode`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orchestrator.conduct.options import DEFAULT_MAX_LATE
from orchestrator.record.recording import part_path
from swarm.exit_codes import ExitCode

__all__ = ["DEFAULT_MAX_LATE", "EXIT_CODES", "Outcome", "existing", "realtime_check"]
EXIT_CODES = {"ok": ExitCode.OK, "fault": ExitCode.FAULT, "invalid": ExitCode.INVALID}


@dataclass(frozen=True)
class Outcome:
    status: str  # "ok", "fault" or "invalid"
    reason: str = ""
    agents: tuple[int, ...] = ()

    @classmethod
    def fault(cls, reason: str, agents: Sequence[int] = ()) -> Outcome:
        return cls("fault", reason, tuple(agents))

    @property
    def exit_code(self) -> ExitCode:
        return EXIT_CODES[self.status]

    def as_json(self) -> dict[str, Any]:
        return {"outcome": self.status, "outcome_reason": self.reason or None, "outcome_agents": list(self.agents)}

    def banner(self) -> str:
        """A line above the metrics table for anything but ``ok`` (else empty)."""
        if self.status == "invalid":
            return f"INVALID RESULT: {self.reason}\n"
        if self.status == "fault":
            return f"FAULTED RUN (the numbers are of what was recorded until then): {self.reason}\n"
        return ""


def realtime_check(misses: Mapping[int, int], steps: Mapping[int, int], max_late: float) -> Outcome | None:
    """``invalid`` when some agent's late steps exceed ``max_late`` of its steps, else None."""
    late = {i: misses.get(i, 0) / n for i, n in steps.items() if n > 0}
    over = sorted((i for i, share in late.items() if share > max_late), key=lambda i: -late[i])
    if not over:
        return None
    worst = over[0]
    others = f", agents {', '.join(map(str, sorted(over[1:])))} too" if over[1:] else ""
    return Outcome(
        "invalid",
        f"realtime deadlines missed: agent {worst} was late on {misses.get(worst, 0)} of "
        f"{steps[worst]} steps ({late[worst]:.1%}){others}; the limit is --max-late "
        f"{max_late:g}",
        tuple(sorted(over)),
    )


def existing(paths: Sequence[Path]) -> list[str]:
    """The files of ``paths`` that exist; a recording that was not finalized is named as its
    ``.part`` (readable up to its last chunk)."""
    out = []
    for path in paths:
        part = part_path(path)
        if path.exists():
            out.append(str(path))
        elif part.exists():
            out.append(f"{part} (not finalized; readable up to its last chunk)")
    return out
