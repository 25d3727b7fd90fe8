"""The step-pattern generator as a batched state machine (paper Sec. III).

At the start of every step (training, Sec. III last paragraph) or at every control tick
(re-plan mode: rough terrain and hardware, Sec. V-A-4 and V-B) it predicts the final
capture point of the current support foot over the remaining step time and places the
swing foot with the offsets of eq. 9, rotated towards the commanded heading (eq. 11).

Choices where the paper and its code release differ, or where the paper is silent:
- Physics from the paper: r and r_dot are the whole-body CoM position and velocity (the
  code release uses link origins and the base velocity), and z_0 is the measured CoM
  height above the support foot (or a nominal value when `measured_height` is off).
- Offsets: eq. 5-6 scale s_d and w_d with dT and eq. 9 divides by e^(omega dT) -/+ 1.
  Evaluated with the step's full duration (dT = T_s, where training computes them) b is
  the "constant offset vector" the paper names it; re-planning then moves the target only
  when the CoM leaves the LIP prediction, so a pendulum that follows the LIP exactly keeps
  its step-start target. offset_timing="remaining" evaluates eq. 5, 6 and 9 at the current
  dT literally instead (b_x then grows from 0.110 m to |v|/omega_0 = 0.245 m over a 1 m/s
  step even on an exact LIP). The final capture point (eq. 7) always uses the remaining dT.
- The stance foot's desired step stays the target it was sent to (the paper's p_hat of r_cs;
  the code release updates only the swing foot's step command); eq. 7 takes the measured
  support foot. A stance target overwritten with the measured foot would make r_cs blind
  to where the foot landed.
- Our additions: commands slower than min_speed (0.2 m/s, as the code release) step in
  place and keep the last heading; the swing target is kept at least min_separation and
  at most max_step_length (horizontal distance) from the stance foot; optionally
  (speed_feedback.gain > 0, off by default) eq. 5 plans with the commanded speed plus an
  integral of the speed error (speed_feedback.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lip_footstep_planner import lip
from lip_footstep_planner.gait import GaitState
from lip_footstep_planner.speed_feedback import SpeedFeedbackConfig, SpeedIntegrator

OFFSET_TIMINGS = ("step_start", "remaining")


@dataclass(frozen=True)
class PlannerConfig:
    step_duration: float = 0.35  # T_s, s (Table I)
    step_width: float = 0.3  # w_hat, m (Table I)
    nominal_com_height: float = 0.58  # z_0 when measured_height is off, m
    measured_height: bool = True
    min_com_height: float = 0.3  # clamp for z_0 from measurements, m
    max_com_height: float = 1.0
    min_speed: float = 0.2  # m/s: slower commands step in place
    max_speed: float = 2.0  # m/s: commands are clamped to this norm
    min_separation: float = 0.2  # m, horizontal, swing target vs stance foot
    max_step_length: float = 1.0  # m, horizontal, swing target vs stance foot
    replan: bool = False
    offset_timing: str = "step_start"
    speed_feedback: SpeedFeedbackConfig = field(default_factory=SpeedFeedbackConfig)

    def __post_init__(self) -> None:
        if self.offset_timing not in OFFSET_TIMINGS:
            raise ValueError(f"offset_timing {self.offset_timing!r} not in {OFFSET_TIMINGS}")
        if not 0.0 < self.step_duration:
            raise ValueError("step_duration must be positive")
        if not 0.0 < self.min_com_height < self.max_com_height:
            raise ValueError("need 0 < min_com_height < max_com_height")


def clamp_command(command: np.ndarray, max_speed: float, min_speed: float) -> np.ndarray:
    """Clamp the commanded planar velocity to max_speed; below min_speed it is zero."""
    speed = np.linalg.norm(command, axis=-1, keepdims=True)
    scaled = command * np.minimum(1.0, max_speed / np.maximum(speed, 1e-12))
    return np.where(speed >= min_speed, scaled, 0.0)


@dataclass
class StepPlan:
    """Planner output, batch-first. targets[:, 0] right foot, targets[:, 1] left foot."""

    targets: np.ndarray  # (batch, 2, 3) desired step positions, m
    headings: np.ndarray  # (batch, 2) desired step yaw, rad
    final_icp: np.ndarray  # (batch, 2) predicted capture point at the end of the step
    omega: np.ndarray  # (batch,) 1/s
    command_heading: np.ndarray  # (batch,) theta, rad
    speed_correction: np.ndarray  # (batch,) c added to the planned speed (speed_feedback.py), m/s


class FootstepPlanner:
    """Batched planner state: one row per robot."""

    def __init__(self, config: PlannerConfig, batch: int = 1) -> None:
        self.config = config
        self.batch = batch
        self.step_index = np.full(batch, -1, dtype=np.int64)
        self.heading = np.zeros(batch)
        self.support = np.zeros((batch, 3))
        self.plan = StepPlan(
            targets=np.zeros((batch, 2, 3)), headings=np.zeros((batch, 2)), final_icp=np.zeros((batch, 2)),
            omega=np.full(batch, lip.natural_frequency(config.nominal_com_height)), command_heading=np.zeros(batch),
            speed_correction=np.zeros(batch),
        )
        self.speed = SpeedIntegrator(config.speed_feedback, batch)

    def reset(self, rows: np.ndarray, feet: np.ndarray, feet_yaw: np.ndarray, heading: np.ndarray) -> None:
        """Restart the given rows (bool mask or indices): targets = current feet, heading kept."""
        self.step_index[rows] = -1
        self.heading[rows] = heading[rows] if np.ndim(heading) else heading
        self.plan.targets[rows] = feet[rows]
        self.plan.headings[rows] = feet_yaw[rows]
        self.speed.reset(rows)

    def update(
        self,
        gait: GaitState,
        com: np.ndarray,
        com_vel: np.ndarray,
        feet: np.ndarray,
        command: np.ndarray,
        ground_height: np.ndarray | None = None,
    ) -> StepPlan:
        """Advance one tick.

        gait: the clock now; com, com_vel (batch, 3); feet (batch, 2, 3) measured sole
        positions [right, left]; command (batch, 2) planar velocity command
        (m/s, world frame); ground_height (batch,) terrain height under the swing
        target (default: the support foot's height, i.e. flat ground).
        """
        cfg = self.config
        cmd = clamp_command(command, cfg.max_speed, cfg.min_speed)
        self.heading = lip.command_heading(cmd, self.heading, cfg.min_speed)
        clock = gait.step_index * gait.step_duration + gait.time_in_step
        planned = self.speed.update(cmd, com_vel[:, :2], clock)
        self.plan.speed_correction = self.speed.correction.copy()
        new_step = gait.step_index != self.step_index
        rows = np.ones(self.batch, bool) if cfg.replan else new_step
        if not rows.any():
            return self.plan
        stance = gait.stance_foot
        idx = np.arange(self.batch)
        # The support foot is fixed at the start of each step: its measured position then.
        self.support[new_step] = feet[idx, stance][new_step]
        self.step_index = gait.step_index.copy()
        self._plan_rows(rows, gait, com, com_vel, planned, ground_height)
        return self.plan

    def _plan_rows(
        self, rows: np.ndarray, gait: GaitState, com: np.ndarray, com_vel: np.ndarray, planned: np.ndarray,
        ground_height: np.ndarray | None,
    ) -> None:
        """Place the swing foot of `rows`; planned is the command eq. 5 steps for (the user's,
        or with the speed correction), the heading (self.heading) is the user's."""
        cfg = self.config
        support = self.support[rows]
        if cfg.measured_height:
            z0 = np.clip(com[rows, 2] - support[:, 2], cfg.min_com_height, cfg.max_com_height)
        else:
            z0 = np.full(support.shape[0], cfg.nominal_com_height)
        omega = lip.natural_frequency(z0)
        remaining = gait.remaining[rows]
        xi = lip.capture_point(com[rows, :2], com_vel[rows, :2], omega)
        xi_final = lip.final_capture_point(xi, support[:, :2], omega, remaining)
        offset_time = remaining if cfg.offset_timing == "remaining" else np.full_like(remaining, cfg.step_duration)
        speed = np.linalg.norm(planned[rows], axis=-1)
        b_x, b_y = lip.step_offsets(
            lip.step_length(speed, offset_time), lip.step_width(cfg.step_width, offset_time, cfg.step_duration),
            omega, offset_time,
        )
        theta = self.heading[rows]
        target = lip.desired_step(xi_final, b_x, b_y, theta, gait.step_index[rows])
        target = self._constrain(target, support[:, :2], theta, gait.swing_foot[rows])
        height = support[:, 2] if ground_height is None else ground_height[rows]
        swing = gait.swing_foot[rows]
        sub = np.nonzero(rows)[0]
        # Only the swing foot gets a new target. The stance foot keeps the one it was sent to
        # when it swung: r_cs compares the stance foot with it (placement is what it pays
        # for), as the code release keeps the stance foot's step command.
        self.plan.targets[sub, swing] = np.concatenate([target, height[:, None]], -1)
        self.plan.headings[sub, swing] = theta
        self.plan.final_icp[sub] = xi_final
        self.plan.omega[sub] = omega
        self.plan.command_heading[sub] = theta

    def _constrain(self, target: np.ndarray, support: np.ndarray, theta: np.ndarray, swing: np.ndarray) -> np.ndarray:
        """Keep the swing target between min_separation and max_step_length from the stance foot.

        The minimum is a distance, not a side: forcing the swing foot to the "correct"
        side of a new heading during a sharp turn would fight the pendulum. A target on
        top of the stance foot is pushed towards the swing foot's own side.
        """
        cfg = self.config
        delta = target - support
        dist = np.linalg.norm(delta, axis=-1, keepdims=True)
        side = np.where(swing == 1, 1.0, -1.0)[:, None] * np.stack([-np.sin(theta), np.cos(theta)], -1)
        direction = np.where(dist > 1e-9, delta / np.maximum(dist, 1e-12), side)
        return support + direction * np.clip(dist, cfg.min_separation, cfg.max_step_length)
