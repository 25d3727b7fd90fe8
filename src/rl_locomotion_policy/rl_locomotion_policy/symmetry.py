"""Left-right mirror of the observation and the action, for rsl-rl's symmetry extension.

Not in the paper: CPU-trained policies without it limp, alternating a long step with a
short one (the capture point 0.05-0.12 m ahead of the left foot at its step starts, 0-0.05 m
ahead of the right foot), at every commanded speed, under a zero command as well, where
that limp is what keeps it walking (history: docs/log/2026-12-14-training.md). A mirror loss (Mittal et al.,
ICRA 2024; rsl_rl.extensions.Symmetry) asks the actor to act on the mirrored state as the
mirror of its own action.

The mirror is the reflection of the world in the base's sagittal plane (y -> -y): world
vectors and base-frame vectors negate their y component, angular velocities (axial
vectors) their x and z components, headings (yaws) change sign, the right and left feet
and steps swap, and the gait phase moves by half a cycle (phi -> phi + 1/2: the other
foot stands). Joints swap legs with no sign change, because the robot model mirrors the
axes of the left leg's yaw and abduction joints (config/mit_humanoid.xml: right hip yaw
+z, left -z; right abad -x, left +x); test_symmetry checks that with MuJoCo.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict

from rl_locomotion_policy.observation import OBSERVATION_SIZE, observation_slices

LEG = 5  # joints per leg: [right leg, left leg] in the joint order


def _swap_pairs(size: int) -> np.ndarray:
    """Index permutation that swaps the two halves [right, left] of a term."""
    half = size // 2
    return np.concatenate([np.arange(half, size), np.arange(half)])


def _term_mirror(name: str, size: int) -> tuple[np.ndarray, np.ndarray]:
    """(permutation, sign) of one observation term under the mirror; raises on an unknown term."""
    keep = np.arange(size)
    ones = np.ones(size)
    if name in ("base_height",):
        return keep, ones
    if name in ("base_lin_vel_world", "projected_gravity"):  # (x, y, z): y flips
        return keep, np.array([1.0, -1.0, 1.0])
    if name in ("base_heading", "velocity_command"):  # (cos yaw, sin yaw) / (v_x, v_y)
        return keep, np.array([1.0, -1.0])
    if name == "base_ang_vel":  # axial vector: x and z flip
        return keep, np.array([-1.0, 1.0, -1.0])
    if name in ("feet_pos_base", "steps_pos_base"):  # [right xyz, left xyz]: swap, y flips
        return _swap_pairs(size), np.tile([1.0, -1.0, 1.0], 2)
    if name in ("feet_heading_base", "steps_heading_base"):  # [right, left] yaws: swap, flip
        return _swap_pairs(size), -ones
    if name == "phase_clock":  # (sin, cos) of 2 pi phi -> of 2 pi (phi + 1/2)
        return keep, -ones
    if name in ("joint_pos", "joint_vel"):  # [right leg, left leg]: swap (mirrored axes)
        return _swap_pairs(size), ones
    raise ValueError(f"observation term {name!r} has no mirror rule (rl_locomotion_policy.symmetry)")


def observation_mirror() -> tuple[np.ndarray, np.ndarray]:
    """(permutation, sign) of the whole observation: mirrored = obs[..., perm] * sign."""
    perm, sign = np.zeros(OBSERVATION_SIZE, dtype=np.int64), np.zeros(OBSERVATION_SIZE)
    for name, where in observation_slices().items():
        p, s = _term_mirror(name, where.stop - where.start)
        perm[where] = p + where.start
        sign[where] = s
    return perm, sign


OBS_PERM, OBS_SIGN = observation_mirror()
ACTION_PERM = _swap_pairs(2 * LEG)


def mirror_observation(obs: torch.Tensor) -> torch.Tensor:
    """The observation (..., OBSERVATION_SIZE) of the mirrored robot."""
    return obs[..., torch.from_numpy(OBS_PERM)] * torch.from_numpy(OBS_SIGN).to(obs.dtype)


def mirror_actions(actions: torch.Tensor) -> torch.Tensor:
    """The residual joint setpoints (..., 10) of the mirrored robot: the legs swap."""
    return actions[..., torch.from_numpy(ACTION_PERM)]


def augment_with_mirror(
    env: object, obs: TensorDict | None = None, actions: torch.Tensor | None = None
) -> tuple[TensorDict | None, torch.Tensor | None]:
    """rsl-rl's data_augmentation_func: [original; mirrored] along the batch dimension.

    Every observation group ("policy", "critic") has the same layout (observation.py).
    """
    obs_aug = None
    if obs is not None:
        obs_aug = TensorDict(
            {key: torch.cat([value, mirror_observation(value)], 0) for key, value in obs.items()},
            batch_size=[2 * obs.batch_size[0]],
        )
    actions_aug = None if actions is None else torch.cat([actions, mirror_actions(actions)], 0)
    return obs_aug, actions_aug
