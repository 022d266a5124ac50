"""Numbers in the CLI's human-readable output: a precision that fits the unit, counts with the right
plural. JSON output does not come through here: it keeps every digit."""

from __future__ import annotations

import math

__all__ = ["count", "metres", "seconds", "percent", "rate", "number", "figure"]

#: nouns whose plural is not noun + "s"
_PLURALS = {"crash": "crashes", "lap": "laps", "pass": "passes", "process": "processes", "entry": "entries"}


def count(n: int, noun: str, plural: str | None = None) -> str:
    """``1 crash``, ``2 crashes``, ``1,200 steps``: an integer count and its noun."""
    many = plural or _PLURALS.get(noun, noun + "s")
    return f"{n:,} {noun if n == 1 else many}"


def number(x: float | None, digits: int = 3) -> str:
    """``x`` to ``digits`` significant digits, in plain notation where it stays short (0.05, 10,
    1234.5 → 1235); ``n/a`` for None or NaN."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    if isinstance(x, int):
        return str(x)
    if math.isinf(x) or x == 0:
        return f"{x:g}"
    magnitude = math.floor(math.log10(abs(x)))
    if magnitude < -4 or magnitude >= 15:
        return f"{x:.{digits}g}"
    if magnitude >= digits:
        return f"{x:.0f}"
    text = f"{x:.{digits - 1 - magnitude}f}"
    return text.rstrip("0").rstrip(".") if "." in text else text


def metres(x: float | None, decimals: int = 2) -> str:
    """A length with a fixed number of decimals (``17.00 m``); a grid resolution such as
    0.050000000000000003 reads ``0.05 m`` with :func:`number` instead."""
    return "n/a" if x is None else f"{x:.{decimals}f} m"


def seconds(s: float | None) -> str:
    """A duration: ``0.12 s`` under 10 s, ``12.3 s`` under 1000 s, ``1234 s`` above."""
    if s is None or math.isnan(s):
        return "n/a"
    if abs(s) < 10:
        return f"{s:.2f} s"
    return f"{s:.1f} s" if abs(s) < 1000 else f"{s:.0f} s"


def percent(fraction: float | None, decimals: int = 1) -> str:
    """A fraction as a percentage: 0.4567 → ``45.7 %``."""
    return "n/a" if fraction is None else f"{100.0 * fraction:.{decimals}f} %"


def rate(hz: float) -> str:
    """A rate in Hz: ``10 Hz``, ``9.87 Hz``."""
    return f"{number(hz, 3)} Hz"


def figure(value) -> str:
    """A measured figure of any type (``supsafe bench``): floats to 4 significant digits, integers
    with thousands separators, lists and dicts element by element, anything else as str."""
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, int):
        return f"{value:,}"
    if isinstance(value, float):
        return number(value, 4)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(figure(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {figure(v)}" for k, v in value.items()) + "}"
    return str(value)
