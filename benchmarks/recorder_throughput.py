"""Recorder throughput: messages/s written to MCAP with zero loss, publishers in other processes.

    python benchmarks/recorder_throughput.py [--messages 200000] [--publishers 2] [--size 200]
        [--rate 0] [--intake fifo|callback|process|all] [--repeat 1] [--no-latency]

The benchmark process hosts a Zenoh router session (as the orchestrator does) with the recorder on
it; ``--publishers`` child processes (clients of the router, ``CongestionControl.BLOCK``) each publish
their share of ``--messages`` StateSamples of about ``--size`` bytes on 4 keys, flat out (or at
``--rate`` messages/s in total). Meanwhile two more clients ping-pong a small Event through the
router every 2 ms, to see what the recorder does to the swarm's latency. Printed per intake:

* ``recorder`` — messages recorded / (last - first receive time in the file), the loss (published -
  recorded; must be 0), the backlog's high-water mark, CPU time per message (``fifo``/``callback``:
  the router process with the recorder in it; ``process``: the recorder process alone, a client of
  the router, ended by a Stop);
* ``publishers`` — their aggregate rate, against the same run with a bare subscriber that only
  counts (``baseline``);
* ``rtt`` — median / p99 round trip of the ping-pong pair during the load.

Publishers stay connected until every sample has arrived: a session closed while its samples are
still queued (the router backed up) loses that tail, which would look like recorder loss.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import zenoh  # noqa: E402

from agents.session import config  # noqa: E402
from orchestrator.launch.router import free_port  # noqa: E402
from orchestrator.record.recorder import Recorder  # noqa: E402
from orchestrator.record.recording import iter_messages, read_metadata  # noqa: E402
from swarm.proto import swarm_pb2 as pb  # noqa: E402
from swarm.wire import keys  # noqa: E402

KEYS_PER_PUBLISHER = 4
PINGS = 1000
PING_GAP_S = 0.002
BLOCK = zenoh.CongestionControl.BLOCK


def child_publish(connect: str, run: str, index: int, count: int, size: int, rate: float) -> None:
    """Wait for a line on stdin, publish ``count`` StateSamples, print the time, wait for a line."""
    pad = max(0, (size - 60) // 8)
    with zenoh.open(config("client", connect=[connect])) as session:
        pubs = [
            session.declare_publisher(keys.state(run, index * KEYS_PER_PUBLISHER + j), congestion_control=BLOCK)
            for j in range(KEYS_PER_PUBLISHER)
        ]
        msg = pb.StateSample(sender=index, x=[0.5] * pad, z=[1.0, 2.0], time=0.0)
        print("ready", flush=True)
        sys.stdin.readline()
        t0 = time.perf_counter()
        for k in range(count):
            msg.step = k
            msg.wall_time = time.time()
            pubs[k % KEYS_PER_PUBLISHER].put(msg.SerializeToString())
            if rate > 0:
                lag = t0 + (k + 1) / rate - time.perf_counter()
                if lag > 0.001:  # sleep in ~1 ms bursts: per-message sleeps cannot pace 25k/s
                    time.sleep(lag)
        elapsed = time.perf_counter() - t0
        print(f"{elapsed:.6f} {len(msg.SerializeToString())}", flush=True)
        sys.stdin.readline()


def child_ping(connect: str, run: str) -> None:
    """Ping ``event/900`` -> pong ``event/901`` PINGS times; print median and p99 RTT (us)."""
    with zenoh.open(config("client", connect=[connect])) as session:
        pub = session.declare_publisher(keys.event(run, 900), congestion_control=BLOCK)
        sub = session.declare_subscriber(keys.event(run, 901), zenoh.handlers.FifoChannel(16))
        print("ready", flush=True)
        sys.stdin.readline()
        rtts = []
        for i in range(PINGS):
            t0 = time.perf_counter()
            pub.put(pb.Event(sender=900, step=i, kind="ping").SerializeToString())
            sub.recv()
            rtts.append(time.perf_counter() - t0)
            time.sleep(PING_GAP_S)
        rtts.sort()
        print(f"{1e6 * statistics.median(rtts):.0f} {1e6 * rtts[int(0.99 * len(rtts))]:.0f}", flush=True)
        sys.stdin.readline()


def child_pong(connect: str, run: str) -> None:
    """Answer every ping on ``event/900`` with a pong on ``event/901`` until stdin closes."""
    with zenoh.open(config("client", connect=[connect])) as session:
        pub = session.declare_publisher(keys.event(run, 901), congestion_control=BLOCK)
        sub = session.declare_subscriber(keys.event(run, 900), zenoh.handlers.FifoChannel(16))
        print("ready", flush=True)
        sys.stdin.readline()
        while True:
            sample = sub.try_recv()
            if sample is None:
                if sys.stdin in _readable():
                    return
                time.sleep(0.0001)
                continue
            pub.put(pb.Event(sender=901, kind="pong").SerializeToString())


def _readable() -> list[object]:
    import select

    return select.select([sys.stdin], [], [], 0)[0]


def _spawn(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, __file__, *args], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)


def _tell(procs: list[subprocess.Popen[str]], line: str) -> None:
    for p in procs:
        assert p.stdin is not None
        p.stdin.write(line + "\n")
        p.stdin.flush()


def _read(p: subprocess.Popen[str]) -> list[str]:
    assert p.stdout is not None
    return p.stdout.readline().split()


def _states_in(path: Path) -> tuple[int, float]:
    """StateSamples in a recording and the span of their receive times (s)."""
    times = [m.log_time_ns for m in iter_messages(path, kinds=("state",), decode=False)]
    return len(times), max(1e-9, (max(times) - min(times)) / 1e9) if times else 1e-9


def run_once(intake: str, opts: argparse.Namespace, workdir: Path) -> dict[str, float]:
    """One measurement; ``intake`` is a Recorder intake or ``baseline`` (a counting subscriber)."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    run = f"bench{os.getpid()}{intake}"
    per = opts.messages // opts.publishers
    total = per * opts.publishers
    out = workdir / f"{intake}.mcap"
    with zenoh.open(config("router", listen=[endpoint])) as router:
        recorder = None
        rec_proc: subprocess.Popen[str] | None = None
        n = [0]
        first_last = [0, 0]
        lock = threading.Lock()
        if intake == "baseline":

            def count(sample: zenoh.Sample) -> None:
                if "/state/" not in str(sample.key_expr):
                    return
                with lock:
                    n[0] += 1
                    t = time.time_ns()
                    if not first_last[0]:
                        first_last[0] = t
                    first_last[1] = t

            sub = router.declare_subscriber(keys.everything(run), count)
        elif intake == "process":
            rec_proc = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "orchestrator",
                    "record",
                    "--run",
                    run,
                    "--connect",
                    endpoint,
                    "--out",
                    str(out),
                ],
                stdout=subprocess.PIPE,
                text=True,
                cwd=Path(__file__).resolve().parent.parent,
            )
            assert "recording" in " ".join(_read(rec_proc))
        else:
            recorder = Recorder(router, run, out, intake=intake)
            recorder.start()
        pubs = [
            _spawn("--child", endpoint, run, str(i), str(per), str(opts.size), str(opts.rate / opts.publishers))
            for i in range(opts.publishers)
        ]
        probes = [_spawn("--pong", endpoint, run), _spawn("--ping", endpoint, run)] if opts.latency else []
        everyone = pubs + probes
        try:
            for p in everyone:
                assert _read(p) == ["ready"]
            time.sleep(0.5)  # routes for every publisher are in place
            cpu0 = time.process_time()
            _tell(probes, "go")
            _tell(pubs, "go")
            results = [_read(p) for p in pubs]
            pub_elapsed = max(float(r[0]) for r in results)
            rtt = [float(x) for x in _read(probes[1])] if probes else [0.0, 0.0]
            deadline = time.monotonic() + 60

            def received() -> int:
                if recorder is None:
                    return n[0]
                return sum(v for k, v in recorder.counts().items() if "/state/" in k)

            if rec_proc is not None:
                # The recorder process ends 0.5 s after a Stop and the last sample.
                stop = pb.Stop(sender=keys.ORCHESTRATOR_ID, reason="benchmark done").SerializeToString()
                router.put(keys.ctl(run, "stop"), stop, congestion_control=BLOCK)
                _pid, _status, usage = os.wait4(rec_proc.pid, 0)
                rec_proc.returncode = 0
                cpu = usage.ru_utime + usage.ru_stime
            else:
                while received() < total and time.monotonic() < deadline:
                    time.sleep(0.05)
                cpu = time.process_time() - cpu0
            _tell(everyone, "exit")
            for p in everyone:
                p.wait(timeout=30)
        finally:
            for p in everyone + ([rec_proc] if rec_proc is not None else []):
                if p.poll() is None:
                    p.kill()
                    p.wait()
        if rec_proc is not None:
            recorded, span_s = _states_in(out)
            backlog = int(read_metadata(out)["recorder_stats"]["max_backlog"])
        elif recorder is not None:
            stats = recorder.stop()
            backlog = stats.max_backlog
            recorded, span_s = _states_in(out)
        else:
            sub.undeclare()
            recorded, backlog = n[0], 0
            span_s = max(1e-9, (first_last[1] - first_last[0]) / 1e9)
    return {
        "recorded": recorded,
        "lost": total - recorded,
        "rate": recorded / span_s,
        "pub_rate": total / pub_elapsed,
        "backlog": backlog,
        "cpu_us": 1e6 * cpu / max(1, recorded),
        "size": int(results[0][1]),
        "file_mb": out.stat().st_size / 1e6 if out.exists() else 0.0,
        "rtt_med": rtt[0],
        "rtt_p99": rtt[1],
    }


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] in ("--child", "--ping", "--pong"):
        mode, args = sys.argv[1], sys.argv[2:]
        if mode == "--child":
            child_publish(args[0], args[1], int(args[2]), int(args[3]), int(args[4]), float(args[5]))
        elif mode == "--ping":
            child_ping(args[0], args[1])
        else:
            child_pong(args[0], args[1])
        return 0
    p = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    p.add_argument("--messages", type=int, default=200_000)
    p.add_argument("--publishers", type=int, default=2)
    p.add_argument("--size", type=int, default=200, help="approximate message size (bytes)")
    p.add_argument(
        "--intake",
        default="all",
        choices=("fifo", "callback", "process", "all"),
        help="fifo/callback: Recorder on the router session; process: `python -m orchestrator record` as a client",
    )
    p.add_argument("--rate", type=float, default=0.0, help="total publish rate (msg/s), 0 = flat out")
    p.add_argument("--repeat", type=int, default=1)
    p.add_argument("--no-latency", dest="latency", action="store_false", help="skip the ping-pong probe")
    opts = p.parse_args()
    intakes = ["baseline"] + (["fifo", "callback", "process"] if opts.intake == "all" else [opts.intake])
    print(
        f"{opts.messages} StateSamples, {opts.publishers} publisher processes x {KEYS_PER_PUBLISHER} keys, "
        f"{'flat out' if opts.rate <= 0 else f'{opts.rate:.0f} msg/s'}, {os.cpu_count()} CPUs"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(opts.repeat):
            base_rate = 0.0
            for intake in intakes:
                r = run_once(intake, opts, Path(tmp))
                if intake == "baseline":
                    base_rate = r["pub_rate"]
                change = f" ({100.0 * (r['pub_rate'] / base_rate - 1.0):+.0f} %)" if intake != "baseline" else ""
                print(
                    f"[{rep}] {intake:8s} {r['size']:.0f} B: recorder {r['rate']:8,.0f} msg/s, lost "
                    f"{r['lost']:.0f}, max backlog {r['backlog']:.0f}, {r['cpu_us']:.1f} us CPU/msg, "
                    f"{r['file_mb']:.1f} MB | publishers {r['pub_rate']:8,.0f} msg/s{change}"
                    + (f" | rtt {r['rtt_med']:.0f}/{r['rtt_p99']:.0f} us" if opts.latency else ""),
                    flush=True,
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())
