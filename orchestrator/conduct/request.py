"""Sending a live request to a running swarm's orchestrator (``impair``, ``fault``): the operator
role's session on the run's network, one sample on ``swarm/<run>/ctl/<what>``, checked to reach an
orchestrator that listens. The orchestrator validates the request, applies it at the next window
boundary and announces what it applied."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import zenoh

from agents import session as session_mod
from swarm.exit_codes import ExitCode
from swarm.security import acl
from swarm.wire import keys


@dataclass(frozen=True)
class RunTarget:
    """A running swarm: its run id, its router's endpoint and the credentials folder to reach it with."""

    run: str
    connect: str
    credentials: str | None = None


class RequestError(Exception):
    """A live request that could not be sent: the reason, and the exit code it means."""

    def __init__(self, message: str, code: ExitCode) -> None:
        super().__init__(message)
        self.code = code


def open_session(args: RunTarget) -> zenoh.Session:
    """The operator role's session on run ``args.run`` (open it ahead to send at a moment of your
    choosing: opening costs a process start's worth of time on a loaded machine)."""
    try:
        keys.check_run_id(args.run)
        cfg, _ = session_mod.for_role(acl.OPERATOR, args.run, args.credentials, connect=[args.connect])
    except ValueError as exc:  # CredentialError and KeyExprError are ValueErrors
        raise RequestError(str(exc), ExitCode.BAD_INPUT) from exc
    try:
        return zenoh.open(cfg)
    except zenoh.ZError as exc:
        raise RequestError(
            f"cannot reach the run's network at {args.connect} (with the run's --credentials?): {exc}", ExitCode.FAULT
        ) from exc


def put(session: zenoh.Session, args: RunTarget, what: str, payload: bytes) -> None:
    """Put ``payload`` on ``ctl/<what>`` once an orchestrator of the run listens (within 5 s)."""
    pub = session.declare_publisher(keys.ctl(args.run, what), congestion_control=zenoh.CongestionControl.BLOCK)
    try:
        deadline = time.monotonic() + 5.0
        while not pub.matching_status.matching:  # type: ignore[attr-defined]  # zenoh stub: bool, is MatchingStatus
            if time.monotonic() > deadline:
                raise RequestError(f"no orchestrator of run {args.run} is listening at {args.connect}", ExitCode.FAULT)
            time.sleep(0.01)
        pub.put(payload)
        time.sleep(0.2)  # let the sample leave before the session closes
    finally:
        pub.undeclare()


def send(args: RunTarget, what: str, payload: bytes) -> int:
    """Put ``payload`` on ``ctl/<what>`` of run ``args.run``; the exit code (0 sent, 2 bad
    credentials, 3 no orchestrator of the run reachable), with the reason on stderr."""
    try:
        with open_session(args) as session:
            put(session, args, what, payload)
    except RequestError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.code
    return ExitCode.OK
