"""Each reward term against a hand-computed value; weights and unknown names."""

from __future__ import annotations

import numpy as np
import pytest

from rl_locomotion_policy import rewards as R  # noqa: N812 - short name for many calls
from rl_locomotion_policy.observation import RobotState


def _inputs(**changes: object) -> R.RewardInputs:
    state = RobotState(
        base_pos=np.array([[0.0, 0.0, 0.52]]), base_quat=np.array([[1.0, 0.0, 0.0, 0.0]]),
        base_lin_vel=np.array([[0.5, 0.0, 0.2]]), base_ang_vel=np.array([[0.3, -0.4, 1.0]]),
        joint_pos=np.zeros((1, 10)), joint_vel=np.full((1, 10), 0.5),
        feet_pos=np.array([[[0.0, -0.1, 0.0], [0.2, 0.1, 0.0]]]), feet_yaw=np.zeros((1, 2)),
    )
    base = dict(
        state=state, target_height=0.62, target_heading=np.array([0.5]), command=np.array([[1.0, 0.0]]),
        contact_schedule=np.array([0.8]), contacts=np.array([[True, True]]),
        steps_pos=np.array([[[0.0, -0.1, 0.0], [0.45, 0.1, 0.0]]]), torques=np.full((1, 10), 10.0),
        torque_limits=np.full(10, 10.0), joint_lower=np.full(10, -1.0), joint_upper=np.full(10, 1.0),
        q_ref=np.zeros(10), hip_indices=np.array([0, 1, 5, 6]), actions=np.full((1, 10), 0.1),
        last_actions=np.zeros((1, 10)), last_last_actions=np.full((1, 10), 0.05), dt=0.01,
        terminated=np.array([False]),
    )
    base.update(changes)
    return R.RewardInputs(**base)


def test_task_terms_by_hand() -> None:
    r = _inputs()
    assert R.base_height(r)[0] == pytest.approx(np.exp(-(0.1**2) / 0.25))
    assert R.base_heading(r)[0] == pytest.approx(np.exp(-0.5 / 0.25))
    assert R.velocity_tracking(r)[0] == pytest.approx(np.exp(-((0.5 / 2.0) ** 2) / 0.25))
    r.velocity_sigma = 0.05  # the CPU-budget option sharpens r_vt alone
    assert R.velocity_tracking(r)[0] == pytest.approx(np.exp(-((0.5 / 2.0) ** 2) / 0.05))
    r.velocity_scale_gain = 0.5  # |v_hat| = 1 m/s: the normalisation 1 + 0.5 * 1
    assert R.velocity_tracking(r)[0] == pytest.approx(np.exp(-((0.5 / 1.5) ** 2) / 0.05))
    r.velocity_scale_gain = 1.0
    assert R.base_height(r)[0] == pytest.approx(np.exp(-(0.1**2) / 0.25))
    # both feet down: (1_r - 1_l) = 0, nothing for standing in double support
    assert R.contact_schedule(r)[0] == 0.0
    # right stance (phi 0.8 > 0), right foot alone on its step (distance 0): 0.8
    r_swing = _inputs(contacts=np.array([[True, False]]))
    assert R.contact_schedule(r_swing)[0] == pytest.approx(0.8)
    # the right foot 0.25 m from its step: 0.8 e^-1
    r_off = _inputs(contacts=np.array([[True, False]]))
    r_off.state.feet_pos = r_off.state.feet_pos + np.array([0.25, 0.0, 0.0])
    assert R.contact_schedule(r_off)[0] == pytest.approx(0.8 * np.exp(-1.0))
    # the wrong foot down (left, in right stance): -0.8, scaled by the stance foot's distance
    r_wrong = _inputs(contacts=np.array([[False, True]]))
    assert R.contact_schedule(r_wrong)[0] == pytest.approx(-0.8)
    # left stance (phi < 0) with the left foot alone, 0.25 m short of its step (0.45 vs 0.2)
    r_left = _inputs(contacts=np.array([[False, True]]), contact_schedule=np.array([-0.5]))
    assert R.contact_schedule(r_left)[0] == pytest.approx(0.5 * np.exp(-0.25 / 0.25))
    # the placement option sharpens r_cs alone: 0.25 m short at step_sigma 0.1 keeps e^-2.5
    r_left.step_sigma = 0.1
    assert R.contact_schedule(r_left)[0] == pytest.approx(0.5 * np.exp(-2.5))
    assert R.base_height(r_left)[0] == pytest.approx(R.base_height(_inputs())[0])


def test_heading_error_wraps_around_pi() -> None:
    r = _inputs(target_heading=np.array([np.pi - 0.05]), state=_inputs().state)
    r.state.base_quat = np.array([[np.cos((-np.pi + 0.05) / 2), 0, 0, np.sin((-np.pi + 0.05) / 2)]])
    assert R.base_heading(r)[0] == pytest.approx(np.exp(-0.1 / 0.25))


