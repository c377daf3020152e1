"""The quick start's install progress: a line per phase of pip's install, not pip's whole log (issue 18)."""

from __future__ import annotations

import subprocess

from tests.support import REPO

PIP_LOG = [
    "Obtaining file:///somewhere/swarm",
    "  Installing build dependencies: started",
    "  Installing build dependencies: finished with status 'done'",
    *(f"Collecting package-{i}>=1.0 (from swarm-emulator==0.1.0)" for i in range(300)),
    *(f"Requirement already satisfied: present-{i} in ./.venv/lib" for i in range(200)),
    "Installing collected packages: package-0, package-1",
    "Successfully installed package-0-1.0 package-1-1.0",
]


def _progress(lines: list[str]) -> list[str]:
    """Run the quickstart's own ``install_progress`` (taken from the script) on pip's lines."""
    script = (REPO / "quickstart").read_text()
    start = script.index("install_progress() {")
    function = script[start : script.index("\n}\n", start) + 3]
    done = subprocess.run(
        ["bash", "-c", function + "install_progress"],
        input="\n".join(lines) + "\n",
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0 and done.stdout == "", done
    return done.stderr.splitlines()


def test_pip_install_shows_its_phases_in_a_few_lines() -> None:
    shown = _progress(PIP_LOG)
    assert shown[0] == "quickstart: preparing the project's build"
    assert shown[-2:] == ["quickstart: 500 packages resolved; installing the missing ones", "quickstart: installed"]
    # between them at most one line per 5 s of resolving (none here: it all came at once), never one a package
    assert all(line.startswith("quickstart: ") and "packages resolved (now " in line for line in shown[1:-2])
    assert len(shown) < 10
