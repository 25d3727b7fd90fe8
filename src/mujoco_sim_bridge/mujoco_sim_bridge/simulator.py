"""The simulated robot (no ROS): MuJoCo model, motor-space PD at 1 kHz, harness, safety states.

Actuation (the convention of config/mit_humanoid.xml, shared with training and the motor
bridge): one MuJoCo position actuator per MOTOR, kp = 30, kv = 1, torque clipped by
forcerange to the effort limit. ctrl is the motor-space target m_des = J q_des with
J = RobotConfig.motor_from_joint (ankle motor = knee + ankle, a fixed tendon), so
    tau_motor = clip(Kp (J q_des - J q) - Kd J qdot, -effort, +effort),
    tau_joint = J^T tau_motor   (= data.qfrc_actuator[6:], reported as joint effort).
Damping (the bridge's safe state) zeroes the Kp terms of the actuators and keeps Kd.
Hardware in the loop (use_external_torques, motor_coupling.py): every actuator gain is
zeroed for good and the joint torques come from emulated motor controllers through
data.qfrc_applied; the simulator's own target watchdog is off (the bridge and the
firmware emulation have theirs).

States: HELD (in the harness, PD to the targets), RUNNING, DAMPING, FALLEN.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from humanoid_common.geometry import fall_reason, projected_gravity
from humanoid_common.robot import RobotConfig, check_model_actuators, check_model_com
from mujoco_sim_bridge.config import SimConfig
from mujoco_sim_bridge.harness import add_harness, engage_harness, harness_qpos, release_harness
from mujoco_sim_bridge.terrain import Terrain, add_terrain_to_spec, generate_terrain

FREE_NQ, FREE_NV = 7, 6  # the base's free joint in qpos / qvel
SOLE_SITES = ("right_sole", "left_sole")
TOUCH_SENSORS = ("right_touch", "left_touch")


class SimState(enum.Enum):
    HELD = "held"
    RUNNING = "running"
    DAMPING = "damping"
    FALLEN = "fallen"


class ModelLoadError(RuntimeError):
    """The MJCF could not be loaded or compiled; the message has the path and MuJoCo's words."""


class TargetError(ValueError):
    """Rejected joint targets; the message names the problem."""


@dataclass(frozen=True)
class JointSample:
    """Joint-space state in robot joint order, each (10,): rad, rad/s, N m."""

    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


@dataclass(frozen=True)
class ImuSample:
    """IMU at site "imu": quat (4,) w x y z world<-imu, gyro (3,) rad/s and accel (3,) m/s^2 in the IMU frame."""

    orientation: np.ndarray
    angular_velocity: np.ndarray
    linear_acceleration: np.ndarray


@dataclass(frozen=True)
class GroundTruth:
    """True base and feet in the world frame.

    base_pos (3,) m, base_quat (4,) w x y z, base_lin_vel (3,) m/s and base_ang_vel (3,)
    rad/s both in the world frame, sole_pos (2, 3), sole_quat (2, 4) [right, left],
    contact_force (2,) N (touch sensors, normal force summed over the foot's contacts).
    """

    base_pos: np.ndarray
    base_quat: np.ndarray
    base_lin_vel: np.ndarray
    base_ang_vel: np.ndarray
    sole_pos: np.ndarray
    sole_quat: np.ndarray
    contact_force: np.ndarray


def build_model(robot: RobotConfig, terrain: Terrain, model_path: Path | None = None) -> mujoco.MjModel:
    """Load the MJCF, add terrain and harness, compile. ModelLoadError names the path."""
    path = Path(model_path or robot.model_path)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        add_terrain_to_spec(spec, terrain)
        add_harness(spec)
        model = spec.compile()
    except ValueError as err:
        raise ModelLoadError(f"cannot load robot model {path}: {err}") from err
    if not math.isclose(model.opt.timestep, robot.physics_dt):
        raise ModelLoadError(
            f"{path}: timestep {model.opt.timestep} s differs from robot.yaml physics_dt {robot.physics_dt}"
        )
    try:
        check_model_actuators(model, robot, str(path))
        check_model_com(model, robot, str(path))
    except ValueError as err:
        raise ModelLoadError(str(err)) from err
    return model


def validate_targets(robot: RobotConfig, q_des: np.ndarray) -> np.ndarray:
    """q_des (10,) rad in joint order, checked: length, finite, within the joint limits."""
    q = np.asarray(q_des, dtype=float).reshape(-1)
    if q.shape != (robot.num_joints,):
        raise TargetError(f"expected {robot.num_joints} joint targets, got {q.size}")
    if not np.all(np.isfinite(q)):
        bad_names = [robot.joint_names[i] for i in np.flatnonzero(~np.isfinite(q))]
        raise TargetError(f"non-finite joint target(s) for {bad_names}")
    outside = np.flatnonzero((q < robot.lower) | (q > robot.upper))
    if outside.size:
        bad = {robot.joint_names[i]: round(float(q[i]), 4) for i in outside}
        raise TargetError(f"joint target(s) outside the limits: {bad}")
    return q


