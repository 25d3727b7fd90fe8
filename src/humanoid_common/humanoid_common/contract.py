"""The interface contract of the node graph: topics, types, QoS, frames, rates, gait phase.

Every package imports this module; nothing here imports ROS, so pure cores and tests can
use it too (humanoid_common.ros_io turns the type strings and QoS names into objects).
Topic names are relative so a namespace or remap moves the whole graph.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

# --- frames (REP-103/105) ---------------------------------------------------------------
FRAME_ODOM = "odom"
FRAME_BASE = "base_link"
FRAME_IMU = "imu_link"
FRAME_WORLD = "world"  # simulator ground truth

# --- rates (Hz) -------------------------------------------------------------------------
POLICY_RATE = 100.0  # policy and planner (paper Fig. 3)
PHYSICS_RATE = 1000.0  # joint PD loop
SENSOR_RATE = 500.0  # joint_states / imu from either bridge
DIAGNOSTICS_RATE = 1.0
# A base twist beyond these is no estimate of a walking (or falling) robot but a fault: the
# planner and the policy refuse such an odom and keep the last valid one (a persisting one
# goes stale and trips on its age). 5 m/s is 2.5 times the fastest command, 20 rad/s four
# times a fall's rate.
MAX_BASE_SPEED = 5.0  # m/s
MAX_BASE_RATE = 20.0  # rad/s


def check_base_twist(linear: Sequence[float], angular: Sequence[float]) -> None:
    """ValueError naming an implausible odom twist (speed above MAX_BASE_SPEED or angular
    rate above MAX_BASE_RATE)."""
    speed, rate = math.hypot(*linear), math.hypot(*angular)
    if speed > MAX_BASE_SPEED:
        raise ValueError(f"implausible base speed {speed:.3g} m/s (more than {MAX_BASE_SPEED:g})")
    if rate > MAX_BASE_RATE:
        raise ValueError(f"implausible base angular rate {rate:.3g} rad/s (more than {MAX_BASE_RATE:g})")

# --- QoS profile names (resolved in ros_io) ---------------------------------------------
QOS_SENSOR = "sensor"  # best effort, keep last 1: high-rate state, newest wins
QOS_COMMAND = "command"  # reliable, keep last 1: commands and targets
# Writers of reliable topics keep this many samples (100 ms of a 100 Hz stream): a reader
# that missed a sample gets it resent instead of its successor (with keep-last 1 a resend was
# already replaced by the next sample: a recorder beside a busy process lost gait_phase
# messages). It adds no latency: samples go out as they are written. Readers choose their
# own depth and reliability: the control path keeps 1 and reads best effort (the newest
# wins, and no acknack round trip per sample: control_path.SampleReader); recorders and
# probes read reliable and deep, so a recorder that keeps up loses nothing.
RELIABLE_WRITER_DEPTH = 10
QOS_LATCHED = "latched"  # reliable, transient local: maps, model facts
QOS_EVENTS = "events"  # reliable, keep last 50: diagnostics


@dataclass(frozen=True)
class Topic:
    """One topic of the contract: relative name, message type string, QoS profile name."""

    name: str
    type: str
    qos: str
    publisher: str
    description: str


TOPICS: dict[str, Topic] = {
    t.name: t
    for t in (
        Topic("cmd_vel", "geometry_msgs/msg/Twist", QOS_COMMAND, "teleop", "velocity command (linear.x/y m/s, angular.z ignored: heading follows atan2(vy, vx))"),
        Topic("joint_states", "sensor_msgs/msg/JointState", QOS_SENSOR, "bridge", "joint position, velocity, effort (joint space, named)"),
        Topic("imu/data", "sensor_msgs/msg/Imu", QOS_SENSOR, "bridge", "torso IMU: orientation, angular velocity, linear acceleration"),
        Topic("joint_targets", "sensor_msgs/msg/JointState", QOS_COMMAND, "policy", "q_des per joint (position field, joint space, named)"),
        Topic("odom", "nav_msgs/msg/Odometry", QOS_SENSOR, "state_estimator", "estimated base pose and twist, frame odom -> base_link, twist in odom frame"),
        Topic("feet", "geometry_msgs/msg/PoseArray", QOS_SENSOR, "state_estimator", "sole poses [right, left] in odom"),
        Topic("estimator/joint_states", "sensor_msgs/msg/JointState", QOS_SENSOR, "state_estimator", "the joint sample fused into each odom, at odom's rate and stamp: the control chain's joint state"),
        Topic("desired_steps", "geometry_msgs/msg/PoseArray", QOS_COMMAND, "footstep_planner", "desired step poses [right, left] in odom"),
        Topic("gait_phase", "std_msgs/msg/Float64MultiArray", QOS_COMMAND, "footstep_planner", "gait clock, fields GAIT_PHASE_FIELDS"),
        Topic("planner/markers", "visualization_msgs/msg/MarkerArray", QOS_COMMAND, "footstep_planner", "RViz markers of steps and ICP"),
        Topic("height_map", "std_msgs/msg/Float32MultiArray", QOS_LATCHED, "mujoco_sim_bridge", "terrain elevation grid, see encode_height_map_layout"),
        Topic("clock", "rosgraph_msgs/msg/Clock", QOS_SENSOR, "mujoco_sim_bridge", "simulation time"),
        Topic("ground_truth/odom", "nav_msgs/msg/Odometry", QOS_SENSOR, "mujoco_sim_bridge", "true base state, same conventions as odom"),
        Topic("ground_truth/feet", "geometry_msgs/msg/PoseArray", QOS_SENSOR, "mujoco_sim_bridge", "true sole poses [right, left]"),
        Topic("ground_truth/contacts", "std_msgs/msg/Float64MultiArray", QOS_SENSOR, "mujoco_sim_bridge", "fields CONTACT_FIELDS: stamp, right and left contact normal force, N"),
        Topic("sim/push", "geometry_msgs/msg/Vector3", QOS_COMMAND, "user", "base velocity change to apply once (m/s, world frame)"),
        Topic("diagnostics", "diagnostic_msgs/msg/DiagnosticArray", QOS_EVENTS, "every node", "safety state changes and errors"),
    )
}

# --- services (std_srvs/srv/Trigger unless noted) ---------------------------------------
SERVICES: dict[str, tuple[str, str]] = {
    # name: (owner, description)
    "sim/release": ("mujoco_sim_bridge", "release the harness"),
    "sim/reset": ("mujoco_sim_bridge", "put the robot back in the harness at q_ref, held until sim/release"),
    "bridge/enable": ("motor_bridge", "enter motor mode and ramp to q_ref"),
    "bridge/damp": ("both bridges", "all joints to damping (Kp = 0, Kd > 0)"),
    "bridge/disable": ("motor_bridge", "exit motor mode"),
    "bridge/zero": ("motor_bridge", "set the current motor positions as zero (only when disabled)"),
    "estimator/reset": ("state_estimator", "re-initialise the filter"),
    "policy/stand": ("policy", "idle -> standing"),
    "policy/walk": ("policy", "standing -> walking"),
    "policy/damp": ("policy", "any -> damping"),
    "policy/reset": ("policy", "damping -> idle"),
}

# --- the gait phase message (std_msgs/Float64MultiArray) --------------------------------
# data[i] is the field GAIT_PHASE_FIELDS[i]; layout.dim[0].label lists the names joined by ",".
GAIT_PHASE_FIELDS: tuple[str, ...] = (
    "stamp",  # s, planner clock time of this sample
    "phase",  # phi = t' / (2 T_s) in [0, 1), t' from the start of the right-foot step
    "contact_schedule",  # phi_contact in [-1, 1]: > 0 right stance, < 0 left stance
    "swing_foot",  # 0 right swings, 1 left swings
    "step_index",  # n, steps since start
    "remaining_time",  # dT = T_s - t, s
    "step_duration",  # T_s, s
    "right_stance",  # 1 if the schedule puts the right foot on the ground
    "left_stance",  # 1 if the schedule puts the left foot on the ground
)
GAIT_PHASE_LABEL = ",".join(GAIT_PHASE_FIELDS)

# Foot order in PoseArrays and two-element arrays.
FEET: tuple[str, str] = ("right", "left")

# --- the contact force message (std_msgs/Float64MultiArray), laid out like the gait phase ----
# A Float64MultiArray whose layout.dim[0].label lists its fields with "stamp" first carries
# its stamp in data[0] (the gait phase and the contact forces): recorders judge gaps by it.
STAMP_FIELD = "stamp"
assert GAIT_PHASE_FIELDS[0] == STAMP_FIELD
CONTACT_FIELDS: tuple[str, ...] = (STAMP_FIELD, *FEET)  # s (the sensor stamp), then N per foot
CONTACT_LABEL = ",".join(CONTACT_FIELDS)


def encode_gait_phase(values: dict[str, float]) -> list[float]:
    """Gait phase fields in contract order; KeyError names a missing field."""
    missing = [f for f in GAIT_PHASE_FIELDS if f not in values]
    if missing:
        raise KeyError(f"gait phase fields missing: {missing}")
    return [float(values[f]) for f in GAIT_PHASE_FIELDS]


def decode_gait_phase(data: list[float] | tuple[float, ...], label: str = GAIT_PHASE_LABEL) -> dict[str, float]:
    """Inverse of encode_gait_phase; ValueError on a layout other than the contract's."""
    if label != GAIT_PHASE_LABEL:
        raise ValueError(f"gait phase layout {label!r} is not the contract's {GAIT_PHASE_LABEL!r}")
    if len(data) != len(GAIT_PHASE_FIELDS):
        raise ValueError(f"gait phase has {len(data)} values, expected {len(GAIT_PHASE_FIELDS)}")
    return dict(zip(GAIT_PHASE_FIELDS, (float(v) for v in data), strict=True))


