"""Input files (issue 16): only regular files, within a size limit, decode errors naming the file —
for every file a command reads (scenario, controller module, plant FMU, credentials, recordings)."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from orchestrator.record import recording
from plant_fmu.errors import PlantError
from plant_fmu.resolve import resolve_fmu
from swarm import files
from swarm.control.plugins import PluginError, resolve
from swarm.scenario import model as scenario_mod
from swarm.scenario.model import ScenarioError
from swarm.security.credentials import Credential, CredentialError
from tests.support import up

PAPER = Path(__file__).resolve().parents[2] / "scenarios" / "paper.toml"


@pytest.fixture
def bad_inputs(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    """A path of each kind a command must refuse, and a word its one-line error must hold."""
    zero = tmp_path / "z.toml"
    zero.symlink_to("/dev/zero")
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    big = tmp_path / "big.toml"
    with big.open("wb") as f:  # 100 MB, sparse: no disk is used
        f.truncate(100 * 1000 * 1000)
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b'[run]\nname = "\x9e\xff"\n')
    return {
        "/dev/zero": (Path("/dev/zero"), "a character device"),
        "symlink to /dev/zero": (zero, "a character device"),
        "fifo": (fifo, "a FIFO"),
        "folder": (tmp_path, "a folder"),
        "100 MB": (big, "95.4 MiB, more than the 16.0 MiB a scenario file may have"),
        "binary": (binary, "not UTF-8 text (byte 0x9e in line 2, at offset 14)"),
    }


def test_the_bounded_reader_refuses_what_is_not_a_regular_file_within_its_limit(
    bad_inputs: dict[str, tuple[Path, str]],
) -> None:
    for path, words in bad_inputs.values():
        with pytest.raises(files.InputFileError) as err:
            files.read_text(path, files.SCENARIO)
        assert str(err.value).startswith(f"{path}: ") and words in str(err.value), err.value
        assert "\n" not in str(err.value)


def test_a_file_within_the_limit_is_read_and_one_above_it_is_not(tmp_path: Path) -> None:
    path = tmp_path / "f.txt"
    kind = files.Kind("test file", 10)
    path.write_text("0123456789")
    assert files.read_text(path, kind) == "0123456789"
    path.write_text("0123456789a")
    with pytest.raises(files.InputFileError, match=r"f.txt: 11 B, more than the 10 B a test file may have"):
        files.read_bytes(path, kind)
    with pytest.raises(files.InputFileError, match=r"missing: cannot read the test file: No such file"):
        files.read_bytes(tmp_path / "missing", kind)


@pytest.mark.parametrize("case", ["/dev/zero", "symlink to /dev/zero", "100 MB", "binary"])
def test_up_refuses_a_bad_scenario_file_with_one_line_and_starts_nothing(
    bad_inputs: dict[str, tuple[Path, str]], tmp_path: Path, case: str
) -> None:
    path, words = bad_inputs[case]
    out = tmp_path / "out"
    res = up("--scenario", str(path), "--run", "t-badinput", "--out", str(out), timeout=60)
    assert res.returncode == 2, res.stdout + res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0] == f"error: {path}: " + lines[0].split(": ", 2)[2], res.stderr
    assert words in lines[0], lines[0]
    assert not out.exists()  # nothing was written, nothing started


def test_scenario_load_names_the_file(bad_inputs: dict[str, tuple[Path, str]]) -> None:
    path, words = bad_inputs["binary"]
    with pytest.raises(ScenarioError, match=f"{path}: {words}".replace("(", r"\(").replace(")", r"\)")):
        scenario_mod.load(path)


def test_a_controller_module_that_is_not_a_regular_file_is_refused(tmp_path: Path) -> None:
    module = tmp_path / "ctrl.py"
    module.symlink_to("/dev/zero")
    with pytest.raises(PluginError, match="not a regular file"):
        resolve(f"{module}:Controller")


def test_a_plant_fmu_is_a_bounded_regular_zip(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    zero = tmp_path / "zero.fmu"
    zero.symlink_to("/dev/zero")
    with pytest.raises(PlantError, match="zero.fmu: not a regular file"):
        resolve_fmu(str(zero))
    text = tmp_path / "text.fmu"
    text.write_text("not a zip")
    with pytest.raises(PlantError, match="text.fmu: not an FMU"):
        resolve_fmu(str(text))
    bomb = tmp_path / "bomb.fmu"
    with zipfile.ZipFile(bomb, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", b"\0" * 100_000)
    monkeypatch.setattr(files, "FMU_UNPACKED", 50_000)
    with pytest.raises(PlantError, match=r"bomb.fmu: unpacks to 97.7 KiB, more than the 48.8 KiB"):
        resolve_fmu(str(bomb))


def test_a_credential_that_is_not_a_regular_file_is_refused(tmp_path: Path) -> None:
    for name in ("ca.pem", "orchestrator.pem", "orchestrator.key", "orchestrator.json", "salt"):
        (tmp_path / name).write_text("x")
    (tmp_path / "salt").unlink()
    (tmp_path / "salt").symlink_to("/dev/zero")
    with pytest.raises(CredentialError, match=r"salt: not a regular file \(a character device\)"):
        Credential.load(tmp_path, "orchestrator")


def test_a_recording_that_is_not_a_regular_file_is_refused(tmp_path: Path) -> None:
    link = tmp_path / "run.mcap"
    link.symlink_to("/dev/zero")
    with pytest.raises(files.InputFileError, match="run.mcap: not a regular file"):
        recording.read_attachments(link)


@pytest.mark.parametrize("command", ["view", "report"])
def test_view_and_report_refuse_a_device_as_the_recording(tmp_path: Path, command: str) -> None:
    link = tmp_path / "run.mcap"
    link.symlink_to("/dev/zero")
    res = subprocess.run(
        [sys.executable, "-m", "orchestrator", command, str(link)], capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 2, res.stdout + res.stderr
    assert res.stderr.strip().splitlines() == [
        f"error: {link}: not a regular file (a character device); give a recording"
    ]
