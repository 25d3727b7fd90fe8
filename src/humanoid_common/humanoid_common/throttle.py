"""Warnings throttled per kind (no ROS): a node that refuses many samples of one kind says
so at most once a period, and a refusal of another kind in that period is still said.
(rclpy's throttle_duration_sec throttles per call site: one call site reporting every kind
would hide the second kind behind the first.) Used by the simulator, the estimator, the
planner and the policy."""

from __future__ import annotations

from collections.abc import Hashable


class KindThrottle:
    """`due(kind, now)`: True at most once per `period` s of `now` for each kind."""

    def __init__(self, period: float) -> None:
        if not period >= 0.0:
            raise ValueError(f"throttle period must be >= 0, got {period}")
        self.period = period
        self._last: dict[Hashable, float] = {}

    def due(self, kind: Hashable, now: float) -> bool:
        last = self._last.get(kind)
        if last is not None and now - last < self.period:
            return False
        self._last[kind] = now
        return True
