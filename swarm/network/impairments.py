"""Link impairments: constant delay, jitter, Bernoulli and Gilbert-Elliott loss.

Impairments are emulated by the **receiving** side from a seeded model, so that a lockstep run
is exactly reproducible and the in-process reference runner can apply the very same model.

For the directed link ``src -> dst`` and the sample that ``src`` published at step ``m``:

- its delay is ``d(m) = round(delay / h) + J(m)`` steps, ``J(m)`` uniform on
  ``{0, ..., round(jitter / h)}``;
- it is lost with probability ``loss`` (Bernoulli) or, when a burst model is set, according to
  a two-state Gilbert-Elliott chain (good -> bad with ``p_gb``, bad -> good with ``p_bg``, loss
  probability ``loss_good`` / ``loss_bad`` in each state), advanced once per sample.

At step ``k`` the receiver uses the newest sample ``m`` with ``m + d(m) <= k`` that was not lost
(zero-order hold of the last delivered sample). The first sample of a newly wired link (its
``start`` step) is always delivered and is used until a newer one arrives, so that a link never
has "no value": at ``t = 0`` every agent therefore knows its neighbours' initial states.

The random numbers of a link are a pure function of ``(seed, src, dst, m)``: one
``numpy`` generator per link, drawn in blocks, indexed by the sender's step.
"""

from __future__ import annotations

import bisect
import heapq
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np


class ImpairmentError(ValueError):
    """Invalid impairment parameters."""


@dataclass(frozen=True)
class Burst:
    """Gilbert-Elliott two-state loss model."""

    p_gb: float
    p_bg: float
    loss_good: float = 0.0
    loss_bad: float = 1.0


