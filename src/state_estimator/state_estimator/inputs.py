"""Input checks of the estimator node as pure functions (no ROS): each returns None when the
sample is acceptable, or a short reason (the key under which the node counts rejections)."""

from __future__ import annotations

import math
from collections.abc import Sequence

QUAT_NORM_TOLERANCE = 0.1  # |‖q‖ - 1| above this is not an orientation (a driver bug, not noise)


def stamp_problem(stamp: float, last_stamp: float | None, now: float, max_age: float) -> str | None:
    """'out_of_order' if stamp <= the last accepted stamp (s); 'stale' if it is more than
    max_age s behind now, 'future' if more than max_age s ahead (a wrong clock: accepting it
    would make every later sample look out of order); max_age <= 0 disables both; None if
    acceptable."""
    if not math.isfinite(stamp):
        return "bad_stamp"
    if last_stamp is not None and stamp <= last_stamp:
        return "out_of_order"
    if max_age > 0.0 and now - stamp > max_age:
        return "stale"
    if max_age > 0.0 and stamp - now > max_age:
        return "future"
    return None


def imu_problem(quat_wxyz: Sequence[float], gyro: Sequence[float], accel: Sequence[float]) -> str | None:
    """'non_finite' for NaN/inf anywhere, 'bad_quaternion' for a norm far from 1, else None."""
    values = [*quat_wxyz, *gyro, *accel]
    if not all(math.isfinite(v) for v in values):
        return "non_finite"
    norm = math.sqrt(sum(v * v for v in quat_wxyz))
    if abs(norm - 1.0) > QUAT_NORM_TOLERANCE:
        return "bad_quaternion"
    return None


class RejectCounter:
    """Counts rejected samples per '<source>.<reason>' key."""

    def __init__(self) -> None:
        self.counts: dict[str, int] = {}

    def add(self, source: str, reason: str) -> int:
        key = f"{source}.{reason}"
        self.counts[key] = self.counts.get(key, 0) + 1
        return self.counts[key]

    @property
    def total(self) -> int:
        return sum(self.counts.values())
