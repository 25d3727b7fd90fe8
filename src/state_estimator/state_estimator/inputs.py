"""Input checks of the estimator node as pure functions (no ROS): each returns None when the
sample is acceptable, or a short reason (the key under which the node counts rejections)."""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

T = TypeVar("T")
S = TypeVar("S")

QUAT_NORM_TOLERANCE = 0.1  # |‖q‖ - 1| above this is not an orientation (a driver bug, not noise)


def stamp_problem(stamp: float, last_stamp: float | None, now: float, max_age: float,
                  max_lead: float | None = None) -> str | None:
    """'out_of_order' if stamp <= the last accepted stamp (s); 'stale' if it is more than
    max_age s behind now, 'future' if more than max_lead (default max_age) s ahead: a wrong
    clock or a forged stamp, and accepting it would make every later sample look out of
    order until the clock caught up; max_age <= 0 disables both (replay); None if acceptable."""
    if not math.isfinite(stamp):
        return "bad_stamp"
    if last_stamp is not None and stamp <= last_stamp:
        return "out_of_order"
    if max_age > 0.0 and now - stamp > max_age:
        return "stale"
    if max_age > 0.0 and stamp - now > (max_age if max_lead is None else max_lead):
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
    """The last `size` samples by stamp, to pair an IMU sample with the joint state (or gait
    phase) of its time: pairing by stamp instead of "whatever arrived last"."""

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

    def before(self, stamp: float) -> tuple[float, T] | None:
        """The newest sample stamped strictly before `stamp` (by more than 1 ns); None if none."""
        i = bisect.bisect_left(self._stamps, stamp - 1e-9) - 1
        return (self._stamps[i], self._values[i]) if i >= 0 else None

    @property
    def newest_stamp(self) -> float | None:
        return self._stamps[-1] if self._stamps else None

    def clear(self) -> None:
        self._stamps.clear()
        self._values.clear()


@dataclass
class PairedImu(Generic[S, T]):
    """An IMU sample released for filtering with the joint sample of its time (None: none yet)."""

    stamp: float
    imu: S
    joints: tuple[float, T] | None


class ImuJointPairing(Generic[S, T]):
    """Pairs each IMU sample with the joint sample of its own stamp, whichever arrives first.

    A simulator publishes joint_states and imu/data with one stamp, a hardware bridge within a
    bus cycle of each other; which the node's executor serves first is chance. Pairing the IMU
    sample with whatever joints had arrived would use the previous joint sample (10 ms old at
    100 Hz) about as often as not, so the odometry would depend on arrival order: different
    live and replayed from a bag. An IMU sample that arrives before its joint sample is held
    until a joint sample stamped at or after it arrives, the next IMU sample arrives, or
    `wait` s have passed (release_due); then it takes the newest joint sample at or before its
    stamp. Samples are released in the order they arrived.
    """

    def __init__(self, history: int, wait: float) -> None:
        self.joints: StampedHistory[T] = StampedHistory(history)
        self.wait = wait
        self._pending: tuple[float, S, float] | None = None  # (stamp, imu sample, arrival time)

    def _release(self) -> list[PairedImu[S, T]]:
        if self._pending is None:
            return []
        stamp, imu, _ = self._pending
        self._pending = None
        return [PairedImu(stamp, imu, self.joints.at(stamp))]

    def _joints_reached(self, stamp: float) -> bool:
        newest = self.joints.newest_stamp
        return newest is not None and newest >= stamp - 1e-9

    def add_imu(self, stamp: float, imu: S, now: float) -> list[PairedImu[S, T]]:
        """Accept an IMU sample; the samples ready for filtering, oldest first."""
        released = self._release()  # the held sample's joint sample never came: it goes first
        self._pending = (stamp, imu, now)
        if self._joints_reached(stamp):
            released += self._release()
        return released

    def add_joints(self, stamp: float, joints: T) -> list[PairedImu[S, T]]:
        """Accept a joint sample; the held IMU sample if this one reaches its stamp."""
        self.joints.add(stamp, joints)
        if self._pending is not None and self._joints_reached(self._pending[0]):
            return self._release()
        return []

    @property
    def holding(self) -> bool:
        """An IMU sample is waiting for its joint sample."""
        return self._pending is not None

    def release_due(self, now: float) -> list[PairedImu[S, T]]:
        """The held IMU sample once it has waited `wait` s (its joint sample is late or lost)."""
        if self._pending is not None and now - self._pending[2] >= self.wait:
            return self._release()
        return []

    def release_held(self) -> list[PairedImu[S, T]]:
        """The held IMU sample now, however long it waited (the caller waited for its joints)."""
        return self._release()

    def clear(self) -> None:
        """Forget the joint history and the held sample (after a clock restart)."""
        self.joints.clear()
        self._pending = None


def quaternion_angle(a: Sequence[float], b: Sequence[float]) -> float:
    """Rotation angle (rad) between two unit quaternions (w, x, y, z): 2 acos |a . b|."""
    dot = abs(sum(x * y for x, y in zip(a, b, strict=True)))
    return 2.0 * math.acos(min(1.0, dot))


class JumpGate(Generic[T]):
    """Refuses a sample that moved farther from the last accepted one than a body can in the
    time between them: distance(new, last) > max_rate * dt + tolerance. One outlier is refused
    and the stream goes on from the last good sample; a jump that persists is real (a sensor
    re-zeroed, the robot lifted): a sample consistent with the refused one before it is
    accepted. After more than max_gap s without an accepted sample anything is accepted."""

    def __init__(self, distance: Callable[[T, T], float], max_rate: float, tolerance: float, max_gap: float) -> None:
        self.distance, self.max_rate, self.tolerance, self.max_gap = distance, max_rate, tolerance, max_gap
        self._accepted: tuple[float, T] | None = None
        self._refused: tuple[float, T] | None = None

    def _close(self, stamp: float, value: T, reference: tuple[float, T] | None) -> bool:
        if reference is None:
            return False
        dt = stamp - reference[0]
        return 0.0 <= dt <= self.max_gap and self.distance(value, reference[1]) <= self.max_rate * dt + self.tolerance

    def check(self, stamp: float, value: T) -> bool:
        """True (accepted) or False (refused: an implausible jump)."""
        first = self._accepted is None or not 0.0 <= stamp - self._accepted[0] <= self.max_gap
        if first or self._close(stamp, value, self._accepted) or self._close(stamp, value, self._refused):
            self._accepted, self._refused = (stamp, value), None
            return True
        self._refused = (stamp, value)
        return False

    def clear(self) -> None:
        self._accepted = self._refused = None
