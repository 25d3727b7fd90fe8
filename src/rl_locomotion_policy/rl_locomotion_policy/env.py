"""Vectorised MuJoCo training environment for step tracking (paper Sec. IV), an rsl-rl VecEnv.

Physics: the project's MJCF (motor-space PD in position actuators, torque clipping) stepped
by mujoco.rollout over all environments on a thread pool. Per policy step: the action
becomes q_des = q_ref + scale * a, mapped to motor space m_des = J q_des, held for
policy_dt / physics_dt physics steps. The planner core of lip_footstep_planner (batched)
gives the desired steps at the start of every step and the gait clock, reading the CoM
the deployed planner reads (planner_com); the observation is
observation.build_observation, the same function the policy node uses.

State read-out: qpos/qvel from the final state; CoM, soles, touch and motor torques from
the MJCF sensors, which MuJoCo evaluates at the start of the last physics step (one
physics step old).
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np
import torch
from mujoco import rollout
from tensordict import TensorDict

from humanoid_common.geometry import rigid_offset_com, rotate
from humanoid_common.robot import (
    RobotConfig,
    check_model_actuators,
    check_model_com,
    load_robot_config,
    model_com_offset,
)
from lip_footstep_planner.gait import gait_state
from lip_footstep_planner.planner import FootstepPlanner, PlannerConfig
from rl_locomotion_policy.env_config import PLANNER_COMS, EnvConfig, push_problem, touchdown_tolerance_problem
from rl_locomotion_policy.observation import (
    OBSERVATION_SIZE,
    RobotState,
    StepCommand,
    build_observation,
    observation_slices,
    projected_gravity,
    yaw_of,
)
from rl_locomotion_policy.rewards import RewardInputs, compute_rewards, count_unscheduled_touchdowns

STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


def load_model(robot: RobotConfig, physics_dt: float) -> mujoco.MjModel:
    model = mujoco.MjModel.from_xml_path(str(robot.model_path))
    check_model_actuators(model, robot, str(robot.model_path))
    check_model_com(model, robot, str(robot.model_path))
    model.opt.timestep = physics_dt
    return model


class SensorIndex:
    """Slices of named MJCF sensors in sensordata."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self._model = model

    def __call__(self, name: str) -> slice:
        sensor = self._model.sensor(name)
        start = int(self._model.sensor_adr[sensor.id])
        return slice(start, start + int(self._model.sensor_dim[sensor.id]))


