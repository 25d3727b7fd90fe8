"""Messages -> the pipeline's samples, one decoder per input topic, shared by the node and the
offline replay so both hand the pipeline the same numbers for the same bytes. Works on rclpy
messages and on humanoid_common.wire's decoded ones alike (the same field names)."""

from __future__ import annotations

from typing import Any

from humanoid_common import contract
from humanoid_common.contract import joint_vector
from humanoid_common.wire import stamp_to_sec
from state_estimator.pipeline import ImuSample, JointSample


def imu_sample(msg: Any) -> ImuSample:
    """A sensor_msgs/Imu as an ImuSample (the message travels along for publishing)."""
    o, g, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    return ImuSample(stamp_to_sec(msg.header.stamp), (float(o.w), float(o.x), float(o.y), float(o.z)),
                     (float(g.x), float(g.y), float(g.z)), (float(a.x), float(a.y), float(a.z)), msg)


def joint_sample(msg: Any, index_of: dict[str, int]) -> JointSample:
    """A sensor_msgs/JointState mapped by name onto the robot's joint order; ValueError naming
    what is wrong (unknown or missing joints, NaN, lengths)."""
    size = len(index_of)
    return JointSample(stamp_to_sec(msg.header.stamp), joint_vector(msg, "position", index_of, size),
                       joint_vector(msg, "velocity", index_of, size))


def gait_phase_fields(msg: Any) -> dict[str, float]:
    """A gait_phase Float64MultiArray's fields (contract.decode_gait_phase); ValueError for a
    layout that is not the contract's."""
    label = msg.layout.dim[0].label if len(msg.layout.dim) else contract.GAIT_PHASE_LABEL
    return contract.decode_gait_phase([float(v) for v in msg.data], label)
