"""Scenarios for any number of followers on a generated topology (``--agents N --topology T``).

The paper's scenario is the template: the same leader, controller, step and duration. Follower
``i`` starts on the paper's starting line ``py = 2.5``, spaced 0.1 m apart around ``px = 5``, with
the paper's initial speeds and headings and its disturbances ``d1..d3`` taken in turn. The graph
set is one of :data:`swarm.network.graphs.GENERATED_TOPOLOGIES`, switched every 0.8 s in order.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

from swarm.network.graphs import GENERATED_TOPOLOGIES


def generated(
    template: Mapping[str, Any], kind: str, n_followers: int, seed: int, period: float = 0.8
) -> dict[str, Any]:
    """A scenario table like ``template`` with ``n_followers`` followers on topology ``kind``."""
    if kind not in GENERATED_TOPOLOGIES:
        raise ValueError(f"unknown topology {kind!r}; known: paper, {', '.join(GENERATED_TOPOLOGIES)}")
    if n_followers < 1:
        raise ValueError(f"--agents must be at least 1 follower, got {n_followers}")
    data = copy.deepcopy(dict(template))
    data.pop("variants", None)
    data.pop("selected_variants", None)
    base = list(template["followers"])
    followers = []
    for n in range(n_followers):
        f = copy.deepcopy(dict(base[n % len(base)]))
        initial = list(f["initial"])
        initial[0] = 5.0 + 0.1 * ((n_followers - 1) / 2 - n)
        initial[1] = 2.5
        f["initial"] = initial
        f.pop("offset", None)
        followers.append(f)
    data["followers"] = followers
    data["graphs"] = {"generate": kind, "seed": seed}
    data.pop("schedule", None)
    data["schedule"] = {"period": period}
    run = dict(data.get("run", {}))
    run["name"] = f"{kind}-{n_followers}"
    data["run"] = run
    return data
