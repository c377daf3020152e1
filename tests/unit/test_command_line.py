"""Every flag error is one line naming the flag and the value (issue 16): the commands' parser."""

from __future__ import annotations

import subprocess
import sys

import pytest

from swarm.command_line import ArgumentParser


def _parser() -> ArgumentParser:
    p = ArgumentParser(prog="cmd")
    p.add_argument("--agents", type=int)
    p.add_argument("--jitter")
    p.add_argument("--view", action="store_true")
    return p


def test_a_type_error_is_one_line_naming_the_flag_and_the_value(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        _parser().parse_args(["--agents", "3.5"])
    assert done.value.code == 2
    err = capsys.readouterr().err
    assert err == "cmd: error: argument --agents: invalid int value: '3.5' (--help lists the options)\n"


def test_a_value_beginning_with_a_minus_is_the_value_of_the_option_before_it() -> None:
    p = _parser()
    assert p.parse_args(["--jitter", "-5ms"]).jitter == "-5ms"
    assert p.parse_args(["--jitter=-5ms", "--view"]).jitter == "-5ms"
    assert p.parse_args(["--view", "--jitter", "-1", "--agents", "2"]).agents == 2


def test_an_option_after_an_option_is_not_taken_for_its_value(capsys: pytest.CaptureFixture[str]) -> None:
    for words in (["--jitter", "--view"], ["--jitter", "--ag", "3"]):
        with pytest.raises(SystemExit):
            _parser().parse_args(words)
        assert (
            capsys.readouterr().err
            == "cmd: error: argument --jitter: expected one argument (--help lists the options)\n"
        )


@pytest.mark.parametrize(
    ("flags", "line"),
    [
        (["--agents", "3.5"], "python -m orchestrator up: error: argument --agents: invalid int value: '3.5'"),
        (["--jitter", "-5ms"], "error: --jitter -5ms: must be >= 0 (a time cannot be negative)"),
        (["--jitter=-5ms"], "error: --jitter -5ms: must be >= 0 (a time cannot be negative)"),
    ],
)
def test_up_names_a_bad_flag_in_one_line(flags: list[str], line: str) -> None:
    res = subprocess.run(
        [sys.executable, "-m", "orchestrator", "up", *flags], capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 2, res.stdout + res.stderr
    (got,) = res.stderr.strip().splitlines()
    assert got.startswith(line), got
