"""Building the built-in plant FMUs: sources -> shared library -> reproducible ``.fmu`` zip.

Reproducibility: fixed zip timestamps, permissions and entry order; a GUID derived from the content;
compiler flags that do not embed the build path. Up-to-date check: a stamp file ``.<name>.fmu.stamp``
next to the FMU records the SHA-256 of the inputs (C sources, FMI headers, model description, flags)
and of the FMU itself; when both match nothing is done (the compiler is not even looked for).
The compiler's identity is not part of the key: use ``force=True`` after changing compilers.

Concurrency: one builder at a time per FMU (an ``fcntl`` lock where available), and the FMU and its
stamp are written to temporary files and renamed into place, so readers never see a partial file.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import tempfile
import zipfile
from collections.abc import Iterator
from importlib import resources
from pathlib import Path

import fmpy

from plant_fmu import compiler, modeldesc
from plant_fmu.errors import PlantBuildError
from plant_fmu.models import DEFAULT_MAX_STEP, ModelSpec, builtin_spec

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: atomic rename only
    fcntl = None  # type: ignore[assignment]

DEFAULT_BUILTINS = ("wmr", "integrator_o1_n2", "integrator_o2_n2")
BUILD_FORMAT = "swarm-plant-fmu-1"
WRAPPER_SOURCES = ("fmi2_cs.c", "model.h")
FMI2_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def source_dir() -> Path:
    """Directory of the C sources shipped with the package."""
    return Path(str(resources.files("plant_fmu") / "src"))


def fmi_header_dir() -> Path:
    """The FMI 2.0 headers shipped with the installed fmpy package (never copied into the repo)."""
    return Path(fmpy.__file__).parent / "c-code"


def _read_inputs(spec: ModelSpec) -> dict[str, bytes]:
    files: dict[str, bytes] = {}
    for name in (*WRAPPER_SOURCES, spec.model_source):
        files[name] = (source_dir() / name).read_bytes()
    for name in FMI2_HEADERS:
        path = fmi_header_dir() / name
        if not path.is_file():
            raise PlantBuildError(f"FMI 2.0 header {name} not found in fmpy's {fmi_header_dir()}")
        files[f"fmi/{name}"] = path.read_bytes()
    return files


def _digest(files: dict[str, bytes]) -> str:
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode() + b"\0" + len(files[name]).to_bytes(8, "little") + files[name])
    return h.hexdigest()


class _Plan:
    """The resolved inputs of one build: sources, model description, flags and the cache key."""

    def __init__(self, spec: ModelSpec) -> None:
        self.spec = spec
        self.files = _read_inputs(spec)
        self.guid = modeldesc.guid_for(spec, _digest(self.files))
        self.xml = modeldesc.render(spec, self.guid)
        self.defines = (("MODEL_GUID", f'"{self.guid}"'), ("DEFAULT_MAX_STEP", repr(DEFAULT_MAX_STEP)), *spec.defines)
        key = hashlib.sha256()
        for part in (
            BUILD_FORMAT,
            _digest(self.files),
            self.xml,
            repr(compiler.CFLAGS),
            repr(compiler.LIBS),
            repr(self.defines),
            fmpy.platform,
            fmpy.sharedLibraryExtension,
        ):
            key.update(part.encode() + b"\0")
        self.key = key.hexdigest()


def _sha256_file(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _stamp_path(fmu: Path) -> Path:
    return fmu.with_name(f".{fmu.name}.stamp")


def is_up_to_date(fmu: Path, key: str) -> bool:
    """True when ``fmu`` exists and its stamp records ``key`` and the FMU's current hash."""
    try:
        stamp = json.loads(_stamp_path(fmu).read_text())
        return stamp.get("key") == key and stamp.get("fmu_sha256") == _sha256_file(fmu)
    except (OSError, ValueError):
        return False


def _write_atomic(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _zip_bytes(entries: list[tuple[str, bytes]]) -> bytes:
    with tempfile.SpooledTemporaryFile() as buf:
        with zipfile.ZipFile(buf, "w") as zf:
            for name, data in entries:
                info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.create_system = 3
                info.external_attr = 0o644 << 16
                zf.writestr(info, data, compresslevel=9)
        buf.seek(0)
        return buf.read()


def _compile(plan: _Plan) -> bytes:
    cc = compiler.find_compiler()
    spec = plan.spec
    with tempfile.TemporaryDirectory(prefix="plant_fmu_") as tmp:
        work = Path(tmp)
        for name in (*WRAPPER_SOURCES, spec.model_source):
            shutil.copyfile(source_dir() / name, work / name)
        lib = compiler.compile_shared(
            cc,
            sources=("fmi2_cs.c", spec.model_source),
            work_dir=work,
            include_dirs=(fmi_header_dir(),),
            defines=plan.defines,
            output=spec.identifier + fmpy.sharedLibraryExtension,
        )
        return lib.read_bytes()


@contextlib.contextmanager
def _lock(path: Path) -> Iterator[None]:
    if fcntl is None:  # pragma: no cover
        yield
        return
    with open(path, "a+b") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def build_fmu(name: str, out_dir: Path, force: bool = False) -> tuple[Path, bool]:
    """Build the built-in ``name`` into ``out_dir/<name>.fmu`` unless up to date.

    Returns the FMU path and whether it was (re)built. Raises PlantBuildError.
    """
    try:
        spec = builtin_spec(name)
    except ValueError as exc:
        raise PlantBuildError(str(exc)) from exc
    plan = _Plan(spec)
    fmu = Path(out_dir) / f"{spec.identifier}.fmu"
    if not force and is_up_to_date(fmu, plan.key):
        return fmu, False
    try:
        fmu.parent.mkdir(parents=True, exist_ok=True)
        lock_path = fmu.with_name(f".{fmu.name}.lock")
        with _lock(lock_path):
            if not force and is_up_to_date(fmu, plan.key):
                return fmu, False  # another process built it meanwhile
            library = _compile(plan)
            data = _zip_bytes(
                [
                    ("modelDescription.xml", plan.xml.encode("utf-8")),
                    (f"binaries/{fmpy.platform}/{spec.identifier}{fmpy.sharedLibraryExtension}", library),
                ]
            )
            _write_atomic(fmu, data)
            stamp = {"key": plan.key, "fmu_sha256": hashlib.sha256(data).hexdigest(), "guid": plan.guid}
            _write_atomic(_stamp_path(fmu), (json.dumps(stamp, indent=1, sort_keys=True) + "\n").encode())
    except OSError as exc:
        raise PlantBuildError(
            f"cannot write the FMU {fmu}: {exc}. Set SWARM_FMU_DIR or --out to a writable directory."
        ) from exc
    return fmu, True
