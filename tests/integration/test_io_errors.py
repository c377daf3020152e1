"""Outputs that cannot be written: one-line errors naming the path, before a run (exit 2) or
during one (exit 3: a recorder that cannot write stops the run)."""

from __future__ import annotations

import contextlib
import os
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.support import kill_run, processes_of, up


def _one_line_error(res: subprocess.CompletedProcess[str], *words: str) -> None:
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    for word in words:
        assert word in lines[0], lines[0]


@pytest.mark.parametrize("flag", ["--out", "--record"])
def test_a_path_under_proc_is_refused_before_the_run(tmp_path: Path, flag: str) -> None:
    target = "/proc/swarm-x" if flag == "--out" else "/proc/swarm-x/run.mcap"
    args = [flag, target] + (["--out", str(tmp_path / "out")] if flag == "--record" else [])
    res = up("--duration", "0.2", "--run", f"t-proc{flag[2:]}", *args, timeout=60)
    assert res.returncode == 2, res.stdout + res.stderr
    _one_line_error(res, flag, target)
    assert not processes_of(f"t-proc{flag[2:]}")


def test_a_file_given_as_the_output_folder_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "a-file"
    path.write_text("not a folder")
    res = up("--duration", "0.2", "--run", "t-outfile", "--out", str(path), timeout=60)
    assert res.returncode == 2, res.stdout + res.stderr
    _one_line_error(res, "--out", str(path), "not a folder")


def test_a_folder_given_as_the_recording_is_refused(tmp_path: Path) -> None:
    res = up(
        "--duration", "0.2", "--run", "t-recdir", "--out", str(tmp_path / "o"), "--record", str(tmp_path), timeout=60
    )
    assert res.returncode == 2, res.stdout + res.stderr
    _one_line_error(res, "--record", str(tmp_path), "not a file")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders anyway")
def test_a_read_only_recording_folder_is_refused(tmp_path: Path) -> None:
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    res = up(
        "--duration",
        "0.2",
        "--run",
        "t-ro",
        "--out",
        str(tmp_path / "o"),
        "--record",
        str(folder / "run.mcap"),
        timeout=60,
    )
    assert res.returncode == 2, res.stdout + res.stderr
    _one_line_error(res, "--record", str(folder))


@contextlib.contextmanager
def _small_tmpfs(where: Path, size: str) -> Iterator[Path]:
    where.mkdir()
    if os.geteuid() != 0:
        pytest.skip("a full disk needs a small tmpfs, and mounting one needs root")
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)], capture_output=True, text=True
    )
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.strip()}")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


@pytest.mark.slow
def test_a_full_disk_stops_the_run_naming_the_recording(tmp_path: Path) -> None:
    with _small_tmpfs(tmp_path / "small", "192k") as small:
        record = small / "run.mcap"
        try:
            res = up(
                "--duration",
                "120",
                "--run",
                "t-full",
                "--out",
                str(tmp_path / "out"),
                "--record",
                str(record),
                "--no-figures",
                "--force",  # past the work guard, which sees the recording cannot fit (tested there)
                timeout=180,
            )
        finally:
            kill_run("t-full")
    assert res.returncode == 3, res.stdout + res.stderr
    errors = [line for line in res.stderr.splitlines() if line.startswith("error: ")]
    assert errors and str(record) in errors[0] and "No space left" in errors[0], res.stderr
    assert not processes_of("t-full")
    # The printed file list is what exists: the unfinished recording is named as its .part.
    files = next(line for line in res.stdout.splitlines() if line.startswith("files: "))
    assert (f"{record}.part" in files) == (not record.exists()), files
