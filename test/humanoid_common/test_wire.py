"""wire: rosbags' CDR codec against rclpy's serialisation of the same messages."""

from __future__ import annotations

import array

import numpy as np
import pytest
from geometry_msgs.msg import Pose, PoseArray
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from humanoid_common import wire

NAMES = [f"joint_{k}" for k in range(12)]


def _joint_state() -> JointState:
    msg = JointState(name=NAMES)
    msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id = 17, 250_000_000, "base_link"
    msg.position = array.array("d", np.linspace(-1.0, 1.0, 12))
    msg.velocity = array.array("d", np.arange(12.0))
    return msg


def test_rclpy_bytes_decode_to_the_same_fields() -> None:
    js = wire.decode(serialize_message(_joint_state()), "sensor_msgs/msg/JointState")
    assert (js.header.stamp.sec, js.header.stamp.nanosec, js.header.frame_id) == (17, 250_000_000, "base_link")
    assert js.name == NAMES
    np.testing.assert_array_equal(js.position, np.linspace(-1.0, 1.0, 12))
    np.testing.assert_array_equal(js.velocity, np.arange(12.0))
    assert js.effort.shape == (0,)
    targets = JointState(name=NAMES, position=[0.5] * 12)  # the policy's shape: empty trailing sequences
    assert list(wire.decode(serialize_message(targets), "sensor_msgs/msg/JointState").position) == [0.5] * 12

    odom = Odometry(child_frame_id="base_link")
    odom.pose.pose.position.x, odom.pose.pose.orientation.z, odom.twist.twist.angular.z = 1.5, 0.6, -0.25
    odom.pose.covariance[7] = 3.0
    got = wire.decode(serialize_message(odom), "nav_msgs/msg/Odometry")
    assert (got.child_frame_id, got.pose.pose.position.x, got.pose.pose.orientation.z) == ("base_link", 1.5, 0.6)
    assert got.pose.pose.orientation.w == 1.0 and got.twist.twist.angular.z == -0.25 and got.pose.covariance[7] == 3.0

    imu = Imu()
    imu.linear_acceleration.z, imu.angular_velocity.x = 9.81, 0.1
    got = wire.decode(serialize_message(imu), "sensor_msgs/msg/Imu")
    assert (got.linear_acceleration.z, got.angular_velocity.x) == (9.81, 0.1)

    phase = Float64MultiArray(data=[0.25, -1.0])
    phase.layout.dim = [MultiArrayDimension(label="a,b", size=2, stride=2)]
    got = wire.decode(serialize_message(phase), "std_msgs/msg/Float64MultiArray")
    assert got.layout.dim[0].label == "a,b" and list(got.data) == [0.25, -1.0]

    feet = PoseArray(poses=[Pose(), Pose()])
    feet.poses[1].position.y = -0.1
    got = wire.decode(serialize_message(feet), "geometry_msgs/msg/PoseArray")
    assert len(got.poses) == 2 and got.poses[1].position.y == -0.1 and got.poses[0].orientation.w == 1.0


def test_built_messages_encode_to_bytes_rclpy_reads() -> None:
    for type_name, cls in (("nav_msgs/msg/Odometry", Odometry), ("sensor_msgs/msg/JointState", JointState),
                           ("sensor_msgs/msg/Imu", Imu), ("geometry_msgs/msg/PoseArray", PoseArray)):
        assert deserialize_message(wire.encode(wire.message(type_name)), cls) == cls()  # ROS defaults, w = 1
    msg = wire.message("sensor_msgs/msg/JointState", name=NAMES[:2], position=np.array([0.5, -0.5]))
    msg.header.stamp.sec = 3
    back = deserialize_message(wire.encode(msg), JointState)
    assert back.name == NAMES[:2] and list(back.position) == [0.5, -0.5] and back.header.stamp.sec == 3


@pytest.mark.parametrize("raw", [
    b"",  # no encapsulation header
    b"\x07\x07\x00\x00" + bytes(64),  # an encapsulation CDR does not have
    b"\x00\x01\x00\x00\x01\x00",  # truncated inside the header
    serialize_message(_joint_state())[:100],  # cut in the names
    b"\x00\x01\x00\x00" + bytes(8) + b"\xff\xff\xff\x7f",  # a frame_id of 2^31 bytes
])
def test_bytes_that_are_not_a_message_raise_one_error(raw: bytes) -> None:
    with pytest.raises(wire.MalformedMessageError, match="not a sensor_msgs/msg/JointState"):
        wire.decode(raw, "sensor_msgs/msg/JointState")


def test_fixed_encoders_write_each_field_where_rclpy_reads_it() -> None:
    odom = wire.message("nav_msgs/msg/Odometry", child_frame_id="base_link")
    odom.header.frame_id = "odom"
    encoder = wire.FixedEncoder(odom, (*wire.STAMP, "pose.pose", "pose.covariance", "twist.twist"))
    raw = encoder.encode(12, 5_000, [1.0, 2.0, 3.0, 0.0, 0.0, 0.6, 0.8], np.arange(36.0), np.arange(6.0) - 3.0)
    got = deserialize_message(raw, Odometry)
    assert (got.header.stamp.sec, got.header.stamp.nanosec, got.header.frame_id) == (12, 5_000, "odom")
    assert (got.pose.pose.position.z, got.pose.pose.orientation.z, got.pose.pose.orientation.w) == (3.0, 0.6, 0.8)
    assert list(got.pose.covariance) == list(range(36)) and got.twist.twist.angular.z == 2.0
    assert got.child_frame_id == "base_link" and list(got.twist.covariance) == [0.0] * 36  # not a field: template

    joints = deserialize_message(wire.joint_state_encoder(NAMES, ("position",)).encode(3, 7, np.arange(12.0)),
                                 JointState)
    assert joints.name == NAMES and list(joints.position) == list(range(12)) and not joints.velocity

    feet = deserialize_message(wire.pose_array_encoder(2, "odom").encode(
        1, 0, wire.yaw_pose([0.0, -0.1, 0.0], 0.0), wire.yaw_pose([0.3, 0.1, 0.02], np.pi / 2)), PoseArray)
    assert feet.header.frame_id == "odom" and feet.poses[1].position.x == 0.3
    assert feet.poses[1].orientation.z == pytest.approx(np.sqrt(0.5)) and feet.poses[0].orientation.w == 1.0

    phase = deserialize_message(wire.gait_phase_encoder().encode(np.arange(9.0)), Float64MultiArray)
    assert phase.layout.dim[0].label.startswith("stamp,phase") and list(phase.data) == list(range(9))


def test_a_fixed_encoder_refuses_unknown_fields_and_values_of_another_length() -> None:
    with pytest.raises(ValueError, match="no field"):
        wire.joint_state_encoder(NAMES, ("position", "temperature"))
    encoder = wire.joint_state_encoder(NAMES, ("position",))
    with pytest.raises(ValueError):
        encoder.encode(0, 0, np.zeros(11))  # 11 values for 12 names
    with pytest.raises(ValueError):
        encoder.encode(0, 0)  # a field missing


def test_stamp_fields_split_seconds_without_float_drift() -> None:
    assert wire.stamp_fields(12.345) == (12, 345_000_000)
    assert wire.stamp_fields(0.1 * 3) == (0, 300_000_000)
