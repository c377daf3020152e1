"""Publisher process for tests/integration/test_recorder.py: a fake swarm publishing under swarm/<run>/**.

Run as ``python tests/support/recorder_pub.py --connect EP --run R [...]``. Publishes, per agent, ``--states``
StateSamples (step k, wall_time set) and ``--telemetry`` Telemetry batches, then ``--garbage``
undecodable payloads on ``state/<agent0>`` and ``--foreign`` samples on ``swarm/<run>/foreign/x``,
all with CongestionControl.BLOCK, optionally a Stop on ctl/stop, then prints ``published N``.
With ``--forever`` it keeps publishing states at ``--rate`` steps per second until killed; with
``--hold`` it stays connected after publishing until its stdin closes.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import zenoh  # noqa: E402

from agents.session import config  # noqa: E402
from swarm.proto import swarm_pb2 as pb  # noqa: E402
from swarm.wire import keys  # noqa: E402

GARBAGE = b"\xff\xff\xff\xff"  # an invalid tag/varint: never parses as any message


def state(agent: int, step: int) -> bytes:
    return pb.StateSample(
        sender=agent,
        step=step,
        time=step * 0.01,
        x=[1.0 * step, 2.0, 0.5, 0.1 * agent],
        z=[float(agent), float(step)],
        wall_time=time.time(),
    ).SerializeToString()


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--connect", required=True)
    p.add_argument("--run", required=True)
    p.add_argument("--agents", type=int, default=2)
    p.add_argument("--states", type=int, default=100)
    p.add_argument("--telemetry", type=int, default=0)
    p.add_argument("--garbage", type=int, default=0)
    p.add_argument("--foreign", type=int, default=0)
    p.add_argument("--stop", action="store_true")
    p.add_argument("--forever", action="store_true")
    p.add_argument("--rate", type=float, default=2000.0)
    p.add_argument("--delay", type=float, default=0.3, help="wait before publishing (s)")
    p.add_argument("--hold", action="store_true", help="stay connected until stdin closes")
    a = p.parse_args()
    block = zenoh.CongestionControl.BLOCK
    with zenoh.open(config("client", connect=[a.connect])) as session:
        states = [session.declare_publisher(keys.state(a.run, i), congestion_control=block) for i in range(a.agents)]
        tele = [session.declare_publisher(keys.telemetry(a.run, i), congestion_control=block) for i in range(a.agents)]
        time.sleep(a.delay)  # the subscriber's declaration reaches the router's routing table first
        n = 0
        if a.forever:
            print("publishing", flush=True)
            step = 0
            t0 = time.monotonic()
            while True:
                for i, pub in enumerate(states):
                    pub.put(state(i, step))
                step += 1
                lag = t0 + step / a.rate - time.monotonic()
                if lag > 0:
                    time.sleep(lag)
        for k in range(a.states):
            for i, pub in enumerate(states):
                pub.put(state(i, k))
                n += 1
        for b in range(a.telemetry):
            for i, pub in enumerate(tele):
                msg = pb.Telemetry(sender=i, first_step=10 * b, count=10, m=2, u=[0.1] * 20, s=[0.2] * 20)
                pub.put(msg.SerializeToString())
                n += 1
        for _ in range(a.garbage):
            states[0].put(GARBAGE)
            n += 1
        for _ in range(a.foreign):
            session.put(f"{keys.root(a.run)}/foreign/x", b"not a swarm message", congestion_control=block)
            n += 1
        if a.stop:
            stop = pb.Stop(sender=keys.ORCHESTRATOR_ID, step=a.states, reason="done")
            session.put(keys.ctl(a.run, "stop"), stop.SerializeToString(), congestion_control=block)
            n += 1
        print(f"published {n}", flush=True)
        if a.hold:
            sys.stdin.readline()  # a session closed with samples still queued loses them
        else:
            time.sleep(0.3)
    return 0


if __name__ == "__main__":
    sys.exit(main())
