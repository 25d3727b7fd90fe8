"""End to end: motor_bridge and motor_emulator as separate processes, every frame on 127.0.0.1."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from humanoid_common.robot import load_robot_config
from humanoid_common.ros_io import make_publisher, make_subscription
from motor_bridge.testing import private_motor_config

pytestmark = [pytest.mark.ros, pytest.mark.slow]




def test_joint_states_flow_and_target_timeout_damps(start_node, probe, tmp_path: Path) -> None:
    config = private_motor_config(tmp_path)
    ros_args = ["--params-file", str(config), "-p", f"config_file:={config}"]
    emulator = start_node("motor_bridge", "motor_emulator", ros_args=ros_args)
    bridge = start_node("motor_bridge", "motor_bridge", ros_args=ros_args)
    robot = load_robot_config()
    states: list[JointState] = []
    messages: list[str] = []
    make_subscription(probe.node, "joint_states", states.append)
    probe.node.create_subscription(DiagnosticArray, "diagnostics",
                                   lambda m: messages.extend(s.message for s in m.status), 50)
    targets = make_publisher(probe.node, "joint_targets")
    probe.wait_for_publishers("joint_states")
    probe.spin_until(lambda: len(states) >= 20, 15.0, "20 joint_states")
    assert tuple(states[-1].name) == robot.joint_names and len(states[-1].position) == 10

    enable = probe.node.create_client(Trigger, "bridge/enable")
    assert probe.call(enable, Trigger.Request()).success
    probe.spin_until(lambda: any(m.startswith("active") for m in messages), 10.0, "the active state")

    probe.wait_for_subscribers("joint_targets")
    target = JointState(name=list(robot.joint_names), position=robot.q_ref.tolist())
    start, last = time.monotonic(), -1.0

    def publish_for_a_while() -> bool:
        nonlocal last
        now = time.monotonic()
        if now - last >= 0.01:  # 100 Hz like the policy, well inside the 100 ms target timeout
            targets.publish(target)
            last = now
        return now - start >= 0.4

    probe.spin_until(publish_for_a_while, 5.0, "targets published")
    assert not any(m.startswith("damping") for m in messages), messages
    probe.spin_until(lambda: any(m.startswith("damping: no joint_targets") for m in messages), 5.0,
                     f"damping after the targets stopped (diagnostics so far: {messages})")
    n = len(states)
    probe.spin_until(lambda: len(states) > n + 10, 5.0, "joint_states while damping")
    assert bridge.alive() and emulator.alive(), bridge.log() + emulator.log()
