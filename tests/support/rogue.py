"""A rogue Zenoh client for the security tests: garbage and forged messages on a run's keys.

    python tests/support/rogue.py RUN ENDPOINT SECONDS [CREDENTIALS_DIR ROLE]

It copies every state sample of agent 2 it sees into a forged one of the next step (z = +-1000,
the attack of issue 9), and keeps sending forged Stop/Grant/Topology messages (sender = the
orchestrator's id), ten random bytes on ctl/stop and ctl/grant, and forged states of agent 3.
With a credentials folder it connects with ROLE's credential (e.g. agent-2's, as a second process
next to the real agent 2, under its own session id); it prints ``connected`` once its session is
open and ``sent N`` when it ends.
"""

from __future__ import annotations

import os
import sys
import time

import zenoh

from agents import session as session_mod
from swarm.proto import swarm_pb2 as pb
from swarm.security.credentials import Credential
from swarm.wire import keys


def main() -> int:
    run, endpoint, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3])
    cred = Credential.load(sys.argv[4], sys.argv[5]) if len(sys.argv) > 5 else None
    orch = keys.ORCHESTRATOR_ID
    cfg = session_mod.config("client", connect=[endpoint], credential=cred)
    sent = 0
    with zenoh.open(cfg) as s:
        print("connected", flush=True)
        block = zenoh.CongestionControl.BLOCK

        def forge(sample: zenoh.Sample) -> None:
            if sample.source_info is None:
                return  # one of ours, delivered back to us
            real = pb.StateSample()
            real.ParseFromString(sample.payload.to_bytes())
            fake = pb.StateSample(
                sender=2,
                step=real.step + 1,
                time=real.time,
                x=real.x,
                z=[1000.0 if i % 2 else -1000.0 for i in range(len(real.z))],
            )
            s.put(keys.state(run, 2), fake.SerializeToString(), congestion_control=block)

        s.declare_subscriber(keys.state(run, 2), forge)
        forged = {
            keys.ctl(run, "stop"): pb.Stop(sender=orch, reason="forged stop", error=False),
            keys.ctl(run, "grant"): pb.Grant(sender=orch, until_step=10**9),
            keys.ctl(run, "topology"): pb.Topology(
                sender=orch, epoch=99, step=1, hold_step=0, edges=[pb.Edge(dst=i, src=0, weight=1.0) for i in (1, 2, 3)]
            ),
            keys.state(run, 3): pb.StateSample(sender=3, step=1, z=[1000.0] * 4),
        }
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            for key, msg in forged.items():
                s.put(key, msg.SerializeToString(), congestion_control=block)
            for what in ("stop", "grant"):
                s.put(keys.ctl(run, what), os.urandom(10), congestion_control=block)
            sent += 6
            time.sleep(0.02)
    print(f"sent {sent}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
