"""Link models: seeded, reproducible, and the same whether a change is known early or applied late."""

from __future__ import annotations

import numpy as np

from swarm.network.impairments import Burst, LinkBuffer, LinkModel, LinkParams, NetworkChange, NetworkSpec

H = 1e-3


def fates(model: LinkModel, n: int) -> list[tuple[bool, int]]:
    return [model.fate(m) for m in range(n)]


def test_bernoulli_loss_rate_and_seed_reproducibility() -> None:
    net = NetworkSpec(LinkParams(loss=0.1))
    a, b = LinkModel(1, 2, net, H, seed=4), LinkModel(1, 2, net, H, seed=4)
    fa = fates(a, 20000)
    assert fa == fates(b, 20000)
    lost = sum(not d for d, _ in fa) / len(fa)
    assert 0.09 < lost < 0.11
    assert fa != fates(LinkModel(1, 2, net, H, seed=5), 20000)
    assert fa != fates(LinkModel(2, 1, net, H, seed=4), 20000)  # per directed link


def test_delay_and_jitter_in_steps() -> None:
    model = LinkModel(0, 1, NetworkSpec(LinkParams(delay=0.02, jitter=0.005)), H, seed=1)
    delays = np.array([d for _, d in fates(model, 5000)])
    assert delays.min() == 20 and delays.max() == 25 and set(np.unique(delays)) == set(range(20, 26))


def test_gilbert_elliott_is_bursty() -> None:
    model = LinkModel(0, 1, NetworkSpec(LinkParams(burst=Burst(p_gb=0.01, p_bg=0.2))), H, seed=2)
    lost = np.array([not d for d, _ in fates(model, 50000)])
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, lost.astype(int), 0])))[::2]
    assert 0.03 < lost.mean() < 0.07  # stationary share of the bad state: 0.01 / 0.21
    assert runs.mean() > 3  # mean burst about 1 / p_bg = 5 samples


def test_change_applied_late_equals_change_known_from_the_start() -> None:
    later = LinkParams(delay=0.01, loss=0.3, burst=None)
    known = NetworkSpec(LinkParams(), changes=(NetworkChange(3000, later),))
    early = LinkModel(0, 1, known, H, seed=9)
    late = LinkModel(0, 1, NetworkSpec(LinkParams()), H, seed=9)
    head = fates(late, 3000)
    late.apply(3000, later)
    assert head + [late.fate(m) for m in range(3000, 6000)] == fates(early, 6000)


def test_buffer_uses_newest_arrived_sample_and_keeps_the_first() -> None:
    buf = LinkBuffer(LinkModel(0, 1, NetworkSpec(LinkParams(delay=0.003)), H, seed=0), start=10)
    for m in range(10, 20):
        buf.push(m, f"z{m}")
        got = buf.select(m)
        assert got == ((m - 3, f"z{m - 3}") if m >= 13 else (10, "z10"))


def test_wall_clock_release_delays_every_sample_and_holds_the_newest() -> None:
    """Realtime: a sample is released d(m) h seconds after it arrives (the link's first one too), the
    newest released one is held, and a sender ahead of the receiver counts as age 0."""
    buf = LinkBuffer(LinkModel(0, 1, NetworkSpec(LinkParams(delay=0.003)), H, seed=0), start=10)
    buf.arrive(10, "z10", now=1.0, h=H)
    assert buf.latest(10, now=1.002) is None  # not released yet
    buf.arrive(11, "z11", now=1.001, h=H)
    assert buf.latest(13, now=1.0031) == (10, "z10")
    assert buf.latest(14, now=1.0045) == (11, "z11")
    assert buf.latest(9, now=1.005) == (11, "z11")
    stats = buf.stats
    assert (stats.received, stats.lost, stats.steps, stats.age_sum, stats.age_max) == (2, 0, 3, 6, 3)
