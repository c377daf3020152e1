"""Memory that samples waiting in a subscriber's Zenoh channel hold, per sample.

A subscriber process declares a channel on one key and does not drain it; a publisher process
(another Zenoh session over loopback TCP, the run's low-latency transport settings) puts N samples
of 100 bytes. The subscriber's RSS before and after, divided by the samples it then finds queued,
is the cost of one waiting sample; the RSS after draining them shows what the allocator keeps.

    python benchmarks/queued_sample_memory.py [--samples N] [--channel fifo|ring] [--capacity C]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import zenoh

KEY = "probe/queued"


def _rss_mb() -> float:
    return int(Path("/proc/self/status").read_text().split("VmRSS:")[1].split()[0]) / 1024


def _config(listen: str | None = None, connect: str | None = None) -> zenoh.Config:
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"peer"')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("transport/shared_memory/enabled", "false")
    cfg.insert_json5("transport/unicast/lowlatency", "true")
    cfg.insert_json5("transport/unicast/qos/enabled", "false")
    if listen:
        cfg.insert_json5("listen/endpoints", json.dumps([listen]))
    if connect:
        cfg.insert_json5("connect/endpoints", json.dumps([connect]))
    return cfg


def publish(endpoint: str, samples: int) -> None:
    with zenoh.open(_config(connect=endpoint)) as session:
        pub = session.declare_publisher(KEY, congestion_control=zenoh.CongestionControl.DROP, express=True)
        time.sleep(1.0)  # the subscription reaches this session
        for i in range(samples):
            pub.put(b"x" * 100)
            if i % 50 == 0:
                time.sleep(0.001)  # let the receiver keep up with the socket (nothing dropped)
        time.sleep(0.5)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--samples", type=int, default=3000)
    p.add_argument("--channel", choices=["fifo", "ring"], default="fifo")
    p.add_argument("--capacity", type=int, default=4096)
    p.add_argument("--port", type=int, default=17601)
    p.add_argument("--publish", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    endpoint = f"tcp/127.0.0.1:{args.port}"
    if args.publish:
        publish(endpoint, args.samples)
        return 0
    channel = zenoh.handlers.FifoChannel if args.channel == "fifo" else zenoh.handlers.RingChannel
    with zenoh.open(_config(listen=endpoint)) as session:
        sub = session.declare_subscriber(KEY, channel(args.capacity))
        time.sleep(0.5)
        before = _rss_mb()
        subprocess.run(
            [sys.executable, __file__, "--publish", "--samples", str(args.samples), "--port", str(args.port)],
            check=True,
        )
        time.sleep(1.0)
        full = _rss_mb()
        queued = 0
        while sub.try_recv() is not None:
            queued += 1
        time.sleep(0.5)
        drained = _rss_mb()
        sub.undeclare()
    per = 1024 * (full - before) / max(queued, 1)
    print(
        f"{args.channel}({args.capacity}): {queued} samples queued: RSS {before:.1f} -> {full:.1f} MB "
        f"(+{full - before:.1f} MB, {per:.1f} KB per sample); after draining {drained:.1f} MB"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
