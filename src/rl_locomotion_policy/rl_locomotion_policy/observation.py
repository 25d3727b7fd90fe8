"""The policy observation (paper Sec. IV-A): one definition for training and deployment.

The training environment and the runtime policy node both call build_observation on a
RobotState; terms are named and sized here, and the exported policy carries
OBSERVATION_TERMS as metadata so a mismatch is refused at load time.

Count: the paper lists base height (1), world-frame base velocity (3), angular velocity
(3), projected gravity (3), foot locations (2 x 3) and headings (2) in the base frame,
desired step locations (2 x 3) and headings (2) in the base frame, the velocity command
(2), the phase clock (sin, cos: 2), joint positions (10) and velocities (10) = 50, and
says 51. The 51st is the base heading: the code release's actor input has a
"base_heading" term after the world-frame velocity (its 52 adds a yaw-rate command that
is always 0). Without it the policy cannot relate world-frame velocity and command to
its own body (nothing else in the input carries the yaw). We give the heading as
(cos, sin) of the yaw rather than the wrapped angle, so the input is continuous through
+-pi (backward commands face the robot there): 52 entries, no dead input. Joint
positions are relative to q_ref.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from humanoid_common.geometry import projected_gravity, rotate_inverse, wrap_angle, yaw_of

__all__ = ["projected_gravity", "rotate_inverse", "wrap_angle", "yaw_of"]  # re-exported for the terms' users


@dataclass
class RobotState:
    """What the observation needs, batch-first; frames: world (= odom) unless noted."""

    base_pos: np.ndarray  # (B, 3) m
    base_quat: np.ndarray  # (B, 4) w, x, y, z: base orientation in world
    base_lin_vel: np.ndarray  # (B, 3) m/s, world frame
    base_ang_vel: np.ndarray  # (B, 3) rad/s, base frame (gyro)
    joint_pos: np.ndarray  # (B, 10) rad, joint order
    joint_vel: np.ndarray  # (B, 10) rad/s
    feet_pos: np.ndarray  # (B, 2, 3) m, sole positions [right, left]
    feet_yaw: np.ndarray  # (B, 2) rad
    ground_height: np.ndarray | None = None  # (B,) m, terrain under the base (default 0)


@dataclass
class StepCommand:
    """The planner's output and the user's command, batch-first."""

    steps_pos: np.ndarray  # (B, 2, 3) desired step positions [right, left], world
    steps_yaw: np.ndarray  # (B, 2) desired step headings, rad
    velocity: np.ndarray  # (B, 2) commanded planar velocity, world, m/s
    phase: np.ndarray  # (B,) gait phase phi in [0, 1)


# --- the terms ------------------------------------------------------------------------------


def _base_height(s: RobotState, c: StepCommand, q_ref: np.ndarray) -> np.ndarray:
    ground = 0.0 if s.ground_height is None else s.ground_height
    return (s.base_pos[:, 2] - ground)[:, None]


def _base_lin_vel(s: RobotState, c: StepCommand, q_ref: np.ndarray) -> np.ndarray:
    return s.base_lin_vel


def _base_heading(s: RobotState, c: StepCommand, q_ref: np.ndarray) -> np.ndarray:
    yaw = yaw_of(s.base_quat)
    return np.stack([np.cos(yaw), np.sin(yaw)], -1)


def _base_ang_vel(s: RobotState, c: StepCommand, q_ref: np.ndarray) -> np.ndarray:
    return s.base_ang_vel


def _projected_gravity(s: RobotState, c: StepCommand, q_ref: np.ndarray) -> np.ndarray:
    return projected_gravity(s.base_quat)


def _in_base_frame(s: RobotState, points: np.ndarray) -> np.ndarray:
    return rotate_inverse(s.base_quat, points - s.base_pos[:, None]).reshape(points.shape[0], -1)


def _feet_pos(s: RobotState, c: StepCommand, q_ref: np.ndarray) -> np.ndarray:
    return _in_base_frame(s, s.feet_pos)


def _feet_heading(s: RobotState, c: StepCommand, q_ref: np.ndarray) -> np.ndarray:
    return wrap_angle(s.feet_yaw - yaw_of(s.base_quat)[:, None])


def _steps_pos(s: RobotState, c: StepCommand, q_ref: np.ndarray) -> np.ndarray:
    return _in_base_frame(s, c.steps_pos)


def _steps_heading(s: RobotState, c: StepCommand, q_ref: np.ndarray) -> np.ndarray:
    return wrap_angle(c.steps_yaw - yaw_of(s.base_quat)[:, None])


def _velocity_command(s: RobotState, c: StepCommand, q_ref: np.ndarray) -> np.ndarray:
    return c.velocity


def _phase_clock(s: RobotState, c: StepCommand, q_ref: np.ndarray) -> np.ndarray:
    angle = 2.0 * np.pi * c.phase
    return np.stack([np.sin(angle), np.cos(angle)], -1)


def _joint_pos(s: RobotState, c: StepCommand, q_ref: np.ndarray) -> np.ndarray:
    return s.joint_pos - q_ref


def _joint_vel(s: RobotState, c: StepCommand, q_ref: np.ndarray) -> np.ndarray:
    return s.joint_vel


Term = Callable[[RobotState, StepCommand, np.ndarray], np.ndarray]

# (name, size, function): the order is the policy input order.
OBSERVATION_TERMS: tuple[tuple[str, int, Term], ...] = (
    ("base_height", 1, _base_height),
    ("base_lin_vel_world", 3, _base_lin_vel),
    ("base_heading", 2, _base_heading),
    ("base_ang_vel", 3, _base_ang_vel),
    ("projected_gravity", 3, _projected_gravity),
    ("feet_pos_base", 6, _feet_pos),
    ("feet_heading_base", 2, _feet_heading),
    ("steps_pos_base", 6, _steps_pos),
    ("steps_heading_base", 2, _steps_heading),
    ("velocity_command", 2, _velocity_command),
    ("phase_clock", 2, _phase_clock),
    ("joint_pos", 10, _joint_pos),
    ("joint_vel", 10, _joint_vel),
)
OBSERVATION_SIZE = sum(size for _, size, _ in OBSERVATION_TERMS)


def observation_layout() -> list[tuple[str, int]]:
    """[(term name, size)] in input order: the metadata the exported policy carries."""
    return [(name, size) for name, size, _ in OBSERVATION_TERMS]


def observation_slices() -> dict[str, slice]:
    """Where each named term sits in the observation vector."""
    out, start = {}, 0
    for name, size, _ in OBSERVATION_TERMS:
        out[name] = slice(start, start + size)
        start += size
    return out


def build_observation(state: RobotState, command: StepCommand, q_ref: np.ndarray) -> np.ndarray:
    """The policy input (B, OBSERVATION_SIZE), float32."""
    parts = []
    for name, size, term in OBSERVATION_TERMS:
        value = term(state, command, q_ref)
        if value.shape[-1] != size:
            raise ValueError(f"observation term {name} has size {value.shape[-1]}, expected {size}")
        parts.append(value)
    return np.concatenate(parts, -1).astype(np.float32)
