"""Gaps in a recorded stream from the header stamps (pure)."""

from __future__ import annotations

import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from humanoid_common.bag_gaps import GapCount, header_stamp_ns


def test_the_header_stamp_is_read_from_the_serialized_bytes() -> None:
    msg = JointState(name=["a"], position=[1.0])
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1797901870, 221211606
    assert header_stamp_ns(serialize_message(msg)) == 1797901870 * 1_000_000_000 + 221211606
    assert header_stamp_ns(b"\x00\x01\x00") is None  # too short
    assert header_stamp_ns(b"\x00\x00\x00\x00" + bytes(8)) is None  # big endian: not read


def test_missing_messages_are_counted_from_the_stamp_intervals() -> None:
    counts = GapCount()
    for k in range(100):  # 10 ms period; 3 lost in a row at 20-22, 1 at 50
        if k not in (20, 21, 22, 50):
            counts.add(1_000_000_000 + k * 10_000_000)
    summary = counts.summary()
    assert (summary.received, summary.missing) == (96, 4)
    assert summary.period == pytest.approx(0.01) and summary.largest_gap == pytest.approx(0.04)
    assert "96 received, 4 missing by their stamps" in summary.line("/odom")
    steady = GapCount()
    for k in range(50):  # jitter within half a period is no gap
        steady.add(k * 10_000_000 + (3_000_000 if k % 2 else 0))
    assert steady.summary().missing == 0


def test_the_gait_phase_stamp_is_read_from_its_data_and_other_arrays_are_not_judged() -> None:
    import numpy as np
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    from humanoid_common import contract, wire
    from humanoid_common.bag_gaps import array_stamp_ns, stamp_reader

    values = np.zeros(len(contract.GAIT_PHASE_FIELDS))
    values[contract.GAIT_PHASE_FIELDS.index("stamp")] = 1797914385.655
    stamp = array_stamp_ns(wire.gait_phase_encoder().encode(values))
    assert stamp is not None and abs(stamp - 1797914385_655_000_000) < 1_000  # a float64 of s: ~0.24 us here
    contacts = Float64MultiArray(data=[1797914385.125, 100.0, 0.0])
    contacts.layout.dim = [MultiArrayDimension(label=contract.CONTACT_LABEL, size=3, stride=3)]
    stamp = array_stamp_ns(serialize_message(contacts))
    assert stamp is not None and abs(stamp - 1797914385_125_000_000) < 1_000
    unstamped = Float64MultiArray(data=[100.0, 0.0])
    unstamped.layout.dim = [MultiArrayDimension(label="right,left", size=2, stride=2)]
    assert array_stamp_ns(serialize_message(unstamped)) is None  # no stamp field: not judged
    assert array_stamp_ns(b"\x00\x01\x00\x00") is None  # not a message
    assert stamp_reader("std_msgs/msg/Float64MultiArray", False) is array_stamp_ns
    assert stamp_reader("geometry_msgs/msg/Twist", False) is None
