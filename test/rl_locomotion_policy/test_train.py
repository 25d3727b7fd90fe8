"""The training command line: the environment it builds (pushes) and the arguments it refuses."""

from __future__ import annotations

import pytest

from rl_locomotion_policy.env_config import DomainRandomization
from rl_locomotion_policy.train import env_config_from, parse_args


def test_default_pushes_are_the_code_release_ones() -> None:
    pushes = env_config_from(parse_args([])).randomization
    assert pushes == DomainRandomization()
    assert (pushes.push_mode, pushes.push_velocity, pushes.push_interval_s) == ("set", 0.5, 2.5)


def test_added_pushes_change_only_the_push_and_keep_the_other_randomisation() -> None:
    cfg = env_config_from(parse_args(["--push-mode", "add", "--push-velocity", "0.4", "--step-sigma", "0.1",
                                      "--push-interval", "5"]))
    pushes = cfg.randomization
    assert (pushes.push_mode, pushes.push_velocity, pushes.push_interval_s) == ("add", 0.4, 5.0)
    assert pushes.friction == (0.5, 1.25) and pushes.torso_mass_delta == (-1.0, 1.0) and pushes.obs_noise
    assert cfg.step_sigma == 0.1


@pytest.mark.parametrize("argv", [["--push-mode", "shove"], ["--push-velocity", "-0.5"], ["--push-velocity", "nan"],
                                  ["--push-interval", "0"], ["--push-interval", "inf"], ["--push-interval", "nan"]])
def test_bad_push_arguments_are_refused(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        parse_args(argv)
    assert exit_info.value.code == 2
    assert "push" in capsys.readouterr().err


def test_reward_options_reach_the_environment_and_default_to_the_paper() -> None:
    assert env_config_from(parse_args([])).velocity_scale_gain == 1.0
    cfg = env_config_from(parse_args(["--velocity-scale-gain", "0.5", "--velocity-sigma", "0.05"]))
    assert (cfg.velocity_scale_gain, cfg.velocity_sigma) == (0.5, 0.05)
    assert env_config_from(parse_args([])).rewards.unscheduled_touchdowns == 0.0  # not in the paper: off
    cfg = env_config_from(parse_args(["--unscheduled-touchdown-weight", "0.5", "--touchdown-tolerance", "0.04"]))
    assert (cfg.rewards.unscheduled_touchdowns, cfg.touchdown_tolerance_s) == (0.5, 0.04)
    assert cfg.rewards.contact_schedule == 9.0  # the other weights stay the paper's


def test_the_planner_speed_feedback_is_off_unless_asked_for() -> None:
    assert env_config_from(parse_args([])).planner_speed_feedback.gain == 0.0  # the paper's planner
    assert env_config_from(parse_args(["--speed-integral-gain", "0.5"])).planner_speed_feedback.gain == 0.5


@pytest.mark.parametrize(("flag", "value"), [("--unscheduled-touchdown-weight", "-0.5"),
                                            ("--unscheduled-touchdown-weight", "nan"),
                                            ("--unscheduled-touchdown-weight", "inf"),
                                            ("--touchdown-tolerance", "0"), ("--touchdown-tolerance", "nan"),
                                            ("--speed-integral-gain", "-1"), ("--speed-integral-gain", "nan")])
def test_bad_reward_and_planner_settings_are_refused(flag: str, value: str,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        parse_args([flag, value])
    assert exc.value.code == 2
    assert flag in capsys.readouterr().err
