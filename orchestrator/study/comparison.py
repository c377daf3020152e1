"""The ref. [30] counterpart of a scenario, for the paper's comparison figures (Figs. 8-10).

Section 6 compares the SMCP with the prescribed-time protocol of ref. [30], whose followers are
double integrators ``p' = v + d_p``, ``v' = u + d_v``. The counterpart of a scenario is:

- its own ``pt30`` variant when the table still has one (a scenario file such as paper.toml);
- otherwise (a recorded scenario, whose variants were resolved away) the same scenario with the
  controller ``pt30`` and every WMR follower replaced by a ``double-integrator`` starting at the
  consensus coordinates of its initial state, ``z = [px, py, v cos(phi), v sin(phi)]`` (eq. 31),
  with the same disturbance signals: exactly what paper.toml's ``pt30`` variant spells out.

Everything else (leader, graphs, schedule, impairments, h, duration, seed) is unchanged.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

from swarm.scenario import model as scenario_mod
from swarm.scenario.model import Scenario
from swarm.wmr import z_from_x

KIND = "pt30"


def counterpart_table(table: Mapping[str, Any], source: str = "<scenario>") -> dict[str, Any]:
    """The scenario table of the [30] comparison run (see the module docstring)."""
    if KIND in table.get("variants", {}):
        return scenario_mod.apply_variants(table, [KIND], source)
    out = {k: copy.deepcopy(v) for k, v in table.items() if k not in ("variants", "selected_variants")}
    followers = []
    for f in out.get("followers", []):
        f = dict(f)
        if f.get("plant", "wmr") == "wmr":
            f["plant"] = "double-integrator"
            f["initial"] = list(z_from_x(f["initial"]))
        followers.append(f)
    out["followers"] = followers
    out.setdefault("controller", {})["kind"] = KIND
    run = dict(out.get("run", {}))
    run["name"] = f"{run.get('name', 'scenario')}-{KIND}"
    out["run"] = run
    return out


def counterpart(scenario: Scenario) -> Scenario:
    """The validated [30] counterpart of ``scenario``."""
    return scenario_mod.from_dict(counterpart_table(scenario.raw, scenario.source), scenario.source)
