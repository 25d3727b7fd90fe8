"""The pure cores import no ROS: each runs (and is tested) without rclpy, so offline tools
(the estimator's replay, the evaluation, training) and unit tests need no ROS graph.
The modules are imported one after another in a fresh interpreter, which reports the first
that brought rclpy in (the rest cannot be judged after it: fix that one and run again)."""

from __future__ import annotations

import os
import subprocess
import sys

PURE = (
    "humanoid_common.contract", "humanoid_common.wire", "humanoid_common.parameter_file", "humanoid_common.robot",
    "humanoid_common.geometry", "humanoid_common.scheduling", "humanoid_common.throttle", "humanoid_common.bag_io",
    "humanoid_common.bag_gaps", "humanoid_common.graph",
    "state_estimator.pipeline", "state_estimator.parameters", "state_estimator.samples", "state_estimator.replay",
    "state_estimator.contact_slip", "state_estimator.estimator", "state_estimator.kalman",
    "state_estimator.kinematics", "state_estimator.inputs", "state_estimator.trust",
    "lip_footstep_planner.planner", "lip_footstep_planner.lip", "lip_footstep_planner.gait",
    "lip_footstep_planner.terrain", "lip_footstep_planner.command", "lip_footstep_planner.speed_feedback",
    "motor_bridge.codec", "motor_bridge.motor_map", "motor_bridge.state_machine", "motor_bridge.transmission",
    "motor_bridge.transport", "motor_bridge.emulator", "motor_bridge.runner",
    "rl_locomotion_policy.runtime", "rl_locomotion_policy.observation", "rl_locomotion_policy.numpy_actor",
    "rl_locomotion_policy.committed", "rl_locomotion_policy.contract",
    "mujoco_sim_bridge.simulator", "mujoco_sim_bridge.config", "mujoco_sim_bridge.harness",
)

_CHECK = """
import importlib, sys
for module in sys.argv[1:]:
    importlib.import_module(module)
    if any(k.startswith("rclpy") for k in sys.modules):
        print(module)
        break
"""


def _first_importing_ros(modules: tuple[str, ...]) -> str:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    return subprocess.run([sys.executable, "-c", _CHECK, *modules], capture_output=True, text=True, env=env,
                          check=True).stdout.strip()


def test_no_pure_core_imports_ros() -> None:
    assert _first_importing_ros(PURE) == ""


def test_the_check_names_a_module_that_does_import_ros() -> None:
    assert _first_importing_ros(("humanoid_common.geometry", "humanoid_common.ros_io", "humanoid_common.wire")) == \
        "humanoid_common.ros_io"
