"""Samples -> contract messages: quaternion order, frames, stamps, encoded sensor messages."""

from __future__ import annotations

import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu, JointState

from humanoid_common import contract
from humanoid_common.robot import load_robot_config
from mujoco_sim_bridge import messages
from mujoco_sim_bridge.simulator import Simulator

ROBOT = load_robot_config()


def test_sim_stamp_splits_seconds_without_float_drift() -> None:
    stamp = messages.sim_stamp(12.345)
    assert (stamp.sec, stamp.nanosec) == (12, 345_000_000)
    assert messages.sim_stamp(0.1 * 3).nanosec == 300_000_000


def test_messages_carry_the_simulator_state_in_ros_conventions() -> None:
    sim = Simulator(ROBOT)
    sim.release()
    sim.data.qpos[3:7] = [np.cos(0.1), 0.0, 0.0, np.sin(0.1)]  # yawed 0.2 rad: w x y z
    sim.data.qvel[0:6] = [0.1, 0.2, 0.0, 0.0, 0.0, 0.5]
    sim.forward()
    stamp = messages.sim_stamp(sim.time)
    encoders = messages.SensorEncoders(ROBOT.joint_names)
    imu = deserialize_message(encoders.imu(sim.imu(), stamp), Imu)
    assert (imu.header.stamp.sec, imu.header.stamp.nanosec) == (stamp.sec, stamp.nanosec)
    assert imu.header.frame_id == contract.FRAME_IMU
    np.testing.assert_allclose([imu.orientation.w, imu.orientation.z], [np.cos(0.1), np.sin(0.1)])
    assert imu.angular_velocity.z == 0.5
    gt = sim.ground_truth()
    odom = messages.odom_msg(gt, stamp)
    assert (odom.header.frame_id, odom.child_frame_id) == (contract.FRAME_ODOM, contract.FRAME_BASE)
    assert odom.pose.pose.orientation.z == np.sin(0.1) and odom.twist.twist.linear.y == 0.2
    feet = messages.feet_msg(gt, stamp)
    assert len(feet.poses) == 2 and feet.poses[0].position.y < 0 < feet.poses[1].position.y  # right, left
    contacts = messages.contacts_msg(gt, stamp)
    assert contacts.layout.dim[0].label == "stamp,right,left" == contract.CONTACT_LABEL
    assert list(contacts.data) == [stamp.sec + 1e-9 * stamp.nanosec, *gt.contact_force]
    joints = deserialize_message(encoders.joint_state(sim.joint_state(), stamp), JointState)
    assert list(joints.name) == list(ROBOT.joint_names) and joints.header.stamp.nanosec == stamp.nanosec
    np.testing.assert_allclose(joints.position, sim.data.qpos[7:])
    np.testing.assert_allclose(joints.velocity, sim.data.qvel[6:])
    assert len(joints.effort) == ROBOT.num_joints
