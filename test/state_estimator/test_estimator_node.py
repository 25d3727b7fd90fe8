"""The node as its own process, fed imu/data + joint_states + gait_phase; and in this process,
its callbacks called in a chosen order (the pairing of IMU and joint samples)."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.parameter import Parameter
from rclpy.time import Time
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from humanoid_common import contract, wire
from humanoid_common.paths import config_file
from humanoid_common.robot import load_robot_config
from humanoid_common.ros_io import make_publisher, make_subscription, stamp_to_sec
from mujoco_sim_bridge.messages import sim_stamp
from state_estimator.estimator_node import StateEstimatorNode

ROBOT = load_robot_config()


class Feeder:
    """Publishes a standing robot's sensors from the probe; joint names deliberately reversed
    (the node must map by name)."""

    def __init__(self, probe) -> None:  # type: ignore[no-untyped-def]
        self.probe = probe
        self.imu = make_publisher(probe.node, "imu/data")
        self.joints = make_publisher(probe.node, "joint_states")
        self.gait = make_publisher(probe.node, "gait_phase")
        self.t0 = time.monotonic()

    def _stamp(self, offset: float = 0.0):  # type: ignore[no-untyped-def]
        return (self.probe.node.get_clock().now() + Duration(nanoseconds=int(offset * 1e9))).to_msg()

    def publish(self, imu: bool = True, bad: bool = False) -> None:
        """One good joint_states, gait_phase and (if imu) IMU sample; with bad, also a joint_states
        missing a joint, a NaN IMU sample and an out-of-order IMU sample (0.1 s in the past)."""
        joints = JointState(name=list(reversed(ROBOT.joint_names)), position=list(reversed(ROBOT.q_ref.tolist())),
                            velocity=[0.0] * 10)
        joints.header.stamp = self._stamp()
        self.joints.publish(joints)
        if bad:
            missing = JointState(name=joints.name[1:], position=joints.position[1:], velocity=joints.velocity[1:])
            missing.header.stamp = self._stamp()
            self.joints.publish(missing)
        phase = ((time.monotonic() - self.t0) / (2 * ROBOT.step_duration)) % 1.0
        fields = dict.fromkeys(contract.GAIT_PHASE_FIELDS, 0.0)
        fields.update(stamp=stamp_to_sec(self._stamp()), phase=phase, step_duration=ROBOT.step_duration,
                      right_stance=1.0, left_stance=1.0)
        gait = Float64MultiArray(data=contract.encode_gait_phase(fields))
        gait.layout.dim = [MultiArrayDimension(label=contract.GAIT_PHASE_LABEL, size=len(fields), stride=len(fields))]
        self.gait.publish(gait)
        if imu:
            self.imu.publish(self._imu(self._stamp()))
        if bad:
            self.imu.publish(self._imu(self._stamp(), accel_z=math.nan))
            self.imu.publish(self._imu(self._stamp(-0.1)))

    @staticmethod
    def _imu(stamp, accel_z: float = 9.81) -> Imu:  # type: ignore[no-untyped-def]
        msg = Imu()
        msg.header.stamp = stamp
        msg.header.frame_id = contract.FRAME_IMU
        msg.orientation.w = 1.0
        msg.linear_acceleration.z = accel_z
        return msg

    def run(self, seconds: float, imu: bool = True) -> None:
        """Publish at about 500 Hz for `seconds`, spinning the probe in between."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.publish(imu)
            self.probe.executor.spin_once(timeout_sec=0.002)


