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
        wanted = {1: "a positive integer", 0: "a non-negative integer"}.get(minimum, f">= {minimum}")
        raise SupsafeError(f"--{name} must be {wanted}, got {value}")
    return value


def optional_int_option(name: str, text, minimum: int = 1) -> int | None:
    """int_option, or None when the option was not given."""
    return None if text is None else int_option(name, text, minimum)
