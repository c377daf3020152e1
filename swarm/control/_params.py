"""Validation helpers shared by the controllers.

Every error is a ``ValueError`` of the form ``controller.<name>: <problem> (got <value>)`` so
that the scenario loader can prefix it with the file name.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np


def fail(name: str, problem: str, value: Any = None) -> ValueError:
    got = f" (got {value!r})" if value is not None else ""
    return ValueError(f"controller.{name}: {problem}{got}")


KNOWN_KEYS: dict[str, frozenset[str]] = {}
"""Top-level parameter names of every controller kind (filled by the controller modules)."""


def register_keys(kind: str, keys: Iterable[str]) -> None:
    KNOWN_KEYS[kind] = frozenset(keys)


def reject_unknown(params: Mapping[str, Any], allowed: Iterable[str], kind: str, prefix: str = "") -> None:
    """Reject parameter names that ``kind`` does not know, naming them and listing the known ones.

    At the top level of the ``[controller]`` table (``prefix = ""``) names that belong to another
    registered controller kind are tolerated and ignored: one table may carry the parameters of
    several kinds, so that a variant or ``--controller`` can switch the kind of a scenario. A name
    that no kind knows (a typo) is an error.
    """
    allowed = sorted(allowed)
    others: set[str] = set()
    if not prefix:
        for other_kind, keys in KNOWN_KEYS.items():
            if other_kind != kind:
                others |= keys
    unknown = sorted(str(k) for k in params if k not in allowed and k not in others)
    if unknown:
        where = f"{prefix}{unknown[0]}"
        raise fail(
            where,
            f"unknown parameter{'s' if len(unknown) > 1 else ''} {', '.join(unknown)} for kind "
            f"{kind!r}; known: {', '.join(allowed)}",
        )


def number(
    params: Mapping[str, Any],
    name: str,
    default: float,
    *,
    positive: bool = False,
    non_negative: bool = False,
    prefix: str = "",
) -> float:
    """A finite real number (``positive``: > 0, ``non_negative``: >= 0)."""
    if name not in params:
        return default
    return as_number(params[name], prefix + name, positive=positive, non_negative=non_negative)


def as_number(value: Any, where: str, *, positive: bool = False, non_negative: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise fail(where, "must be a number", value)
    out = float(value)
    if not math.isfinite(out):
        raise fail(where, "must be finite", value)
    if positive and out <= 0:
        raise fail(where, "must be > 0", value)
    if non_negative and out < 0:
        raise fail(where, "must be >= 0", value)
    return out


def matrix(value: Any, where: str) -> np.ndarray:
    """A rectangular list of rows of finite numbers."""
    rows_ok = isinstance(value, list | tuple) and value and all(isinstance(r, list | tuple) for r in value)
    if not rows_ok:
        raise fail(where, "must be a non-empty list of rows", value)
    widths = {len(r) for r in value}
    if len(widths) != 1 or 0 in widths:
        raise fail(where, f"rows must be non-empty and of equal length, got lengths {sorted(widths)}", value)
    rows = [[as_number(v, f"{where}[{i}][{j}]") for j, v in enumerate(r)] for i, r in enumerate(value)]
    return np.array(rows, dtype=float)


def vector(value: Any, where: str, *, positive: bool = False) -> np.ndarray:
    if not isinstance(value, list | tuple) or not value:
        raise fail(where, "must be a non-empty list of numbers", value)
    items = [as_number(v, f"{where}[{i}]", positive=positive) for i, v in enumerate(value)]
    return np.array(items, dtype=float)


def positive_definite(value: Any, where: str, size: int) -> np.ndarray:
    """A list (the diagonal) or a ``size x size`` matrix that must be positive definite.

    For a non-symmetric matrix "positive definite" means ``x^T M x > 0`` for all ``x != 0``,
    i.e. its symmetric part is positive definite.
    """
    if isinstance(value, list | tuple) and value and all(isinstance(r, list | tuple) for r in value):
        mat = matrix(value, where)
        if mat.shape != (size, size):
            shape = f"{mat.shape[0]}x{mat.shape[1]}"
            raise fail(where, f"must be {size}x{size} (m x m, m = rows of C), is {shape}", value)
    elif isinstance(value, int | float) and not isinstance(value, bool):
        mat = np.eye(size) * as_number(value, where, positive=True)
    else:
        diag = vector(value, where)
        if diag.size != size:
            raise fail(where, f"must have {size} diagonal entries (m = rows of C), has {diag.size}", value)
        mat = np.diag(diag)
    sym_min = float(np.linalg.eigvalsh(0.5 * (mat + mat.T)).min())
    if sym_min <= 0:
        raise fail(
            where, f"must be positive definite (smallest eigenvalue of the symmetric part is {sym_min:g})", value
        )
    return mat


def as_tuple_matrix(mat: np.ndarray) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(float(v) for v in row) for row in mat)
