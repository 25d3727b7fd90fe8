"""The velocity command as the planner sees it: validated, clamped, and decayed when it stops coming.

Pure (no ROS): the node feeds it cmd_vel values and the node clock's time in seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CommandLimits:
    """Bounds on the planar velocity command (m/s, s, m/s^2)."""

    max_speed: float = 2.0  # commands faster than this are clamped to it (Table I: U[-2, 2])
    reject_speed: float = 10.0  # faster than this is absurd: rejected, the previous command stays
    timeout: float = 0.5  # no command for this long starts the decay to zero
    deceleration: float = 4.0  # decay rate after the timeout, m/s^2 (2 m/s -> 0 in 0.5 s)

    def __post_init__(self) -> None:
        for name in ("max_speed", "reject_speed", "timeout", "deceleration"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"command {name} must be finite and positive, got {value}")
        if self.reject_speed < self.max_speed:
            raise ValueError("command reject_speed must be >= max_speed")


class CommandFilter:
    """Holds the last accepted command and when it arrived."""

    def __init__(self, limits: CommandLimits) -> None:
        self.limits = limits
        self._last = np.zeros(2)
        self._stamp: float | None = None

    def receive(self, values: tuple[float, ...], now: float) -> str | None:
        """Offer a command; values[:2] = (v_x, v_y) m/s, the rest must be finite too.

        Returns None when accepted, else the reason it was rejected (the previous
        command and its timeout are kept).
        """
        if not all(math.isfinite(v) for v in values):
            return f"non-finite cmd_vel {values}"
        command = np.array(values[:2], dtype=float)
        speed = float(np.linalg.norm(command))
        if speed > self.limits.reject_speed:
            return f"absurd cmd_vel speed {speed:.3g} m/s > {self.limits.reject_speed} m/s"
        if speed > self.limits.max_speed:
            command *= self.limits.max_speed / speed
        self._last, self._stamp = command, now
        return None

    def value(self, now: float) -> np.ndarray:
        """The command (2,) m/s at time now (s): the last one, linearly decayed to zero after the timeout."""
        if self._stamp is None:
            return np.zeros(2)
        late = now - self._stamp - self.limits.timeout
        speed = float(np.linalg.norm(self._last))
        if late <= 0.0 or speed == 0.0:
            return self._last.copy()
        return self._last * max(0.0, 1.0 - self.limits.deceleration * late / speed)

    def timed_out(self, now: float) -> bool:
        """True when no command has arrived for longer than the timeout (or none ever did)."""
        return self._stamp is None or now - self._stamp > self.limits.timeout