@pytest.mark.ros
def test_node_estimates_from_sensors_stops_without_imu_and_resumes(start_node, probe) -> None:  # type: ignore[no-untyped-def]
    node = start_node("state_estimator", "state_estimator",
                      ros_args=["--params-file", str(config_file("state_estimator.yaml"))])
    odom, feet, statuses = [], [], []
    make_subscription(probe.node, "odom", odom.append)
    make_subscription(probe.node, "feet", feet.append)
    make_subscription(probe.node, "diagnostics", lambda m: statuses.extend(m.status))
    feeder = Feeder(probe)
    for topic in ("imu/data", "joint_states", "gait_phase"):
        probe.wait_for_subscribers(topic, timeout=30.0)
    for topic in ("odom", "feet"):
        probe.wait_for_publishers(topic, timeout=30.0)

    # 1. running: odom and feet arrive with the contract's frames and a standing pose
    probe.spin_until(lambda: (feeder.publish(), len(odom) > 20 and len(feet) > 20)[1], 20.0, "odom and feet")
    last = odom[-1]
    assert (last.header.frame_id, last.child_frame_id) == (contract.FRAME_ODOM, contract.FRAME_BASE)
    assert last.pose.pose.position.z == pytest.approx(0.613, abs=0.01)
    speed = np.linalg.norm([last.twist.twist.linear.x, last.twist.twist.linear.y, last.twist.twist.linear.z])
    assert speed < 0.05
    assert np.all(np.isfinite(last.pose.covariance)) and last.pose.covariance[0] > 0
    assert feet[-1].header.frame_id == contract.FRAME_ODOM and len(feet[-1].poses) == 2
    right, left = feet[-1].poses
    assert right.position.y < 0 < left.position.y  # [right, left]
    assert abs(right.position.z) < 0.01 and abs(left.position.z) < 0.01

    # 2. bad input (a joint missing, NaN, out-of-order stamps) is rejected and counted, by
    # reason (sent until each got through the best-effort, keep-last-1 queues); the node runs on
    reasons = ("joint_states.bad_joints", "imu.non_finite", "imu.out_of_order")

    def counted() -> bool:
        feeder.publish(bad=True)
        keys = {kv.key for s in statuses for kv in s.values}
        return all(r in keys for r in reasons)

    probe.spin_until(counted, 15.0, f"rejection counts {reasons}")
    assert node.alive()
    feeder.run(0.2)
    statuses.clear()

    # 3. no IMU for longer than 50 ms: diagnostics error, then no odom at all
    def timed_out() -> bool:
        feeder.publish(imu=False)
        return any(s.level == DiagnosticStatus.ERROR and "no valid imu/data" in s.message for s in statuses)

    probe.spin_until(timed_out, 5.0, "the IMU timeout")
    feeder.run(0.05, imu=False)  # anything published before the timeout has arrived by now
    odom.clear()
    feeder.run(0.3, imu=False)
    assert odom == [], f"{len(odom)} odom messages without IMU"

    # 4. IMU back: re-initialised and publishing again
    statuses.clear()
    probe.spin_until(lambda: (feeder.publish(), len(odom) > 10)[1], 10.0, "odom after the IMU returned")
    assert odom[-1].pose.pose.position.z == pytest.approx(0.613, abs=0.01)
    probe.spin_until(lambda: (feeder.publish(), any("again after imu_timeout" in s.message for s in statuses))[1],
                     5.0, "the recovery report")
    assert node.alive(), node.log()


