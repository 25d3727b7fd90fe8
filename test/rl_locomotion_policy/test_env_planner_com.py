"""The CoM the training planner reads is the one the deployed planner computes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from humanoid_common.geometry import rigid_offset_com, rotate
from humanoid_common.parameter_file import read_parameter_file
from humanoid_common.paths import config_dir
from humanoid_common.robot import COM_OFFSET_TOLERANCE, load_robot_config
from lip_footstep_planner.planner_node import PARAMETERS
from rl_locomotion_policy.env import StepTrackingEnv
from rl_locomotion_policy.env_config import EnvConfig

ROBOT = load_robot_config()


def _env(**changes: object) -> StepTrackingEnv:
    cfg = replace(EnvConfig(), num_envs=4, nthread=1, randomization=None, **changes)
    return StepTrackingEnv(cfg, ROBOT)


def test_the_planners_com_offset_is_robot_yaml_s_and_the_model_s_com_at_q_ref() -> None:
    """One truth: robot.yaml's com_offset, which the deployed planner and training both use,
    is the model's CoM at q_ref; the planner has no parameter of its own for it."""
    env = _env()
    model = env.com_offset_at_q_ref()
    env.close()
    assert np.abs(ROBOT.com_offset - model).max() < COM_OFFSET_TOLERANCE
    assert "com_offset" not in PARAMETERS
    assert "com_offset" not in read_parameter_file(config_dir() / "lip_footstep_planner.yaml", "footstep_planner")


def test_training_plans_with_the_rigid_offset_com() -> None:
    """At the first plan the capture point of the step's final_icp comes from base + offset:
    recompute eq. 2 and 7 from rigid_offset_com by hand; the whole-body option differs."""
    finals = {}
    for source in ("rigid_offset", "whole_body"):
        env = _env(planner_com=source, seed=3)
        state = env.robot_state()
        plan = env.planner.plan
        finals[source] = plan.final_icp.copy()
        if source == "rigid_offset":
            com, vel = rigid_offset_com(state.base_pos, state.base_quat, state.base_lin_vel,
                                        rotate(state.base_quat, state.base_ang_vel), env.com_offset_at_q_ref())
            xi = com[:, :2] + vel[:, :2] / plan.omega[:, None]
            growth = np.exp(plan.omega * ROBOT.step_duration)[:, None]
            support = env.planner.support[:, :2]
            np.testing.assert_allclose(plan.final_icp, growth * xi + (1 - growth) * support, atol=1e-6)
        env.close()
    assert np.abs(finals["rigid_offset"] - finals["whole_body"]).max() > 1e-3


def test_unknown_planner_com_is_refused() -> None:
    with pytest.raises(ValueError, match="planner_com"):
        _env(planner_com="pelvis")


def test_replan_moves_the_swing_target_within_a_step_and_step_start_planning_does_not() -> None:
    """With zero residual actions the crouched robot sags and drifts, so its capture point leaves
    the LIP prediction: re-planning (as the graph's node) follows it inside step 0, the
    paper's training planner keeps the step-start target."""
    import torch

    moved = {}
    for replan in (False, True):
        env = _env(planner_replan=replan, seed=5)
        env.set_commands(np.tile([0.8, 0.0], (4, 1)), restart_plan=True)
        env.step(torch.zeros(4, 10))  # step 0 planned (left foot swings)
        first = env.planner.plan.targets[:, 1].copy()
        for _ in range(20):  # 0.2 s, still inside the 0.35 s step 0
            env.step(torch.zeros(4, 10))
        moved[replan] = np.abs(env.planner.plan.targets[:, 1] - first).max()
        env.close()
    assert moved[False] == 0.0
    assert moved[True] > 1e-3
