"""Pure timing of bag replay: when each recorded message is due, what /clock says meanwhile.

All times are integer nanoseconds. "Bag time" is a message's recorded log time (receive
time when it was recorded); "wall time" is the player's monotonic clock. Replay at rate r
maps bag time b to wall time  w = w0 + (b - b0) / r , and back  b = b0 + (w - w0) * r ,
where b0 is the first message's log time and w0 the wall time playback started.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


def validate_rate(rate: float, name: str = "rate") -> float:
    """The rate as a float; ValueError naming the argument unless finite and > 0."""
    try:
        value = float(rate)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a number, got {rate!r}") from err
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be finite and > 0, got {rate!r}")
    return value


@dataclass(frozen=True)
class Schedule:
    """The affine map between bag time and wall time for one playback."""

    bag_start_ns: int  # b0: log time of the first message played
    wall_start_ns: int  # w0: player clock when that message is due
    rate: float = 1.0  # > 1 plays faster than recorded

    def __post_init__(self) -> None:
        validate_rate(self.rate)

    def wall_due(self, bag_ns: int) -> int:
        """Wall time at which a message with log time bag_ns is published."""
        return self.wall_start_ns + round((bag_ns - self.bag_start_ns) / self.rate)

    def bag_time(self, wall_ns: int) -> int:
        """Bag time at wall time wall_ns (what /clock publishes); never before b0."""
        return self.bag_start_ns + max(0, round((wall_ns - self.wall_start_ns) * self.rate))


def clock_period_ns(clock_rate_hz: float) -> int:
    """Wall-time period of /clock messages for a publish rate in Hz (validated)."""
    return max(1, round(1e9 / validate_rate(clock_rate_hz, "clock rate")))


def next_wakeup_ns(due_ns: int, next_clock_ns: int | None) -> int:
    """When the player must wake next: the next message or the next /clock tick."""
    return due_ns if next_clock_ns is None else min(due_ns, next_clock_ns)


def split_ns(ns: int) -> tuple[int, int]:
    """Nanoseconds -> (sec, nanosec) as builtin_interfaces/Time holds them."""
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return sec, nanosec
