"""A flooding Zenoh client for the robustness tests: many puts on one agent's state key.

    python tests/support/flood.py RUN ENDPOINT CREDENTIALS_DIR ROLE AGENT COUNT [RATE]

Connects with ROLE's credential (e.g. ``agent-2``, a second process next to the real agent 2; a
CREDENTIALS_DIR of ``-`` for none, a run started with ``--insecure``),
declares a publisher on ``state/<AGENT>`` (congestion control BLOCK, as the agents' own) and, from
the first ``state/1`` sample it sees (the run is stepping), puts COUNT well-formed state samples of
agent AGENT there: as fast as it can (a burst) or, with RATE, at about RATE puts per second (a
sustained flood). It prints ``connected`` once subscribed, ``flooding`` at the first put and
``sent N`` when it ends (it gives up if the run does not step within 120 s).
"""

from __future__ import annotations

import sys
import threading
import time

import zenoh

from agents import session as session_mod
from swarm.proto import swarm_pb2 as pb
from swarm.security.credentials import Credential
from swarm.wire import keys

STEPPING_TIMEOUT = 120.0  # s to wait for the run to step before giving up


def main() -> int:
    run, endpoint, folder, role = sys.argv[1:5]
    agent, count = int(sys.argv[5]), int(sys.argv[6])
    rate = float(sys.argv[7]) if len(sys.argv) > 7 else 0.0
    cred = Credential.load(folder, role) if folder != "-" else None
    cfg = session_mod.config("client", connect=[endpoint], credential=cred)
    stepping = threading.Event()
    with zenoh.open(cfg) as s:
        s.declare_subscriber(keys.state(run, 1), lambda _sample: stepping.set())
        pub = s.declare_publisher(keys.state(run, agent), congestion_control=zenoh.CongestionControl.BLOCK)
        print("connected", flush=True)
        if not stepping.wait(STEPPING_TIMEOUT):
            print(f"no state/1 sample within {STEPPING_TIMEOUT:g} s", flush=True)
            return 1
        print("flooding", flush=True)
        start = time.monotonic()
        for i in range(count):
            pub.put(pb.StateSample(sender=agent, step=i, time=0.0, z=[0.0] * 4).SerializeToString())
            if rate and i % 100 == 99:
                ahead = start + (i + 1) / rate - time.monotonic()
                if ahead > 0:
                    time.sleep(ahead)
        print(f"sent {count} in {time.monotonic() - start:.2f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
