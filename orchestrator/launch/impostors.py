"""One session per role: the run's router names any other session that authenticated as a role.

Every process of a run opens its Zenoh session under its role's fixed session id (``zid_of``, salted
by the run's credentials), and Zenoh refuses a second session under an id that is connected
already. So a second holder of agent ``j``'s credential (certificate, key and password) can reach
the router only under *another* id — and its samples could still name agent ``j``'s session in
their source info, which nothing in Zenoh authenticates (issue 16 item 3). The router sees both
facts of every link it accepts (Zenoh's link events: the remote session id, and the identity the
link authenticated with, the role); a link of a run's role whose session is not that role's own
is an impostor, reported at once by :class:`ImpostorWatch` (``up`` reads the router's log line
and stops the run naming the role, exit 3).
"""

from __future__ import annotations

import re
from collections.abc import Callable

import zenoh

IMPOSTOR = "impostor session:"
"""How the router's log line starts when a session authenticated as a role is not that role's own."""


_AGENT = re.compile(r"authenticated as agent-(\d+) ")


def agents_named(line: str) -> list[int]:
    """The agent an impostor line names (none for another role)."""
    m = _AGENT.search(line)
    return [int(m[1])] if m else []


class ImpostorWatch:
    """Calls ``report(line)`` for each link authenticated as a role whose session id is not
    ``own_zid(role)`` (once per such session)."""

    def __init__(self, session: zenoh.Session, own_zid: Callable[[str], str], report: Callable[[str], None]) -> None:
        self.own_zid = own_zid
        self.report = report
        self.seen: set[str] = set()  # impostor session ids reported (one line each)
        # history=False: declared before anyone connects; with history=True, back-to-back sessions of one
        # role (two `orchestrator fault` commands) were refused (realtime live-fault test: 2 of 2 failed,
        # 1 of 1 passed with history=False; not understood further).
        self._listener = session.info.declare_link_events_listener(self._on_link, history=False)

    def _on_link(self, event: zenoh.LinkEvent) -> None:
        if event.kind != zenoh.SampleKind.PUT:
            return
        link = event.link
        role, zid = link.auth_identifier, str(link.zid)
        if not role:
            return  # not authenticated: a run without credentials
        own = self.own_zid(role)
        if zid == own or zid in self.seen:
            return
        self.seen.add(zid)
        self.report(
            f"{IMPOSTOR} a second session authenticated as {role} (session {zid} from {link.dst}; "
            f"{role}'s own is {own})"
        )

    def close(self) -> None:
        self._listener.undeclare()
