"""Reward terms of the paper (Sec. IV-C and Table III) as small pure functions.

Each term returns (B,) before its weight. The paper's leading coefficients (1, 2, 4, 9)
are the weights in RewardWeights; all weights but those of the event counts (termination,
and our unscheduled_touchdowns) are multiplied by the policy period dt (as the code release
does). sigma = 0.25.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np

from rl_locomotion_policy.eval_metrics import LEFT, RIGHT, schedule_errors, scheduled_phase_offset
from rl_locomotion_policy.observation import RobotState, projected_gravity, wrap_angle, yaw_of


@dataclass
class RewardInputs:
    """Everything the terms read, batch-first."""

    state: RobotState
    target_height: float  # p_hat_base_z, m
    target_heading: np.ndarray  # (B,) theta_hat_base = atan2(v_y, v_x), rad
    command: np.ndarray  # (B, 2) v_hat, m/s
    contact_schedule: np.ndarray  # (B,) phi_contact in [-1, 1]
    contacts: np.ndarray  # (B, 2) bool [right, left] foot touching
    steps_pos: np.ndarray  # (B, 2, 3) desired steps
    torques: np.ndarray  # (B, 10) motor torques, N m
    torque_limits: np.ndarray  # (10,)
    joint_lower: np.ndarray  # (10,)
    joint_upper: np.ndarray  # (10,)
    q_ref: np.ndarray  # (10,)
    hip_indices: np.ndarray  # indices of hip yaw and abad joints (x, z axes)
    actions: np.ndarray  # (B, 10) a_t = the residual setpoint delta q_hat (rad), as Sec. IV-B defines it
    last_actions: np.ndarray  # (B, 10) a_{t-1}
    last_last_actions: np.ndarray  # (B, 10) a_{t-2}
    dt: float  # policy period, s
    terminated: np.ndarray  # (B,) bool
    sigma: float = 0.25
    # r_vt's own sigma (paper: the common 0.25). Our CPU-budget option: at 0.25 a robot that
    # stands still under a 0.5 m/s command keeps 64 % of r_vt, too little pull to walk in the
    # few million samples we can afford; 0.05 leaves it 11 %. See docs/training.md.
    velocity_sigma: float = 0.25
    # the coefficient k of |v_hat| in r_vt's normalisation 1 + k |v_hat| (paper: 1). Our
    # option for fast walking: at k = 1 a 0.3 m/s shortfall at 1.5 m/s keeps 75 % of r_vt
    # (velocity_sigma 0.05), at k = 0.5 it keeps 56 %; at 0.5 m/s the change is small.
    velocity_scale_gain: float = 1.0
    # r_cs's own sigma (paper: the common 0.25). Our option against a placement bias: at 0.25
    # a foot 4 cm short of its step keeps 85 % of r_cs; 0.1 leaves it 67 %. docs/training.md.
    step_sigma: float = 0.25
    # (B,) touchdowns in this policy period far from the schedule (count_unscheduled_touchdowns);
    # None = not counted (the term then gives 0). Our addition, not in the paper.
    unscheduled_touchdown_count: np.ndarray | None = None


def count_unscheduled_touchdowns(
    touch: np.ndarray, t_first: np.ndarray, sample_dt: float, step_duration: float, tolerance: float,
) -> np.ndarray:
    """Touchdowns more than `tolerance` (s) from the nearest scheduled touchdown of their foot.

    touch: (B, S + 1, 2) bool contact trace [right, left] at the physics rate, sample 0 the
    last one of the previous policy period, sample k at t_first + (k - 1) sample_dt (s, on
    the gait clock; t_first (B,)). A touchdown is a no-contact -> contact transition, timed
    and matched as the evaluation's contact timing error does (eval_metrics: the right foot
    is due at 2k T_s, the left at (2k + 1) T_s). Toe-off chatter (lift off, touch again
    ~20 ms later) is ~T_s from any scheduled touchdown, so it counts; a step a few ms early
    or late does not. Returns (B,) counts.
    """
    touch = np.asarray(touch, dtype=bool)
    new = touch[:, 1:] & ~touch[:, :-1]  # (B, S, 2)
    times = t_first[:, None] + sample_dt * np.arange(new.shape[1])[None, :]  # (B, S)
    count = np.zeros(touch.shape[0])
    for foot in (RIGHT, LEFT):
        first = scheduled_phase_offset(foot, "touchdown", step_duration)
        far = schedule_errors(times, first, 2.0 * step_duration) > tolerance
        count += np.count_nonzero(new[:, :, foot] & far, axis=1)
    return count


def base_height(r: RewardInputs) -> np.ndarray:
    """r_bh = exp(-(p_hat_z - p_z)^2 / sigma)."""
    return np.exp(-((r.target_height - r.state.base_pos[:, 2]) ** 2) / r.sigma)


def base_heading(r: RewardInputs) -> np.ndarray:
    """r_bo / 2 = exp(-|theta_hat - theta| / sigma), the angle difference wrapped to (-pi, pi]."""
    error = wrap_angle(r.target_heading - yaw_of(r.state.base_quat))
    return np.exp(-np.abs(error) / r.sigma)


def velocity_tracking(r: RewardInputs) -> np.ndarray:
    """r_vt / 4 = exp(-(|v_hat - v| / (1 + k |v_hat|))^2 / sigma), planar world velocity;
    k = velocity_scale_gain (paper: 1)."""
    error = np.linalg.norm(r.command - r.state.base_lin_vel[:, :2], axis=-1)
    scale = 1.0 + r.velocity_scale_gain * np.linalg.norm(r.command, axis=-1)
    return np.exp(-((error / scale) ** 2) / r.velocity_sigma)


def contact_schedule(r: RewardInputs) -> np.ndarray:
    """r_cs / 9 = (1_r - 1_l) phi_contact exp(-|p_hat - p| / sigma) (paper eq. of r_cs), with
    sigma = step_sigma.

    p_hat and p: the desired step and the position of the foot the schedule puts in stance
    (right for phi_contact >= 0, left otherwise): that foot must stand where it was sent,
    for the step duration. Both feet down gives 0, as the paper's (1_r - 1_l) says: standing
    still in double support earns nothing. (Weighting each foot by its own distance instead
    would let a robot standing with both feet down keep most of r_cs while the swing foot's
    target is far, and a policy learns to stand.)
    """
    stance = np.where(r.contact_schedule >= 0.0, 0, 1)
    rows = np.arange(len(stance))
    dist = np.linalg.norm(r.steps_pos[rows, stance] - r.state.feet_pos[rows, stance], axis=-1)
    contact = r.contacts[:, 0].astype(float) - r.contacts[:, 1].astype(float)
    return contact * r.contact_schedule * np.exp(-dist / r.step_sigma)


def torques(r: RewardInputs) -> np.ndarray:
    return -np.sum(r.torques**2, -1)


def torque_limits(r: RewardInputs) -> np.ndarray:
    return -np.sum(np.maximum(np.abs(r.torques) - 0.9 * r.torque_limits, 0.0), -1)


def joint_velocity(r: RewardInputs) -> np.ndarray:
    return -np.sum(r.state.joint_vel**2, -1)


def joint_limits(r: RewardInputs) -> np.ndarray:
    """-clip(excess beyond the middle 90 % of each joint's range, 0, 1), summed.

    Table III writes |q| - 0.9 q_max for symmetric ranges; the knee (0 .. 2.2) is not.
    """
    mid, half = 0.5 * (r.joint_upper + r.joint_lower), 0.5 * (r.joint_upper - r.joint_lower)
    excess = np.abs(r.state.joint_pos - mid) - 0.9 * half
    return -np.sum(np.clip(excess, 0.0, 1.0), -1)


def action_smoothness_1(r: RewardInputs) -> np.ndarray:
    return -np.sum(((r.actions - r.last_actions) / r.dt) ** 2, -1)


def action_smoothness_2(r: RewardInputs) -> np.ndarray:
    return -np.sum(((r.actions - 2.0 * r.last_actions + r.last_last_actions) / r.dt) ** 2, -1)


def hip_regularization(r: RewardInputs) -> np.ndarray:
    """exp(-sum (q_hip_xz - q_ref)^2 / sigma) over hip yaw and abduction of both legs."""
    dev = r.state.joint_pos[:, r.hip_indices] - r.q_ref[r.hip_indices]
    return np.exp(-np.sum(dev**2, -1) / r.sigma)


def base_roll_pitch_velocity(r: RewardInputs) -> np.ndarray:
    return -(r.state.base_ang_vel[:, 0] ** 2 + r.state.base_ang_vel[:, 1] ** 2)


def base_z_velocity(r: RewardInputs) -> np.ndarray:
    return -(r.state.base_lin_vel[:, 2] ** 2)


def base_tilt(r: RewardInputs) -> np.ndarray:
    g = projected_gravity(r.state.base_quat)
    return np.exp(-(g[:, 0] ** 2 + g[:, 1] ** 2) / r.sigma)


def unscheduled_touchdowns(r: RewardInputs) -> np.ndarray:
    """-(touchdowns far from the schedule in this period): our addition against toe-off
    chatter, which r_cs barely charges (a 20 ms re-touch where phi_contact is still small).
    docs/training.md, "Formulation"."""
    if r.unscheduled_touchdown_count is None:
        return np.zeros(r.state.base_pos.shape[0])
    return -np.asarray(r.unscheduled_touchdown_count, dtype=float)


def termination(r: RewardInputs) -> np.ndarray:
    return -r.terminated.astype(float)


RewardTerm = Callable[[RewardInputs], np.ndarray]

REWARD_TERMS: dict[str, RewardTerm] = {
    "base_height": base_height,
    "base_heading": base_heading,
    "velocity_tracking": velocity_tracking,
    "contact_schedule": contact_schedule,
    "torques": torques,
    "torque_limits": torque_limits,
    "joint_velocity": joint_velocity,
    "joint_limits": joint_limits,
    "action_smoothness_1": action_smoothness_1,
    "action_smoothness_2": action_smoothness_2,
    "hip_regularization": hip_regularization,
    "base_roll_pitch_velocity": base_roll_pitch_velocity,
    "base_z_velocity": base_z_velocity,
    "base_tilt": base_tilt,
    "termination": termination,
    "unscheduled_touchdowns": unscheduled_touchdowns,
}
UNSCALED_BY_DT = ("termination", "unscheduled_touchdowns")  # counts of events, not rates


@dataclass(frozen=True)
class RewardWeights:
    """Paper Sec. IV-C (1, 2, 4, 9) and Table III."""

    base_height: float = 1.0
    base_heading: float = 2.0
    velocity_tracking: float = 4.0
    contact_schedule: float = 9.0
    torques: float = 1e-4
    torque_limits: float = 1e-2
    joint_velocity: float = 1e-3
    joint_limits: float = 10.0
    action_smoothness_1: float = 1e-3
    action_smoothness_2: float = 1e-4
    hip_regularization: float = 1.25
    base_roll_pitch_velocity: float = 1e-2
    base_z_velocity: float = 1e-1
    base_tilt: float = 1.0
    termination: float = 100.0
    unscheduled_touchdowns: float = 0.0  # per event; our addition, 0 = the paper's reward

    def as_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def reward_weights_from(mapping: dict[str, float]) -> RewardWeights:
    """RewardWeights from a mapping; an unknown term name is an error that names it."""
    unknown = sorted(set(mapping) - set(REWARD_TERMS))
    if unknown:
        raise ValueError(f"unknown reward term(s) {unknown}; known: {sorted(REWARD_TERMS)}")
    return RewardWeights(**{k: float(v) for k, v in mapping.items()})


def compute_rewards(inputs: RewardInputs, weights: RewardWeights) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Total reward (B,) and each weighted term (B,), dt applied as documented above."""
    total = np.zeros(inputs.state.base_pos.shape[0])
    terms = {}
    for name, weight in weights.as_dict().items():
        if weight == 0.0:
            continue
        scale = weight if name in UNSCALED_BY_DT else weight * inputs.dt
        terms[name] = scale * REWARD_TERMS[name](inputs)
        total += terms[name]
    return total, terms
