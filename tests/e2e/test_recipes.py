"""Every recipe's commands, run as the documentation gives them (so the docs cannot rot).

A recipe block is a fenced block of a page under ``docs/`` whose info string is
``sh title="Run it"`` (rendered by MkDocs-Material as a code block titled "Run it"); ``title="Run it
(Docker)"`` marks one that needs a Docker engine (skipped, with the reason, where there is none). The
blocks of one page run in order, as one ``bash -euo pipefail`` script, in a fresh folder holding a copy
of ``scenarios/`` and ``examples/`` (what the commands name), with this interpreter's ``python`` first on
``PATH``. So that a recipe costs seconds, not its full length, every ``python -m orchestrator``
command that runs a scenario (:data:`SHORTENED`) gets ``--duration`` appended (the last flag wins):
:data:`QUICK_DURATION` seconds, or what an HTML comment on the line before the block says
(``<!-- recipe-test: duration=2 -->``; ``duration=off`` keeps the page's own). Nothing else changes:
a command that fails, or exits non-zero, fails the test with the script and its output.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
FENCE = re.compile(r'^```sh title="Run it( \(Docker\))?"\s*$')
DIRECTIVE = re.compile(r"^<!-- recipe-test: (.*) -->$")
SHORTENED = ("up", "reference", "sweep", "compose")
QUICK_DURATION = "0.3"
QUICK_COMMANDS = ("compose", "stack", "credentials")  # pages with only these are in the fast tier; the others are slow
PAGE_TIMEOUT_S = 900


@dataclass
class Block:
    page: str
    line: int
    text: str
    docker: bool
    options: dict[str, str] = field(default_factory=dict)


def recipe_blocks(page: Path) -> list[Block]:
    """The recipe blocks of one page, in order."""
    lines = page.read_text().split("\n")
    blocks, n = [], 0
    while n < len(lines):
        fence = FENCE.match(lines[n])
        if not fence:
            n += 1
            continue
        before = lines[n - 1] if n > 0 else ""
        directive = DIRECTIVE.match(before.strip())
        options = dict(item.split("=", 1) for item in shlex.split(directive.group(1))) if directive else {}
        end = next((m for m in range(n + 1, len(lines)) if lines[m].startswith("```")), None)
        assert end is not None, f"{page}:{n + 1}: recipe block without its closing fence"
        rel = str(page.relative_to(ROOT))
        blocks.append(Block(rel, n + 1, "\n".join(lines[n + 1 : end]), fence.group(1) is not None, options))
        n = end + 1
    return blocks


def logical_lines(text: str) -> list[str]:
    """The block's command lines, with backslash continuations joined; blank lines dropped."""
    out: list[str] = []
    pending = ""
    for raw in text.split("\n"):
        line = pending + raw
        if line.endswith("\\"):
            pending = line[:-1] + " "
            continue
        pending = ""
        if line.strip():
            out.append(line.strip())
    return out


def split_comment(line: str) -> tuple[str, str]:
    """``(command, trailing comment)``: the comment starts at the first ``#`` after a blank that is
    outside any quotes."""
    for match in re.finditer(r"\s#", line):
        head = line[: match.start()]
        try:
            shlex.split(head)
        except ValueError:  # the '#' is inside quotes
            continue
        return head.rstrip(), line[match.start() :].strip()
    return line, ""


def shortened(line: str, duration: str) -> str:
    """The command with ``--duration`` appended when it runs a scenario through the orchestrator."""
    command, _comment = split_comment(line)
    if not command or command.startswith("#") or duration == "off":
        return command
    argv = shlex.split(command)
    if argv[:3] == ["python", "-m", "orchestrator"] and len(argv) > 3 and argv[3] in SHORTENED:
        return f"{command} --duration {duration}"
    return command


def script_of(blocks: list[Block], compose_tool: str = "docker compose") -> str:
    """The blocks as one script; ``docker compose`` becomes ``compose_tool`` (``docker-compose``, v1, takes
    the same arguments, as the Containers page says)."""
    lines = []
    for block in blocks:
        duration = block.options.get("duration", QUICK_DURATION)
        lines.append(f"# {block.page}:{block.line}")
        for line in logical_lines(block.text):
            command = shortened(line, duration)
            if command:
                lines.append(re.sub(r"\bdocker compose\b", compose_tool, command) if block.docker else command)
    return "\n".join(lines) + "\n"


