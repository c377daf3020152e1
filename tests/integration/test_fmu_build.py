"""Building the plant FMUs: validity, reproducibility, the up-to-date cache, errors, concurrency."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from plant_fmu import PlantBuildError, PlantError, resolve_fmu
from plant_fmu.__main__ import main as cli_main
from plant_fmu.build import build_fmu

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("name", ["wmr", "integrator_o1_n2", "integrator_o2_n2", "integrator_o1_n1"])
def test_builtin_fmus_pass_fmpy_validation(name):
    path = resolve_fmu(f"builtin:{name}")
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert md.fmiVersion == "2.0" and md.coSimulation.modelIdentifier == name
    assert md.guid.startswith("{") and md.guid.endswith("}")


def test_model_structure_and_variables_of_the_wmr():
    md = read_model_description(str(resolve_fmu("builtin:wmr")))
    by_name = {v.name: v for v in md.modelVariables}
    assert [v.name for v in md.modelVariables if v.causality == "output"] == ["px", "py", "v", "phi"]
    assert [v.name for v in md.modelVariables if v.causality == "input"] == [
        "ua",
        "uw",
        "d1",
        "d2",
        "d3",
        "d4",
    ]
    assert all(by_name[n].start == "0" for n in ("ua", "uw", "d1", "d2", "d3", "d4"))
    params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    assert set(params) == {"px0", "py0", "v0", "phi0", "max_step"}
    assert all(v.variability == "fixed" for v in params.values())
    assert float(params["max_step"].start) == 1e-4
    # outputs: no direct feed-through; initial unknowns depend on their own initial-state parameter
    assert [u.variable.name for u in md.outputs] == ["px", "py", "v", "phi"]
    assert all(u.dependencies == [] for u in md.outputs)
    assert [[d.name for d in u.dependencies] for u in md.initialUnknowns] == [
        ["px0"],
        ["py0"],
        ["v0"],
        ["phi0"],
    ]


def test_integrator_variables_follow_the_block_layout():
    md = read_model_description(str(resolve_fmu("builtin:integrator_o2_n2")))
    names = [v.name for v in md.modelVariables]
    assert names[:4] == ["x1", "x2", "x3", "x4"]
    assert names[4:10] == ["u1", "u2", "d1", "d2", "d3", "d4"]
    assert names[10:] == ["x1_0", "x2_0", "x3_0", "x4_0", "max_step"]


def test_rebuild_is_byte_identical_and_independent_of_the_build_directory(tmp_path):
    a, built_a = build_fmu("wmr", tmp_path / "a", force=True)
    b, built_b = build_fmu("wmr", tmp_path / "deeper" / "b", force=True)
    assert built_a and built_b
    assert a.read_bytes() == b.read_bytes() == resolve_fmu("builtin:wmr").read_bytes()
    with zipfile.ZipFile(a) as zf:
        assert [i.filename for i in zf.infolist()][0] == "modelDescription.xml"
        assert {i.date_time for i in zf.infolist()} == {(1980, 1, 1, 0, 0, 0)}
        library = next(i for i in zf.infolist() if i.filename.startswith("binaries/"))
        data = zf.read(library)
    assert str(tmp_path).encode() not in data


def test_second_build_is_skipped_and_a_damaged_fmu_is_rebuilt(tmp_path):
    path, built = build_fmu("integrator_o1_n2", tmp_path)
    assert built
    mtime = path.stat().st_mtime_ns
    again, built = build_fmu("integrator_o1_n2", tmp_path)
    assert again == path and not built and path.stat().st_mtime_ns == mtime
    good = path.read_bytes()
    path.write_bytes(b"damaged")
    _, built = build_fmu("integrator_o1_n2", tmp_path)
    assert built and path.read_bytes() == good


def test_cli_builds_the_defaults_and_extra_integrators(tmp_path, capsys):
    assert cli_main(["build", "--out", str(tmp_path), "--integrator", "3x1"]) == 0
    names = sorted(p.name for p in tmp_path.glob("*.fmu"))
    assert names == ["integrator_o1_n2.fmu", "integrator_o2_n2.fmu", "integrator_o3_n1.fmu", "wmr.fmu"]
    assert validate_fmu(str(tmp_path / "integrator_o3_n1.fmu")) == []
    assert cli_main(["build", "--out", str(tmp_path)]) == 0
    assert capsys.readouterr().out.count("up to date") == 3


def test_missing_compiler_named_by_cc_gives_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with pytest.raises(PlantBuildError, match=r"no C compiler was found: CC=.*no-such-cc.*apt-get install gcc"):
        build_fmu("wmr", tmp_path / "out")
    assert not (tmp_path / "out" / "wmr.fmu").exists()


def test_no_compiler_on_path_gives_a_clear_error_and_cli_exit_code(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("CC", raising=False)
    empty = tmp_path / "empty-bin"
    empty.mkdir()
    monkeypatch.setenv("PATH", str(empty))
    with pytest.raises(PlantBuildError, match="no C compiler was found: CC is not set and none of cc, gcc"):
        build_fmu("integrator_o1_n1", tmp_path / "out")
    assert cli_main(["build", "--out", str(tmp_path / "out")]) == 1
    assert "no C compiler was found" in capsys.readouterr().err


def test_up_to_date_fmus_need_no_compiler(tmp_path, monkeypatch):
    build_fmu("wmr", tmp_path)
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    path, built = build_fmu("wmr", tmp_path)
    assert path.is_file() and not built


def test_compile_errors_are_reported_with_the_compiler_output(tmp_path, monkeypatch):
    fake = tmp_path / "fake-cc"
    fake.write_text("#!/bin/sh\necho 'fake-cc: broken on purpose' >&2\nexit 3\n")
    fake.chmod(0o755)
    monkeypatch.setenv("CC", str(fake))
    with pytest.raises(PlantBuildError, match=r"(?s)C compilation failed \(exit 3\).*broken on purpose"):
        build_fmu("wmr", tmp_path / "out")


def test_resolve_fmu_errors():
    with pytest.raises(PlantBuildError, match="unknown built-in plant 'nope'"):
        resolve_fmu("builtin:nope")
    with pytest.raises(PlantBuildError, match="integrator order must be in"):
        resolve_fmu("builtin:integrator_o0_n2")
    with pytest.raises(PlantError, match="FMU file not found"):
        resolve_fmu("/no/such/plant.fmu")


def test_resolve_fmu_accepts_a_path(tmp_path):
    path, _ = build_fmu("wmr", tmp_path)
    assert resolve_fmu(str(path)) == path.resolve()


def test_concurrent_resolve_in_several_processes_yields_one_valid_fmu(tmp_path):
    env = {**os.environ, "SWARM_FMU_DIR": str(tmp_path), "PYTHONPATH": str(REPO)}
    code = "from plant_fmu import resolve_fmu; print(resolve_fmu('builtin:integrator_o2_n3'))"
    procs = [
        subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        for _ in range(4)
    ]
    results = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), [r[1] for r in results]
    paths = {r[0].decode().strip() for r in results}
    assert paths == {str(tmp_path / "integrator_o2_n3.fmu")}
    assert validate_fmu(str(tmp_path / "integrator_o2_n3.fmu")) == []
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    assert leftovers == []
