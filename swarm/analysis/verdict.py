"""What a run's numbers mean: each follower's consensus verdict, and whether the run was long enough.

The paper's consensus (sections 5-6, Figs. 3-5) is that the position, the linear velocity and the
heading of every follower track the leader's (plus the formation offset). The controller works in
the consensus coordinates of eq. (31), ``z = [px, py, v cos(phi), v sin(phi)]``, which cannot tell
``(v, phi)`` from ``(-v, phi + pi)``: a robot that falls into place driving *backwards* has
``z_i - z_0 - p_i -> 0`` like one driving forwards, with ``ev = v_i - v_0 ~ -2 v_0`` and
``|ephi| ~ pi``. A verdict on positions alone would call it converged; this module does not.

Verdicts of one follower (:func:`follower_verdict`), the first that applies:

``out``
    a fault took it out of the swarm and it was not back at the end (not judged).
``reversed``
    a WMR (its ``v`` and ``phi`` are states, not derived from ``z``) whose speed has the opposite
    sign of the leader's for more than half of the steady window's samples
    (:func:`backwards_fraction`): it drives backwards, heading error about ``pi``.
``yes``
    the position errors ``ex, ey``, the speed error ``ev`` and the heading error ``ephi`` each enter
    their band and stay there to the end, for at least ``hold`` seconds (a signal that is not defined,
    e.g. the speed of a single integrator, is not asked for).
``too short``
    not ``yes``, and the run is too short to tell: it ends before the nominal steady window starts
    plus ``hold`` (:attr:`RunLength.short`), so an error still outside its band may be a transient.
``no``
    otherwise: some error did not enter its band and stay there for ``hold`` seconds, in a run long
    enough to tell (an error that enters its band less than ``hold`` seconds before the end is a
    ``no`` too: at a band's edge it goes in and out).

The swarm's verdict (:func:`swarm_verdict`) is over the followers not out at the end: ``reversed``
if any is, else ``no`` if any is, else ``too short`` if any is, else ``yes``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

YES, NO, REVERSED, TOO_SHORT, OUT = "yes", "no", "reversed", "too short", "out"
VERDICTS = (YES, NO, REVERSED, TOO_SHORT, OUT)
JUDGED = ("position", "ev", "ephi")  # the errors a "yes" needs settled (position: ex and ey together)
_SWARM_ORDER = (REVERSED, NO, TOO_SHORT, YES)  # the first present wins


def min_duration(nominal: tuple[float, float], hold: float) -> float:
    """The shortest run that can give a verdict: the nominal steady window's start plus ``hold``."""
    return float(nominal[0]) + float(hold)


@dataclass(frozen=True)
class RunLength:
    """A run's duration against the steady window its metrics need.

    ``duration`` is the time of the last step and ``h`` the step (the run covers ``duration + h``
    seconds); ``nominal`` is the steady window asked for (``(3, 10)`` s by default), ``used`` the one
    the metrics were computed over (clipped to the run, or its second half when the run ends first).
    """

    duration: float
    h: float
    nominal: tuple[float, float]
    used: tuple[float, float]
    hold: float

    @property
    def min_duration(self) -> float:
        """:func:`min_duration` of this run's window and hold."""
        return min_duration(self.nominal, self.hold)

    @property
    def covered(self) -> float:
        """The simulated time the run covers (``n_steps * h``)."""
        return self.duration + self.h

    @property
    def short(self) -> bool:
        """The run ends before :attr:`min_duration`: its "steady" numbers come from the transient."""
        return self.covered < self.min_duration - 1e-9

    @property
    def clipped(self) -> bool:
        """The window used is not the nominal one (the run ends before the nominal window does)."""
        return tuple(self.used) != tuple(self.nominal)

    def note(self) -> str | None:
        """One sentence for the table and ``metrics.json`` when the window is short, else ``None``."""
        if not self.short:
            return None
        a, b = self.used
        return (
            f"run too short: it ends at {self.covered:g} s, before the steady window "
            f"[{self.nominal[0]:g}, {self.nominal[1]:g}] s starts plus the {self.hold:g} s hold "
            f"(a verdict needs >= {self.min_duration:g} s); steady numbers are over [{a:g}, {b:g}] s"
        )

    def as_json(self) -> dict[str, object]:
        return {
            "nominal": [float(self.nominal[0]), float(self.nominal[1])],
            "used": [float(self.used[0]), float(self.used[1])],
            "clipped": self.clipped,
            "short": self.short,
            "min_duration": self.min_duration,
            "note": self.note(),
        }


def backwards_fraction(v_i: np.ndarray, v_0: np.ndarray, mask: np.ndarray) -> float | None:
    """The fraction of the samples in ``mask`` where follower and leader speeds have opposite signs
    (``v_i v_0 < 0``), over the samples where both are defined; ``None`` if there are none."""
    prod = np.asarray(v_i, dtype=float)[mask] * np.asarray(v_0, dtype=float)[mask]
    prod = prod[np.isfinite(prod)]
    return float(np.mean(prod < 0.0)) if prod.size else None


def is_reversed(fraction: float | None) -> bool:
    """Driving backwards for more than half of the steady window."""
    return fraction is not None and fraction > 0.5


def follower_verdict(
    settle: Mapping[str, float | None],
    defined: Mapping[str, bool],
    t_end: float,
    length: RunLength,
    reversed_: bool,
    out: bool,
) -> str:
    """The verdict of one follower (module docstring). ``settle`` holds the enter-and-stay times of
    :data:`JUDGED` (``None``: never settled), ``defined`` whether each error has a finite sample."""
    if out:
        return OUT
    if reversed_:
        return REVERSED
    hold = min(length.hold, length.duration)
    asked = [name for name in JUDGED if defined.get(name, False)]
    times = [settle.get(name) for name in asked]
    if asked and all(ts is not None and ts <= t_end - hold + 1e-12 for ts in times):
        return YES
    return TOO_SHORT if length.short else NO


def swarm_verdict(verdicts: Sequence[str]) -> str:
    """The swarm's verdict over its followers' (those ``out`` left aside; all out: ``out``)."""
    judged = [v for v in verdicts if v != OUT]
    if not judged:
        return OUT if verdicts else NO
    return next(v for v in _SWARM_ORDER if v in judged)


def describe(verdict: str) -> str:
    """The table's cell for a verdict."""
    return {YES: "yes", NO: "NO", REVERSED: "REVERSED", TOO_SHORT: "too short", OUT: "out"}.get(verdict, verdict)


def finite_any(a: np.ndarray) -> bool:
    """Whether ``a`` has a finite sample."""
    arr = np.asarray(a, dtype=float)
    return bool(arr.size) and bool(np.isfinite(arr).any())
