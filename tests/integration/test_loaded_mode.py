"""``./quickstart test --loaded``: the suite (here one small test file) runs beside one CPU burner per
core, which end with it (issue 16: the suite must pass with both cores busy)."""

from __future__ import annotations

import os
import re
import subprocess

import pytest

from tests.support import REPO


@pytest.mark.slow
def test_the_loaded_mode_runs_the_tests_beside_a_burner_per_core_and_ends_them() -> None:
    res = subprocess.run(
        [str(REPO / "quickstart"), "test", "--loaded", "-p", "no:cacheprovider", "tests/unit/test_rejection_counts.py"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    assert "3 passed" in res.stdout
    found = re.search(r"quickstart: (\d+) CPU burners beside the suite \(pids ([\d ]+)\)", res.stderr)
    assert found is not None, res.stderr
    pids = [int(p) for p in found.group(2).split()]
    assert int(found.group(1)) == len(pids) == os.cpu_count()
    # ended with the suite: no busy loop of this checkout's interpreter is left
    assert not [pid for pid in os.listdir("/proc") if pid.isdigit() and _cmdline(pid) == BURNER]


BURNER = f"{REPO}/.venv/bin/python\0-c\0while True: pass\0"


def _cmdline(pid: str) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read().decode(errors="replace")
    except OSError:
        return ""
