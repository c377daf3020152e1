"""Who may do what on a run's network: the roles and Zenoh's ``access_control`` rules for them.

Every process of a run has a role, and each role authenticates with its own per-run credential
(user name = certificate common name = the role). The rules below are Zenoh 1.x ``access_control``
configuration with ``default_permission: "deny"``: anything not listed is dropped by the router (and,
in a mesh of peers, by every peer on its own ingress).

====================  =========================================================================
role                  may
====================  =========================================================================
``agent-<i>``         put its own ``state/<i>``, ``telemetry/<i>``, ``status/<i>``, ``event/<i>``;
                      hold the token ``alive/<i>``; answer ``ping/<i>``; query ``ping/*`` and
                      ``alive/*``; subscribe to ``state/*`` and ``ctl/**``
``orchestrator``      put ``ctl/grant``, ``ctl/topology``, ``ctl/network``, ``ctl/stop``,
                      ``ctl/fault`` and ``event/orchestrator``; subscribe to ``status/*``,
                      ``telemetry/*``, ``ctl/impair``, ``ctl/fault-request`` and the liveliness of
                      ``alive/*``; hold ``alive/orchestrator``
``operator``          put ``ctl/impair`` and ``ctl/fault-request`` only (``python -m orchestrator
                      impair`` / ``fault``); the orchestrator validates the request and announces
                      it on ``ctl/network`` / ``ctl/fault``
``recorder``,         subscribe to ``swarm/<run>/**``; put nothing
``live-view``
====================  =========================================================================

Agents, the recorder and the live view may also watch ``alive/orchestrator`` (they end when the
orchestrator is gone, ``agents.run_watch``).

Declarations (subscribers, queryables, liveliness tokens) may flow *out* to every role: in a mesh a
peer only sends to peers whose subscriptions it has seen, and a publisher's matching status needs
them. Who subscribes to what is not a secret of a run.
"""

from __future__ import annotations

from typing import Any

from swarm.wire import keys

ORCHESTRATOR = "orchestrator"
OPERATOR = "operator"
RECORDER = "recorder"
LIVE_VIEW = "live-view"
ROUTER = "router"
CONTROL_KINDS = ("grant", "topology", "network", "stop", "fault")
REQUEST_KINDS = ("impair", "fault-request")  # what the operator may ask the orchestrator


def agent_role(agent: int) -> str:
    return f"agent-{agent}"


def roles(n_agents: int) -> list[str]:
    """Every role of a run of ``n_agents`` agents that connects to the network (the router listens)."""
    return [ORCHESTRATOR, OPERATOR, RECORDER, LIVE_VIEW, *(agent_role(i) for i in range(n_agents))]


def _rule(rid: str, messages: list[str], flow: str, key_exprs: list[str]) -> dict[str, Any]:
    return {"id": rid, "messages": messages, "flows": [flow], "permission": "allow", "key_exprs": key_exprs}


def _agent_rules(run: str, i: int) -> list[dict[str, Any]]:
    own = [keys.state(run, i), keys.telemetry(run, i), keys.status(run, i), keys.event(run, i)]
    r = agent_role(i)
    return [
        _rule(f"{r}-put", ["put"], "ingress", own),
        _rule(f"{r}-token", ["liveliness_token"], "ingress", [keys.alive(run, i)]),
        _rule(f"{r}-ping-answer", ["declare_queryable", "reply"], "ingress", [keys.ping(run, i)]),
        _rule(f"{r}-ping-asked", ["query"], "egress", [keys.ping(run, i)]),
    ]


