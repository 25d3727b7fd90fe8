"""The one reader of ROS parameter files outside ROS."""

from __future__ import annotations

from pathlib import Path

import pytest

from humanoid_common.parameter_file import flatten, read_parameter_file
from humanoid_common.paths import config_dir


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "params.yaml"
    path.write_text(text)
    return path


def test_the_node_s_own_section_goes_over_the_wildcard_key_by_key(tmp_path: Path) -> None:
    path = _write(tmp_path, "/**:\n  ros__parameters: {rate: 500.0, gains: {kp: 1.0, kd: 2.0}}\n"
                            "/planner:\n  ros__parameters: {rate: 100.0}\n")
    assert read_parameter_file(path) == {"rate": 500.0, "gains": {"kp": 1.0, "kd": 2.0}}
    assert read_parameter_file(path, "planner") == {"rate": 100.0, "gains": {"kp": 1.0, "kd": 2.0}}
    assert flatten(read_parameter_file(path)) == {"rate": 500.0, "gains.kp": 1.0, "gains.kd": 2.0}


def test_what_is_not_a_parameter_file_is_named(tmp_path: Path) -> None:
    for text, message in (("[1, 2]\n", "expected sections"), ("other: {}\n", "no '/\\*\\*' section"),
                          ("/**: {rate: 1}\n", "without a 'ros__parameters' mapping"), ("/**: [\n", "not YAML")):
        with pytest.raises(ValueError, match=message):
            read_parameter_file(_write(tmp_path, text))


@pytest.mark.parametrize("name", ["motor_bridge", "mujoco_sim_bridge", "lip_footstep_planner", "state_estimator",
                                  "rl_locomotion_policy"])
def test_every_committed_node_file_reads(name: str) -> None:
    assert read_parameter_file(config_dir() / f"{name}.yaml", name)
