"""An impostor for the security tests: a second holder of agent 2's credential passing as agent 2.

    python tests/support/impostor.py RUN ENDPOINT CREDENTIALS_DIR SECONDS

The recipe of issue 16 item 3: it computes agent 2's session id from the credential folder's salt,
takes an entity id under that session id from a session of its own that connects nowhere, and
connects to the run with agent 2's credential (under another session id: Zenoh refuses a second
session under agent 2's own). For every state sample of agent 2 it sees it puts a forged one of
the next step (z = +-1000) whose source info names agent 2's session. It prints ``connected``
once its session is open and ``forged N`` when it ends (after SECONDS, or when the run is gone).
"""

from __future__ import annotations

import sys
import time

import zenoh

from agents import session as session_mod
from swarm.proto import swarm_pb2 as pb
from swarm.security.credentials import Credential
from swarm.wire import codec as wire
from swarm.wire import keys


def main() -> int:
    run, endpoint, folder, seconds = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
    cred = Credential.load(folder, "agent-2")
    # A session under agent 2's id that connects nowhere lends its entity id to the forgeries.
    alone = session_mod.config("peer", zid=cred.zid("agent-2", run), gossip=False)
    alone.insert_json5("listen/endpoints", "[]")
    forged = 0
    with (
        zenoh.open(alone) as lender,
        zenoh.open(session_mod.config("client", connect=[endpoint], credential=cred)) as s,
    ):
        source = lender.declare_publisher(keys.state(run, 2)).id
        pub = s.declare_publisher(keys.state(run, 2), congestion_control=zenoh.CongestionControl.BLOCK)
        print("connected", flush=True)

        def forge(sample: zenoh.Sample) -> None:
            nonlocal forged
            real = pb.StateSample()
            real.ParseFromString(sample.payload.to_bytes())
            if real.z and abs(real.z[0]) == 1000.0:
                return  # one of ours, delivered back to us
            step = real.step + wire.state_count(real)
            fake = pb.StateSample(sender=2, step=step, time=real.time, x=real.x[:4], z=[1000.0, -1000.0] * 2)
            pub.put(fake.SerializeToString(), source_info=zenoh.SourceInfo(source, step))
            forged += 1

        s.declare_subscriber(keys.state(run, 2), forge)
        end = time.monotonic() + seconds
        while time.monotonic() < end and s.info.routers_zid():  # until the run's router is gone
            time.sleep(0.05)
    print(f"forged {forged}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
