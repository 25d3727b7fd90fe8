"""The estimator node's input logic without ROS: decoded samples in, what to publish and
report out, time passed in (`now`, the node clock's seconds; a replay passes each sample's
stamp).

What it does with each sample, in the order the node takes them (gait phases and joint
samples queued with an IMU sample first, then the IMU sample):
- stamps: out of order, stale (behind `now` by more than max_stamp_age) or future (ahead
  by more than max_stamp_lead) samples are refused and counted (inputs.stamp_problem);
- jumps: an orientation or joint sample that moved faster than a body can is one outlier,
  refused and counted (inputs.JumpGate);
- pairing: each IMU sample due for publishing is filtered with the joint sample of its own
  stamp, whichever arrives first (inputs.ImuJointPairing); the caller decides how long a
  held IMU sample waits (the node: joint_wait of wall time) and then calls release_held;
- gait: the newest gait phase stamped strictly before the IMU sample, and not before the
  filter's (re)start, gives the foot trust (so the first sample of a start trusts both feet:
  a bag that starts there holds no gait phase before it, and its replay must match);
- publish grid: the first IMU sample at or after each multiple of 1 / publish_rate gets
  the full update (prediction and leg-kinematics correction) and is published; the
  samples between are predictions only;
- gaps: more than imu_timeout between two filtered samples re-initialises the filter from
  the kinematics (horizontal position kept);
- states: waiting (no joint sample yet), running, imu_timeout (watchdog: no IMU sample
  for imu_timeout of `now`), stale_joints (the joint sample is older than joint_timeout).

Every (re)start is reported with the stamp of the first IMU sample the filter takes
(START_KEY): the filter's output from there on is a function of the messages alone, which
is what lets state_estimator_replay reproduce a recorded run (docs/rosbags.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from humanoid_common.robot import RobotConfig
from state_estimator.estimator import BaseStateEstimator, Estimate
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
from state_estimator.kinematics import LegKinematics
from state_estimator.parameters import estimator_config
from state_estimator.trust import BOTH_TRUSTED, schedule_trust

# Beyond the rate: what one sample may move in any case (sensor noise, quantisation).
ORIENTATION_JUMP_TOLERANCE = 0.05  # rad
JOINT_JUMP_TOLERANCE = 0.05  # rad
# Odometry is published once per control period (the planner's and the policy's 100 Hz),
# on the first IMU sample at or after each multiple of 1 / publish_rate; stamps may come up
# to this early (a driver stamping at publish time jitters by less; samples are 2 ms apart).
PUBLISH_SLACK = 0.001  # s
JOINT_HISTORY = 20  # joint samples kept to pair each IMU sample with its time's
GAIT_HISTORY = 10  # gait_phase messages kept (100 Hz planner: 0.1 s)
# gait_phase carries its stamp as a float64 of seconds: on the system clock (1.8e9 s) that
# resolves about 0.24 us, so stamps this close are the same instant
GAIT_STAMP_SLACK = 1e-6  # s
# diagnostics key of a (re)start report: the stamp (repr of the float, exact) of the first
# IMU sample the filter took; the replay restarts its pipeline at that sample
START_KEY = "filter_started_at"


@dataclass(frozen=True)
class ImuSample:
    """One decoded imu/data message; `message` is passed through to the publisher (its
    header stamp and covariances go into odom)."""

    stamp: float  # s
    orientation: tuple[float, float, float, float]  # w, x, y, z
    gyro: tuple[float, float, float]  # rad/s, body
    accel: tuple[float, float, float]  # m/s^2 specific force, body
    message: Any = None


@dataclass(frozen=True)
class JointSample:
    """One decoded joint_states message in the robot's joint order."""

    stamp: float  # s
    q: np.ndarray  # rad
    qd: np.ndarray  # rad/s


@dataclass(frozen=True)
class Published:
    """An estimate to publish, with the IMU sample it estimates and the joint sample fused."""

    estimate: Estimate
    imu: ImuSample
    joints: JointSample


@dataclass(frozen=True)
class Report:
    """A diagnostics entry: a state change or an event (level ok | warn | error)."""

    level: str
    message: str
    values: dict[str, Any]


@dataclass(frozen=True)
class Reject:
    """A refused sample; count: how many of this source and reason so far."""

    source: str
    reason: str
    detail: str
    count: int


