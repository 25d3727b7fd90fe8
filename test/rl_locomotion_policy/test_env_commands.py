"""Command sampling of the training environment: the paper's box and our heading curriculum."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from humanoid_common.geometry import wrap_angle, yaw_of
from humanoid_common.robot import load_robot_config
from rl_locomotion_policy.env import StepTrackingEnv
from rl_locomotion_policy.env_config import DomainRandomization, EnvConfig

ROBOT = load_robot_config()


def _env(**changes: object) -> StepTrackingEnv:
    settings: dict[str, object] = {"num_envs": 256, "nthread": 1, "randomization": None, "zero_command_fraction": 0.0}
    cfg = replace(EnvConfig(), **{**settings, **changes})
    return StepTrackingEnv(cfg, ROBOT)


def test_heading_sampling_keeps_the_direction_near_each_robots_yaw() -> None:
    env = _env(command_sampling="heading", max_command=1.0, max_command_turn=0.4, seed=5)
    yaw = yaw_of(env.qpos[:, 3:7])
    assert np.ptp(yaw) > 4.0  # random initial yaw: the test would pass trivially facing +x
    speed = np.linalg.norm(env.command, axis=1)
    off = wrap_angle(np.arctan2(env.command[:, 1], env.command[:, 0]) - yaw)
    assert speed.max() <= 1.0 and speed.min() >= 0.0 and np.median(speed) > 0.3
    assert np.abs(off).max() <= 0.4 + 1e-9 and np.abs(off).max() > 0.3  # the whole band is used
    env.close()


def test_box_sampling_is_the_papers_square_independent_of_yaw() -> None:
    env = _env(seed=5)
    assert np.abs(env.command).max() <= 2.0 and np.abs(env.command).max() > 1.9
    yaw = yaw_of(env.qpos[:, 3:7])
    off = wrap_angle(np.arctan2(env.command[:, 1], env.command[:, 0]) - yaw)
    assert np.abs(off).max() > 2.5  # commands point anywhere relative to the robot
    env.close()


def test_the_zero_command_share_is_the_configured_fraction() -> None:
    env = _env(command_sampling="heading", max_command=1.0, zero_command_fraction=0.25, seed=3)
    zero = np.all(env.command == 0.0, axis=1)
    # 256 draws of a 0.25 chance: 64 expected, sd 7; continuous speeds are never exactly 0
    assert 40 < zero.sum() < 90
    env.close()
    with pytest.raises(ValueError, match="zero_command_fraction"):
        _env(zero_command_fraction=1.5)


def test_a_non_positive_reward_sigma_is_refused() -> None:
    with pytest.raises(ValueError, match=r"step_sigma 0\.0"):
        _env(step_sigma=0.0)
    with pytest.raises(ValueError, match=r"velocity_sigma -0\.1"):
        _env(velocity_sigma=-0.1)
    for bad in (-0.5, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="velocity_scale_gain"):
            _env(velocity_scale_gain=bad)
    for bad in (0.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="touchdown_tolerance_s"):
            _env(touchdown_tolerance_s=bad)


@pytest.mark.parametrize(("field", "value"), [("push_mode", "shove"), ("push_velocity", -0.3),
                                              ("push_velocity", float("nan")), ("push_interval_s", 0.0),
                                              ("push_interval_s", float("inf"))])
def test_bad_push_settings_are_refused_by_the_environment(field: str, value: object) -> None:
    # built directly (not through the training command line, which reports the same)
    with pytest.raises(ValueError, match=field):
        _env(randomization=replace(DomainRandomization(), **{field: value}))


def test_fast_forward_commands_are_the_configured_share_ahead_of_each_robot() -> None:
    env = _env(command_sampling="heading", max_command=2.0, fast_command_fraction=0.5, fast_command_min=1.2,
               fast_command_turn=0.3, seed=7)
    yaw = yaw_of(env.qpos[:, 3:7])
    speed = np.linalg.norm(env.command, axis=1)
    off = np.abs(wrap_angle(np.arctan2(env.command[:, 1], env.command[:, 0]) - yaw))
    # the heading draws alone put a speed of 1.2-2.0 within 0.3 rad of the yaw 0.4 * 0.3 / pi
    # = 3.8 % of the time (10 of 256); with half the draws fast: 128 + 5 expected, sd ~8
    ahead_and_fast = (speed >= 1.2) & (off <= 0.3 + 1e-9)
    assert 100 < ahead_and_fast.sum() < 165
    assert speed.max() <= 2.0 + 1e-9
    env.close()
    with pytest.raises(ValueError, match="fast_command_fraction"):
        _env(fast_command_fraction=-0.1)
    with pytest.raises(ValueError, match="fast_command_min"):
        _env(fast_command_fraction=0.2, fast_command_min=2.5)