def _shared_rules(run: str) -> list[dict[str, Any]]:
    everything = keys.everything(run)
    state_all, ctl_all = keys.state(run, "*"), keys.ctl(run, "**")  # type: ignore[arg-type]
    requests = [keys.ctl(run, k) for k in REQUEST_KINDS]
    return [
        # every role: declarations may flow out (see the module's documentation)
        _rule(
            "declarations-out",
            ["declare_subscriber", "declare_queryable", "liveliness_token", "declare_liveliness_subscriber"],
            "egress",
            [everything],
        ),
        # agents: what every agent may read and ask
        _rule("agent-subscribe", ["declare_subscriber"], "ingress", [state_all, ctl_all]),
        _rule("agent-receive", ["put"], "egress", [state_all, ctl_all]),
        _rule("agent-ask", ["query"], "ingress", [keys.ping(run)]),
        _rule("agent-answers", ["reply"], "egress", [keys.ping(run)]),
        _rule("agent-peers", ["liveliness_query"], "ingress", [keys.alive(run)]),
        # the orchestrator
        _rule(
            "orchestrator-put",
            ["put"],
            "ingress",
            [*(keys.ctl(run, k) for k in CONTROL_KINDS), keys.event(run, ORCHESTRATOR)],
        ),
        _rule(
            "orchestrator-subscribe",
            ["declare_subscriber"],
            "ingress",
            [keys.status(run), keys.telemetry(run, "*"), *requests],
        ),
        _rule("orchestrator-receive", ["put"], "egress", [keys.status(run), keys.telemetry(run, "*"), *requests]),
        _rule(
            "orchestrator-liveliness",
            ["declare_liveliness_subscriber", "liveliness_query"],
            "ingress",
            [keys.alive(run)],
        ),
        _rule("orchestrator-token", ["liveliness_token"], "ingress", [keys.orchestrator_alive(run)]),
        # the roles that end when the orchestrator is gone watch its token (agents.run_watch)
        _rule(
            "watch-orchestrator",
            ["declare_liveliness_subscriber", "liveliness_query"],
            "ingress",
            [keys.orchestrator_alive(run)],
        ),
        # the operator's live requests (impairments, faults)
        _rule("operator-put", ["put"], "ingress", requests),
        # observers: the recorder and the live view read everything
        _rule("observe-subscribe", ["declare_subscriber"], "ingress", [everything]),
        _rule("observe-receive", ["put"], "egress", [everything]),
    ]


_SHARED_POLICY = {
    ORCHESTRATOR: [
        "orchestrator-put",
        "orchestrator-subscribe",
        "orchestrator-receive",
        "orchestrator-liveliness",
        "orchestrator-token",
    ],
    OPERATOR: ["operator-put"],
    RECORDER: ["observe-subscribe", "observe-receive", "watch-orchestrator"],
    LIVE_VIEW: ["observe-subscribe", "observe-receive", "watch-orchestrator"],
}
_AGENT_POLICY = ["agent-subscribe", "agent-receive", "agent-ask", "agent-answers", "agent-peers", "watch-orchestrator"]


def access_control(run: str, n_agents: int, usernames: bool = True, certificates: bool = True) -> dict[str, Any]:
    """The ``access_control`` section for a run: default deny, one subject and policy per role.

    A subject matches a session whose user name (``usernames``, user/password authentication) and
    certificate common name (``certificates``, mutual TLS) are both the role's name.
    """
    if not (usernames or certificates):
        raise ValueError("access control needs user names, certificates or both to tell the roles apart")
    keys.check_run_id(run)
    rules = _shared_rules(run)
    policies: list[dict[str, Any]] = []
    for role in roles(n_agents):
        if role.startswith("agent-"):
            own = _agent_rules(run, int(role.removeprefix("agent-")))
            rules.extend(own)
            allowed = [*_AGENT_POLICY, *(r["id"] for r in own)]
        else:
            allowed = _SHARED_POLICY[role]
        policies.append({"id": f"{role}-policy", "rules": ["declarations-out", *allowed], "subjects": [role]})
    subjects = []
    for role in roles(n_agents):
        subject: dict[str, Any] = {"id": role}
        if usernames:
            subject["usernames"] = [role]
        if certificates:
            subject["cert_common_names"] = [role]
        subjects.append(subject)
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}


def publisher_role(run: str, key: str) -> str | None:
    """The role whose session alone publishes ``key`` and stamps its source info (state and control
    keys: the ones agents check), or None for any other key."""
    prefix = keys.root(run) + "/"
    if not key.startswith(prefix):
        return None
    kind, _, what = key[len(prefix) :].partition("/")
    if kind == "state" and what.isdigit():
        return agent_role(int(what))
    if kind == "ctl" and what in CONTROL_KINDS:
        return ORCHESTRATOR
    return None
