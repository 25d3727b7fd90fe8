"""Input checks of the estimator node as pure functions (no ROS): each returns None when the
sample is acceptable, or a short reason (the key under which the node counts rejections)."""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from typing import Generic, TypeVar

T = TypeVar("T")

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


class StampedHistory(Generic[T]):
    """The last `size` samples by stamp, to pair an IMU sample with the joint state of its time.

    Pairing by stamp instead of "whatever arrived last" makes the estimator's output a
    function of the messages alone: the same live and replayed from a bag, whichever of two
    topics the executor happens to serve first.
    """

    def __init__(self, size: int) -> None:
        self.size = size
        self._stamps: list[float] = []
        self._values: list[T] = []

    def add(self, stamp: float, value: T) -> None:
        """Append a sample (stamps increase: the caller rejects out-of-order ones); a sample
        with the newest stamp again replaces it (a later message about the same instant)."""
        if self._stamps and stamp == self._stamps[-1]:
            self._values[-1] = value
            return
        self._stamps.append(stamp)
        self._values.append(value)
        if len(self._stamps) > self.size:
            del self._stamps[0], self._values[0]

    def at(self, stamp: float) -> tuple[float, T] | None:
        """The newest sample stamped at or before `stamp`; the oldest if all are later; None if empty."""
        if not self._stamps:
            return None
        i = max(bisect.bisect_right(self._stamps, stamp + 1e-9) - 1, 0)
        return self._stamps[i], self._values[i]

    @property
    def newest_stamp(self) -> float | None:
        return self._stamps[-1] if self._stamps else None

    def clear(self) -> None:
        self._stamps.clear()
        self._values.clear()