@dataclass(frozen=True)
class LinkParams:
    """Impairment of one directed link (or the default for all links). Times in seconds."""

    delay: float = 0.0
    jitter: float = 0.0
    loss: float = 0.0
    burst: Burst | None = None

    def validate(self, where: str) -> None:
        for name in ("delay", "jitter"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ImpairmentError(f"{where}.{name} must be a finite number >= 0, got {value}")
        probs = {"loss": self.loss}
        if self.burst is not None:
            probs.update({f"burst.{k}": getattr(self.burst, k) for k in ("p_gb", "p_bg", "loss_good", "loss_bad")})
        for name, p in probs.items():
            if not (0.0 <= p <= 1.0):
                raise ImpairmentError(f"{where}.{name} must be a probability in [0, 1], got {p}")

    @property
    def is_ideal(self) -> bool:
        return self.delay == 0 and self.jitter == 0 and self.loss == 0 and self.burst is None

    def delay_steps(self, h: float) -> tuple[int, int]:
        """``(constant, jitter)`` in whole steps of ``h``."""
        return int(round(self.delay / h)), int(round(self.jitter / h))

    def describe(self) -> str:
        parts = [f"delay={self.delay * 1e3:g}ms"]
        if self.jitter:
            parts.append(f"jitter={self.jitter * 1e3:g}ms")
        if self.burst is not None:
            b = self.burst
            parts.append(f"burst(p_gb={b.p_gb:g},p_bg={b.p_bg:g},good={b.loss_good:g},bad={b.loss_bad:g})")
        elif self.loss:
            parts.append(f"loss={self.loss:g}")
        return " ".join(parts)


IDEAL = LinkParams()


@dataclass(frozen=True)
class NetworkChange:
    """From sender step ``step`` on: a new default and/or new per-link parameters."""

    step: int
    default: LinkParams | None = None
    links: dict[tuple[int, int], LinkParams] = field(default_factory=dict)


@dataclass(frozen=True)
class NetworkSpec:
    """All impairments of a run: defaults, per-link overrides, own-measurement delay, changes."""

    default: LinkParams = IDEAL
    links: dict[tuple[int, int], LinkParams] = field(default_factory=dict)
    self_delay: float = 0.0
    changes: tuple[NetworkChange, ...] = ()

    def params_at(self, src: int, dst: int, step: int) -> LinkParams:
        """Parameters in force for the sample ``src`` sends at ``step``."""
        default, link = self.default, self.links.get((src, dst))
        for change in self.changes:
            if change.step > step:
                break
            if change.default is not None:
                default = change.default
            if (src, dst) in change.links:
                link = change.links[(src, dst)]
        return link if link is not None else default

    def with_change(self, change: NetworkChange) -> NetworkSpec:
        """These impairments with ``change`` in force from its step (after earlier-known changes at that step)."""
        changes = sorted([*self.changes, change], key=lambda c: c.step)
        return NetworkSpec(self.default, self.links, self.self_delay, tuple(changes))

    def segments(self, src: int, dst: int) -> list[tuple[int, LinkParams]]:
        """``[(from_step, params)]`` for one link, the first from step 0."""
        steps = [0] + [c.step for c in self.changes if c.step > 0]
        return [(s, self.params_at(src, dst, s)) for s in steps]

    def _all_params(self) -> list[LinkParams]:
        params = [self.default, *self.links.values()]
        for c in self.changes:
            params += [*(p for p in [c.default] if p is not None), *c.links.values()]
        return params

    def is_ideal(self) -> bool:
        """No delay, jitter or loss on any link at any step, and no own-measurement delay."""
        return not self.self_delay and all(p.is_ideal for p in self._all_params())

    def max_delay_steps(self, h: float) -> int:
        """The largest possible delay of any sample on any link, in steps."""
        return max(sum(p.delay_steps(h)) for p in self._all_params())

    def min_delay_steps(self, h: float) -> int:
        """The smallest possible delay of any sample on any link, in steps (the lockstep lookahead:
        jitter only adds to the constant delay; a link's first sample is not delayed at all, which
        the agents allow for separately)."""
        return min(p.delay_steps(h)[0] for p in self._all_params())

    def self_delay_steps(self, h: float) -> int:
        return int(round(self.self_delay / h))


_BLOCK = 1024
_DELIVERED_NOW = (True, 0)


class LinkModel:
    """The seeded per-sample fate (delivered or lost, delay in steps) of one directed link.

    The random draws are fixed per sample index; the fate of sample ``m`` is computed when it
    is first asked for, with the parameters in force for ``m``. A change announced before any
    sample it affects has been asked for (:meth:`apply`) therefore gives the same result as the
    same change known from the start, which is what lets a live change stay reproducible.
    """

    def __init__(self, src: int, dst: int, network: NetworkSpec, h: float, seed: int) -> None:
        self.src, self.dst = src, dst
        self._h = h
        self._segments = [(s, p) for s, p in network.segments(src, dst)]
        self._starts = [seg[0] for seg in self._segments]
        self._rng = np.random.default_rng([seed, src, dst])
        self._draws: list[list[float]] = []  # per sample: (state, loss, jitter) uniforms
        self._fates: list[tuple[bool, int]] = []
        self._bad = False  # Gilbert-Elliott state after the last computed sample

    def apply(self, step: int, params: LinkParams, late_ok: bool = False) -> int:
        """Use ``params`` for samples sent from ``step`` until the next change already known; the
        step it applies from.

        None of the affected samples may have been computed yet, unless ``late_ok`` (realtime,
        where a change can arrive after samples it was meant for): it then applies from the
        first sample not computed yet.
        """
        if step < len(self._fates) and late_ok:
            step = len(self._fates)
        elif step < len(self._fates):
            raise ImpairmentError(
                f"link {self.src}->{self.dst}: change at step {step} comes after sample {len(self._fates) - 1}"
            )
        self._segments = sorted(
            [seg for seg in self._segments if seg[0] != step] + [(step, params)], key=lambda seg: seg[0]
        )
        self._starts = [seg[0] for seg in self._segments]
        return step

    def _params(self, m: int) -> LinkParams:
        pos = bisect.bisect_right(self._starts, m) - 1
        return self._segments[max(pos, 0)][1]

    def fate(self, m: int) -> tuple[bool, int]:
        """``(delivered, delay_steps)`` of the sample sent at step ``m``."""
        while len(self._fates) <= m:
            n = len(self._fates)
            params = self._params(n)
            if params.is_ideal:  # the draws are indexed by n, so skipping them shifts nothing
                self._fates.append(_DELIVERED_NOW)
                continue
            while n >= len(self._draws):  # Python floats: the same values as the array, cheaper to index
                self._draws.extend(self._rng.random((_BLOCK, 3)).tolist())
            u_state, u_loss, u_jit = self._draws[n]
            if params.burst is not None:
                b = params.burst
                self._bad = (u_state >= b.p_bg) if self._bad else (u_state < b.p_gb)
                p_loss = b.loss_bad if self._bad else b.loss_good
            else:
                p_loss = params.loss
            d_const, d_jit = params.delay_steps(self._h)
            self._fates.append((u_loss >= p_loss, d_const + (int(u_jit * (d_jit + 1)) if d_jit else 0)))
        return self._fates[m]


@dataclass
class LinkStats:
    """What one receiver saw on one link."""

    received: int = 0
    lost: int = 0
    age_sum: int = 0
    age_max: int = 0
    steps: int = 0

    def as_dict(self) -> dict[str, Any]:
        return {
            "received": self.received,
            "lost": self.lost,
            "mean_age_steps": self.age_sum / self.steps if self.steps else 0.0,
            "max_age_steps": self.age_max,
        }

    def used(self, age: int) -> None:
        """A step used a sample ``age`` steps old."""
        self.steps += 1
        self.age_sum += age
        self.age_max = max(self.age_max, age)


class LinkBuffer:
    """Receiver-side buffer of one wired link applying a :class:`LinkModel`.

    Lockstep: :meth:`push` every sample in order, :meth:`select` at step ``k`` (delay in steps).
    Realtime: :meth:`arrive` a sample when it comes off the wire at wall time ``now``, released
    ``d(m) h`` seconds later; :meth:`latest` is the newest released one (zero-order hold). One
    buffer serves one clock; both count into the same :class:`LinkStats`.
    """

    def __init__(self, model: LinkModel, start: int) -> None:
        self.model = model
        self.start = start
        self._pending: list[tuple[float, int, Any]] = []  # heap of (arrival step or wall time, m, payload)
        self._current: tuple[int, Any] | None = None
        self.stats = LinkStats()
        self.last_pushed = start - 1

    def push(self, m: int, payload: Any) -> None:
        """Hand over the sample sent at step ``m`` (samples arrive in order of ``m``)."""
        self.last_pushed = m
        if m < self.start:
            return
        self.stats.received += 1
        delivered, delay = self.model.fate(m)
        if m == self.start:
            delivered = True
        if not delivered:
            self.stats.lost += 1
            return
        arrival = m if m == self.start else m + delay  # the first sample is there from the start
        heapq.heappush(self._pending, (arrival, m, payload))

    def select(self, k: int) -> tuple[int, Any]:
        """``(m, payload)`` of the newest delivered sample that has arrived by step ``k``.

        Needs every sample ``m <= k`` to have been pushed already.
        """
        best = self._release(k)
        if best is None:
            raise RuntimeError(f"link {self.model.src}->{self.model.dst}: no sample at step {k}")
        self.stats.used(k - best[0])
        return best

    def arrive(self, m: int, payload: Any, now: float, h: float) -> None:
        """Realtime: the sample sent at step ``m`` came off the wire at wall time ``now``."""
        self.stats.received += 1
        delivered, delay = self.model.fate(m)
        if not delivered and m != self.start:
            self.stats.lost += 1
            return
        heapq.heappush(self._pending, (now + delay * h, m, payload))

    def latest(self, k: int, now: float) -> tuple[int, Any] | None:
        """Realtime: ``(m, payload)`` of the newest sample released by wall time ``now``, or None yet."""
        best = self._release(now)
        if best is not None:
            self.stats.used(max(0, k - best[0]))  # a sender ahead of us gives age 0
        return best

    def _release(self, until: float) -> tuple[int, Any] | None:
        """The newest sample of those due by ``until`` and the current one; it becomes current."""
        best = self._current
        pending = self._pending
        while pending and pending[0][0] <= until:  # arrived by now; an older one than best is stale
            _, m, payload = heapq.heappop(pending)
            if best is None or m > best[0]:
                best = (m, payload)
        self._current = best
        return best
