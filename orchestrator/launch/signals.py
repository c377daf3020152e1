"""SIGINT and SIGTERM in the orchestrator: the same clean stop, never in the middle of a launch.

:func:`stop_on_signals` makes SIGTERM (what ``timeout``, ``docker stop``, systemd and CI send)
raise :class:`Terminated`, a :class:`KeyboardInterrupt`, so ``up`` stops the run exactly as on
Ctrl-C. :func:`deferred` holds both signals back over a short critical section (starting a child
and registering it, stopping the children): one that arrives meanwhile is delivered when the
section ends (or dropped, with ``deliver=False``), so no child is ever started without being
known to the code that stops them.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType

from swarm.exit_codes import ExitCode

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C."""


def exit_code(exc: KeyboardInterrupt) -> ExitCode:
    """The conventional exit code (128 + the signal's number) of the signal behind ``exc``:
    ``TERMINATED`` (143) for SIGTERM, ``INTERRUPTED`` (130) for SIGINT."""
    return ExitCode.TERMINATED if isinstance(exc, Terminated) else ExitCode.INTERRUPTED


def _raise_terminated(signum: int, frame: FrameType | None) -> None:
    raise Terminated()


def stop_on_signals() -> None:
    """SIGTERM raises :class:`Terminated` in the main thread (SIGINT keeps KeyboardInterrupt)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _raise_terminated)


@contextlib.contextmanager
def deferred(deliver: bool = True) -> Iterator[None]:
    """Hold SIGINT/SIGTERM back inside the block; deliver the first one after it (``deliver``).

    Only the main thread can handle signals: elsewhere this does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []

    def remember(signum: int, frame: FrameType | None) -> None:
        caught.append(signum)

    previous = {sig: signal.signal(sig, remember) for sig in SIGNALS}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)
        if caught and deliver:
            signal.raise_signal(caught[0])
