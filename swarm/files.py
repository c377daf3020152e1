"""Reading the files a command is given: regular files only, within a size limit, decoded with errors
that name the file; and writing an output whole or not at all (:func:`write_atomic`).

Every file a command reads on a user's say-so goes through here: a scenario and the files it refers to
(a controller module, a plant FMU), a run's credentials, a recording given to ``view`` or ``report``.
A path that is not a regular file (``/dev/zero``, a FIFO, a folder; a symlink is followed and its target
judged) is refused before a byte is read, a file above its limit before it is read, and a file that
grows past its limit while it is read is cut off at the limit + 1 byte, so no file can exhaust the
memory or block the command. Every refusal is an :class:`InputFileError`, one line naming the file::

    z.toml: not a regular file (a character device) — give a scenario file
    big.toml: 100.0 MiB, more than the 16.0 MiB a scenario file may have
    bin.toml: not UTF-8 text (byte 0x9e in line 2, at offset 14)

The limits fit any real input with a wide margin (a generated 1000-agent scenario is ~0.3 MiB).
"""

from __future__ import annotations

import contextlib
import io
import os
import stat
from dataclasses import dataclass
from pathlib import Path

KIB, MIB, GIB = 1024, 1024 * 1024, 1024 * 1024 * 1024


class InputFileError(ValueError):
    """A file that cannot be read as the input it should be (the message names the file)."""


@dataclass(frozen=True)
class Kind:
    """What a file is for (named in the errors) and the most it may hold."""

    name: str
    limit: int


SCENARIO = Kind("scenario file", 16 * MIB)
CONTROLLER = Kind("controller module", 4 * MIB)
FMU = Kind("plant FMU", 1 * GIB)
"""An FMU is a zip; what it unpacks to has its own bound (:data:`FMU_UNPACKED`)."""
FMU_UNPACKED = 4 * GIB
"""The most an FMU may unpack to (the sum of its members' sizes as its zip directory declares them)."""
CREDENTIAL = Kind("credential file", 16 * MIB)
"""A certificate, key, password or the access rules of a run (the rules grow with the agents)."""
RECORDING = Kind("recording", 1 << 62)
"""A recording is read as a stream (never as a whole): only its file type is checked."""


def _describe(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def size_text(n: int) -> str:
    """``n`` bytes in the unit that reads best (B, KiB, MiB, GiB)."""
    if n < KIB:
        return f"{n} B"
    for unit, size in (("GiB", GIB), ("MiB", MIB), ("KiB", KIB)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{n} B"  # pragma: no cover


def open_regular(path: str | Path, kind: Kind) -> io.BufferedReader:
    """``path`` opened for reading in binary, once it is known to be a regular file within ``kind``'s limit.

    The file is opened without blocking (a FIFO with no writer would hang a plain ``open``) and judged
    by the descriptor's own ``fstat``, so a file swapped after the check is still the one judged.
    """
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise InputFileError(f"{path}: cannot read the {kind.name}: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise InputFileError(f"{path}: not a regular file ({_describe(st.st_mode)}); give a {kind.name}")
        if st.st_size > kind.limit:
            raise InputFileError(
                f"{path}: {size_text(st.st_size)}, more than the {size_text(kind.limit)} a {kind.name} may have"
            )
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_bytes(path: str | Path, kind: Kind) -> bytes:
    """The content of the regular file ``path``, at most ``kind.limit`` bytes (more is an error)."""
    with open_regular(path, kind) as f:
        try:
            data = f.read(kind.limit + 1)
        except OSError as exc:
            raise InputFileError(f"{path}: cannot read the {kind.name}: {exc.strerror or exc}") from None
    if len(data) > kind.limit:  # it grew while it was read
        raise InputFileError(f"{path}: more than the {size_text(kind.limit)} a {kind.name} may have")
    return data


def decode(data: bytes, where: str | Path) -> str:
    """``data`` as UTF-8 text; an error names ``where`` and the first byte that is not UTF-8."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        bad, line = data[exc.start : exc.start + 1].hex(), data.count(b"\n", 0, exc.start) + 1
        raise InputFileError(f"{where}: not UTF-8 text (byte 0x{bad} in line {line}, at offset {exc.start})") from None


def read_text(path: str | Path, kind: Kind) -> str:
    """The content of the regular file ``path`` as UTF-8 text, at most ``kind.limit`` bytes."""
    return decode(read_bytes(path, kind), path)


def check_regular(path: str | Path, kind: Kind) -> Path:
    """``path`` itself once it is a regular file within ``kind``'s limit (for readers that open it themselves)."""
    open_regular(path, kind).close()
    return Path(path)


def write_atomic(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` whole or not at all: into a temporary file beside it,
    flushed to the disk, then renamed over ``path``. A write that fails (a full disk) removes the
    temporary file, leaves ``path`` as it was (no 0-byte file) and raises an OSError whose
    ``filename`` is ``path``."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    payload = data.encode("utf-8") if isinstance(data, str) else data
    try:
        with open(tmp, "wb") as f:
            f.write(payload)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    return path