class StepTrackingEnv:
    """rsl-rl VecEnv (duck-typed: num_envs, num_actions, max_episode_length, episode_length_buf,
    device, cfg, get_observations, step)."""

    def __init__(self, config: EnvConfig, robot: RobotConfig | None = None, device: str = "cpu") -> None:
        self.config = config
        self.cfg = config
        self.robot = robot or load_robot_config()
        self.device = device
        self.num_envs = config.num_envs
        self.num_actions = self.robot.num_joints
        self.substeps = round(config.policy_dt / config.physics_dt)
        if abs(self.substeps * config.physics_dt - config.policy_dt) > 1e-9:
            raise ValueError("policy_dt must be a multiple of physics_dt")
        if config.planner_com not in PLANNER_COMS:
            raise ValueError(f"planner_com {config.planner_com!r} not in {PLANNER_COMS}")
        if config.randomization and (problem := push_problem(config.randomization, config.policy_dt)):
            raise ValueError(problem)
        for name in ("zero_command_fraction", "fast_command_fraction"):
            if not 0.0 <= getattr(config, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(config, name)}")
        if config.fast_command_fraction > 0.0 and not 0.0 <= config.fast_command_min <= config.max_command:
            raise ValueError(f"fast_command_min must be in [0, max_command {config.max_command}], "
                             f"got {config.fast_command_min}")
        if not (config.velocity_sigma > 0.0 and config.step_sigma > 0.0):
            raise ValueError(f"reward sigmas must be positive, got velocity_sigma {config.velocity_sigma}, "
                             f"step_sigma {config.step_sigma}")
        if not 0.0 <= config.velocity_scale_gain < float("inf"):
            raise ValueError(f"velocity_scale_gain must be finite and >= 0, got {config.velocity_scale_gain}")
        if problem := touchdown_tolerance_problem(config.touchdown_tolerance_s):
            raise ValueError(problem)
        self.max_episode_length = round(config.episode_length_s / config.policy_dt)
        self.rng = np.random.default_rng(config.seed)
        self.base_model = load_model(self.robot, config.physics_dt)
        self.models, self.model_friction, self.model_mass_delta = self._make_variants()
        self.variant = self.rng.integers(0, len(self.models), self.num_envs)
        self._pool = rollout.Rollout(nthread=config.nthread)
        self._datas = [mujoco.MjData(self.base_model) for _ in range(max(1, config.nthread))]
        self.nstate = mujoco.mj_stateSize(self.base_model, STATE_SPEC)
        self._sensor = SensorIndex(self.base_model)
        self._init_state = self._keyframe_state()
        self.jac = self.robot.motor_from_joint
        # the model's own, unrounded (robot.yaml's com_offset agrees within 0.1 mm: load_model checks)
        self._com_offset = self.com_offset_at_q_ref()
        self.planner = FootstepPlanner(PlannerConfig(step_duration=self.robot.step_duration,
                                                     step_width=self.robot.step_width,
                                                     replan=config.planner_replan,
                                                     speed_feedback=config.planner_speed_feedback), self.num_envs)
        names = self.robot.joint_names
        self.hip_indices = np.array([i for i, n in enumerate(names) if "hip_yaw" in n or "hip_abad" in n])
        self._noise = self._noise_vector()
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long)
        self.state = np.tile(self._init_state, (self.num_envs, 1))
        self.sensordata = np.zeros((self.num_envs, self.base_model.nsensordata))
        # rollout output buffers, reused every step
        self._state_buf = np.zeros((self.num_envs, self.substeps, self.nstate))
        self._sensor_buf = np.zeros((self.num_envs, self.substeps, self.base_model.nsensordata))
        self.elapsed = np.zeros(self.num_envs)  # gait clock time, s
        self.command = np.zeros((self.num_envs, 2))
        self.actions = np.zeros((self.num_envs, self.num_actions))
        self.last_actions = np.zeros_like(self.actions)
        self.last_last_actions = np.zeros_like(self.actions)
        self.nan_resets = 0
        self.episode_sums: dict[str, np.ndarray] = {}
        self._reset_envs(np.arange(self.num_envs))
        self._obs = self._observe()

    # --- set-up ---------------------------------------------------------------------------

    def _make_variants(self) -> tuple[list[mujoco.MjModel], np.ndarray, np.ndarray]:
        dr = self.config.randomization
        count = dr.model_variants if dr else 1
        models, frictions, masses = [], np.ones(count), np.zeros(count)
        base_id = self.base_model.body("base").id
        for k in range(count):
            m = copy.copy(self.base_model)  # parsed and checked against robot.yaml once, by load_model
            if dr:
                frictions[k] = self.rng.uniform(*dr.friction)
                masses[k] = self.rng.uniform(*dr.torso_mass_delta)
                m.geom_friction[:, 0] = frictions[k]
                m.body_mass[base_id] += masses[k]
            models.append(m)
        return models, frictions, masses

    def _keyframe_data(self) -> mujoco.MjData:
        """The nominal model at the q_ref keyframe, forward kinematics done."""
        data = mujoco.MjData(self.base_model)
        mujoco.mj_resetDataKeyframe(self.base_model, data, self.base_model.key("q_ref").id)
        mujoco.mj_forward(self.base_model, data)
        return data

    def com_offset_at_q_ref(self) -> np.ndarray:
        """The whole-body CoM minus the base origin at q_ref, base frame (m), of this
        environment's model: the constant c of geometry.rigid_offset_com."""
        return model_com_offset(self.base_model)

    def _keyframe_state(self) -> np.ndarray:
        data = self._keyframe_data()
        state = np.zeros(self.nstate)
        mujoco.mj_getState(self.base_model, data, state, STATE_SPEC)
        return state

    def _noise_vector(self) -> np.ndarray:
        noise = np.zeros(OBSERVATION_SIZE, dtype=np.float32)
        if self.config.randomization:
            slices = observation_slices()
            for name, width in self.config.randomization.obs_noise:
                noise[slices[name]] = width
        return noise

    # --- state views ------------------------------------------------------------------------

    @property
    def qpos(self) -> np.ndarray:
        return self.state[:, 1:1 + self.base_model.nq]

    @property
    def qvel(self) -> np.ndarray:
        nq = self.base_model.nq
        return self.state[:, 1 + nq:1 + nq + self.base_model.nv]

    def sensor(self, name: str) -> np.ndarray:
        return self.sensordata[:, self._sensor(name)]

    def robot_state(self) -> RobotState:
        qpos, qvel = self.qpos, self.qvel
        feet_quat = np.stack([self.sensor("right_sole_quat"), self.sensor("left_sole_quat")], 1)
        return RobotState(
            base_pos=qpos[:, 0:3].copy(),
            base_quat=qpos[:, 3:7].copy(),
            base_lin_vel=qvel[:, 0:3].copy(),
            base_ang_vel=qvel[:, 3:6].copy(),  # free joint angular velocity is in the body frame
            joint_pos=qpos[:, 7:].copy(),
            joint_vel=qvel[:, 6:].copy(),
            feet_pos=np.stack([self.sensor("right_sole_pos"), self.sensor("left_sole_pos")], 1),
            feet_yaw=yaw_of(feet_quat),
        )

    def contacts(self) -> np.ndarray:
        return self._touching(self.sensordata)

    def _touching(self, sensordata: np.ndarray) -> np.ndarray:
        """Contact [right, left] (..., 2) bool from sensordata (..., nsensordata)."""
        touch = np.stack([sensordata[..., self._sensor("right_touch")][..., 0],
                          sensordata[..., self._sensor("left_touch")][..., 0]], -1)
        return touch > self.config.contact_force_threshold

    def _unscheduled_touchdowns(self, before: np.ndarray, substeps: np.ndarray, t_start: np.ndarray) -> np.ndarray:
        """(B,) touchdowns in the last policy period far from the schedule: the contact at the
        end of the previous period (before, (B, 2)) and at each physics step (substeps)."""
        trace = np.concatenate([before[:, None, :], self._touching(substeps)], axis=1)
        return count_unscheduled_touchdowns(trace, t_start, self.config.physics_dt, self.robot.step_duration,
                                            self.config.touchdown_tolerance_s)

    # --- reset --------------------------------------------------------------------------------

    def _sample_commands(self, rows: np.ndarray) -> None:
        cfg, n = self.config, len(rows)
        if cfg.command_sampling == "heading":
            cmd = self._commands_near_yaw(rows, 0.0, cfg.max_command_turn)
        elif cfg.command_sampling == "polar":
            speed = self.rng.uniform(0.0, cfg.max_command, n)
            angle = self.rng.uniform(-np.pi, np.pi, n)
            cmd = speed[:, None] * np.stack([np.cos(angle), np.sin(angle)], -1)
        else:
            cmd = self.rng.uniform(-cfg.max_command, cfg.max_command, (n, 2))
        # drawn only when asked for, so a run without fast commands keeps the random stream
        # (and the seeded reproducibility) it had before the option existed
        if cfg.fast_command_fraction > 0.0:
            fast = self.rng.random(n) < cfg.fast_command_fraction
            if fast.any():
                cmd[fast] = self._commands_near_yaw(rows[fast], cfg.fast_command_min, cfg.fast_command_turn)
        cmd[self.rng.random(n) < cfg.zero_command_fraction] = 0.0
        self.command[rows] = cmd

    def _commands_near_yaw(self, rows: np.ndarray, min_speed: float, turn: float) -> np.ndarray:
        """Speed in U[min_speed, max_command], direction within `turn` of each robot's yaw:
        the "heading" curriculum (min_speed 0) and the fast forward share
        (EnvConfig.fast_command_fraction), the part of the range uniform draws visit least."""
        n = len(rows)
        speed = self.rng.uniform(min_speed, self.config.max_command, n)
        angle = yaw_of(self.qpos[rows, 3:7]) + self.rng.uniform(-turn, turn, n)
        return speed[:, None] * np.stack([np.cos(angle), np.sin(angle)], -1)

    def _reset_envs(self, rows: np.ndarray) -> None:
        if len(rows) == 0:
            return
        n, nq = len(rows), self.base_model.nq
        state = np.tile(self._init_state, (n, 1))
        qpos = state[:, 1:1 + nq]
        yaw = self.rng.uniform(-self.config.init_yaw_range, self.config.init_yaw_range, n)
        qpos[:, 3:7] = np.stack([np.cos(yaw / 2), np.zeros(n), np.zeros(n), np.sin(yaw / 2)], -1)
        qpos[:, 7:] += self.rng.uniform(-1, 1, (n, self.num_actions)) * self.config.init_joint_noise
        self.state[rows] = state
        self.variant[rows] = self.rng.integers(0, len(self.models), n)
        self.elapsed[rows] = 0.0
        self.episode_length_buf[torch.as_tensor(rows)] = 0
        self.actions[rows] = self.last_actions[rows] = self.last_last_actions[rows] = 0.0
        self._sample_commands(rows)
        # one forward pass so the sensors (feet, CoM) describe the reset pose
        self._refresh_sensors(rows)
        state = self.robot_state()
        self.planner.reset(rows, state.feet_pos, state.feet_yaw, yaw_of(state.base_quat))

    def _refresh_sensors(self, rows: np.ndarray) -> None:
        data = self._datas[0]
        for i in rows:
            model = self.models[self.variant[i]]
            mujoco.mj_setState(model, data, self.state[i], STATE_SPEC)
            mujoco.mj_forward(model, data)
            self.sensordata[i] = data.sensordata

    # --- stepping -------------------------------------------------------------------------------

    def set_commands(self, commands: np.ndarray, restart_plan: bool = False) -> None:
        """Fix the planar velocity commands (num_envs, 2), world frame, m/s, and refresh the
        observation. Resampling still happens every command_resample_s (make it large to
        keep them). restart_plan: also restart the planner from the current feet and base
        yaw (use at the start of an episode, so step 0 is planned with these commands)."""
        self.command[:] = np.asarray(commands, dtype=float).reshape(self.num_envs, 2)
        if restart_plan:
            s = self.robot_state()
            self.planner.reset(np.arange(self.num_envs), s.feet_pos, s.feet_yaw, yaw_of(s.base_quat))
        self._obs = self._observe()

    def substep_sensor(self, name: str) -> np.ndarray:
        """(num_envs, substeps, dim): sensor `name` at every physics step of the last step()
        (each read at the start of its physics step, as sensordata)."""
        return self._sensor_buf[:, :, self._sensor(name)]

    def get_observations(self) -> TensorDict:
        return self._obs

    def planner_com(self, state: RobotState) -> tuple[np.ndarray, np.ndarray]:
        """The CoM position and velocity (B, 3) the planner reads (EnvConfig.planner_com)."""
        if self.config.planner_com == "whole_body":
            return self.sensor("com_pos"), self.sensor("com_vel")
        # what the deployed planner computes from odometry (ros_convert.base_state)
        return rigid_offset_com(state.base_pos, state.base_quat, state.base_lin_vel,
                                rotate(state.base_quat, state.base_ang_vel), self._com_offset)

    def _plan(self, state: RobotState) -> tuple[np.ndarray, object]:
        gait = gait_state(self.elapsed, self.robot.step_duration)
        com, com_vel = self.planner_com(state)
        plan = self.planner.update(gait, com, com_vel, state.feet_pos, self.command)
        return gait, plan

    def _observe(self) -> TensorDict:
        state = self.robot_state()
        gait, plan = self._plan(state)
        command = StepCommand(plan.targets.copy(), plan.headings.copy(), self.command.copy(), gait.phase)
        clean = build_observation(state, command, self.robot.q_ref)
        noisy = clean + self._noise * self.rng.uniform(-1, 1, clean.shape).astype(np.float32)
        self._last = (state, gait, plan)
        return TensorDict(
            {"policy": torch.from_numpy(noisy), "critic": torch.from_numpy(clean)}, batch_size=[self.num_envs]
        )

    def _apply_pushes(self) -> None:
        dr = self.config.randomization
        if not dr:
            return
        interval = round(dr.push_interval_s / self.config.policy_dt)
        rows = np.nonzero((self.episode_length_buf.numpy() % interval == 0) & (self.episode_length_buf.numpy() > 0))[0]
        if not len(rows):
            return
        if dr.push_mode == "add":
            angle = self.rng.uniform(-np.pi, np.pi, len(rows))
            self.qvel[rows, 0:2] += dr.push_velocity * np.stack([np.cos(angle), np.sin(angle)], -1)
        else:  # "set" (the constructor refused any other mode)
            self.qvel[rows, 0:2] = self.rng.uniform(-dr.push_velocity, dr.push_velocity, (len(rows), 2))

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        cfg = self.config
        a = np.clip(actions.detach().cpu().numpy().astype(float), -cfg.action_clip, cfg.action_clip)
        self.last_last_actions, self.last_actions, self.actions = self.last_actions, self.actions, a
        q_des = self.robot.clamp_to_limits(self.robot.q_ref + cfg.action_scale * a)
        ctrl = np.repeat((q_des @ self.jac.T)[:, None, :], self.substeps, axis=1)
        models = [self.models[v] for v in self.variant]
        states, sensordata = self._state_buf, self._sensor_buf
        # the unscheduled-touchdown count only where its term is weighted (off by default)
        count_touchdowns = cfg.rewards.unscheduled_touchdowns != 0.0
        contact_before, t_start = (self.contacts(), self.elapsed.copy()) if count_touchdowns else (None, None)
        self._pool.rollout(
            models, self._datas, np.ascontiguousarray(self.state), np.ascontiguousarray(ctrl), nstep=self.substeps,
            skip_checks=True, state=states, sensordata=sensordata,
        )
        self.state = states[:, -1].copy()
        self.sensordata = sensordata[:, -1].copy()
        # RMS motor torque over the policy period's physics steps (what the torque terms penalise)
        torques = np.sqrt(np.mean(sensordata[:, :, self._sensor_block("tau")] ** 2, axis=1))
        self.elapsed += cfg.policy_dt
        self.episode_length_buf += 1

        bad = ~np.all(np.isfinite(self.state), axis=1) | ~np.all(np.isfinite(self.sensordata), axis=1)
        if bad.any():
            self.nan_resets += int(bad.sum())
            self.state[bad] = self._init_state
            self.sensordata[bad] = 0.0
        state = self.robot_state()
        terminated = self._terminated(state) & ~bad
        time_out = self.episode_length_buf.numpy() >= self.max_episode_length
        _, gait, plan = self._last
        inputs = RewardInputs(
            state=state, target_height=self.robot.base_height, target_heading=plan.command_heading.copy(),
            command=self.command.copy(), contact_schedule=gait.contact, contacts=self.contacts(),
            steps_pos=plan.targets.copy(), torques=torques, torque_limits=self.robot.effort_limit,
            joint_lower=self.robot.lower, joint_upper=self.robot.upper, q_ref=self.robot.q_ref,
            hip_indices=self.hip_indices, actions=cfg.action_scale * self.actions,
            last_actions=cfg.action_scale * self.last_actions,
            last_last_actions=cfg.action_scale * self.last_last_actions, dt=cfg.policy_dt, terminated=terminated,
            velocity_sigma=cfg.velocity_sigma, velocity_scale_gain=cfg.velocity_scale_gain,
            step_sigma=cfg.step_sigma,
            unscheduled_touchdown_count=(self._unscheduled_touchdowns(contact_before, sensordata, t_start)
                                         if count_touchdowns else None),
        )
        reward, terms = compute_rewards(inputs, cfg.rewards)
        reward[bad] = 0.0
        done = terminated | time_out | bad
        extras = self._episode_log(terms, done)
        extras["time_outs"] = torch.from_numpy(time_out & ~terminated)
        extras["log"]["/nan_resets"] = float(self.nan_resets)
        resample = (self.episode_length_buf.numpy() % round(cfg.command_resample_s / cfg.policy_dt) == 0) & ~done
        if resample.any():
            self._sample_commands(np.nonzero(resample)[0])
        self._reset_envs(np.nonzero(done)[0])
        self._apply_pushes()
        self._obs = self._observe()
        return (self._obs, torch.from_numpy(reward.astype(np.float32)), torch.from_numpy(done.astype(np.int64)),
                extras)

    def _sensor_block(self, suffix: str) -> np.ndarray:
        idx = [self._sensor(f"{n}_{suffix}").start for n in self.robot.joint_names]
        return np.array(idx)

    def _terminated(self, s: RobotState) -> np.ndarray:
        cfg = self.config
        g = projected_gravity(s.base_quat)
        collided = self.sensor("legs_touch")[:, 0] > 0
        return (
            (np.linalg.norm(s.base_lin_vel, axis=-1) >= cfg.max_base_speed)
            | (np.linalg.norm(s.base_ang_vel, axis=-1) >= cfg.max_base_ang_speed)
            | (np.abs(g[:, 0]) >= cfg.max_tilt) | (np.abs(g[:, 1]) >= cfg.max_tilt)
            | (s.base_pos[:, 2] < cfg.min_base_height)
            | collided
        )

    def _episode_log(self, terms: dict[str, np.ndarray], done: np.ndarray) -> dict:
        for name, value in terms.items():
            self.episode_sums.setdefault(name, np.zeros(self.num_envs))
            self.episode_sums[name] += value
        log: dict[str, float] = {}
        if done.any():
            seconds = np.maximum(self.episode_length_buf.numpy()[done] * self.config.policy_dt, 1e-6)
            for name, total in self.episode_sums.items():
                log[f"Episode_Reward/{name}"] = float(np.mean(total[done] / seconds))
                total[done] = 0.0
            log["Episode/length_s"] = float(np.mean(seconds))
        return {"log": log}

    def close(self) -> None:
        """Stop the rollout thread pool."""
        self._pool.close()
