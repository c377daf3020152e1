"""The public API end to end: the notebook example, and the CLI's ``--set`` over the same library."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.slow


def _run(*argv: str, cwd: Path = REPO, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, *argv], cwd=cwd, capture_output=True, text=True, timeout=timeout)


def test_the_notebook_example_runs_a_swarm_equal_to_the_reference_and_plots(tmp_path: Path) -> None:
    done = _run("examples/api/notebook.py", str(tmp_path))
    assert done.returncode == 0, done.stdout + done.stderr
    assert "bit-identical with the reference (1000 steps)" in done.stdout
    assert (tmp_path / "errors.png").stat().st_size > 10_000
    assert (tmp_path / "swarm" / "run.mcap").is_file()
    # quiet: the API printed none of up's lines (header, security, the table)
    assert "security: " not in done.stdout and "output in" not in done.stdout
    script = (REPO / "examples/api/notebook.py").read_text()
    assert "import subprocess" not in script and "import argparse" not in script


def test_up_takes_settings_and_refuses_a_bad_key_in_one_line(tmp_path: Path) -> None:
    bad = _run("-m", "orchestrator", "up", "--set", "controller.alfa=3", "--out", str(tmp_path / "bad"))
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1, bad.stderr
    assert bad.stderr.startswith("error: --set controller.alfa=3: ")
    assert not (tmp_path / "bad").exists()
    out = tmp_path / "set"
    flags = ["--set", "controller.alpha=3", "--set", "run.on_agent_loss=continue", "--duration", "0.2"]
    done = _run("-m", "orchestrator", "up", *flags, "--out", str(out), "--no-figures")
    assert done.returncode == 0, done.stdout + done.stderr
    resolved = tomllib.loads((out / "scenario.toml").read_text())  # what the agents ran
    assert resolved["controller"]["alpha"] == 3 and resolved["run"]["on_agent_loss"] == "continue"
