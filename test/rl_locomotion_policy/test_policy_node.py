"""The policy node refuses to start on a configuration error (separate processes)."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

pytestmark = [pytest.mark.ros]


@pytest.mark.parametrize(("parameter", "value", "said"), [
    ("policy_path", "/nonexistent/policy.pt", "no policy loaded"),
    ("max_speed", "-1.0", "max_speed must be positive"),
])
def test_a_configuration_error_exits_non_zero_and_says_why(start_node, tmp_path: Path, parameter: str, value: str,
                                                           said: str) -> None:
    node = start_node("rl_locomotion_policy", "policy", ros_args=["-p", f"{parameter}:={value}"])
    end = time.monotonic() + 60.0
    while node.alive() and time.monotonic() < end:
        time.sleep(0.1)
    assert not node.alive(), "the policy node kept running: " + node.log()
    assert node.proc.returncode == 2, node.log()
    assert said in node.log() and "does not start" in node.log(), node.log()
