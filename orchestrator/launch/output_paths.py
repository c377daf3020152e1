"""Where a run writes, checked before anything starts: a one-line error naming the flag and path.

``up`` checks its output folder (``--out``) and, when it starts its own recorder, the recording
(``--record``) before it launches a single process, so a typo or a read-only place costs an
error line (exit 2), not a run that ends without its files. The check creates the folder and a
probe file in it (then removes the probe): that is the only test that holds for every reason a
write can fail (a missing parent, a file in the way, permissions, a read-only or pseudo file
system such as ``/proc``).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


class OutputPathError(ValueError):
    """An output path that cannot be written (the message names the flag and the path)."""


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


def check_folder(path: Path, flag: str) -> None:
    """Create the folder ``path`` if needed and make sure a file can be written in it."""
    if path.exists() and not path.is_dir():
        raise OutputPathError(f"{flag} {path}: is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".swarm-write-test-", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputPathError(f"{flag} {path}: cannot write there: {_reason(exc)}") from None


def check_file(path: Path, flag: str) -> None:
    """Make sure the file ``path`` can be created (its folder is created if needed)."""
    if path.is_dir():
        raise OutputPathError(f"{flag} {path}: is a folder, not a file")
    try:
        check_folder(path.parent, flag)
    except OutputPathError as exc:
        raise OutputPathError(
            f"{flag} {path}: cannot write its folder {path.parent}: {str(exc).rsplit(': ', 1)[-1]}"
        ) from None
