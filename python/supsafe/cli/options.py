"""Option parsing shared by the sub-commands: one message format for every bad value."""

from __future__ import annotations

from ..errors import SupsafeError


def int_option(name: str, text, minimum: int = 1) -> int:
    """`text` as an integer ≥ `minimum`, or a SupsafeError naming the option `--name`."""
    try:
        value = int(text)
    except (TypeError, ValueError):
        raise SupsafeError(f"--{name} must be an integer, got {text!r}") from None
    if value < minimum:
        raise SupsafeError(f"--{name} must be >= {minimum}, got {value}")
    return value
