"""The training environment's count of unscheduled touchdowns against the evaluation's own
contact events, on a kept checkpoint trained without the unscheduled-touchdown penalty
(walk_v24's average of 6600-6650), whose toe-off chatters at 1.5 m/s: 3.6 unscheduled
touchdowns a second."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from humanoid_common.robot import load_robot_config
from rl_locomotion_policy import eval_metrics as m
from rl_locomotion_policy.env import StepTrackingEnv
from rl_locomotion_policy.evaluate import COMMITTED_POLICY, evaluation_env_config
from rl_locomotion_policy.export import export_checkpoint, load_policy
from rl_locomotion_policy.rewards import REWARD_TERMS, reward_weights_from

ROBOT = load_robot_config()
TOLERANCE = 0.05
CHATTERING = COMMITTED_POLICY.parents[1] / "in_training" / "experiments" / "walk_v24_avg_6600-6650.pt"


def _unscheduled_from_the_whole_trace(contact: np.ndarray, dt: float, step_duration: float) -> int:
    """The same count, from evaluation functions over the whole episode at once."""
    count = 0
    for foot in (m.RIGHT, m.LEFT):
        times = m.contact_events(contact[:, foot], dt).touchdown
        first = m.scheduled_phase_offset(foot, "touchdown", step_duration)
        count += int(np.count_nonzero(m.schedule_errors(times, first, 2 * step_duration) > TOLERANCE))
    return count


@pytest.mark.skipif(not CHATTERING.is_file(), reason=f"no kept checkpoint at {CHATTERING}")
def test_the_environment_charges_each_touchdown_far_from_the_schedule_once(tmp_path: Path) -> None:
    policy = load_policy(export_checkpoint(CHATTERING, tmp_path)[0], ROBOT)
    torch.set_num_threads(1)
    weights = reward_weights_from({name: 0.0 for name in REWARD_TERMS} | {"unscheduled_touchdowns": 1.0})
    cfg = replace(evaluation_env_config(episodes=2, duration_s=3.0, seed=0, threads=1, replan=True),
                  rewards=weights, touchdown_tolerance_s=TOLERANCE, randomization=None)
    env = StepTrackingEnv(cfg, ROBOT)
    try:
        env.set_commands(np.tile([1.5, 0.0], (2, 1)), restart_plan=True)
        steps, sub = 300, env.substeps
        contact = np.zeros((2, steps * sub, 2), bool)
        charged = np.zeros(2)
        obs = env.get_observations()["policy"].numpy()
        for k in range(steps):
            obs_t, reward, done, _ = env.step(torch.from_numpy(policy(obs)))
            obs = obs_t["policy"].numpy()
            assert not done.any(), "the policy fell at 1.5 m/s"
            for foot, name in enumerate(("right_touch", "left_touch")):
                touch = env.substep_sensor(name)[:, :, 0]
                contact[:, k * sub:(k + 1) * sub, foot] = touch > cfg.contact_force_threshold
            charged -= reward.numpy()
    finally:
        env.close()
    expected = [_unscheduled_from_the_whole_trace(contact[e], cfg.physics_dt, ROBOT.step_duration) for e in range(2)]
    assert min(expected) > 0  # it chatters, so the comparison means something
    np.testing.assert_allclose(charged, expected, atol=1e-4)
