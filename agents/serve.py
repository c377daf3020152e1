"""One agent process's life: its node and loop (lockstep or realtime), a stop watchdog, SIGTERM, the exit code."""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections.abc import Callable, Sequence
from types import FrameType

import zenoh

from agents.clocks.lockstep import run_lockstep
from agents.clocks.realtime import run_realtime
from agents.node import AgentNode, Stopped
from agents.robot import AgentFault
from agents.run_watch import OrchestratorWatch, outlive_s, terminate_self
from plant_fmu.errors import PlantError
from swarm.exit_codes import ExitCode
from swarm.proto import swarm_pb2 as pb
from swarm.scenario.model import Clock, Scenario

STOP_GRACE = 2.0  # s the process may take to finish after a stop before the watchdog ends it
LINGER = 0.1  # s to wait after the last publication before closing the session


def _watchdog(node: AgentNode, extra: float) -> None:
    """End the process if it cannot finish within STOP_GRACE (+ ``extra``) of a stop (e.g. blocked
    on a dead peer)."""
    node.stop_requested.wait()
    time.sleep(STOP_GRACE + extra)
    os._exit(ExitCode.OK if node.finished else ExitCode.FAULT)


class Terminated(Exception):
    """SIGTERM: the process is asked to end (``docker stop``, the orchestrator's clean-up)."""


def _on_sigterm(signum: int, frame: FrameType | None) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # once: a second one must not cut the clean-up short
    raise Terminated()


def serve(
    scenario: Scenario,
    agent_id: int,
    run: str,
    session: zenoh.Session,
    clock: Clock,
    zid_of_role: Callable[[str], str] | None = None,
    rt_priority: int = 0,
    start_step: int = 0,
    initial: Sequence[float] | None = None,
    mesh: bool = False,
) -> int:
    """Run one agent until the orchestrator stops it; the process exit code (``start_step``,
    ``initial``: a robot that starts late; ``mesh``: a peer of a full mesh; see :class:`AgentNode`)."""
    node = AgentNode(scenario, agent_id, run, session, clock, zid_of_role, start_step, initial, mesh, rt_priority)
    outlive = outlive_s()
    threading.Thread(target=_watchdog, args=(node, outlive), daemon=True, name="stop-watchdog").start()
    signal.signal(signal.SIGTERM, _on_sigterm)
    orchestrator = OrchestratorWatch(session, run, terminate_self(f"agent {agent_id}", node.stop_requested))
    try:
        if clock == Clock.REALTIME:
            run_realtime(node)
        else:
            run_lockstep(node)
    except Stopped as stop:
        node.flush_telemetry()
        if outlive and orchestrator.seen:  # see OUTLIVE_ENV; SIGTERM cuts the wait short
            with contextlib.suppress(Terminated):
                orchestrator.gone.wait(outlive)
        return ExitCode.ERROR if stop.error else ExitCode.OK
    except Terminated:
        node.stop_requested.set()  # the watchdog ends a process that cannot close in time
        return ExitCode.OK if node.finished else ExitCode.TERMINATED
    except (AgentFault, PlantError) as fault:
        node.flush_telemetry()
        node.status(pb.AgentStatus.ERROR, node.k, message=str(fault))
        node.event("fault", node.k, str(fault), [agent_id])
        return ExitCode.AGENT_FAULT
    finally:
        # Ending already: a SIGTERM now (the orchestrator gone, compose's abort) must not turn
        # this end into a traceback and exit code 1.
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        time.sleep(LINGER)  # let the last samples leave before the session goes
        orchestrator.close()
        node.close()
    return ExitCode.OK
