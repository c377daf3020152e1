"""The argument parser of every command: a bad flag is ONE line naming the flag and the value.

:class:`ArgumentParser` is ``argparse``'s with two changes:

- an error is ``<prog>: error: <message> (--help lists the options)`` and exit 2, without the usage
  block (argparse's own messages already name the flag and the value: ``argument --agents: invalid
  int value: '3.5'``);
- a value that begins with ``-`` is taken as the value of the option before it when that option takes
  one value and the word is not an option itself: ``--jitter -5ms`` means ``--jitter=-5ms``, which the
  flag's own check then judges (argparse took ``-5ms`` for an unknown option and said "expected one
  argument").
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

from swarm.exit_codes import ExitCode
from swarm.security import CREDENTIALS_ENV


class ArgumentParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` with one-line errors and values that may begin with ``-``."""

    def error(self, message: str) -> NoReturn:
        self.exit(ExitCode.BAD_INPUT, f"{self.prog}: error: {message} (--help lists the options)\n")

    def parse_known_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        words = list(sys.argv[1:] if args is None else args)
        return super().parse_known_args(self._dash_values_joined(words), namespace)

    def _is_option(self, word: str) -> bool:
        name = word.split("=", 1)[0]
        if name in self._option_string_actions:
            return True
        return (
            self.allow_abbrev and name.startswith("--") and any(s.startswith(name) for s in self._option_string_actions)
        )

    def _dash_values_joined(self, words: list[str]) -> list[str]:
        out: list[str] = []
        i = 0
        while i < len(words):
            word = words[i]
            if word == "--":
                out.extend(words[i:])
                break
            action: Any = self._option_string_actions.get(word)
            value = words[i + 1] if i + 1 < len(words) else None
            if (
                action is not None
                and action.nargs is None
                and word.startswith("--")
                and value is not None
                and value.startswith("-")
                and value != "-"
                and not self._is_option(value)
            ):
                out.append(f"{word}={value}")
                i += 2
                continue
            out.append(word)
            i += 1
        return out


def add_credentials_flag(p: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """The ``--credentials DIR`` option every process of a run has."""
    p.add_argument(
        "--credentials",
        default=None,
        metavar="DIR",
        help=f"the run's credentials folder (default ${CREDENTIALS_ENV}); without it the session is "
        "unauthenticated, which only a run started with --insecure admits",
    )
