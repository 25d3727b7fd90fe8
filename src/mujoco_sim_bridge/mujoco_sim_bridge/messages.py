"""Simulator samples -> contract messages (ROS types, no node state)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, PoseArray, Quaternion
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float32MultiArray, Float64MultiArray, MultiArrayDimension

from humanoid_common import contract, wire
from mujoco_sim_bridge.simulator import GroundTruth, ImuSample, JointSample
from mujoco_sim_bridge.terrain import Terrain


def sim_stamp(t: float) -> Time:
    """Simulation time t (s) as a ROS stamp."""
    ns = round(t * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def ros_quat(wxyz: np.ndarray) -> Quaternion:
    """MuJoCo (w, x, y, z) -> ROS Quaternion (x, y, z, w fields)."""
    return Quaternion(w=float(wxyz[0]), x=float(wxyz[1]), y=float(wxyz[2]), z=float(wxyz[3]))


class SensorEncoders:
    """The simulator's two sensor messages (500 Hz each), encoded straight to CDR bytes
    (humanoid_common.wire: no rclpy conversion); stamps are ROS Time messages."""

    def __init__(self, names: Sequence[str]) -> None:
        self._joints = wire.joint_state_encoder(names, ("position", "velocity", "effort"))
        imu = wire.message("sensor_msgs/msg/Imu")
        imu.header.frame_id = contract.FRAME_IMU
        self._imu = wire.FixedEncoder(imu, (*wire.STAMP, "orientation", "angular_velocity", "linear_acceleration"))

    def joint_state(self, sample: JointSample, stamp: Time) -> bytes:
        """JointState in joint order."""
        return self._joints.encode(stamp.sec, stamp.nanosec, sample.position, sample.velocity, sample.effort)

    def imu(self, sample: ImuSample, stamp: Time) -> bytes:
        """Imu in frame imu_link (orientation MuJoCo w, x, y, z -> ROS x, y, z, w)."""
        return self._imu.encode(stamp.sec, stamp.nanosec, sample.orientation[[1, 2, 3, 0]],
                                sample.angular_velocity, sample.linear_acceleration)


def clock_msg(stamp: Time) -> Clock:
    return Clock(clock=stamp)


def odom_msg(gt: GroundTruth, stamp: Time) -> Odometry:
    """True base state; like the estimator's odom: frame odom -> base_link, twist in odom (= world)."""
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = contract.FRAME_ODOM
    msg.child_frame_id = contract.FRAME_BASE
    p = gt.base_pos
    msg.pose.pose.position = Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
    msg.pose.pose.orientation = ros_quat(gt.base_quat)
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    lin.x, lin.y, lin.z = (float(v) for v in gt.base_lin_vel)
    ang.x, ang.y, ang.z = (float(v) for v in gt.base_ang_vel)
    return msg


def feet_msg(gt: GroundTruth, stamp: Time) -> PoseArray:
    """Sole poses [right, left] in odom (= world)."""
    msg = PoseArray()
    msg.header.stamp = stamp
    msg.header.frame_id = contract.FRAME_ODOM
    for pos, quat in zip(gt.sole_pos, gt.sole_quat, strict=True):
        point = Point(x=float(pos[0]), y=float(pos[1]), z=float(pos[2]))
        msg.poses.append(Pose(position=point, orientation=ros_quat(quat)))
    return msg


def contacts_msg(gt: GroundTruth, stamp: Time) -> Float64MultiArray:
    """contract.CONTACT_FIELDS: the stamp (s) of the sensor sample, then the right and left
    normal contact force (N)."""
    msg = Float64MultiArray(data=[wire.stamp_to_sec(stamp), *(float(v) for v in gt.contact_force)])
    size = len(contract.CONTACT_FIELDS)
    msg.layout.dim = [MultiArrayDimension(label=contract.CONTACT_LABEL, size=size, stride=size)]
    return msg


def height_map_msg(terrain: Terrain) -> Float32MultiArray:
    """The contract's height map: rows along y, columns along x, NaN in gaps."""
    grid = terrain.height_map()
    ny, nx = grid.shape
    msg = Float32MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(
            label=contract.encode_height_map_label("y", terrain.origin_y, terrain.resolution), size=ny, stride=ny * nx
        ),
        MultiArrayDimension(
            label=contract.encode_height_map_label("x", terrain.origin_x, terrain.resolution), size=nx, stride=nx
        ),
    ]
    msg.data = grid.ravel().tolist()
    return msg
