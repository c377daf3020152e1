"""A child that does not start is named with the reason (issue 16: "router did not start: " said nothing)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator.conduct.conductor import RunFault
from orchestrator.conduct.swarm_run import _wait_for_line
from orchestrator.launch.processes import Child


def _child(tmp_path: Path, code: str) -> Child:
    log = tmp_path / "router.log"
    with log.open("wb") as out:
        proc = subprocess.Popen([sys.executable, "-c", code], stdout=out, stderr=subprocess.STDOUT)
    proc.wait(timeout=60)
    return Child("router", proc, log)


def test_a_router_killed_during_start_up_is_named_with_the_signal(tmp_path: Path) -> None:
    child = _child(tmp_path, "import os, signal; os.kill(os.getpid(), signal.SIGKILL)")
    with pytest.raises(RunFault) as err:
        _wait_for_line(child, "ready", 60.0)
    assert str(err.value) == "router did not start: it was killed by SIGKILL, before writing to its log"


def test_a_router_that_exits_during_start_up_is_named_with_its_code_and_last_line(tmp_path: Path) -> None:
    child = _child(tmp_path, "import sys; print('router: address in use', flush=True); sys.exit(2)")
    with pytest.raises(RunFault) as err:
        _wait_for_line(child, "ready", 60.0)
    assert str(err.value) == "router did not start: it exited with code 2; its log: router: address in use"


# Bad input is refused before the run's machinery is loaded (issue 18: a bad --controller took 12.9 s):
# the check is what `up` imported when it refused, not how long it took.
_REFUSE = """
import sys
from orchestrator.commands.run import up
code = up.main(sys.argv[1:])
heavy = ("fmpy", "rich", "matplotlib", "orchestrator.conduct.conductor", "orchestrator.conduct.swarm_run")
print(code, *sorted(m for m in heavy if m in sys.modules))
"""


def _refused(tmp_path: Path, *flags: str) -> tuple[str, str]:
    done = subprocess.run(
        [sys.executable, "-c", _REFUSE, *flags, "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert not (tmp_path / "out").exists()  # nothing started, nothing written
    return done.stdout.strip(), done.stderr.strip()


def test_a_bad_controller_reference_is_refused_before_fmi_or_the_conductor_is_loaded(tmp_path: Path) -> None:
    laws = tmp_path / "laws.py"
    laws.write_text("x = 1\n")
    loaded, err = _refused(tmp_path, "--controller", f"{laws}:Nope", "--duration", "0.1")
    assert loaded == "2"
    assert err == f"error: --controller {laws}:Nope: {laws} has no attribute 'Nope' (got '{laws}:Nope')"


def test_a_missing_fmu_is_refused_before_the_conductor_is_loaded(tmp_path: Path) -> None:
    scenario = tmp_path / "s.toml"
    plant = (
        '[plants.mine]\nfmu = "nowhere.fmu"\nmodel = "wmr"\ncontrol_inputs = ["ua", "uw"]\n'
        'outputs = ["px", "py", "v", "phi"]\ninitial_parameters = ["px0", "py0", "v0", "phi0"]\n'
    )
    paper = (Path(__file__).parents[2] / "scenarios" / "paper.toml").read_text()
    scenario.write_text(plant + paper.replace('[leader]\nplant = "wmr"', '[leader]\nplant = "mine"'))
    loaded, err = _refused(tmp_path, "--scenario", str(scenario), "--duration", "0.1")
    assert loaded.split()[0] == "2" and "orchestrator.conduct.conductor" not in loaded, loaded
    assert err.startswith("error: ") and "nowhere.fmu" in err and "\n" not in err, err
