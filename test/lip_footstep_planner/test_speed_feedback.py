"""The planner's integral speed feedback: hand-computed steps, restarts, and a LIP that oversteps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from lip_sim import simulate_lip

from lip_footstep_planner import lip
from lip_footstep_planner.gait import gait_state
from lip_footstep_planner.planner import FootstepPlanner, PlannerConfig
from lip_footstep_planner.speed_feedback import (
    SpeedFeedbackConfig,
    SpeedIntegrator,
    config_from_parameters,
    integrate_correction,
    planning_command,
    speed_along_command,
)

ON = SpeedFeedbackConfig(gain=0.5, max_error=0.5, max_correction=0.7, reset_change=0.1, settle_time=1.0)
AT_ONCE = SpeedFeedbackConfig(gain=0.5, settle_time=0.0)


def test_speed_along_the_command() -> None:
    command = np.array([[1.0, 0.0], [0.0, -0.5], [0.0, 0.0], [3.0, 4.0]])
    vel = np.array([[0.8, 0.3], [0.1, -0.4], [0.7, 0.2], [1.0, 1.0]])
    np.testing.assert_allclose(speed_along_command(command, vel), [0.8, 0.4, 0.0, 7.0 / 5.0])


def test_one_euler_step_clips_the_error_and_clamps_the_correction() -> None:
    command = np.array([[1.0, 0.0], [1.5, 0.0], [1.0, 0.0], [0.5, 0.0]])
    vel = np.array([[0.7, 0.0], [-1.0, 0.0], [0.0, 0.0], [1.5, 0.0]])
    before = np.array([0.1, 0.0, 0.699, 0.0])
    after = integrate_correction(before, command, vel, np.full(4, 0.01), ON)
    # 0.5 * 0.3 * 0.01; error 2.5 clipped to 0.5; clamped at 0.7; error -1.0 clipped to -0.5
    np.testing.assert_allclose(after, [0.1015, 0.0025, 0.7, -0.0025])


def test_the_planning_command_keeps_the_direction_and_floors_the_speed_at_zero() -> None:
    command = np.array([[1.2, 0.9], [0.5, 0.0], [0.0, 0.0]])
    out = planning_command(command, np.array([0.3, -0.7, 0.4]))
    np.testing.assert_allclose(out, [[1.44, 1.08], [0.0, 0.0], [0.0, 0.0]])


def _run(integrator: SpeedIntegrator, command: np.ndarray, vel: np.ndarray, times: np.ndarray) -> np.ndarray:
    for t in times:
        out = integrator.update(command, vel, np.array([t]))
    return out


def test_a_constant_error_integrates_from_the_settling_time_on() -> None:
    integ = SpeedIntegrator(ON, 1)
    command, vel = np.array([[1.0, 0.0]]), np.array([[0.8, 0.05]])
    out = _run(integ, command, vel, np.arange(101) * 0.01)  # the first update only starts the clock
    assert integ.correction[0] == 0.0  # held 1.0 s: not yet
    np.testing.assert_allclose(out, command)
    out = _run(integ, command, vel, 1.0 + np.arange(1, 151) * 0.01)
    assert integ.correction[0] == pytest.approx(0.5 * 0.2 * 1.5)
    np.testing.assert_allclose(out, [[1.15, 0.0]])


def test_gain_zero_is_the_papers_planner() -> None:
    integ = SpeedIntegrator(SpeedFeedbackConfig(), 1)
    command = np.array([[1.0, 0.0]])
    assert _run(integ, command, np.zeros((1, 2)), np.arange(50) * 0.01) is command
    assert integ.correction[0] == 0.0


def test_a_new_command_a_stop_a_clock_jump_and_nan_velocity_restart_it() -> None:
    integ = SpeedIntegrator(AT_ONCE, 1)
    slow = np.array([[0.8, 0.0]])
    times = iter(np.arange(1000) * 0.01)

    def build(command: np.ndarray | None = None) -> None:
        command = np.array([[1.0, 0.0]]) if command is None else command
        _run(integ, command, slow, [next(times) for _ in range(30)])

    build()
    assert integ.correction[0] > 0.02
    # two changes of 0.06 m/s: the first is inside reset_change of the reference, the second is not
    integ.update(np.array([[1.06, 0.0]]), slow, np.array([next(times)]))
    assert integ.correction[0] > 0.02
    integ.update(np.array([[1.12, 0.0]]), slow, np.array([next(times)]))
    assert integ.correction[0] == 0.0
    build(np.array([[1.12, 0.0]]))
    integ.update(np.zeros((1, 2)), slow, np.array([next(times)]))  # stop: step in place
    assert integ.correction[0] == 0.0
    build()
    integ.update(np.array([[1.0, 0.0]]), slow, np.array([0.0]))  # the clock went back
    assert integ.correction[0] == 0.0
    integ.last_time[:] = 5.0
    build()
    assert integ.correction[0] > 0.02
    out = integ.update(np.array([[1.0, 0.0]]), np.array([[np.nan, 0.0]]), np.array([integ.last_time[0] + 0.01]))
    assert integ.correction[0] == 0.0 and np.all(np.isfinite(out))
    integ.update(np.array([[1.0, 0.0]]), slow, np.array([integ.last_time[0] + 0.5]))  # a 0.5 s gap
    assert integ.correction[0] == 0.0


def test_the_correction_moves_the_target_by_eq9s_offset_of_the_added_speed() -> None:
    """With c on the planned speed, b_x of eq. 9 grows by c T_s / (e^(omega T_s) - 1): the
    target moves that far back along the command, and nowhere else."""
    z0, period = 0.58, 0.35
    targets = {}
    for name, feedback in (("off", SpeedFeedbackConfig()), ("on", AT_ONCE)):
        planner = FootstepPlanner(PlannerConfig(measured_height=False, nominal_com_height=z0, replan=True,
                                                speed_feedback=feedback), 1)
        com, vel = np.array([[0.0, 0.0, z0]]), np.array([[0.8, 0.0, 0.0]])
        feet = np.array([[[0.0, -0.15, 0.0], [0.0, 0.15, 0.0]]])
        for k in range(31):  # 0.30 s of one step at 100 Hz: 30 integrations of 0.5 * 0.2 * 0.01
            plan = planner.update(gait_state(np.array([k * 0.01]), period), com, vel, feet, np.array([[1.0, 0.0]]))
        targets[name] = plan.targets[0, 1].copy()  # step 0: the left foot swings
        if name == "on":
            correction = plan.speed_correction[0]
    assert correction == pytest.approx(0.5 * 0.2 * 0.30)
    omega = float(lip.natural_frequency(z0))
    expected = correction * period / (math.exp(omega * period) - 1.0)
    np.testing.assert_allclose(targets["off"] - targets["on"], [expected, 0.0, 0.0], atol=1e-12)


def test_a_lip_that_oversteps_walks_slow_without_it_and_at_the_command_with_it() -> None:
    """A walker landing 3 cm past every target is a stand-in for a policy that does not walk the
    planner's pendulum: the paper's planner leaves it slow, the feedback closes the gap."""
    command = np.array([1.0, 0.0])
    base = PlannerConfig(measured_height=False, nominal_com_height=0.588, replan=True)
    with_feedback = PlannerConfig(measured_height=False, nominal_com_height=0.588, replan=True, speed_feedback=ON)
    slow = simulate_lip(command, 40, base, placement_bias=0.03)
    fixed = simulate_lip(command, 40, with_feedback, placement_bias=0.03)
    exact = simulate_lip(command, 40, with_feedback)
    assert np.mean(slow["mean_vel"][-10:, 0]) < 0.9
    assert np.abs(np.mean(fixed["mean_vel"][-10:, 0]) - 1.0) < 0.02
    assert 0.05 < fixed["correction"][-1] < ON.max_correction
    # on an exact LIP there is (almost) nothing to correct
    assert abs(exact["correction"][-1]) < 0.02
    assert np.abs(np.mean(exact["mean_vel"][-10:, 0]) - 1.0) < 0.01


@pytest.mark.parametrize(
    ("name", "value", "message"),
    [("speed_integral_gain", -0.5, "speed_integral_gain must be finite and >= 0"),
     ("speed_max_correction", float("nan"), "speed_max_correction must be finite"),
     ("speed_max_error", "fast", "speed_max_error must be a number"),
     ("speed_reset_change", True, "speed_reset_change must be a number")],
)
def test_bad_parameters_are_refused_by_name(name: str, value: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        config_from_parameters({name: value})


def test_parameters_map_onto_the_config_and_default_to_off() -> None:
    assert config_from_parameters({}) == SpeedFeedbackConfig()
    assert SpeedFeedbackConfig().gain == 0.0
    got = config_from_parameters({"speed_integral_gain": 0.5, "speed_max_error": 0.5, "speed_max_correction": 0.7,
                                  "speed_reset_change": 0.1, "speed_settle_time": 1.0})
    assert got == ON


def test_a_new_command_waits_the_settling_time_again() -> None:
    integ = SpeedIntegrator(ON, 1)
    slow = np.array([[0.8, 0.0]])
    _run(integ, np.array([[1.0, 0.0]]), slow, np.arange(201) * 0.01)
    assert integ.correction[0] == pytest.approx(0.5 * 0.2 * 1.0)
    _run(integ, np.array([[1.3, 0.0]]), slow, 2.0 + np.arange(1, 100) * 0.01)  # 0.99 s of the new command
    assert integ.correction[0] == 0.0
    _run(integ, np.array([[1.3, 0.0]]), slow, 2.99 + np.arange(1, 11) * 0.01)
    assert integ.correction[0] == pytest.approx(0.5 * 0.5 * 0.09)
