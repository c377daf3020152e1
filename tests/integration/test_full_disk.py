"""A full disk leaves no half-written output (issue 16: a 0-byte trajectories.csv): every output is
written whole or not at all, and the error names the file. The "disk" fills at a file-size limit
(RLIMIT_FSIZE) in a child process of its own."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from tests.support import REPO

CHILD = """
import json, resource, signal, sys
from pathlib import Path
from swarm.analysis.trajectory import Trajectory

signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG instead
out = Path(sys.argv[1])
tr = Trajectory.allocate(1e-3, 2000, range(2), {0: "wmr", 1: "wmr"}, {0: [0, 0], 1: [1, 1]}, {0: 4, 1: 4}, 4, 2)
resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))
try:
    tr.to_csv(out / "trajectories.csv")
except OSError as exc:
    print(json.dumps({"filename": exc.filename, "strerror": exc.strerror}))
"""


def test_a_full_disk_leaves_no_half_written_trajectories_csv(tmp_path: Path) -> None:
    old = tmp_path / "trajectories.csv"
    old.write_text("the previous run's table\n")
    res = subprocess.run(
        [sys.executable, "-c", CHILD, str(tmp_path)], cwd=REPO, capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, res.stderr
    error = json.loads(res.stdout)
    assert error == {"filename": str(old), "strerror": "File too large"}
    assert old.read_text() == "the previous run's table\n"  # untouched, not cut
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trajectories.csv"]  # no temporary file left