class InProcessEstimator:
    """The node in this process, its control-thread handler called directly and its sim clock
    set by hand: message order and clock jumps exactly as chosen. Joint samples go through
    the node's own joint_states reader (published in this context), as they do live."""

    def __init__(self, domain_id: int, **parameters: float) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        overrides = [Parameter("use_sim_time", value=True), *(Parameter(k, value=v) for k, v in parameters.items())]
        self.node = StateEstimatorNode(context=self.context, parameter_overrides=overrides)
        self.node.close()  # no control thread: this test calls its handler
        self.odom: dict[float, np.ndarray] = {}
        self.node._odom_pub.publish = self._record  # type: ignore[method-assign]
        self._joints_pub = make_publisher(self.node, "joint_states")
        self._later: list[threading.Timer] = []
        end = time.monotonic() + 10.0
        while self.node.count_subscribers("joint_states") < 1 and time.monotonic() < end:
            time.sleep(0.01)

    def _record(self, raw: bytes) -> None:
        msg = wire.decode(raw, "nav_msgs/msg/Odometry")  # the node publishes encoded bytes
        p, v = msg.pose.pose.position, msg.twist.twist.linear
        self.odom[round(stamp_to_sec(msg.header.stamp), 6)] = np.array([p.x, p.y, p.z, v.x, v.y, v.z])

    def set_clock(self, t: float) -> None:
        self.node.get_clock().set_ros_time_override(Time(nanoseconds=round(t * 1e9)))

    def joints(self, t: float, q: np.ndarray, delay: float = 0.0) -> None:
        """Publish a joint sample stamped t to the node, now or `delay` s of wall time later."""
        msg = JointState(name=list(ROBOT.joint_names), position=q.tolist(), velocity=[0.0] * len(q))
        msg.header.stamp = sim_stamp(t)
        if delay > 0.0:
            self._later.append(threading.Timer(delay, self._joints_pub.publish, args=(msg,)))
            self._later[-1].start()
            return
        self._joints_pub.publish(msg)
        end = time.monotonic() + 5.0
        while not self.node._joint_reader.wait(0.0) and time.monotonic() < end:  # in the node's queue
            time.sleep(0.001)

    def imu(self, t: float, roll: float = 0.0) -> None:
        """One IMU sample (orientation: a roll, rad) through the control thread's handler
        (takes the queued joints first)."""
        msg = Feeder._imu(sim_stamp(t))
        msg.orientation.w, msg.orientation.x = math.cos(0.5 * roll), math.sin(0.5 * roll)
        self.node._on_imu_sample(msg)

    def close(self) -> None:
        for timer in self._later:
            timer.join()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def test_an_imu_sample_waits_for_its_joint_sample_in_wall_time_across_a_clock_jump(domain_id: int) -> None:
    """An IMU sample whose joint sample is still in transit waits for it (joint_wait, wall
    time): a replayed bag's /clock jumping between the two must not pair the IMU sample with
    the previous joint sample (it did when the wait ran on the node clock: 0.013 m/s off)."""
    q0, q1 = ROBOT.q_ref.copy(), ROBOT.q_ref + 0.05  # two joint samples that give other feet
    # imu_timeout 2 s keeps the 1 s clock jump from counting as a lost IMU; max_stamp_age and
    # max_stamp_lead 5 s keep the samples fresh and not "future"; joint_wait 1 s of wall time
    # is far more than the 0.1 s delay
    params = {"joint_wait": 1.0, "imu_timeout": 2.0, "max_stamp_age": 5.0, "max_stamp_lead": 5.0}
    runs = {}
    for case in ("in order", "late joints, clock jump", "given up"):
        est = InProcessEstimator(domain_id, **(params if case != "given up" else {**params, "joint_wait": 0.02}))
        try:
            est.set_clock(10.0)
            est.joints(9.99, q0)
            est.imu(9.99)
            if case == "in order":
                est.joints(10.0, q1)
                est.imu(10.0)
            else:
                est.joints(10.0, q1, delay=0.1)
                est.set_clock(11.0)
                start = time.monotonic()
                est.imu(10.0)  # waits for its joint sample (or gives up after 20 ms)
                waited = time.monotonic() - start
                assert waited >= (0.09 if case != "given up" else 0.019), waited
            runs[case] = dict(est.odom)
        finally:
            est.close()
    for case in runs:
        assert sorted(runs[case]) == [9.99, 10.0], case
    np.testing.assert_allclose(runs["late joints, clock jump"][10.0], runs["in order"][10.0], rtol=0, atol=1e-12)
    # the check can fail: IMU 10.0 filtered with the previous joint sample gives another estimate
    assert np.abs(runs["given up"][10.0] - runs["in order"][10.0]).max() > 1e-3