class Simulator:
    """One simulated robot. All times are simulation seconds; arrays in robot joint order."""

    def __init__(self, robot: RobotConfig, config: SimConfig | None = None, release_on_target: bool = True) -> None:
        self.robot = robot
        self.config = config or SimConfig()
        self.terrain = generate_terrain(self.config.terrain)
        self.model = build_model(robot, self.terrain, self.config.model_path)
        self.data = mujoco.MjData(self.model)
        self.release_on_target = release_on_target
        self.steps_per_policy = round(robot.policy_dt / robot.physics_dt)
        self._jac = robot.motor_from_joint
        self._kp_gain = self.model.actuator_gainprm[:, 0].copy()
        self._kp_bias = self.model.actuator_biasprm[:, 1].copy()
        self._imu_adr = {n: self.model.sensor(n).adr[0] for n in ("imu_quat", "imu_gyro", "imu_acc")}
        self._touch_adr = [self.model.sensor(n).adr[0] for n in TOUCH_SENSORS]
        self._sole_ids = [self.model.site(n).id for n in SOLE_SITES]
        self._rng = np.random.default_rng(self.config.imu.seed)
        self.state = SimState.HELD
        self.reason = "start"
        self._latched = False  # damping that only a reset ends (commanded, or after a fall)
        self._last_target_time = 0.0
        self.targets = robot.q_ref.copy()
        self.reset(keep_time=False)
        self._held_until_release = False  # at start the first valid target lets go (release_on_target)

    # --- commands ---------------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self.data.time)

    def reset(self, keep_time: bool = True) -> None:
        """Back into the harness at q_ref, PD on, held until release(): a policy still
        publishing targets must not pull the robot out of the harness the moment it is
        back. Sim time keeps running (ROS clocks must not jump back)."""
        now = self.time if keep_time else 0.0
        mujoco.mj_resetData(self.model, self.data)
        self.data.time = now
        qpos = harness_qpos(self.model, self.robot, self.terrain.height_at(0.0, 0.0))
        self.data.qpos[:] = qpos
        engage_harness(self.model, self.data, qpos[:3], qpos[3:7])
        self._set_gains(damping=False)
        self._latched = False
        self._held_until_release = True
        self._apply_targets(self.robot.q_ref)
        self._last_target_time = now
        self._set_state(SimState.HELD, "reset")
        mujoco.mj_forward(self.model, self.data)

    def release(self) -> None:
        """Let go of the base (HELD -> RUNNING); the watchdog starts counting now."""
        if self.state is SimState.HELD:
            self._held_until_release = False
            release_harness(self.model, self.data)
            self._last_target_time = self.time
            self._set_state(SimState.RUNNING, "released")

    def damp(self, reason: str = "commanded") -> None:
        """All joints to damping (Kp = 0, Kd kept), latched until reset."""
        self._latched = True
        if self.state is not SimState.FALLEN:
            self._enter_damping(reason)

    def push(self, delta_v: Sequence[float]) -> None:
        """Add delta_v (3,) m/s to the base's world-frame linear velocity."""
        dv = np.asarray(delta_v, dtype=float)
        if dv.shape != (3,) or not np.all(np.isfinite(dv)):
            raise ValueError(f"push must be 3 finite numbers (got {delta_v!r})")
        self.data.qvel[0:3] += dv

    def set_targets(self, q_des: np.ndarray, names: Sequence[str] | None = None) -> None:
        """New q_des (rad). With names, q_des[k] belongs to joint names[k] (all joints needed).

        TargetError on bad input; the previous valid targets stay in force.
        A valid target releases the harness (if release_on_target, and not after a reset:
        then only release() does) and ends watchdog damping.
        """
        if names is not None:
            if len(names) != len(q_des):
                raise TargetError(f"{len(q_des)} targets for {len(names)} names")
            if sorted(names) != sorted(self.robot.joint_names):
                raise TargetError(f"targets must name every joint once; got {list(names)}")
            ordered = np.empty(self.robot.num_joints)
            ordered[self.robot.index_of(list(names))] = np.asarray(q_des, dtype=float)
            q_des = ordered
        q = validate_targets(self.robot, q_des)
        self._apply_targets(q)
        self._last_target_time = self.time
        if self.state is SimState.HELD and self.release_on_target and not self._held_until_release:
            self.release()
        elif self.state is SimState.DAMPING and not self._latched:
            self._set_gains(damping=False)
            self._set_state(SimState.RUNNING, "joint_targets resumed")

    def step(self, n: int = 1) -> None:
        """Advance n physics steps (n * physics_dt s), with the target watchdog and fall check."""
        remaining = int(n)
        while remaining > 0:
            chunk = remaining
            if self.state is SimState.RUNNING and not self.external_torques:
                left = self._steps_until_watchdog()
                if left <= 0:
                    self._enter_damping(f"no joint_targets for {self.config.target_timeout * 1e3:.0f} ms "
                                        f"(last target at sim time {self._last_target_time:.3f} s)")
                else:
                    chunk = min(chunk, left)
            mujoco.mj_step(self.model, self.data, nstep=chunk)
            remaining -= chunk
        self._dirty = True
        self._check_fall()

    def forward(self) -> None:
        """Recompute sensors and forces after editing data.qpos / data.qvel directly (tests, tools)."""
        self._dirty = True
        self._refresh()

    # --- readout ----------------------------------------------------------------------
    def joint_state(self) -> JointSample:
        self._refresh()
        d = self.data
        return JointSample(d.qpos[FREE_NQ:].copy(), d.qvel[FREE_NV:].copy(), d.qfrc_actuator[FREE_NV:].copy())

    def imu(self) -> ImuSample:
        """IMU sensors of the MJCF plus the configured noise and bias."""
        self._refresh()
        s, noise = self.data.sensordata, self.config.imu
        gyro = s[self._imu_adr["imu_gyro"]:][:3] + np.asarray(noise.gyro_bias)
        acc = s[self._imu_adr["imu_acc"]:][:3] + np.asarray(noise.accel_bias)
        if noise.gyro_noise_std > 0.0:
            gyro = gyro + self._rng.normal(0.0, noise.gyro_noise_std, 3)
        if noise.accel_noise_std > 0.0:
            acc = acc + self._rng.normal(0.0, noise.accel_noise_std, 3)
        return ImuSample(s[self._imu_adr["imu_quat"]:][:4].copy(), gyro, acc)

    def ground_truth(self) -> GroundTruth:
        self._refresh()
        d = self.data
        rot = d.xmat[self.model.body("base").id].reshape(3, 3)
        sole_quat = np.zeros((2, 4))
        for k, sid in enumerate(self._sole_ids):
            mujoco.mju_mat2Quat(sole_quat[k], d.site_xmat[sid])
        return GroundTruth(
            base_pos=d.qpos[0:3].copy(),
            base_quat=d.qpos[3:7].copy(),
            base_lin_vel=d.qvel[0:3].copy(),  # free joint: linear velocity is in the world frame
            base_ang_vel=rot @ d.qvel[3:6],  # free joint: angular velocity is in the body frame
            sole_pos=d.site_xpos[self._sole_ids].copy(),
            sole_quat=sole_quat,
            contact_force=np.array([d.sensordata[a] for a in self._touch_adr]),
        )

    def projected_gravity(self) -> np.ndarray:
        """Unit gravity direction in the base frame (3,)."""
        return projected_gravity(self.data.qpos[3:7])

    # --- hardware in the loop -----------------------------------------------------------
    external_torques = False  # True once use_external_torques ran (for the life of this Simulator)

    def use_external_torques(self) -> None:
        """Switch the MJCF's actuators off for good; joint torques only from apply_joint_torques.

        The model is this Simulator's own copy, so the MJCF on disk and every other
        simulator keep their PD. Kp, Kv and the damping Kd are zeroed: emulated motor
        controllers run the PD, and the simulator must not add its own on top.
        """
        self.external_torques = True
        self._kp_gain[:] = 0.0
        self._kp_bias[:] = 0.0
        self.model.actuator_biasprm[:, 2] = 0.0  # -Kv of the position actuators
        self._set_gains(damping=False)

    def apply_joint_torques(self, tau_q: np.ndarray) -> None:
        """Joint torques (N m, (10,), joint order) held until the next call (or reset)."""
        self.data.qfrc_applied[FREE_NV:] = tau_q

    # --- internals --------------------------------------------------------------------
    _dirty = False

    def _refresh(self) -> None:
        # mj_step leaves sensors and actuator forces at the pre-step state; one mj_forward
        # makes every readout belong to the current qpos/qvel.
        if self._dirty:
            mujoco.mj_forward(self.model, self.data)
            self._dirty = False

    def _apply_targets(self, q: np.ndarray) -> None:
        self.targets = q.copy()
        self.data.ctrl[:] = self._jac @ q  # motor-space targets m_des = J q_des

    def _steps_until_watchdog(self) -> int:
        # damping starts at the first step that begins target_timeout after the last target
        left = (self._last_target_time + self.config.target_timeout - self.time) / self.model.opt.timestep
        return math.ceil(left - 1e-6)

    def _set_gains(self, damping: bool) -> None:
        self.model.actuator_gainprm[:, 0] = 0.0 if damping else self._kp_gain
        self.model.actuator_biasprm[:, 1] = 0.0 if damping else self._kp_bias

    def _enter_damping(self, reason: str) -> None:
        self._set_gains(damping=True)
        self._set_state(SimState.DAMPING, reason)

    def _check_fall(self) -> None:
        if self.state in (SimState.HELD, SimState.FALLEN):
            return
        base = self.data.qpos[0:3]
        ground = max(self.terrain.height_at(float(base[0]), float(base[1])), 0.0)
        reason = fall_reason(self.data.qpos[3:7], float(base[2]) - ground)
        if reason:
            self._set_gains(damping=True)
            self._latched = True
            self._set_state(SimState.FALLEN, reason)

    def _set_state(self, state: SimState, reason: str) -> None:
        self.state, self.reason = state, reason
