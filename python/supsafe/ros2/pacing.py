"""When the node ticks and when it sends its drive command again, without ROS.

The ackermann mux drops an input whose last message arrived more than its timeout ago (0.2 s on the
F1Tenth car): with one command per 10 Hz tick, a single late or lost message stops the car. So the
node sends each tick's command again between ticks, at ``drive_rate_hz`` — at least
:data:`MIN_MESSAGES_PER_TIMEOUT` messages inside the mux's timeout — but never a command older
than :attr:`DrivePacer.hold_s` (1.5 tick periods): when the ticks stop, the repeats stop too and the
mux times out as it should. The repeated message is the tick's own (same stamp, same command).

``tick_on``: ``timer`` ticks every period on the node's clock (the rclpy node's default);
``scan`` ticks right after the first scan that arrives at least 0.9 period after the last tick
(with a 40 Hz LiDAR, every 4th scan at 10 Hz): the observation is then a fresh scan, not one up to
a scan period old. When no scan starts a tick for 1.5 periods, a timer tick runs anyway (the
trainer's watchdog then decides whether the car stops).
"""

from __future__ import annotations

import math
from typing import Any

from ..errors import SupsafeError

__all__ = ["DrivePacer", "MUX_TIMEOUT_S", "MIN_MESSAGES_PER_TIMEOUT", "TICK_ON"]

#: The F1Tenth ackermann mux's input timeout [s].
MUX_TIMEOUT_S = 0.2
#: Drive messages the node sends inside one mux timeout, at least: three may be late or lost.
MIN_MESSAGES_PER_TIMEOUT = 4
#: What starts a tick.
TICK_ON = ("timer", "scan")


def _positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
        raise SupsafeError(f"parameter {name} must be a positive number, got {value!r}")
    return float(value)


class DrivePacer:
    """The tick and drive-message schedule of ``rate_hz`` ticks and ``drive_rate_hz`` drive
    messages under a mux that times out after ``mux_timeout_s`` (see the module docstring)."""

    def __init__(self, rate_hz: float, drive_rate_hz: float, mux_timeout_s: float = MUX_TIMEOUT_S,
                 tick_on: str = "timer") -> None:
        rate_hz = _positive("rate_hz", rate_hz)
        drive_rate_hz = _positive("drive_rate_hz", drive_rate_hz)
        self.mux_timeout_s = _positive("mux_timeout_s", mux_timeout_s)
        if tick_on not in TICK_ON:
            raise SupsafeError(f"parameter tick_on must be one of {', '.join(TICK_ON)}, got {tick_on!r}")
        self.tick_on = tick_on
        self.period_s = 1.0 / rate_hz
        self.drive_period_s = 1.0 / drive_rate_hz
        if self.period_s > self.mux_timeout_s / 2 + 1e-12:
            raise SupsafeError(f"rate_hz {rate_hz:g}: a tick every {self.period_s * 1e3:.0f} ms leaves less than two "
                               f"ticks in the mux's {self.mux_timeout_s:g} s timeout; use rate_hz >= "
                               f"{2 / self.mux_timeout_s:g}")
        if drive_rate_hz < rate_hz:
            raise SupsafeError(f"drive_rate_hz ({drive_rate_hz:g}) must be at least rate_hz ({rate_hz:g})")
        if self.drive_period_s * MIN_MESSAGES_PER_TIMEOUT > self.mux_timeout_s + 1e-12:
            raise SupsafeError(
                f"drive_rate_hz {drive_rate_hz:g}: a drive message every {self.drive_period_s * 1e3:.0f} ms is fewer "
                f"than {MIN_MESSAGES_PER_TIMEOUT} in the mux's {self.mux_timeout_s:g} s timeout (a late or lost "
                f"message would stop the car); use drive_rate_hz >= {MIN_MESSAGES_PER_TIMEOUT / self.mux_timeout_s:g}")
        #: A tick's command is sent again for at most this long after the tick.
        self.hold_s = 1.5 * self.period_s
        #: tick_on="scan": a scan starts a tick this long after the last one, at the earliest.
        self.scan_gap_s = 0.9 * self.period_s
        #: tick_on="scan": without a scan, a timer tick runs this long after the last tick.
        self.fallback_s = 1.5 * self.period_s
        self.last_tick: float | None = None
        self.next_tick: float | None = None
        self.last_sent: float | None = None
        self.message: Any = None
        self.repeats = 0

    def tick_on_scan(self, now: float) -> bool:
        """A scan arrived at ``now``: does it start a tick?"""
        return self.tick_on == "scan" and (self.last_tick is None or now - self.last_tick >= self.scan_gap_s)

    def timer_tick_due(self, now: float) -> bool:
        """Is a timer tick due at ``now``? (``timer``: every period from the first tick; ``scan``: the
        fallback when no scan started one.)"""
        if self.tick_on == "scan":
            return self.last_tick is not None and now - self.last_tick >= self.fallback_s
        return self.next_tick is None or now >= self.next_tick

    def ticked(self, now: float, message: Any) -> None:
        """A tick at ``now`` sent ``message``."""
        self.last_tick = self.last_sent = float(now)
        self.message = message
        if self.tick_on == "timer":
            nxt = now + self.period_s if self.next_tick is None else self.next_tick + self.period_s
            # a tick more than a period late starts the schedule again instead of catching up
            self.next_tick = nxt if nxt > now else now + self.period_s

    def repeat(self, now: float) -> Any:
        """The message to send again at ``now``, or None (not due yet, or the tick's command is
        older than :attr:`hold_s`)."""
        if self.message is None or self.last_tick is None or self.last_sent is None:
            return None
        if now - self.last_tick > self.hold_s or now - self.last_sent < self.drive_period_s * 0.999:
            return None
        self.last_sent = float(now)
        self.repeats += 1
        return self.message

    def next_event(self, now: float) -> float:
        """When the loop must look again at the latest (a timer tick or a repeat), for a loop that
        waits for messages with a timeout."""
        events = []
        if self.tick_on == "timer":
            events.append(now if self.next_tick is None else self.next_tick)
        elif self.last_tick is not None:
            events.append(self.last_tick + self.fallback_s)
        if self.message is not None and self.last_sent is not None and self.last_tick is not None \
                and self.last_sent + self.drive_period_s <= self.last_tick + self.hold_s:
            events.append(self.last_sent + self.drive_period_s)
        return min(events) if events else now + self.period_s