@pytest.mark.parametrize(("rate", "published"), [(100.0, [10.0, 10.01, 10.02]), (0.0, None)])
def test_odom_goes_out_once_per_control_period(domain_id: int, rate: float, published: list[float] | None) -> None:
    """Every 2 ms sample is filtered; odom goes out on the first sample at or after each
    10 ms of stamps (publish_rate 100 Hz), or on every sample (publish_rate 0). Only the
    published samples are corrected with the leg kinematics; the others are predictions."""
    stamps = [round(10.0 + 0.002 * k, 6) for k in range(12)]  # 10.000 .. 10.022
    est = InProcessEstimator(domain_id, publish_rate=rate, imu_timeout=2.0, max_stamp_age=5.0, max_stamp_lead=5.0)
    try:
        est.set_clock(10.0)
        for t in stamps:
            est.joints(t, ROBOT.q_ref)
            est.imu(t)
        corrected = published if published is not None else stamps
        assert sorted(est.odom) == corrected
        assert est.node.pipeline.estimator.updates == len(corrected)
        assert est.node.pipeline.estimator.propagations == len(stamps) - len(corrected)
    finally:
        est.close()


@pytest.mark.parametrize(("parameter", "value", "said"), [
    ("orientation_variance", "nan", "orientation_variance must be finite"),
    ("max_stamp_age", "-1.0", "max_stamp_age must be >= 0"),
    ("kalman.sensor_velocity", "0.0", "sensor_velocity must be finite and > 0"),
])
def test_an_invalid_parameter_stops_the_start_naming_it(start_node, parameter: str, value: str,
                                                        said: str) -> None:  # type: ignore[no-untyped-def]
    node = start_node("state_estimator", "state_estimator", ros_args=["-p", f"{parameter}:={value}"])
    end = time.monotonic() + 60.0
    while node.alive() and time.monotonic() < end:
        time.sleep(0.1)
    assert node.proc.returncode == 2, node.log()
    assert said in node.log() and "Traceback" not in node.log(), node.log()


def test_one_joint_sample_from_the_future_is_refused_and_the_odometry_goes_on(domain_id: int) -> None:
    """A joint sample stamped 0.3 s ahead of the clock (a wrong clock, a forged stamp) is
    refused as "future": accepted, it made every true sample after it look out of order,
    the joint state went stale and the walking robot fell."""
    est = InProcessEstimator(domain_id, imu_timeout=2.0, max_stamp_age=5.0)  # max_stamp_lead as configured
    try:
        for k in range(21):  # 10.000 .. 10.040 s, 2 ms apart, the clock at each sample
            t = round(10.0 + 0.002 * k, 6)
            est.set_clock(t)
            est.joints(t, ROBOT.q_ref)
            if k == 5:
                est.joints(t + 0.3, ROBOT.q_ref + 0.05)
            est.imu(t)
        assert sorted(est.odom) == [10.0, 10.01, 10.02, 10.03, 10.04]
        assert est.node.rejects.counts == {"joint_states.future": 1}
        assert est.node.state == "running"
    finally:
        est.close()


def test_one_imu_sample_tilted_60_degrees_is_refused_and_a_persisting_jump_is_taken(domain_id: int) -> None:
    """An orientation 60 degrees off for one 2 ms sample (a glitch, a forged message) is
    refused as an implausible jump; the odometry stays level. A tilt that persists (two
    samples agreeing) is real and reaches odom."""
    est = InProcessEstimator(domain_id, imu_timeout=2.0, max_stamp_age=5.0)
    tilt = math.radians(60.0)
    try:
        for k in range(11):  # 10.000 .. 10.020 s: one tilted sample at 10.010 (a published one)
            t = round(10.0 + 0.002 * k, 6)
            est.set_clock(t)
            est.joints(t, ROBOT.q_ref)
            est.imu(t, roll=tilt if k == 5 else 0.0)
        assert est.node.rejects.counts == {"imu.implausible_jump": 1}
        assert sorted(est.odom) == [10.0, 10.012, 10.02]  # 10.01 was refused: the next sample is published
        for k in range(11, 16):  # from 10.022 on the tilt persists
            t = round(10.0 + 0.002 * k, 6)
            est.set_clock(t)
            est.joints(t, ROBOT.q_ref)
            est.imu(t, roll=tilt)
        assert est.node.rejects.counts == {"imu.implausible_jump": 2}  # only its first sample
        assert est.node.pipeline.last is not None
        w, x = est.node.pipeline.last.orientation[:2]
        assert 2.0 * math.atan2(x, w) == pytest.approx(tilt, abs=1e-9)
    finally:
        est.close()
