"""Training-environment configuration: frozen dataclasses, built by a factory."""

from __future__ import annotations

from dataclasses import dataclass, field

from humanoid_common.geometry import FALL_MAX_TILT, FALL_MIN_BASE_HEIGHT
from lip_footstep_planner.speed_feedback import SpeedFeedbackConfig
from rl_locomotion_policy.rewards import RewardWeights

PLANNER_COMS = ("rigid_offset", "whole_body")  # EnvConfig.planner_com choices
PUSH_MODES = ("set", "add")  # DomainRandomization.push_mode choices


@dataclass(frozen=True)
class DomainRandomization:
    """Code release values (mit_humanoid_facts.md)."""

    friction: tuple[float, float] = (0.5, 1.25)
    torso_mass_delta: tuple[float, float] = (-1.0, 1.0)  # kg
    push_interval_s: float = 2.5
    push_velocity: float = 0.5  # m/s, see push_mode
    # "set": base xy velocity set to U[-v, v]^2 (training); "add": a velocity change of
    # exactly v in a uniformly random horizontal direction is added (evaluation)
    push_mode: str = "set"
    model_variants: int = 32  # distinct randomised models shared by the environments
    # uniform observation noise half-widths, per observation term
    obs_noise: tuple[tuple[str, float], ...] = (
        ("base_height", 0.01), ("base_lin_vel_world", 0.1), ("base_heading", 0.01), ("base_ang_vel", 0.1),
        ("projected_gravity", 0.03),
        ("feet_pos_base", 0.01), ("feet_heading_base", 0.02), ("joint_pos", 0.01), ("joint_vel", 0.5),
    )


def push_problem(dr: DomainRandomization, policy_dt: float) -> str | None:
    """What is wrong with the push settings (None: nothing). The environment refuses them
    (ValueError) and the training command line reports them (exit status 2)."""
    if dr.push_mode not in PUSH_MODES:
        return f"push_mode {dr.push_mode!r} not in {PUSH_MODES}"
    if not 0.0 <= dr.push_velocity < float("inf"):
        return f"push_velocity must be finite and >= 0 m/s, got {dr.push_velocity}"
    if not policy_dt <= dr.push_interval_s < float("inf"):
        return (f"push_interval_s must be finite and at least one policy period ({policy_dt} s), "
                f"got {dr.push_interval_s}")
    return None


def touchdown_tolerance_problem(tolerance_s: float) -> str | None:
    """What is wrong with the unscheduled-touchdown tolerance (None: nothing); the environment
    refuses it (ValueError), the training command line reports it (exit status 2)."""
    if not 0.0 < tolerance_s < float("inf"):
        return f"touchdown_tolerance_s must be finite and > 0 s, got {tolerance_s}"
    return None


@dataclass(frozen=True)
class EnvConfig:
    num_envs: int = 1024
    physics_dt: float = 0.002  # s; see docs/training.md for why 2 ms in training
    policy_dt: float = 0.01  # s, 100 Hz (paper)
    episode_length_s: float = 10.0
    command_resample_s: float = 5.0
    max_command: float = 2.0  # commands in U[-2, 2]^2 m/s (Table I)
    # "box": U[-m, m]^2 as the paper; "polar": uniform speed and direction; "heading": uniform
    # speed, direction within max_command_turn of the robot's yaw (our curriculum: with random
    # initial yaw the heading reward exp(-|error| / 0.25) gives almost no signal past 1 rad)
    command_sampling: str = "box"
    max_command_turn: float = 3.141592653589793  # rad, "heading" sampling only
    # a share of the commands drawn as fast forward walking (any sampling mode): speed in
    # U[fast_command_min, max_command], direction within fast_command_turn of the yaw. With
    # "heading" sampling alone 1.3-1.7 m/s within 0.3 rad of the yaw is ~1.5 % of the commands
    fast_command_fraction: float = 0.0
    fast_command_min: float = 1.0  # m/s
    fast_command_turn: float = 0.3  # rad
    velocity_sigma: float = 0.25  # sigma of r_vt (paper 0.25; see rewards.RewardInputs)
    velocity_scale_gain: float = 1.0  # k in r_vt's 1 + k |v_hat| (paper 1; rewards.RewardInputs)
    step_sigma: float = 0.25  # sigma of r_cs (paper 0.25; see rewards.RewardInputs)
    # the CoM the planner's eq. 2 and 7 read: "rigid_offset" = base + the CoM offset at q_ref
    # (geometry.rigid_offset_com, what the deployed planner computes from odometry, so the
    # targets are the same in training and in the graph), "whole_body" = the true CoM
    # (at step starts its capture point is ~1 cm behind the rigid one, which eq. 7 makes
    # ~4 cm of target)
    planner_com: str = "rigid_offset"
    zero_command_fraction: float = 0.1
    # False: the planner plans each step at its start (the paper's training, Sec. III last
    # paragraph); True: it re-plans at every policy tick with the remaining dT, as the graph's
    # planner node does (config/lip_footstep_planner.yaml replan_mode every_tick)
    planner_replan: bool = False
    # the planner's integral speed feedback (lip_footstep_planner.speed_feedback; gain 0 = off,
    # the paper's planner; the graph's planner node sets it in config/lip_footstep_planner.yaml)
    planner_speed_feedback: SpeedFeedbackConfig = field(default_factory=SpeedFeedbackConfig)
    action_scale: float = 1.0  # q_des = q_ref + action_scale * a (the paper: q_ref + a)
    action_clip: float = 1.5  # |a| bound, rad of residual
    contact_force_threshold: float = 1.0  # N, a touch sensor above this = contact
    # a touchdown further than this from its foot's scheduled one is "unscheduled" (the
    # unscheduled_touchdowns term, weight 0 by default: rewards.RewardWeights)
    touchdown_tolerance_s: float = 0.05
    # terminations (Table III)
    max_base_speed: float = 10.0
    max_base_ang_speed: float = 5.0
    max_tilt: float = FALL_MAX_TILT  # |projected gravity x or y|
    min_base_height: float = FALL_MIN_BASE_HEIGHT
    init_joint_noise: float = 0.05  # rad, uniform at reset
    init_yaw_range: float = 3.141592653589793  # rad, initial base yaw in U[-r, r] (0: facing +x)
    seed: int = 0
    nthread: int = 2
    rewards: RewardWeights = field(default_factory=RewardWeights)
    randomization: DomainRandomization | None = field(default_factory=DomainRandomization)