@dataclass
class Output:
    """What one call produced, in order."""

    published: list[Published] = field(default_factory=list)
    reports: list[Report] = field(default_factory=list)
    rejects: list[Reject] = field(default_factory=list)

    def add(self, other: Output) -> Output:
        self.published += other.published
        self.reports += other.reports
        self.rejects += other.rejects
        return self


@dataclass(frozen=True)
class PipelineConfig:
    """The node parameters the input logic uses (config/state_estimator.yaml says why)."""

    imu_timeout: float
    joint_timeout: float
    publish_rate: float
    gait_phase_timeout: float
    gait_phase_max_extrapolation: float
    max_stamp_age: float
    max_stamp_lead: float
    trust_window: float
    max_orientation_rate: float
    max_joint_rate: float
    warn_period: float
    step_duration: float  # s, the robot's default step (a gait phase that carries none)

    @classmethod
    def from_parameters(cls, values: dict[str, float], step_duration: float) -> PipelineConfig:
        names = [name for name in cls.__dataclass_fields__ if name != "step_duration"]
        return cls(**{name: values[name] for name in names}, step_duration=step_duration)


class EstimatorPipeline:
    """From decoded samples to estimates: every input check and state of the node, no ROS."""

    def __init__(self, estimator: BaseStateEstimator, config: PipelineConfig) -> None:
        self.estimator = estimator
        self.cfg = config
        self.rejects = RejectCounter()
        self.state = "waiting"
        self.gait_source = "none (both feet trusted)"
        self.last: Estimate | None = None
        # the node waits for a held IMU sample's joint sample itself (wall time) and then
        # calls release_held, so the pairing's own timeout is never used
        self._pairing: ImuJointPairing[ImuSample, JointSample] = ImuJointPairing(JOINT_HISTORY, math.inf)
        self._gaits: StampedHistory[dict[str, float]] = StampedHistory(GAIT_HISTORY)
        # a sample that moved farther than a body can since the last good one is one outlier
        # (refused, counted); one that agrees with the refused sample before it is a real jump
        self._orientation_gate: JumpGate[tuple[float, ...]] = JumpGate(
            quaternion_angle, config.max_orientation_rate, ORIENTATION_JUMP_TOLERANCE, config.imu_timeout)
        self._joint_gate: JumpGate[np.ndarray] = JumpGate(
            lambda a, b: float(np.abs(a - b).max()), config.max_joint_rate, JOINT_JUMP_TOLERANCE,
            config.joint_timeout)
        self._last_imu_stamp: float | None = None
        self._last_imu_now: float | None = None  # `now` at the last accepted IMU sample (watchdog)
        self._last_filtered_stamp: float | None = None  # the IMU sample the filter last took
        self.next_publish: float | None = None  # s, IMU stamp from which the next estimate is due
        self._started = False  # has the filter taken an IMU sample since the last (re)start?
        # stamp of that sample: a gait phase stamped before it is not used (a replay of a bag
        # that starts there has none, and the live filter must see what the replay sees)
        self._gait_floor = -math.inf
        self._last_repair_report = -math.inf  # s of `now`

    @classmethod
    def from_parameters(cls, values: dict[str, float], contact_point: str, robot: RobotConfig) -> EstimatorPipeline:
        """The node's pipeline from its validated parameters (parameters.validated)."""
        kinematics = LegKinematics(robot.model_path, robot.joint_names, contact_point, values["contact_blend_width"])
        return cls(BaseStateEstimator(kinematics, estimator_config(values)),
                   PipelineConfig.from_parameters(values, robot.step_duration))

    # --- inputs ------------------------------------------------------------------------------
    def on_gait_phase(self, fields: dict[str, float]) -> Output:
        """A decoded gait_phase (contract.decode_gait_phase's fields)."""
        if not all(math.isfinite(v) for v in fields.values()):
            return self.refuse("gait_phase", "non_finite")
        newest = self._gaits.newest_stamp
        if newest is not None and fields["stamp"] < newest:
            self._gaits.clear()  # the planner's clock went back (a simulator reset): start again
        self._gaits.add(fields["stamp"], fields)
        return Output()

    def on_joints(self, sample: JointSample, now: float) -> Output:
        """A decoded joint sample; the held IMU sample is filtered if this is its joint sample."""
        # the same stamp again is a newer reading of that instant (motor_bridge publishes each
        # bus cycle, stamped with a /clock that lockstep may not have advanced): it replaces
        newest = self._pairing.joints.newest_stamp
        problem = stamp_problem(sample.stamp, None if sample.stamp == newest else newest, now,
                                self.cfg.max_stamp_age, self.cfg.max_stamp_lead)
        if problem:
            return self.refuse("joint_states", problem)
        if not self._joint_gate.check(sample.stamp, sample.q):
            return self.refuse("joint_states", "implausible_jump",
                               f"faster than max_joint_rate {self.cfg.max_joint_rate:g} rad/s")
        return self._filter_all(self._pairing.add_joints(sample.stamp, sample), now)

    def on_imu(self, sample: ImuSample, now: float) -> Output:
        """A decoded IMU sample: a prediction between two publishes, else held until its joint
        sample is there (`holding`) or filtered with it."""
        problem = imu_problem(sample.orientation, sample.gyro, sample.accel) or stamp_problem(
            sample.stamp, self._last_imu_stamp, now, self.cfg.max_stamp_age, self.cfg.max_stamp_lead)
        if problem:
            return self.refuse("imu", problem)
        if not self._orientation_gate.check(sample.stamp, sample.orientation):
            return self.refuse("imu", "implausible_jump",
                               f"orientation faster than max_orientation_rate {self.cfg.max_orientation_rate:g} rad/s")
        self._last_imu_stamp, self._last_imu_now = sample.stamp, now
        out = self._report_start(sample.stamp)
        if not self._publish_due(sample.stamp):  # between two publishes: the IMU alone, no joint sample needed
            out.add(self.release_held(now))
            return out.add(self._propagate(sample))
        return out.add(self._filter_all(self._pairing.add_imu(sample.stamp, sample, now), now))

    @property
    def holding(self) -> bool:
        """An IMU sample due for publishing waits for the joint sample of its stamp."""
        return self._pairing.holding

    def release_held(self, now: float) -> Output:
        """Filter the held IMU sample with the newest joint sample before it (its own never came)."""
        return self._filter_all(self._pairing.release_held(), now)

    def refuse(self, source: str, reason: str, detail: str = "") -> Output:
        """Count a refused sample (also for messages the caller could not decode)."""
        return Output(rejects=[Reject(source, reason, detail, self.rejects.add(source, reason))])

    # --- time and requests ---------------------------------------------------------------------
    def watchdog(self, now: float) -> Output:
        """No accepted IMU sample for imu_timeout of `now`: stop (nothing is published until
        samples return) and start again from the next one."""
        if self._last_imu_now is None or self.state in ("imu_timeout", "waiting"):
            return Output()
        silent = now - self._last_imu_now
        if silent <= self.cfg.imu_timeout:
            return Output()
        self._restart(keep_position=True)
        # forget the joint history too: after a simulator reset (clock restarted) every new
        # sample would otherwise be rejected as out of order for ever
        self._pairing.clear()
        self._joint_gate.clear()
        return self._set_state("imu_timeout", "error", f"no valid imu/data for {silent * 1e3:.0f} ms: not publishing")

    def reset(self) -> Output:
        """Start again as at start-up, at the odom origin, from the next IMU sample. The joint
        and gait histories stay (they are the messages that arrived, as a replay has them);
        gait phases stamped before that sample are not used."""
        self._restart(keep_position=False)
        return Output(reports=[Report("ok", "reset requested: re-initialising at the next IMU sample",
                                      {"state": self.state})])

    def _restart(self, keep_position: bool) -> None:
        self.estimator.reset(keep_position=keep_position)
        self._last_imu_stamp = self._last_filtered_stamp = None
        self._pairing.release_held()  # dropped: a sample before the restart is not the filter's first
        self._orientation_gate.clear()
        self.next_publish = None
        self._started = False

    def _report_start(self, stamp: float) -> Output:
        if self._started:
            return Output()
        self._started = True
        self._gait_floor = stamp
        return Output(reports=[Report("ok", f"filter started at the IMU sample stamped {stamp:.6f} s",
                                      {START_KEY: repr(stamp), "state": self.state})])

    # --- filtering -----------------------------------------------------------------------------
    def _publish_due(self, stamp: float) -> bool:
        """Is this sample the first at or after the next multiple of the publish period?"""
        rate = self.cfg.publish_rate
        if rate <= 0.0:
            return True
        period = 1.0 / rate
        due = self.next_publish
        if due is not None and stamp < due - PUBLISH_SLACK:
            return False
        # next period on the grid; after a gap (or the first sample) the grid restarts here
        self.next_publish = due + period if due is not None and stamp < due + period else stamp + period
        return True

    def _since_filtered(self, stamp: float) -> float | None:
        """dt (s) from the IMU sample the filter last took to this one; None after a gap of
        more than imu_timeout (or at the first sample), when the filter starts again from
        the kinematics, never from a stale state."""
        dt = None if self._last_filtered_stamp is None else stamp - self._last_filtered_stamp
        self._last_filtered_stamp = stamp
        if dt is None or dt > self.cfg.imu_timeout:
            self.estimator.reset(keep_position=True)
            return None
        return dt

    def _trust(self, imu_stamp: float) -> np.ndarray:
        """Schedule trust from the newest gait phase stamped before the IMU sample, or both
        feet (standing fallback)."""
        gait = self._gaits.before(imu_stamp)
        if gait is not None and gait[0] < self._gait_floor - GAIT_STAMP_SLACK:
            gait = None  # from before the filter's (re)start
        trust = schedule_trust(None if gait is None else gait[1], imu_stamp, self.cfg.gait_phase_timeout,
                               self.cfg.gait_phase_max_extrapolation, self.cfg.trust_window, self.cfg.step_duration)
        if trust is None:
            self.gait_source = "none (both feet trusted)"
            return BOTH_TRUSTED.copy()
        self.gait_source = "gait_phase"
        return trust

    def _propagate(self, sample: ImuSample) -> Output:
        """Prediction only, for an IMU sample between two publishes (estimator.propagate)."""
        dt = self._since_filtered(sample.stamp)
        if dt is None:
            return Output()
        try:
            self.estimator.propagate(dt, np.array(sample.orientation), np.array(sample.accel),
                                     self._trust(sample.stamp))
        except ValueError as err:
            return self.refuse("estimator", "bad_input", str(err))
        return Output()

    def _filter_all(self, samples: list[PairedImu[ImuSample, JointSample]], now: float) -> Output:
        out = Output()
        for sample in samples:
            out.add(self._filter(sample, now))
        return out

    def _filter(self, sample: PairedImu[ImuSample, JointSample], now: float) -> Output:
        """One filter update (prediction and correction) from an IMU sample due for
        publishing and its joint sample."""
        dt = self._since_filtered(sample.stamp)
        if sample.joints is None:
            return self._set_state("waiting", "warn", "waiting for joint_states")
        joints = sample.joints[1]
        if abs(sample.stamp - joints.stamp) > self.cfg.joint_timeout:
            self.estimator.reset(keep_position=True)
            return self._set_state("stale_joints", "error", "joint_states stale: not publishing")
        return self._update(sample.imu, joints, dt, now)

    def _update(self, imu: ImuSample, joints: JointSample, dt: float | None, now: float) -> Output:
        try:
            est = self.estimator.update(dt or 0.0, np.array(imu.orientation), np.array(imu.gyro),
                                        np.array(imu.accel), joints.q, joints.qd, self._trust(imu.stamp))
        except ValueError as err:
            return self.refuse("estimator", "bad_input", str(err))
        out = Output()
        if est.status in ("repaired", "reset") and now - self._last_repair_report >= self.cfg.warn_period:
            self._last_repair_report = now  # throttled: a filter repaired every sample must not flood diagnostics
            health = self.estimator.filter.health
            out.reports.append(Report("warn", f"covariance {est.status}", {
                "asymmetry_repairs": health.asymmetry_repairs, "definiteness_repairs": health.definiteness_repairs,
                "resets": health.resets}))
        was = self.state
        out.add(self._set_state("running", "ok", "estimating" if was == "waiting" else f"estimating again after {was}"))
        self.last = est
        out.published.append(Published(est, imu, joints))
        return out

    def _set_state(self, state: str, level: str, message: str) -> Output:
        if state == self.state:
            return Output()
        self.state = state
        return Output(reports=[Report(level, message, {"state": state, "rejected": self.rejects.total})])
