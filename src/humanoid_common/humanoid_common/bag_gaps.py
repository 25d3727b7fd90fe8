"""Gaps in a recorded stream, from the messages' own header stamps (no ROS).

A topic published on a schedule (sensors, odom, targets: one message per period, each
stamped with its instant) shows a lost message as a stamp interval of about two periods or
more. The period is the median interval of what arrived; each interval longer than
GAP_FACTOR periods counts round(interval / period) - 1 messages missing. The stamp is the
header's, or for the contract's gait_phase (no header) its `stamp` field; other topics
without a header (cmd_vel) are not judged.
"""

from __future__ import annotations

import re
import struct
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from humanoid_common import contract, wire

GAP_FACTOR = 1.5  # an interval longer than this many periods holds a lost message
_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time: int32 sec, uint32 nanosec
CDR_LITTLE_ENDIAN = (0, 1)  # the encapsulation's first two bytes: CDR, little endian


def header_stamp_ns(cdr: bytes | memoryview) -> int | None:
    """The header stamp (ns) of a CDR-serialized message whose first field is a
    std_msgs/Header: after the 4-byte encapsulation, int32 sec and uint32 nanosec. None
    for a big-endian or too short message."""
    if len(cdr) < 12 or tuple(cdr[:2]) != CDR_LITTLE_ENDIAN:
        return None
    sec, nanosec = _STAMP.unpack_from(cdr, 4)
    return sec * 1_000_000_000 + nanosec


def array_stamp_ns(cdr: bytes | memoryview) -> int | None:
    """The stamp (ns) of a std_msgs/Float64MultiArray whose layout names "stamp" as its first
    field (the contract's gait phase and contact forces: data[0], s); None for any other
    array or bytes that are not one."""
    try:
        msg = wire.decode(cdr, "std_msgs/msg/Float64MultiArray")
    except wire.MalformedMessageError:
        return None
    if not msg.layout.dim or msg.layout.dim[0].label.split(",")[0] != contract.STAMP_FIELD or len(msg.data) < 1:
        return None
    stamp = float(msg.data[0])
    return round(stamp * 1e9) if np.isfinite(stamp) else None


def stamp_reader(msgtype: str, header_first: bool) -> Callable[[bytes | memoryview], int | None] | None:
    """How to read the stamp of a topic's messages (header first, or a stamped array), or None."""
    if header_first:
        return header_stamp_ns
    if msgtype == "std_msgs/msg/Float64MultiArray":
        return array_stamp_ns
    return None


@dataclass
class GapCount:
    """One topic's stamps as they arrived; the summary judges them."""

    stamps: list[int] = field(default_factory=list)  # ns

    def add(self, stamp_ns: int) -> None:
        self.stamps.append(stamp_ns)

    def summary(self) -> GapSummary:
        received = len(self.stamps)
        if received < 3:
            return GapSummary(received, 0, 0.0, 0.0)
        intervals = np.diff(np.sort(np.array(self.stamps, dtype=np.int64))) * 1e-9
        period = float(np.median(intervals))
        if period <= 0.0:
            return GapSummary(received, 0, float(intervals.max()), period)
        long = intervals[intervals > GAP_FACTOR * period]
        missing = int(np.sum(np.round(long / period) - 1))
        return GapSummary(received, missing, float(intervals.max()), period)


@dataclass(frozen=True)
class GapSummary:
    received: int
    missing: int  # messages the stamps say should have been there
    largest_gap: float  # s, the longest stamp interval
    period: float  # s, the median stamp interval

    def line(self, topic: str) -> str:
        if self.received < 3:
            return f"{topic}: {self.received} received, too few to judge gaps"
        return (f"{topic}: {self.received} received, {self.missing} missing by their stamps "
                f"(period {1e3 * self.period:.1f} ms, largest interval {1e3 * self.largest_gap:.1f} ms)")


def recorded_gap_lines(metadata_yaml: str) -> list[str]:
    """The per-topic gap lines bag_record wrote into a bag's metadata.yaml (custom_data
    'gaps'); [] when it has none."""
    import yaml

    info = (yaml.safe_load(metadata_yaml) or {}).get("rosbag2_bagfile_information", {})
    text = (info.get("custom_data") or {}).get("gaps", "")
    return [line for line in str(text).splitlines() if line.strip()]


def missing_of(line: str) -> int:
    """The missing count of one gap line (0 for a topic too short to judge)."""
    found = re.search(r", (\d+) missing by their stamps", line)
    return int(found.group(1)) if found else 0
