"""Lookahead batches on the wire: what a batch holds, how readers split it, what the grant promises."""

from __future__ import annotations

from agents.wire.state_batch import StateBatch
from swarm.network.impairments import LinkParams, NetworkChange, NetworkSpec
from swarm.proto import swarm_pb2 as pb
from swarm.wire import codec as wire

H = 1e-3


def _batch(first: int, count: int) -> pb.StateSample:
    batch = StateBatch()
    for k in range(first, first + count):
        batch.add(k, [float(k), 1.0, 2.0, 3.0], [float(k), -1.0, 0.5, 0.25])
    return pb.StateSample.FromString(batch.take(sender=2, h=H).SerializeToString())


def test_a_single_state_stays_a_v1_message() -> None:
    msg = _batch(7, 1)
    assert msg.count == 0 and msg.h == 0.0 and wire.state_count(msg) == 1
    assert [(k, list(x), list(z)) for k, x, z in wire.state_rows(msg)] == [
        (7, [7.0, 1.0, 2.0, 3.0], [7.0, -1.0, 0.5, 0.25])
    ]
    assert wire.split_states(msg) == [msg]


def test_a_batch_holds_consecutive_states_row_major() -> None:
    msg = _batch(100, 21)
    assert msg.count == 21 and msg.step == 100 and msg.h == H and len(msg.x) == len(msg.z) == 21 * 4
    rows = list(wire.state_rows(msg))
    assert [k for k, _, _ in rows] == list(range(100, 121))
    assert all(list(x)[0] == k and list(z)[0] == k for k, x, z in rows)
    singles = wire.split_states(msg)
    assert [s.step for s in singles] == list(range(100, 121))
    assert all(s.count == 0 and abs(s.time - s.step * H) < 1e-12 and s.sender == 2 for s in singles)


def test_a_batch_whose_arrays_do_not_divide_into_rows_yields_nothing() -> None:
    msg = _batch(0, 3)
    del msg.z[-1]
    assert list(wire.state_rows(msg)) == []


def test_the_lookahead_is_the_smallest_constant_delay_ever_in_force() -> None:
    net = NetworkSpec(LinkParams(delay=0.02, jitter=0.01), links={(0, 1): LinkParams(delay=0.03)})
    assert net.min_delay_steps(H) == 20  # jitter only adds
    later = NetworkSpec(net.default, net.links, changes=(NetworkChange(500, None, {(2, 3): LinkParams(0.005)}),))
    assert later.min_delay_steps(H) == 5
    assert NetworkSpec(LinkParams(delay=0.02), links={(1, 2): LinkParams()}).min_delay_steps(H) == 0
