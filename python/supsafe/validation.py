"""Checks of single configuration values, shared by every options class and constructor.

Each check returns the value converted (``float`` or ``int``) or raises
:class:`~supsafe.errors.SupsafeError` with a message that names the parameter and shows what was
given: ``name`` is the parameter as the user wrote it, with whatever prefix places it
(``"OnlineConfig.period_s"``, ``"track generator: width"``). Booleans are never numbers here
(``True`` is an ``int`` to Python, never a meant value for a count or a length).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Iterable, Mapping
from typing import Any, TypeVar

from .errors import SupsafeError

__all__ = [
    "finite_float",
    "float_in_range",
    "int_in_range",
    "known_fields",
    "non_negative_float",
    "non_negative_int",
    "one_of",
    "positive_float",
    "positive_int",
]

T = TypeVar("T")


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _is_int(value: Any) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def finite_float(name: str, value: Any) -> float:
    """``value`` as a float; it must be a finite real number."""
    if not _is_real(value) or not math.isfinite(value):
        raise SupsafeError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def float_in_range(name: str, value: Any, *, lo: float | None = None, lo_open: bool = False,
                   hi: float | None = None, hi_open: bool = False) -> float:
    """A finite float within the bounds given (``lo``/``hi`` inclusive unless ``*_open``)."""
    v = finite_float(name, value)
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise SupsafeError(f"{name} must be {'>' if lo_open else '>='} {lo}, got {value!r}")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        raise SupsafeError(f"{name} must be {'<' if hi_open else '<='} {hi}, got {value!r}")
    return v


def positive_float(name: str, value: Any) -> float:
    """A finite float > 0."""
    if not _is_real(value):
        raise SupsafeError(f"{name} must be a number, got {value!r}")
    if not math.isfinite(value) or value <= 0:
        raise SupsafeError(f"{name} must be finite and > 0, got {value!r}")
    return float(value)


def non_negative_float(name: str, value: Any) -> float:
    """A finite float >= 0."""
    if not _is_real(value):
        raise SupsafeError(f"{name} must be a number, got {value!r}")
    if not math.isfinite(value) or value < 0:
        raise SupsafeError(f"{name} must be finite and >= 0, got {value!r}")
    return float(value)


def positive_int(name: str, value: Any) -> int:
    """An integer > 0 (a float, even a whole one, is refused: a count is written as an integer)."""
    if not _is_int(value) or value <= 0:
        raise SupsafeError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def non_negative_int(name: str, value: Any) -> int:
    """An integer >= 0."""
    if not _is_int(value) or value < 0:
        raise SupsafeError(f"{name} must be a non-negative integer, got {value!r}")
    return int(value)


def int_in_range(name: str, value: Any, lo: int, hi: int | None = None) -> int:
    """An integer in ``[lo, hi]`` (no upper bound when ``hi`` is None)."""
    if not _is_int(value):
        raise SupsafeError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if v < lo or (hi is not None and v > hi):
        raise SupsafeError(f"{name} must be in [{lo}, {hi if hi is not None else 'inf'}], got {value!r}")
    return v


def one_of(name: str, value: T, choices: Iterable[T]) -> T:
    """``value`` if it is one of ``choices``."""
    options = list(choices)
    if value not in options:
        raise SupsafeError(f"{name} must be one of {', '.join(map(str, options))}, got {value!r}")
    return value


def known_fields(cls: type, values: Mapping[str, Any]) -> dict:
    """A copy of ``values`` after checking that every key is a field of the dataclass ``cls`` (a
    config read back from a file: a misspelt or stale field is an error, not silently dropped)."""
    unknown = set(values) - {f.name for f in dataclasses.fields(cls)}
    if unknown:
        raise SupsafeError(f"{cls.__name__}: unknown fields {sorted(unknown)}")
    return dict(values)
