"""The command filter (pure) and the node's message decoders (no process, no discovery)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import Pose, PoseArray
from nav_msgs.msg import Odometry
from std_msgs.msg import Float32MultiArray, MultiArrayDimension

from humanoid_common import contract
from lip_footstep_planner import ros_convert
from lip_footstep_planner.command import CommandFilter, CommandLimits


def test_command_filter_rejects_clamps_and_decays() -> None:
    f = CommandFilter(CommandLimits(max_speed=2.0, reject_speed=10.0, timeout=0.5, deceleration=4.0))
    np.testing.assert_allclose(f.value(0.0), 0.0)  # nothing received: step in place
    assert f.receive((1.0, 0.0, 0.0, 0.0, 0.0, 0.0), 0.0) is None
    assert "non-finite" in str(f.receive((math.nan, 0.0), 0.1))
    assert "non-finite" in str(f.receive((0.0, 0.0, 0.0, 0.0, 0.0, math.inf), 0.1))
    assert "absurd" in str(f.receive((30.0, 0.0), 0.1))
    np.testing.assert_allclose(f.value(0.5), [1.0, 0.0])  # rejected ones leave the last command
    np.testing.assert_allclose(f.value(0.6), [0.6, 0.0])  # 0.1 s late at 4 m/s^2
    np.testing.assert_allclose(f.value(0.8), [0.0, 0.0])
    assert f.timed_out(0.8)
    assert f.receive((3.0, 4.0), 1.0) is None
    np.testing.assert_allclose(f.value(1.0), [1.2, 1.6])  # clamped to 2 m/s, direction kept
    with pytest.raises(ValueError, match="reject_speed"):
        CommandLimits(max_speed=3.0, reject_speed=2.0)


def height_map_msg(rows: int = 2, cols: int = 3, labels: tuple[str, str] | None = None) -> Float32MultiArray:
    msg = Float32MultiArray(data=[float(v) for v in range(rows * cols)])
    y, x = labels or (contract.encode_height_map_label("y", -1.0, 0.5), contract.encode_height_map_label("x", 2.0, 0.5))
    msg.layout.dim = [MultiArrayDimension(label=y, size=rows, stride=rows * cols),
                      MultiArrayDimension(label=x, size=cols, stride=cols)]
    return msg


def test_height_map_message_decodes_with_the_contract_axes() -> None:
    hm = ros_convert.height_map(height_map_msg())
    assert hm.shape == (2, 3) and (hm.origin_x, hm.origin_y, hm.resolution) == (2.0, -1.0, 0.5)
    assert hm.height_at(np.array([3.0, -0.5])) == 5.0  # row 1, column 2
    for bad in (height_map_msg(labels=("x:origin=0:resolution=1", "y:origin=0:resolution=1")),
                height_map_msg(labels=("y:nonsense", "x:origin=0:resolution=1")),
                height_map_msg(labels=("y:origin=0:resolution=1", "x:origin=0:resolution=0.5"))):
        with pytest.raises(ValueError):
            ros_convert.height_map(bad)
    short = height_map_msg()
    short.data = short.data[:-1]
    with pytest.raises(ValueError, match="values for"):
        ros_convert.height_map(short)


def test_odom_and_feet_decoders_reject_malformed_messages() -> None:
    odom = Odometry()
    odom.header.frame_id = "odom"
    odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = math.sin(0.5), math.cos(0.5)  # yaw 1 rad
    odom.twist.twist.angular.z = 2.0
    offset = np.array([0.1, 0.0, 0.0])
    state = ros_convert.base_state(odom, offset, "odom")
    np.testing.assert_allclose(state.com, [0.1 * math.cos(1.0), 0.1 * math.sin(1.0), 0.0], atol=1e-12)
    np.testing.assert_allclose(state.com_vel, np.cross([0, 0, 2.0], state.com), atol=1e-12)  # omega x (R c)
    assert state.yaw == pytest.approx(1.0)
    odom.twist.twist.linear.x = 60.0  # a finite but impossible estimate
    with pytest.raises(ValueError, match="implausible base speed 60 m/s"):
        ros_convert.base_state(odom, offset, "odom")
    odom.twist.twist.linear.x, odom.twist.twist.angular.z = 0.0, 25.0
    with pytest.raises(ValueError, match="implausible base angular rate 25 rad/s"):
        ros_convert.base_state(odom, offset, "odom")
    odom.twist.twist.angular.z = 2.0
    odom.pose.pose.position.x = math.nan
    with pytest.raises(ValueError, match="non-finite"):
        ros_convert.base_state(odom, offset, "odom")
    feet = PoseArray(poses=[Pose(), Pose(), Pose()])
    feet.header.frame_id = "odom"
    with pytest.raises(ValueError, match="3 poses"):
        ros_convert.feet_state(feet, "odom")
    feet.poses = [Pose(), Pose()]
    feet.poses[1].orientation.w = 0.0  # a zero quaternion
    with pytest.raises(ValueError, match="quaternion"):
        ros_convert.feet_state(feet, "odom")
    feet.header.frame_id = "map"
    with pytest.raises(ValueError, match="frame"):
        ros_convert.feet_state(feet, "odom")
