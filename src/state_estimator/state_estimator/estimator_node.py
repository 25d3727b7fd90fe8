"""The state_estimator node (`ros2 run state_estimator state_estimator`): a thin shell.

Subscribes imu/data (one filter step per sample: a full update on each sample due for
publishing, paired with the joint sample of its stamp, waiting up to joint_wait of wall
time for it, see inputs.ImuJointPairing; a prediction only on the samples between),
joint_states (mapped by name) and gait_phase (the newest stamped before the IMU
sample); publishes feet, estimator/joint_states (the joint sample it fused: the policy's
joint state at the control rate) and odom (the planner's trigger, last) at publish_rate,
stamped with the IMU sample they estimate, and diagnostics; serves estimator/reset.
Control path (humanoid_common.control_path): a thread wakes on the IMU samples and takes
the joint and gait samples that came with them (on the wall clock, the samples between
two publishes in one batch); services and timers stay on the executor.
All estimation lives in the pure core (estimator.py, kalman.py, kinematics.py, trust.py).

Frames and conventions (humanoid_common.contract):
- odom: nav_msgs/Odometry, header.frame_id "odom", child_frame_id "base_link". The pose is
  the base in odom. The TWIST IS EXPRESSED IN THE ODOM FRAME (linear: world velocity of the
  base origin; angular: R w_body), not in the child frame as REP-105 suggests: the planner
  and the policy use the world-frame velocity, and the body-frame angular velocity is the
  gyro in imu/data. Covariances: position/velocity from the filter, orientation/rate from
  the IMU message (or the orientation_variance / angular_velocity_variance parameters).
- feet: geometry_msgs/PoseArray in odom, [right, left] sole poses: position = the mid-sole
  site (as ground_truth/feet and the policy's training), i.e. the filter's foot state (the
  contact point, toe or heel when the foot rolls) moved by the leg kinematics' offset from
  contact point to sole; orientation = the sole's heading only (yaw quaternion).
- Base height above the stance foot = odom z - the trusted foot's z (in diagnostics too).
- Without gait_phase (or its stamp more than gait_phase_timeout before the IMU sample's) both
  feet are trusted: the robot is assumed standing. A walking robot must run the planner. The
  phase is advanced from the planner's stamp to each IMU stamp (message times only). The
  planner stamps its clock's tick, which lands on an IMU stamp in lockstep, and it may arrive
  before or after that IMU sample: only phases stamped strictly before the sample are used,
  so the choice does not depend on arrival order and a replayed bag gives the odometry it
  recorded.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from std_srvs.srv import Trigger

from humanoid_common import contract, wire
from humanoid_common.control_path import ControlPathNode, SampleReader, TriggerLoop, locked
from humanoid_common.geometry import quat_to_matrix
from humanoid_common.robot import load_robot_config
from humanoid_common.ros_io import (
    Diagnostics,
    check_ranges,
    declare_table,
    joint_vector,
    make_publisher,
    run_node,
    stamp_to_sec,
)
from state_estimator.estimator import BaseStateEstimator, Estimate, EstimatorConfig
from state_estimator.inputs import (
    ImuJointPairing,
    JumpGate,
    PairedImu,
    RejectCounter,
    StampedHistory,
    imu_problem,
    quaternion_angle,
    stamp_problem,
)
from state_estimator.kalman import KalmanConfig, kalman_config_from_dict
from state_estimator.kinematics import LegKinematics
from state_estimator.trust import BOTH_TRUSTED, schedule_trust

NODE_PARAMETERS: dict[str, float] = {
    "imu_timeout": 0.05,
    "joint_timeout": 0.05,
    "joint_wait": 0.005,
    "publish_rate": 100.0,
    "gait_phase_timeout": 0.2,
    "gait_phase_max_extrapolation": 0.05,
    "max_stamp_age": 0.5,
    "max_stamp_lead": 0.02,
    "warn_period": 1.0,
    "orientation_variance": 1e-4,
    "angular_velocity_variance": 1e-4,
    "trust_window": 0.2,
    "contact_height_threshold": 0.05,
    "ground_height": 0.0,
    "contact_blend_width": 0.003,
    "max_orientation_rate": 30.0,
    "max_joint_rate": 75.0,
}
# name: (description, lower bound or None) of every parameter, for its ParameterDescriptor
# (config/state_estimator.yaml says why); no upper bounds: the validation sets none
DESCRIPTIONS: dict[str, tuple[str, float | None]] = {
    "imu_timeout": ("s without an IMU sample: stop publishing, diagnostics ERROR, re-initialise on return", 0.0),
    "joint_timeout": ("s: joint_states stamped further behind the IMU sample are not used (nothing published)", 0.0),
    "joint_wait": ("s of wall time an IMU sample waits for the joint sample of its stamp", 0.0),
    "publish_rate": ("Hz of odom, feet and estimator/joint_states (0: every IMU sample)", 0.0),
    "gait_phase_timeout": ("s: an older gait_phase is ignored and both feet are trusted (standing)", 0.0),
    "gait_phase_max_extrapolation": ("s the gait phase is extrapolated past the planner's message at most", 0.0),
    "max_stamp_age": ("s: a sample stamped further behind the node clock is rejected (0: no check)", 0.0),
    "max_stamp_lead": ("s: a sample stamped further ahead of the node clock is refused as future", 0.0),
    "warn_period": ("s, least period of the throttled warning about rejected input", 0.0),
    "orientation_variance": ("rad^2, odom orientation variance when the IMU message carries none", 0.0),
    "angular_velocity_variance": ("(rad/s)^2, odom angular velocity variance when the IMU message carries none", 0.0),
    "trust_window": ("fraction of the stance over which foot trust ramps at touchdown and lift-off", 0.0),
    "contact_height_threshold": ("m: a foot this far above the lower foot is not trusted (<= 0: no check)", None),
    "ground_height": ("m, terrain height under a stance foot (flat ground at the odom origin's height)", None),
    "contact_blend_width": ("m, width of the rolling contact point's toe/heel blend", 0.0),
    "max_orientation_rate": ("rad/s: an IMU orientation that moved faster (plus 0.05 rad) is one outlier", 0.0),
    "max_joint_rate": ("rad/s: a joint sample that moved faster (plus 0.05 rad) is one outlier", 0.0),
    "contact_point": ("point of a stance foot assumed still: rolling (toe/heel blend) | sole (mid-foot site)", None),
    "kalman.process_position": ("base position process noise: Q_p = dt / 20 * this, m^2 per step", 0.0),
    "kalman.process_velocity": ("base velocity process noise: Q_v = dt * 9.8 / 20 * this, (m/s)^2 per step", 0.0),
    "kalman.process_foot": ("trusted foot process noise: Q_foot = dt * this, m^2 per step", 0.0),
    "kalman.sensor_position": ("m^2 at reference_dt, noise R of base-minus-foot from leg kinematics", 0.0),
    "kalman.sensor_velocity": ("(m/s)^2 at reference_dt, noise R of the base velocity from a stance foot", 0.0),
    "kalman.sensor_height": ("m^2 at reference_dt, noise R of the stance foot height", 0.0),
    "kalman.reference_dt": ("s: the sample period the sensor_* noises were tuned for (R = R_ref * reference_dt / dt)",
                            0.0),
    "kalman.high_suspect": ("noise multiplier of an untrusted foot: 1 + (1 - trust) * high_suspect", 0.0),
    "kalman.initial_position_variance": ("m^2, initial base position variance", 0.0),
    "kalman.initial_velocity_variance": ("(m/s)^2, initial base velocity variance", 0.0),
    "kalman.min_eigenvalue": ("eigenvalue floor when a covariance that lost positive definiteness is repaired", 0.0),
}
# Beyond the rate: what one sample may move in any case (sensor noise, quantisation).
ORIENTATION_JUMP_TOLERANCE = 0.05  # rad
JOINT_JUMP_TOLERANCE = 0.05  # rad
# Odometry is published once per control period (the planner's and the policy's 100 Hz),
# on the first IMU sample at or after each multiple of 1 / publish_rate; stamps may come up
# to this early (a driver stamping at publish time jitters by less; samples are 2 ms apart).
PUBLISH_SLACK = 0.001  # s
# On the wall clock the samples between two publishes are filtered in one batch: after a
# sample the control thread sleeps until this long before the next publish is due, then
# takes what queued (the sensor queue holds 10, a period 5), so it wakes about twice per
# period instead of five times; the sample that is published is filtered as it arrives.
BATCH_MARGIN = 0.0015  # s before the due stamp
# Reader queues of imu/data and joint_states: a node starved for a few ms filters the
# backlog in order instead of skipping samples (the contract's sensor QoS keeps 1).
SENSOR_QUEUE = 10
JOINT_HISTORY = 20  # joint samples kept to pair each IMU sample with its time's
GAIT_HISTORY = 10  # gait_phase messages kept (100 Hz planner: 0.1 s)


def imu_vectors(msg: Any) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """(quaternion wxyz, gyro, accelerometer) of a sensor_msgs/Imu."""
    o, g, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    return (o.w, o.x, o.y, o.z), (g.x, g.y, g.z), (a.x, a.y, a.z)


def imu_covariance(values: Any, default: float) -> np.ndarray:
    """(3, 3) covariance from an Imu covariance field; default * I when unknown (-1 or all 0)."""
    cov = np.asarray(values, dtype=float).reshape(3, 3)
    if cov[0, 0] < 0.0 or not np.any(cov) or not np.all(np.isfinite(cov)):
        return default * np.eye(3)
    return cov


class EstimateEncoders:
    """odom, feet and estimator/joint_states of one estimate, encoded straight to CDR bytes
    (humanoid_common.wire: no rclpy conversion on the control path)."""

    def __init__(self, joint_names: tuple[str, ...]) -> None:
        odom = wire.message("nav_msgs/msg/Odometry", child_frame_id=contract.FRAME_BASE)
        odom.header.frame_id = contract.FRAME_ODOM
        self._odom = wire.FixedEncoder(odom, (*wire.STAMP, "pose.pose", "pose.covariance", "twist.twist",
                                              "twist.covariance"))
        self._feet = wire.pose_array_encoder(2, contract.FRAME_ODOM)
        self._joints = wire.joint_state_encoder(joint_names, ("position", "velocity"))

    def odometry(self, est: Estimate, stamp: Any, orientation_cov: np.ndarray, gyro_cov_body: np.ndarray) -> bytes:
        """nav_msgs/Odometry of an estimate; the twist is in the odom frame (see module doc)."""
        w, x, y, z = est.orientation
        pose_cov = np.zeros((6, 6))
        pose_cov[:3, :3], pose_cov[3:, 3:] = est.position_cov, orientation_cov
        rot = quat_to_matrix(est.orientation)
        twist_cov = np.zeros((6, 6))
        twist_cov[:3, :3], twist_cov[3:, 3:] = est.velocity_cov, rot @ gyro_cov_body @ rot.T  # body -> odom axes
        return self._odom.encode(stamp.sec, stamp.nanosec, (*est.position, x, y, z, w), pose_cov.ravel(),
                                 np.concatenate((est.velocity, est.angular_velocity_world)), twist_cov.ravel())

    def feet(self, est: Estimate, stamp: Any) -> bytes:
        """geometry_msgs/PoseArray [right, left] in odom."""
        return self._feet.encode(stamp.sec, stamp.nanosec,
                                 *(wire.yaw_pose(est.soles_position[k], float(est.feet_heading[k])) for k in range(2)))

    def joints(self, stamp: Any, q: np.ndarray, qd: np.ndarray) -> bytes:
        """The joint sample fused into the estimate (estimator/joint_states)."""
        return self._joints.encode(stamp.sec, stamp.nanosec, q, qd)


class StateEstimatorNode(ControlPathNode):
    """Parameters, subscriptions, publishing and the safety states around the core.

    States: waiting (no IMU or no joint_states yet), running, imu_timeout (no IMU for
    imu_timeout: nothing published), stale_joints (joint_states too old: nothing published).
    """

    def __init__(self, **node_options: Any) -> None:
        """node_options: rclpy Node keywords (context, parameter_overrides), for in-process tests."""
        super().__init__("state_estimator", **node_options)
        self._p = self._declare_parameters()
        robot = load_robot_config()
        self._names = robot.joint_names
        self._index_of = {name: i for i, name in enumerate(robot.joint_names)}
        self._step_duration = robot.step_duration
        kinematics = LegKinematics(robot.model_path, robot.joint_names, self._contact_point,
                                   self._p["contact_blend_width"])
        self._estimator = BaseStateEstimator(kinematics, self._config())
        check_ranges(self)  # after the validation above (parameters, kinematics, Kalman), whose messages say why
        self.rejects = RejectCounter()
        self.state = "waiting"
        self._last_imu_stamp: float | None = None
        self._last_imu_rx: float | None = None
        self._last_filtered_stamp: float | None = None  # the IMU sample the filter last took
        self._pairing: ImuJointPairing[Any, tuple[np.ndarray, np.ndarray]] = ImuJointPairing(
            JOINT_HISTORY, self._p["joint_wait"])  # imu/data message with (q, qd)
        self._gaits: StampedHistory[dict[str, float]] = StampedHistory(GAIT_HISTORY)  # gait_phase fields
        self._gait_source = "none (both feet trusted)"
        # a sample that moved farther than a body can since the last good one is one outlier
        # (refused, counted); one that agrees with the refused sample before it is a real jump
        self._orientation_gate: JumpGate[tuple[float, ...]] = JumpGate(
            quaternion_angle, self._p["max_orientation_rate"], ORIENTATION_JUMP_TOLERANCE, self._p["imu_timeout"])
        self._joint_gate: JumpGate[np.ndarray] = JumpGate(
            lambda a, b: float(np.abs(a - b).max()), self._p["max_joint_rate"], JOINT_JUMP_TOLERANCE,
            self._p["joint_timeout"])
        self._last: Estimate | None = None
        self._last_repair_report = -math.inf  # s, node clock
        self._odom_pub = make_publisher(self, "odom")
        self._feet_pub = make_publisher(self, "feet")
        self._joints_pub = make_publisher(self, "estimator/joint_states")
        self._encoders = EstimateEncoders(robot.joint_names)
        self._summary_pub = make_publisher(self, "diagnostics")
        self._diag = Diagnostics(self, "estimator")
        self._next_publish: float | None = None  # s, IMU stamp from which the next odom is due
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        # stamps on the system clock (real time): batching by stamp is batching by wall time
        self._wall_clock = not self.get_parameter("use_sim_time").value
        self.lock = threading.Lock()
        self._gait_reader = SampleReader(self, "gait_phase", depth=GAIT_HISTORY)
        self._joint_reader = SampleReader(self, "joint_states", depth=SENSOR_QUEUE)
        imu_reader = SampleReader(self, "imu/data", depth=SENSOR_QUEUE)
        self.create_service(Trigger, "estimator/reset", locked(self.lock, self._on_reset))
        self.control_loop = TriggerLoop(self, [(imu_reader, self._on_imu_sample)], self.lock, "estimator",
                                 on_idle=self._watchdog, idle_period=self._p["imu_timeout"])
        self.create_timer(1.0 / contract.DIAGNOSTICS_RATE, locked(self.lock, self._publish_summary))
        self.control_loop.start()
        rate = self._p["publish_rate"]
        self.get_logger().info(
            f"state estimator ready: imu/data + joint_states + gait_phase -> odom, feet "
            f"({f'{rate:g} Hz' if rate > 0 else 'every IMU sample'}, imu_timeout {self._p['imu_timeout']} s, "
            f"contact point {self._contact_point}, contact check {self._p['contact_height_threshold']} m)"
        )

    # --- parameters ----------------------------------------------------------------------
    def _declare_parameters(self) -> dict[str, float]:
        kalman = KalmanConfig()
        defaults = {**NODE_PARAMETERS, "contact_point": "rolling",
                    **{f"kalman.{name}": float(getattr(kalman, name)) for name in KalmanConfig.__dataclass_fields__}}
        declared = declare_table(self, defaults, DESCRIPTIONS)
        self._contact_point = str(declared.pop("contact_point"))
        values = {name: float(value) for name, value in declared.items()}
        for key, value in values.items():
            if not math.isfinite(value):
                raise ValueError(f"parameter {key} must be finite, got {value}")
        for key in ("imu_timeout", "joint_timeout", "joint_wait", "gait_phase_timeout", "trust_window", "warn_period",
                    "orientation_variance", "angular_velocity_variance", "contact_blend_width",
                    "max_orientation_rate", "max_joint_rate"):
            if not values[key] > 0.0:
                raise ValueError(f"parameter {key} must be > 0, got {values[key]}")
        for key, zero in (("publish_rate", "every IMU sample"), ("max_stamp_age", "no stamp age check"),
                          ("max_stamp_lead", "no sample ahead of the clock"),
                          ("gait_phase_max_extrapolation", "no extrapolation")):
            if not values[key] >= 0.0:
                raise ValueError(f"parameter {key} must be >= 0 (0: {zero}), got {values[key]}")
        return values

    def _config(self) -> EstimatorConfig:
        kalman = kalman_config_from_dict({k[len("kalman."):]: v for k, v in self._p.items() if k.startswith("kalman.")})
        return EstimatorConfig(kalman=kalman, contact_height_threshold=self._p["contact_height_threshold"],
                               ground_height=self._p["ground_height"])

    # --- helpers ---------------------------------------------------------------------------
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _steady_now(self) -> float:
        return self._steady.now().nanoseconds * 1e-9

    def _reject(self, source: str, reason: str, detail: str = "") -> None:
        count = self.rejects.add(source, reason)
        self.get_logger().warning(
            f"rejected {source} sample ({reason}{': ' + detail if detail else ''}); {count} so far",
            throttle_duration_sec=self._p["warn_period"],
        )

    def _set_state(self, state: str, level: str, message: str) -> None:
        if state != self.state:
            self.state = state
            self._diag.report(level, message, state=state, rejected=self.rejects.total)

    def _trust(self, imu_stamp: float) -> np.ndarray:
        """Schedule trust from the newest gait phase stamped before the IMU sample, or both
        feet (standing fallback)."""
        gait = self._gaits.before(imu_stamp)
        trust = schedule_trust(None if gait is None else gait[1], imu_stamp, self._p["gait_phase_timeout"],
                               self._p["gait_phase_max_extrapolation"], self._p["trust_window"], self._step_duration)
        if trust is None:
            self._gait_source = "none (both feet trusted)"
            return BOTH_TRUSTED.copy()
        self._gait_source = "gait_phase"
        return trust

    # --- callbacks -------------------------------------------------------------------------
    def _on_joints(self, msg: Any) -> None:
        stamp = stamp_to_sec(msg.header.stamp)
        # the same stamp again is a newer reading of that instant (motor_bridge publishes each
        # bus cycle, stamped with a /clock that lockstep may not have advanced): it replaces
        newest = self._pairing.joints.newest_stamp
        problem = stamp_problem(stamp, None if stamp == newest else newest, self._now(), self._p["max_stamp_age"],
                                self._p["max_stamp_lead"])
        if problem:
            self._reject("joint_states", problem)
            return
        try:
            q = joint_vector(msg, "position", self._index_of, len(self._names))
            qd = joint_vector(msg, "velocity", self._index_of, len(self._names))
        except ValueError as err:
            self._reject("joint_states", "bad_joints", str(err))
            return
        if not self._joint_gate.check(stamp, q):
            self._reject("joint_states", "implausible_jump",
                         f"faster than max_joint_rate {self._p['max_joint_rate']:g} rad/s")
            return
        for sample in self._pairing.add_joints(stamp, (q, qd)):
            self._filter(sample, self._now())

    def _on_gait_phase(self, msg: Any) -> None:
        label = msg.layout.dim[0].label if msg.layout.dim else contract.GAIT_PHASE_LABEL
        try:
            fields = contract.decode_gait_phase(list(msg.data), label)
        except ValueError as err:
            self._reject("gait_phase", "bad_layout", str(err))
            return
        if not all(math.isfinite(v) for v in fields.values()):
            self._reject("gait_phase", "non_finite")
            return
        newest = self._gaits.newest_stamp
        if newest is not None and fields["stamp"] < newest:
            self._gaits.clear()  # the planner's clock went back (a simulator reset): start again
        self._gaits.add(fields["stamp"], fields)

    def _on_imu_sample(self, msg: Any) -> None:
        """Control thread, one IMU sample: first the gait and joint samples that came with
        it, then the sample itself; a sample whose joint sample is still in transit waits
        for it up to joint_wait (wall time), then takes the newest before it."""
        for gait in self._gait_reader.take_all():
            self._on_gait_phase(gait)
        for joints in self._joint_reader.take_all():
            self._on_joints(joints)
        self._on_imu(msg)
        deadline = self._steady_now() + self._p["joint_wait"]
        while self._pairing.holding:
            remaining = deadline - self._steady_now()
            if remaining <= 0.0 or not self._joint_reader.wait(remaining):
                break
            for joints in self._joint_reader.take_all():
                self._on_joints(joints)
        for sample in self._pairing.release_held():
            self._filter(sample, self._now())
        self._batch_until_due()

    def _batch_until_due(self) -> None:
        """Sleep the control thread until just before the next publish is due (wall clock only)."""
        if self._wall_clock and self._next_publish is not None and self._p["publish_rate"] > 0.0:
            wait = self._next_publish - BATCH_MARGIN - time.time()
            if 0.0 < wait < 1.0 / self._p["publish_rate"]:
                self.control_loop.hold_until = time.monotonic() + wait

    def _on_imu(self, msg: Any) -> None:
        now, stamp = self._now(), stamp_to_sec(msg.header.stamp)
        quat, gyro, accel = imu_vectors(msg)
        problem = imu_problem(quat, gyro, accel) or stamp_problem(
            stamp, self._last_imu_stamp, now, self._p["max_stamp_age"], self._p["max_stamp_lead"])
        if problem:
            self._reject("imu", problem)
            return
        if not self._orientation_gate.check(stamp, quat):
            self._reject("imu", "implausible_jump",
                         f"orientation faster than max_orientation_rate {self._p['max_orientation_rate']:g} rad/s")
            return
        self._last_imu_stamp, self._last_imu_rx = stamp, now
        if not self._publish_due(stamp):  # between two publishes: the IMU alone, no joint sample needed
            for sample in self._pairing.release_held():
                self._filter(sample, now)
            self._propagate(stamp, quat, accel)
            return
        for sample in self._pairing.add_imu(stamp, msg, self._steady_now()):
            self._filter(sample, now)

    def _since_filtered(self, stamp: float) -> float | None:
        """dt (s) from the IMU sample the filter last took to this one; None after a gap of
        more than imu_timeout (or at the first sample), when the filter starts again from
        the kinematics, never from a stale state."""
        dt = None if self._last_filtered_stamp is None else stamp - self._last_filtered_stamp
        self._last_filtered_stamp = stamp
        if dt is None or dt > self._p["imu_timeout"]:
            self._estimator.reset(keep_position=True)
            return None
        return dt

    def _propagate(self, stamp: float, quat: tuple[float, ...], accel: tuple[float, ...]) -> None:
        """Prediction only, for an IMU sample between two publishes (estimator.propagate)."""
        dt = self._since_filtered(stamp)
        if dt is None:
            return
        try:
            self._estimator.propagate(dt, np.array(quat), np.array(accel), self._trust(stamp))
        except ValueError as err:
            self._reject("estimator", "bad_input", str(err))

    def _filter(self, sample: PairedImu[Any, tuple[np.ndarray, np.ndarray]], now: float) -> None:
        """One filter update (prediction and correction) from an IMU sample due for
        publishing and its joint sample; then the messages."""
        stamp, joints = sample.stamp, sample.joints
        dt = self._since_filtered(stamp)
        if joints is None:
            self._set_state("waiting", "warn", "waiting for joint_states")
            return
        if abs(stamp - joints[0]) > self._p["joint_timeout"]:
            self._set_state("stale_joints", "error", "joint_states stale: not publishing")
            self._estimator.reset(keep_position=True)
            return
        self._update(sample.imu, stamp, dt, now, *joints[1])

    def _update(self, msg: Any, stamp: float, dt: float | None, now: float, q: np.ndarray, qd: np.ndarray) -> None:
        quat, gyro, accel = imu_vectors(msg)
        try:
            est = self._estimator.update(dt or 0.0, np.array(quat), np.array(gyro), np.array(accel), q, qd,
                                         self._trust(stamp))
        except ValueError as err:
            self._reject("estimator", "bad_input", str(err))
            return
        if est.status in ("repaired", "reset") and now - self._last_repair_report >= self._p["warn_period"]:
            self._last_repair_report = now  # throttled: a filter repaired every sample must not flood diagnostics
            health = self._estimator.filter.health
            self._diag.report("warn", f"covariance {est.status}", asymmetry_repairs=health.asymmetry_repairs,
                              definiteness_repairs=health.definiteness_repairs, resets=health.resets)
        was = self.state
        self._set_state("running", "ok", "estimating" if was == "waiting" else f"estimating again after {was}")
        self._last = est
        # odom last: the planner wakes on it and takes the feet of the same stamp
        stamp = msg.header.stamp
        self._feet_pub.publish(self._encoders.feet(est, stamp))
        self._joints_pub.publish(self._encoders.joints(stamp, q, qd))
        self._odom_pub.publish(self._encoders.odometry(
            est, stamp, imu_covariance(msg.orientation_covariance, self._p["orientation_variance"]),
            imu_covariance(msg.angular_velocity_covariance, self._p["angular_velocity_variance"])))

    def _publish_due(self, stamp: float) -> bool:
        """Is this sample the first at or after the next multiple of the publish period?"""
        rate = self._p["publish_rate"]
        if rate <= 0.0:
            return True
        period = 1.0 / rate
        due = self._next_publish
        if due is not None and stamp < due - PUBLISH_SLACK:
            return False
        # next period on the grid; after a gap (or the first sample) the grid restarts here
        self._next_publish = due + period if due is not None and stamp < due + period else stamp + period
        return True

    def _watchdog(self) -> None:
        if self._last_imu_rx is None or self.state in ("imu_timeout", "waiting"):
            return
        silent = self._now() - self._last_imu_rx
        if silent > self._p["imu_timeout"]:
            self._estimator.reset(keep_position=True)
            # forget the stamp history: after a simulator reset (clock restarted) every new
            # sample would otherwise be rejected as out of order for ever
            self._last_imu_stamp = self._last_filtered_stamp = None
            self._pairing.clear()
            self._orientation_gate.clear()
            self._joint_gate.clear()
            self._next_publish = None
            self._set_state("imu_timeout", "error", f"no valid imu/data for {silent * 1e3:.0f} ms: not publishing")

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._estimator.reset(keep_position=False)
        self._diag.report("ok", "reset requested: re-initialising at the next IMU sample", state=self.state)
        response.success, response.message = True, "filter re-initialises at the next IMU sample (odom origin)"
        return response

    def _publish_summary(self) -> None:
        """Periodic status (1 Hz, not logged): state, counters, trust, base height."""
        levels = {"running": DiagnosticStatus.OK, "waiting": DiagnosticStatus.WARN}
        level = levels.get(self.state, DiagnosticStatus.ERROR)
        health = self._estimator.filter.health
        values = {"state": self.state, "updates": self._estimator.updates, "rejected": self.rejects.total,
                  **self.rejects.counts, "gait": self._gait_source,
                  "asymmetry_repairs": health.asymmetry_repairs,
                  "definiteness_repairs": health.definiteness_repairs, "resets": health.resets}
        if self._last is not None:
            values.update(trust=np.round(self._last.trust, 3).tolist(), base_height=round(self._last.base_height, 4))
        status = DiagnosticStatus(level=level, name=f"{self.get_name()}: summary", message=self.state,
                                  hardware_id=self.get_name(),
                                  values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self._summary_pub.publish(array)


def main(args: list[str] | None = None) -> None:
    run_node(StateEstimatorNode, args)


if __name__ == "__main__":
    main()
