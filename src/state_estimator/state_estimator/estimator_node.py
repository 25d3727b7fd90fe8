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
What happens to each sample (stamp and jump checks, pairing, gait history, publish grid,
states, rejects) is pipeline.EstimatorPipeline, without ROS, which the offline replay
(replay.py) runs on a bag's messages; the estimation is the pure core (estimator.py,
kalman.py, kinematics.py, trust.py).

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
- Without gait_phase (or its stamp more than gait_phase_timeout before the IMU sample's, or
  before the filter's (re)start) both feet are trusted: the robot is assumed standing. A
  walking robot must run the planner. The phase is advanced from the planner's stamp to
  each IMU stamp (message times only). The planner stamps its clock's tick, which lands on
  an IMU stamp in lockstep, and it may arrive before or after that IMU sample: only phases
  stamped strictly before the sample are used, so the choice does not depend on arrival
  order and a replayed bag gives the odometry it recorded.
"""

from __future__ import annotations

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
from humanoid_common.ros_io import Diagnostics, check_ranges, declare_table, make_publisher, run_node
from humanoid_common.throttle import KindThrottle
from state_estimator.estimator import Estimate
from state_estimator.inputs import RejectCounter
from state_estimator.parameters import DESCRIPTIONS, parameter_defaults, validated
from state_estimator.pipeline import GAIT_HISTORY, EstimatorPipeline, Output
from state_estimator.samples import gait_phase_fields, imu_sample, joint_sample

# On the wall clock the samples between two publishes are filtered in one batch: after a
# sample the control thread sleeps until this long before the next publish is due, then
# takes what queued (the sensor queue holds 10, a period 5), so it wakes about twice per
# period instead of five times; the sample that is published is filtered as it arrives.
BATCH_MARGIN = 0.0015  # s before the due stamp
# Reader queues of imu/data and joint_states: a node starved for a few ms filters the
# backlog in order instead of skipping samples (the contract's sensor QoS keeps 1).
SENSOR_QUEUE = 10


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
    """ROS around the input logic (pipeline.EstimatorPipeline): parameters, readers, the
    control thread and its wall-clock wait for joint samples, publishers, diagnostics and
    the reset service.

    States (the pipeline's): waiting (no IMU or no joint_states yet), running, imu_timeout
    (no IMU for imu_timeout: nothing published), stale_joints (joint_states too old:
    nothing published).
    """

    def __init__(self, **node_options: Any) -> None:
        """node_options: rclpy Node keywords (context, parameter_overrides), for in-process tests."""
        super().__init__("state_estimator", **node_options)
        self._p = self._declare_parameters()
        robot = load_robot_config()
        self._index_of = {name: i for i, name in enumerate(robot.joint_names)}
        self.pipeline = EstimatorPipeline.from_parameters(self._p, self._contact_point, robot)
        check_ranges(self)  # after the validation above (parameters, kinematics, Kalman), whose messages say why
        self._odom_pub = make_publisher(self, "odom")
        self._feet_pub = make_publisher(self, "feet")
        self._joints_pub = make_publisher(self, "estimator/joint_states")
        self._encoders = EstimateEncoders(robot.joint_names)
        self._summary_pub = make_publisher(self, "diagnostics")
        self._diag = Diagnostics(self, "estimator")
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._warnings = KindThrottle(self._p["warn_period"])  # per (source, reason), on the steady clock
        # stamps on the system clock (real time): batching by stamp is batching by wall time
        self._wall_clock = not self.get_parameter("use_sim_time").value
        self.lock = threading.Lock()
        # gait_phase and joint_states before imu/data: context that came with an IMU sample
        # is taken before it (docs/rosbags.md)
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

    @property
    def state(self) -> str:
        return self.pipeline.state

    @property
    def rejects(self) -> RejectCounter:
        return self.pipeline.rejects

    # --- parameters ----------------------------------------------------------------------
    def _declare_parameters(self) -> dict[str, float]:
        values, self._contact_point = validated(declare_table(self, parameter_defaults(), DESCRIPTIONS))
        return values

    # --- helpers ---------------------------------------------------------------------------
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _steady_now(self) -> float:
        return self._steady.now().nanoseconds * 1e-9

    def _emit(self, out: Output) -> None:
        """Publish, report and warn about what the pipeline produced."""
        for reject in out.rejects:
            if not self._warnings.due((reject.source, reject.reason), self._steady_now()):
                continue  # counted in the pipeline and in diagnostics, said once a warn_period per kind
            detail = f": {reject.detail}" if reject.detail else ""
            self.get_logger().warning(f"rejected {reject.source} sample ({reject.reason}{detail}); "
                                      f"{reject.count} so far")
        for report in out.reports:
            self._diag.report(report.level, report.message, **report.values)
        for published in out.published:
            self._publish(published.estimate, published.imu.message, published.joints.q, published.joints.qd)

    def _publish(self, est: Estimate, imu: Any, q: np.ndarray, qd: np.ndarray) -> None:
        # odom last: the planner wakes on it and takes the feet of the same stamp
        stamp = imu.header.stamp
        self._feet_pub.publish(self._encoders.feet(est, stamp))
        self._joints_pub.publish(self._encoders.joints(stamp, q, qd))
        self._odom_pub.publish(self._encoders.odometry(
            est, stamp, imu_covariance(imu.orientation_covariance, self._p["orientation_variance"]),
            imu_covariance(imu.angular_velocity_covariance, self._p["angular_velocity_variance"])))

    # --- control thread ----------------------------------------------------------------------
    def _take_gait_phase(self, msg: Any) -> None:
        try:
            fields = gait_phase_fields(msg)
        except ValueError as err:
            self._emit(self.pipeline.refuse("gait_phase", "bad_layout", str(err)))
            return
        self._emit(self.pipeline.on_gait_phase(fields))

    def _take_joints(self, msg: Any) -> None:
        try:
            sample = joint_sample(msg, self._index_of)
        except ValueError as err:
            self._emit(self.pipeline.refuse("joint_states", "bad_joints", str(err)))
            return
        self._emit(self.pipeline.on_joints(sample, self._now()))

    def _on_imu_sample(self, msg: Any) -> None:
        """Control thread, one IMU sample: first the gait and joint samples that came with
        it, then the sample itself; a sample whose joint sample is still in transit waits
        for it up to joint_wait (wall time: a replayed /clock served between the two must
        not end the wait), then takes the newest before it."""
        for gait in self._gait_reader.take_all():
            self._take_gait_phase(gait)
        for joints in self._joint_reader.take_all():
            self._take_joints(joints)
        self._emit(self.pipeline.on_imu(imu_sample(msg), self._now()))
        deadline = self._steady_now() + self._p["joint_wait"]
        while self.pipeline.holding:
            remaining = deadline - self._steady_now()
            if remaining <= 0.0 or not self._joint_reader.wait(remaining):
                break
            for joints in self._joint_reader.take_all():
                self._take_joints(joints)
        self._emit(self.pipeline.release_held(self._now()))
        self._batch_until_due()

    def _batch_until_due(self) -> None:
        """Sleep the control thread until just before the next publish is due (wall clock only)."""
        due = self.pipeline.next_publish
        if self._wall_clock and due is not None and self._p["publish_rate"] > 0.0:
            wait = due - BATCH_MARGIN - time.time()
            if 0.0 < wait < 1.0 / self._p["publish_rate"]:
                self.control_loop.hold_until = time.monotonic() + wait

    def _watchdog(self) -> None:
        self._emit(self.pipeline.watchdog(self._now()))

    # --- executor ------------------------------------------------------------------------------
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._emit(self.pipeline.reset())
        response.success, response.message = True, "filter re-initialises at the next IMU sample (odom origin)"
        return response

    def _publish_summary(self) -> None:
        """Periodic status (1 Hz, not logged): state, counters, trust, base height."""
        levels = {"running": DiagnosticStatus.OK, "waiting": DiagnosticStatus.WARN}
        level = levels.get(self.state, DiagnosticStatus.ERROR)
        estimator = self.pipeline.estimator
        health = estimator.filter.health
        values = {"state": self.state, "updates": estimator.updates, "rejected": self.rejects.total,
                  **self.rejects.counts, "gait": self.pipeline.gait_source,
                  "asymmetry_repairs": health.asymmetry_repairs,
                  "definiteness_repairs": health.definiteness_repairs, "resets": health.resets}
        last = self.pipeline.last
        if last is not None:
            values.update(trust=np.round(last.trust, 3).tolist(), base_height=round(last.base_height, 4))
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
