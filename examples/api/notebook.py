"""The swarm from Python, as in a notebook: load, override, run, compare, open the recording, plot.

    python examples/api/notebook.py [OUT_DIR]

No subprocess, no argparse: one import. The swarm run is real (a Zenoh router, a recorder and one
process per robot, started by :func:`orchestrator.run`); the reference runs in this process.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt

import orchestrator as sw

out = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/notebook")

# The paper's scenario, two values changed: the SMCP gain alpha and a shorter run.
sc = sw.load("paper", set={"controller.alpha": 3}, duration=1.0)
print(f"{sc.name}: {len(sc.agents)} agents, {sc.n_steps} steps, alpha = {sc.raw['controller']['alpha']}")

res = sw.run(sc, out=out / "swarm", quiet=True)  # the real swarm, lockstep
ref = sw.reference(sc)  # the same loop in one process
assert res.ok, res.reason
assert res.trajectory.equals(ref.trajectory), "the swarm and the reference differ"
print(f"swarm run {res.run_id}: bit-identical with the reference ({res.trajectory.n_steps} steps)")

rec = sw.open_recording(res.record)  # what crossed the wire, read back from the MCAP file
assert rec.trajectory.equals(res.trajectory)
kinds = sorted({e.kind for e in rec.events})
print(f"recording {rec.path.name}: {len(rec.events)} events ({', '.join(kinds)})")

traj = rec.trajectory
t = traj.t
fig, ax = plt.subplots(figsize=(6, 3.5))
for i in traj.followers:
    ax.plot(t, abs(traj.errors(i)[:, 0]), label=f"follower {i}")
ax.set(xlabel="t [s]", ylabel="|e_x| [m]", title="position error along x (alpha = 3)", yscale="log")
ax.legend()
fig.tight_layout()
figure = out / "errors.png"
fig.savefig(figure, dpi=100)
print(f"figure: {figure}")