def test_regularisation_terms_by_hand() -> None:
    r = _inputs()
    assert R.torques(r)[0] == pytest.approx(-1000.0)
    assert R.torque_limits(r)[0] == pytest.approx(-10.0)  # 10 joints x (10 - 9)
    assert R.joint_velocity(r)[0] == pytest.approx(-2.5)
    assert R.action_smoothness_1(r)[0] == pytest.approx(-10 * (0.1 / 0.01) ** 2)
    assert R.action_smoothness_2(r)[0] == pytest.approx(-10 * ((0.1 + 0.05) / 0.01) ** 2)
    assert R.base_roll_pitch_velocity(r)[0] == pytest.approx(-0.25)
    assert R.base_z_velocity(r)[0] == pytest.approx(-0.04)
    assert R.base_tilt(r)[0] == pytest.approx(1.0)
    assert R.hip_regularization(r)[0] == pytest.approx(1.0)
    q = np.zeros((1, 10))
    q[0, 3] = 0.95  # 0.05 beyond 0.9 of the half range
    r.state.joint_pos = q
    assert R.joint_limits(r)[0] == pytest.approx(-0.05)
    assert R.hip_regularization(r)[0] == pytest.approx(1.0)
    assert R.termination(_inputs(terminated=np.array([True])))[0] == -1.0


def test_weights_scale_by_dt_except_termination() -> None:
    r = _inputs(terminated=np.array([True]))
    weights = R.reward_weights_from({name: 0.0 for name in R.REWARD_TERMS} | {"base_tilt": 2.0, "termination": 100.0})
    total, terms = R.compute_rewards(r, weights)
    assert terms["base_tilt"][0] == pytest.approx(2.0 * 0.01)
    assert terms["termination"][0] == pytest.approx(-100.0)
    assert total[0] == pytest.approx(0.02 - 100.0)


def _trace(events: dict[tuple[int, int], bool], samples: int = 6) -> np.ndarray:
    """(1, samples, 2) contact trace, in contact everywhere except the (sample, foot) given."""
    touch = np.ones((1, samples, 2), dtype=bool)
    for (k, foot), value in events.items():
        touch[0, k, foot] = value
    return touch


def test_touchdowns_far_from_the_schedule_are_counted_and_near_ones_are_not() -> None:
    t_s, dt = 0.35, 0.002
    # sample k at t_first + (k - 1) dt: a right touchdown at sample 3 is at t_first + 0.004 s
    right_down_at_3 = _trace({(0, 0): False, (1, 0): False, (2, 0): False})
    count = R.count_unscheduled_touchdowns
    # the right foot is due at 2 k T_s: at 0.70 s + 0.004 (4 ms late) it is on time
    assert count(right_down_at_3, np.array([0.70]), dt, t_s, 0.05)[0] == 0
    # 0.37 s + 0.004: 20 ms after its scheduled lift-off (0.35 s), 0.326 s from 0.70: chatter
    assert count(right_down_at_3, np.array([0.37]), dt, t_s, 0.05)[0] == 1
    # 20 ms late is within a 0.05 s tolerance, 70 ms late is not; the tolerance decides
    assert count(right_down_at_3, np.array([0.716]), dt, t_s, 0.05)[0] == 0
    assert count(right_down_at_3, np.array([0.766]), dt, t_s, 0.05)[0] == 1
    assert count(right_down_at_3, np.array([0.766]), dt, t_s, 0.08)[0] == 0
    # the left foot is due at (2 k + 1) T_s: 0.35 is on time, 0.70 (its lift-off) is not
    left_down_at_1 = _trace({(0, 1): False})  # touchdown at t_first + 0
    assert count(left_down_at_1, np.array([0.35]), dt, t_s, 0.05)[0] == 0
    assert count(left_down_at_1, np.array([0.70]), dt, t_s, 0.05)[0] == 1
    # a foot already down at sample 0 (no transition) and a lift-off are no touchdowns
    assert count(_trace({(3, 0): False, (4, 0): False, (5, 0): False}), np.array([0.37]), dt, t_s, 0.05)[0] == 0
    # two re-touches of the right foot in one period (down, up, down): both counted
    chatter = _trace({(0, 0): False, (2, 0): False, (3, 0): False})
    assert count(chatter, np.array([0.37]), dt, t_s, 0.05)[0] == 2


def test_the_unscheduled_touchdown_term_is_a_count_not_scaled_by_dt() -> None:
    r = _inputs(unscheduled_touchdown_count=np.array([2.0]))
    assert R.unscheduled_touchdowns(r)[0] == -2.0
    assert R.unscheduled_touchdowns(_inputs())[0] == 0.0  # not counted: nothing
    weights = R.reward_weights_from({name: 0.0 for name in R.REWARD_TERMS} | {"unscheduled_touchdowns": 0.5})
    total, terms = R.compute_rewards(r, weights)
    assert terms["unscheduled_touchdowns"][0] == total[0] == pytest.approx(-1.0)  # 0.5 per event, dt = 0.01 not applied
    assert R.RewardWeights().unscheduled_touchdowns == 0.0  # the paper's reward by default


def test_unknown_reward_term_is_named() -> None:
    with pytest.raises(ValueError, match="feet_air_time"):
        R.reward_weights_from({"feet_air_time": 1.0})
