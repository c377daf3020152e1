"""Reading a parsed TOML table with errors that name the file, the field and the value.

:class:`TableReader` is what every section parser of a scenario (:mod:`swarm.scenario.sections`)
reads with, so that every validation error is a :class:`ScenarioError` of the same form, e.g.
``paper.toml: followers[2].initial[3]: must be finite (got nan)``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, TypeVar

import numpy as np

from swarm.signals import Signal, Sine

T = TypeVar("T")


class ScenarioError(ValueError):
    """A scenario that cannot be run; the message names file, field and value."""


class TableReader:
    """Carries the file name so that every error names it."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, where: str, problem: str, value: Any = None) -> ScenarioError:
        got = f" (got {value!r})" if value is not None else ""
        return ScenarioError(f"{self.source}: {where}: {problem}{got}")

    def table(self, data: Mapping[str, Any], key: str, where: str, required: bool = True) -> dict[str, Any]:
        if key not in data:
            if required:
                raise self.fail(f"{where}{key}", "missing table")
            return {}
        value = data[key]
        if not isinstance(value, Mapping):
            raise self.fail(f"{where}{key}", "must be a table", value)
        return dict(value)

    def number(
        self,
        data: Mapping[str, Any],
        key: str,
        where: str,
        default: float | None = None,
        positive: bool = False,
        non_negative: bool = False,
    ) -> float:
        if key not in data:
            return self.absent(key, where, default)
        return self.as_number(data[key], f"{where}{key}", positive=positive, non_negative=non_negative)

    def as_number(self, value: Any, where: str, positive: bool = False, non_negative: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(where, "must be a number", value)
        value = float(value)
        if not math.isfinite(value):
            raise self.fail(where, "must be finite", value)
        if positive and value <= 0:
            raise self.fail(where, "must be > 0", value)
        if non_negative and value < 0:
            raise self.fail(where, "must be >= 0", value)
        return value

    def vector(self, value: Any, where: str, length: int | None = None) -> tuple[float, ...]:
        if not isinstance(value, list):
            raise self.fail(where, "must be a list of numbers", value)
        if length is not None and len(value) != length:
            raise self.fail(where, f"must have {length} entries, has {len(value)}", value)
        return tuple(self.as_number(v, f"{where}[{n}]") for n, v in enumerate(value))

    def matrix(self, value: Any, where: str) -> np.ndarray:
        if not isinstance(value, list) or not all(isinstance(r, list) for r in value):
            raise self.fail(where, "must be a list of rows", value)
        rows = [self.vector(r, f"{where}[{n}]") for n, r in enumerate(value)]
        widths = {len(r) for r in rows}
        if len(widths) > 1:
            raise self.fail(where, f"rows have different lengths {sorted(widths)}")
        return np.array(rows, dtype=float)

    def absent(self, key: str, where: str, default: T | None) -> T:
        """The value of a field that is not in the table: its default, or an error naming it."""
        if default is None:
            raise self.fail(f"{where}{key}", "missing field")
        return default

    def string(self, data: Mapping[str, Any], key: str, where: str, default: str | None = None) -> str:
        if key not in data:
            return self.absent(key, where, default)
        value = data[key]
        if not isinstance(value, str):
            raise self.fail(f"{where}{key}", "must be a string", value)
        return value

    def integer(self, data: Mapping[str, Any], key: str, where: str, default: int | None = None) -> int:
        if key not in data:
            return self.absent(key, where, default)
        value = data[key]
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(f"{where}{key}", "must be an integer", value)
        return int(value)

    def signal(self, value: Any, where: str) -> Signal:
        """A number, or a table ``{bias, sin = [{amp, omega, phase}], steps = [[t, value]]}``."""
        if isinstance(value, int | float) and not isinstance(value, bool):
            return Signal(bias=self.as_number(value, where))
        if not isinstance(value, Mapping):
            raise self.fail(where, "must be a number or a table {bias, sin, steps}", value)
        unknown = set(value) - {"bias", "sin", "steps"}
        if unknown:
            raise self.fail(where, f"unknown keys {sorted(unknown)}; allowed: bias, sin, steps")
        sines = []
        for n, term in enumerate(value.get("sin", [])):
            w = f"{where}.sin[{n}]"
            if not isinstance(term, Mapping):
                raise self.fail(w, "must be a table {amp, omega, phase}", term)
            sines.append(
                Sine(
                    self.number(term, "amp", w + "."),
                    self.number(term, "omega", w + "."),
                    self.number(term, "phase", w + ".", default=0.0),
                )
            )
        steps = []
        for n, pair in enumerate(value.get("steps", [])):
            t, v = self.vector(pair, f"{where}.steps[{n}]", length=2)
            steps.append((t, v))
        return Signal(self.number(value, "bias", where + ".", default=0.0), tuple(sines), tuple(sorted(steps)))
