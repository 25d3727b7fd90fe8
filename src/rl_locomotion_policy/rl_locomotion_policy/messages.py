"""Message -> array conversions for the policy node, each validating its input.

Every function raises ValueError naming the problem (wrong pose count, non-finite value);
the node logs it (throttled), counts it, and keeps the last valid value.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PoseArray, Twist
from nav_msgs.msg import Odometry
from std_msgs.msg import Float64MultiArray

from humanoid_common import contract
from humanoid_common.geometry import rotate_inverse
from rl_locomotion_policy.observation import yaw_of


def _finite(name: str, values: np.ndarray) -> np.ndarray:
    if not np.all(np.isfinite(values)):
        raise ValueError(f"non-finite value in {name}")
    return values


def odom_arrays(msg: Odometry) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(position (3,), quaternion w, x, y, z (4,), linear velocity in odom (3,), angular
    velocity in the BASE frame (3,)). The contract's odom twist is in the odom frame, so the
    body rate the policy was trained on is R^T w_odom (the estimator publishes R w_gyro)."""
    p, q, v, w = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear, msg.twist.twist.angular
    pos = _finite("odom position", np.array([p.x, p.y, p.z]))
    quat = _finite("odom orientation", np.array([q.w, q.x, q.y, q.z]))
    norm = np.linalg.norm(quat)
    if not 0.9 < norm < 1.1:
        raise ValueError(f"odom orientation is not a unit quaternion (norm {norm:.3f})")
    quat = quat / norm
    omega = _finite("odom angular velocity", np.array([w.x, w.y, w.z]))
    vel = _finite("odom twist", np.array([v.x, v.y, v.z]))
    contract.check_base_twist(vel, omega)
    return pos, quat, vel, rotate_inverse(quat, omega)


def pose_pair(msg: PoseArray, name: str) -> tuple[np.ndarray, np.ndarray]:
    """[right, left] poses -> positions (2, 3) and yaws (2,)."""
    if len(msg.poses) != len(contract.FEET):
        raise ValueError(f"{name} has {len(msg.poses)} poses, expected {len(contract.FEET)} [right, left]")
    pos = np.array([[p.position.x, p.position.y, p.position.z] for p in msg.poses])
    quat = np.array([[p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z] for p in msg.poses])
    return _finite(name, pos), yaw_of(_finite(name, quat))


# a planner's T_s may differ from robot.yaml's by round-off of a YAML float, no more
STEP_DURATION_TOLERANCE = 1e-9  # s


def gait_phase_sample(msg: Float64MultiArray, step_duration: float) -> tuple[float, float]:
    """(stamp s, phase in [0, 1]) of a gait_phase message; ValueError when its step duration
    is not the robot's T_s (step_duration, s): the policy was trained for that gait clock,
    and a phase of another would be read at the wrong rate."""
    label = msg.layout.dim[0].label if msg.layout.dim else contract.GAIT_PHASE_LABEL
    fields = contract.decode_gait_phase(list(msg.data), label)
    if not abs(fields["step_duration"] - step_duration) <= STEP_DURATION_TOLERANCE:
        raise ValueError(f"gait phase with step duration {fields['step_duration']} s, "
                         f"the robot's T_s is {step_duration} s (config/robot.yaml)")
    phase, stamp = fields["phase"], fields["stamp"]
    if not (np.isfinite(phase) and 0.0 <= phase <= 1.0):
        raise ValueError(f"gait phase {phase} outside [0, 1]")
    if not np.isfinite(stamp):
        raise ValueError(f"gait phase stamp {stamp} is not finite")
    return stamp, phase


def planar_command(msg: Twist, max_speed: float) -> np.ndarray:
    """linear.x, linear.y (m/s), clamped to max_speed in norm; ValueError on NaN/inf."""
    v = _finite("cmd_vel", np.array([msg.linear.x, msg.linear.y]))
    speed = float(np.linalg.norm(v))
    return v * (max_speed / speed) if speed > max_speed else v