# --- the height map message (std_msgs/Float32MultiArray) --------------------------------
# Row-major grid of terrain heights (m) in the odom/world frame.
# layout.dim[0] = rows along y, dim[1] = columns along x; dim[0].label carries the
# metadata "y:origin=<y0>:resolution=<res>", dim[1].label "x:origin=<x0>:resolution=<res>";
# cell (i, j) centre is at (x0 + j * res, y0 + i * res). NaN marks no ground (a gap).


def encode_height_map_label(axis: str, origin: float, resolution: float) -> str:
    return f"{axis}:origin={origin:.9g}:resolution={resolution:.9g}"


def decode_height_map_label(label: str) -> tuple[str, float, float]:
    """Return (axis, origin, resolution) from a dimension label; ValueError if malformed."""
    try:
        axis, origin, resolution = label.split(":")
        return axis, float(origin.split("=")[1]), float(resolution.split("=")[1])
    except (ValueError, IndexError) as err:
        raise ValueError(f"malformed height map dimension label {label!r}") from err


def joint_vector(
    msg: Any, field: str, index_of: dict[str, int], size: int
) -> np.ndarray:
    """Map a sensor_msgs/JointState field onto the joint order by name (an rclpy message or
    humanoid_common.wire's decoded one).

    Raises ValueError naming the problem: unknown or missing joints, a field whose
    length differs from the names, or a non-finite value.
    """
    values: Sequence[float] = getattr(msg, field)
    names = msg.name
    if len(values) == size == len(names) and all(index_of.get(n) == i for i, n in enumerate(names)):
        out = np.array(values, dtype=np.float64)  # already in joint order: the chain's every sample
        if np.isfinite(out).all():
            return out  # else the checks below name what is wrong
    if len(values) != len(msg.name):
        raise ValueError(f"{field} has {len(values)} values for {len(msg.name)} names")
    index = [index_of.get(name, -1) for name in msg.name]
    if -1 in index:
        raise ValueError(f"unknown joint name(s) {[n for n in msg.name if n not in index_of]}")
    if len(set(index)) != len(index):
        raise ValueError("duplicate joint names")
    out = np.full(size, np.nan)
    out[index] = np.asarray(values, dtype=np.float64)
    if np.isnan(out).any():
        missing = [n for n, i in index_of.items() if math.isnan(out[i])]
        raise ValueError(f"missing or NaN joint value(s) for {missing}")
    if not np.all(np.isfinite(out)):
        raise ValueError(f"non-finite {field} value")
    return out
