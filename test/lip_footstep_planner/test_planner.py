"""The planner walks a point-mass LIP at the commanded velocity, re-plans consistently, turns."""

from __future__ import annotations

import numpy as np
import pytest
from lip_sim import simulate_lip

from lip_footstep_planner.gait import gait_state
from lip_footstep_planner.planner import FootstepPlanner, PlannerConfig, clamp_command

DIRECTIONS = np.radians(np.arange(0, 360, 30))


@pytest.mark.parametrize("speed", [0.5, 1.0, 2.0])
def test_lip_converges_to_the_commanded_velocity_in_any_direction(speed: float) -> None:
    for angle in DIRECTIONS:
        cmd = speed * np.array([np.cos(angle), np.sin(angle)])
        rec = simulate_lip(cmd, 12)
        errors = np.linalg.norm(rec["mean_vel"] - cmd, axis=1) / speed
        assert np.all(errors[5:] < 0.02), (np.degrees(angle), errors)
        # commanded step width: feet 0.3 m apart across the heading once converged
        right, left = rec["feet"][-1][0, :2], rec["feet"][-1][1, :2]
        across = np.array([-np.sin(angle), np.cos(angle)])
        assert abs(abs((left - right) @ across) - 0.3) < 0.006


def test_zero_and_tiny_commands_step_in_place() -> None:
    for cmd in (np.zeros(2), np.array([0.1, -0.1])):
        rec = simulate_lip(cmd, 10)
        assert np.abs(rec["mean_vel"][6:]).max() < 1e-3  # the start-up sway decays
        # a periodic in-place gait: the CoM is back where it was two steps ago
        np.testing.assert_allclose(rec["com"][-1][:2], rec["com"][-3][:2], atol=1e-3)


def test_replan_on_an_exact_lip_keeps_the_step_start_target() -> None:
    cfg_start = PlannerConfig(measured_height=False, nominal_com_height=0.588)
    cfg_replan = PlannerConfig(measured_height=False, nominal_com_height=0.588, replan=True)
    a = simulate_lip(np.array([1.0, 0.3]), 8, cfg_start)
    b = simulate_lip(np.array([1.0, 0.3]), 8, cfg_replan)
    np.testing.assert_allclose(a["targets"], b["targets"], atol=2e-6)


def test_literal_remaining_time_offsets_move_the_target_on_an_exact_lip() -> None:
    """The documented alternative: eq. 5, 6, 9 re-evaluated with dT shift the target."""
    cfg = PlannerConfig(measured_height=False, nominal_com_height=0.588, replan=True, offset_timing="remaining")
    a = simulate_lip(np.array([1.0, 0.0]), 6)
    b = simulate_lip(np.array([1.0, 0.0]), 6, cfg)
    assert np.abs(a["targets"] - b["targets"]).max() > 0.05


@pytest.mark.parametrize("turn_deg", [90, 180])
def test_heading_follows_a_change_of_command_direction(turn_deg: float) -> None:
    after = 0.5 * np.array([np.cos(np.radians(turn_deg)), np.sin(np.radians(turn_deg))])
    rec = simulate_lip(np.array([0.5, 0.0]), 20, command_after=after, switch_step=6)
    errors = np.linalg.norm(rec["mean_vel"] - after, axis=1)
    assert np.all(errors[6 + 5:] < 0.01), errors


def test_batch_and_single_robot_agree() -> None:
    rng = np.random.default_rng(0)
    n = 16
    cfg = PlannerConfig(replan=True)
    batch = FootstepPlanner(cfg, n)
    singles = [FootstepPlanner(cfg, 1) for _ in range(n)]
    feet = np.stack([np.zeros((n, 3)) + [0, -0.12, 0], np.zeros((n, 3)) + [0, 0.12, 0]], 1)
    for k in range(40):
        gait = gait_state(np.full(n, 0.01 * k), 0.35)
        com = rng.normal(0, 0.05, (n, 3)) + [0, 0, 0.6]
        vel = rng.normal(0, 0.5, (n, 3))
        cmd = rng.uniform(-2, 2, (n, 2))
        plan = batch.update(gait, com, vel, feet, cmd)
        for i, single in enumerate(singles):
            g1 = gait_state(np.array([0.01 * k]), 0.35)
            p1 = single.update(g1, com[i:i + 1], vel[i:i + 1], feet[i:i + 1], cmd[i:i + 1])
            np.testing.assert_allclose(plan.targets[i], p1.targets[0], atol=1e-12)


def test_constraints_min_separation_max_length_and_command_clamp() -> None:
    cfg = PlannerConfig(measured_height=False, max_step_length=0.5)
    planner = FootstepPlanner(cfg, 2)
    feet = np.array([[[0, -0.1, 0], [0, 0.1, 0]]] * 2, float)
    com = np.array([[0, -0.1, 0.58], [0, -0.1, 0.58]])
    vel = np.array([[0.0, 0.0, 0], [3.0, 0.0, 0]])  # first: on the stance foot; second: running off
    plan = planner.update(gait_state(np.zeros(2), 0.35), com, vel, feet, np.zeros((2, 2)))
    dist = np.linalg.norm(plan.targets[:, 1, :2] - feet[:, 0, :2], axis=1)
    assert dist[0] == pytest.approx(0.2)  # pushed out to the minimum separation
    assert dist[1] == pytest.approx(0.5)  # clipped to the maximum step length
    np.testing.assert_allclose(clamp_command(np.array([[3.0, 4.0], [0.1, 0.0]]), 2.0, 0.2), [[1.2, 1.6], [0, 0]])


def test_the_stance_foot_keeps_the_target_it_was_sent_to() -> None:
    """r_cs compares the stance foot with its desired step: after the switch the stance
    target is where the foot was sent as the swing foot, not where it landed."""
    planner = FootstepPlanner(PlannerConfig(measured_height=False), 1)
    feet = np.array([[[0.0, -0.15, 0.0], [0.0, 0.15, 0.0]]])
    com, vel, cmd = np.array([[0.0, 0.0, 0.58]]), np.array([[0.5, 0.0, 0.0]]), np.array([[0.5, 0.0]])
    sent = planner.update(gait_state(np.array([0.0]), 0.35), com, vel, feet, cmd).targets[0, 1].copy()
    landed = sent + [-0.06, -0.04, 0.0]  # the left foot lands 7 cm off
    feet[0, 1] = landed
    com2, vel2 = np.array([[landed[0] - 0.05, landed[1] - 0.15, 0.58]]), np.array([[0.5, 0.3, 0.0]])
    plan = planner.update(gait_state(np.array([0.35]), 0.35), com2, vel2, feet, cmd)  # step 1 starts
    np.testing.assert_allclose(plan.targets[0, 1], sent, atol=1e-12)  # left is stance now
    # eq. 7 and 10 start from the measured support foot (the landed one), by hand:
    omega = np.sqrt(9.81 / 0.58)
    growth = np.exp(omega * 0.35)
    xi = com2[0, :2] + vel2[0, :2] / omega
    xi_final = growth * xi + (1 - growth) * landed[:2]
    b_x, b_y = 0.5 * 0.35 / (growth - 1), 0.3 / (growth + 1)
    np.testing.assert_allclose(plan.targets[0, 0, :2], xi_final + [-b_x, -b_y], atol=1e-9)  # a right step