def compose_tool() -> str:
    """``docker compose`` where the v2 plugin works, else ``docker-compose`` (v1)."""
    v2 = subprocess.run(["docker", "compose", "version"], capture_output=True, text=True)
    return "docker compose" if v2.returncode == 0 or shutil.which("docker-compose") is None else "docker-compose"


def docker_missing() -> str | None:
    """Why Docker recipes cannot run here, or None."""
    if shutil.which("docker") is None:
        return "no docker command on this machine"
    info = subprocess.run(["docker", "info", "--format", "{{.ServerVersion}}"], capture_output=True, text=True)
    if info.returncode != 0:
        return f"no Docker engine reachable: {info.stderr.strip()[:200]}"
    if subprocess.run(["docker", "compose", "version"], capture_output=True).returncode != 0 and not shutil.which(
        "docker-compose"
    ):
        return "neither `docker compose` nor `docker-compose` is installed"
    image = subprocess.run(["docker", "image", "inspect", "swarm"], capture_output=True, text=True)
    if image.returncode != 0:
        return "no image 'swarm' (tests/e2e/test_docker.py or the Containers recipe's build makes it)"
    return None


def _is_quick(line: str) -> bool:
    """A command that runs no scenario and starts no process of a swarm (compose and stack files, credentials)."""
    command, _ = split_comment(line)
    argv = shlex.split(command)
    return argv[:3] == ["python", "-m", "orchestrator"] and len(argv) > 3 and argv[3] in QUICK_COMMANDS


def _pages() -> list:
    params = []
    for page in sorted(DOCS.rglob("*.md")):
        blocks = recipe_blocks(page)
        if not blocks:
            continue
        quick = all(_is_quick(line) for b in blocks for line in logical_lines(b.text))
        marks = [pytest.mark.timeout(PAGE_TIMEOUT_S)] + ([] if quick else [pytest.mark.slow])
        if any(b.docker for b in blocks):
            marks.append(pytest.mark.docker)
        params.append(pytest.param(page, marks=marks, id=str(page.relative_to(DOCS))))
    return params


def test_every_recipe_page_has_a_recipe_block():
    recipes = sorted((DOCS / "recipes").glob("*.md"))
    assert recipes, "no recipe pages"
    without = [str(p.relative_to(ROOT)) for p in recipes if not recipe_blocks(p)]
    assert not without, f"recipe pages without a 'Run it' block: {without}"


def test_the_harness_shortens_only_scenario_runs():
    assert shortened("python -m orchestrator up --agents 3 --out runs/x  # a comment", "0.3") == (
        "python -m orchestrator up --agents 3 --out runs/x --duration 0.3"
    )
    view = "python -m orchestrator view runs/x/run.mcap"
    assert shortened(view, "0.3") == view
    assert shortened("python -m orchestrator up --agents 3", "off") == "python -m orchestrator up --agents 3"
    assert shortened("echo '# not a comment' # a comment", "0.3") == "echo '# not a comment'"
    assert logical_lines("a \\\n  b\n\nc") == ["a    b", "c"]


@pytest.mark.parametrize("page", _pages())
def test_recipe_commands_run(page: Path, tmp_path: Path) -> None:
    blocks = recipe_blocks(page)
    skipped = docker_missing() if any(b.docker for b in blocks) else None
    if skipped:
        blocks = [b for b in blocks if not b.docker]
        if not blocks:
            pytest.skip(skipped)
    for folder in ("scenarios", "examples"):
        shutil.copytree(ROOT / folder, tmp_path / folder, ignore=shutil.ignore_patterns("__pycache__", "*.fmu"))
    script = script_of(blocks, compose_tool() if any(b.docker for b in blocks) else "docker compose")
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    env["NO_COLOR"] = "1"
    done = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", script],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=PAGE_TIMEOUT_S,
    )
    assert done.returncode == 0, (
        f"a recipe of {page.relative_to(ROOT)} failed (exit {done.returncode}).\nscript:\n{script}\n"
        f"stdout (end):\n{done.stdout[-4000:]}\nstderr (end):\n{done.stderr[-4000:]}"
    )
    if skipped:
        pytest.skip(f"ran the page's other recipe blocks; not its Docker ones: {skipped}")
