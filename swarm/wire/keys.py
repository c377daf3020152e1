"""Zenoh key expressions of a run, all under ``swarm/<run>/`` so that runs never see each other.

=============================  ===========================  ==========================
key                            message (``swarm.v1``)        publisher
=============================  ===========================  ==========================
``swarm/<run>/state/<id>``      ``StateSample``              agent ``id``, every step
``swarm/<run>/telemetry/<id>``  ``Telemetry``                agent ``id``, in batches
``swarm/<run>/status/<id>``     ``AgentStatus``              agent ``id``
``swarm/<run>/event/<id>``      ``Event``                    agent ``id`` or orchestrator
``swarm/<run>/ctl/grant``       ``Grant``                    orchestrator
``swarm/<run>/ctl/topology``    ``Topology``                 orchestrator
``swarm/<run>/ctl/network``     ``NetworkUpdate``            orchestrator
``swarm/<run>/ctl/stop``        ``Stop``                     orchestrator
``swarm/<run>/ctl/impair``      ``NetworkUpdate`` (request)  anyone (``orchestrator impair``)
``swarm/<run>/ctl/fault``       ``FaultCommand``             orchestrator
``swarm/<run>/ctl/fault-request`` ``FaultCommand`` (request) anyone (``orchestrator fault``)
``swarm/<run>/alive/<id>``      liveliness token             agent ``id``
``swarm/<run>/ping/<id>``       queryable (empty reply)      agent ``id``
=============================  ===========================  ==========================

The run's orchestrator holds the liveliness token ``swarm/<run>/alive/orchestrator``
(:func:`orchestrator_alive`): the roles of a run end when it is gone (:mod:`agents.run_watch`).
"""

from __future__ import annotations

import re

ORCHESTRATOR_ID = 65535
_RUN_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


class KeyExprError(ValueError):
    """A run id or key that does not belong to the swarm's key space."""


def check_run_id(run: str) -> str:
    if not _RUN_ID.match(run):
        raise KeyExprError(f"run id {run!r} must be 1-64 characters of A-Z a-z 0-9 _ -")
    return run


def root(run: str) -> str:
    return f"swarm/{check_run_id(run)}"


def everything(run: str) -> str:
    return f"{root(run)}/**"


def state(run: str, agent: int) -> str:
    return f"{root(run)}/state/{agent}"


def telemetry(run: str, agent: int | str) -> str:
    """The key of agent ``agent``'s telemetry; ``"*"`` for every agent's."""
    return f"{root(run)}/telemetry/{agent}"


def status(run: str, agent: int | str = "*") -> str:
    return f"{root(run)}/status/{agent}"


def event(run: str, agent: int | str = "*") -> str:
    return f"{root(run)}/event/{agent}"


def alive(run: str, agent: int | str = "*") -> str:
    return f"{root(run)}/alive/{agent}"


def orchestrator_alive(run: str) -> str:
    """The orchestrator's liveliness token: the roles of a run end when it is gone."""
    return f"{root(run)}/alive/orchestrator"


def ping(run: str, agent: int | str = "*") -> str:
    """An agent's queryable: a reply proves that the agent has seen what was sent to it before."""
    return f"{root(run)}/ping/{agent}"


def ctl(run: str, what: str = "*") -> str:
    return f"{root(run)}/ctl/{what}"


# The message type carried by each kind of key (the second path element after the run id).
MESSAGE_OF_KIND = {
    "state": "StateSample",
    "telemetry": "Telemetry",
    "status": "AgentStatus",
    "event": "Event",
    "grant": "Grant",
    "topology": "Topology",
    "network": "NetworkUpdate",
    "stop": "Stop",
    "impair": "NetworkUpdate",
    "fault": "FaultCommand",
    "fault-request": "FaultCommand",
}


def message_name(key: str) -> str | None:
    """``swarm.v1`` message name for a key of the swarm's key space, or None if it is foreign."""
    parts = key.split("/")
    if len(parts) != 4 or parts[0] != "swarm":
        return None
    kind = parts[2] if parts[2] != "ctl" else parts[3]
    return MESSAGE_OF_KIND.get(kind)


def agent_of(key: str) -> int | None:
    """The agent id at the end of an agent key, or None."""
    tail = key.rsplit("/", 1)[-1]
    return int(tail) if tail.isdigit() else None
