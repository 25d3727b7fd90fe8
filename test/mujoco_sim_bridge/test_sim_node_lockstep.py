"""End to end: the sim_bridge node as its own process in lockstep, driven over ROS."""

from __future__ import annotations

from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from humanoid_common import ros_io
from humanoid_common.paths import config_file
from humanoid_common.robot import load_robot_config

ROBOT = load_robot_config()


def _states(diagnostics: list[DiagnosticArray]) -> list[str]:
    return [kv.value for d in diagnostics for s in d.status for kv in s.values if kv.key == "state"]


def test_lockstep_node_advances_one_period_per_target_and_damps_when_targets_stop(
    start_node: Any, probe: Any
) -> None:
    node = start_node(
        "mujoco_sim_bridge", "sim_bridge",
        ros_args=["--params-file", str(config_file("mujoco_sim_bridge.yaml")),
                  "-p", "timing_mode:=lockstep", "-p", "lockstep_timeout:=1.0",
                  "-p", "use_sim_time:=true"],  # as the graph launches it
    )
    joints: list[JointState] = []
    clocks: list[Clock] = []
    diagnostics: list[DiagnosticArray] = []
    ros_io.make_subscription(probe.node, "joint_states", joints.append)
    ros_io.make_subscription(probe.node, "clock", clocks.append)
    ros_io.make_subscription(probe.node, "diagnostics", diagnostics.append)
    targets = ros_io.make_publisher(probe.node, "joint_targets")
    for topic in ("joint_states", "clock", "diagnostics"):
        probe.wait_for_publishers(topic, timeout=30.0)
    probe.wait_for_subscribers("joint_targets", timeout=30.0)
    assert node.alive(), node.log()

    def stamp(msg: JointState) -> float:
        return ros_io.stamp_to_sec(msg.header.stamp)

    def send_target() -> None:
        targets.publish(JointState(name=list(ROBOT.joint_names), position=ROBOT.q_ref.tolist()))

    # Before the first target the held robot advances one period per lockstep timeout (1 s),
    # not one per 10 ms tick: in 2.5 s of wall time at most 3 periods (a tick-paced
    # carry-on would give over 1 s of sim time).
    probe.spin_until(lambda: bool(clocks), 10.0, "a first clock")
    first = ros_io.stamp_to_sec(clocks[-1].clock)
    probe.spin_for(2.5)
    assert ros_io.stamp_to_sec(clocks[-1].clock) - first <= 0.03 + 1e-6, "held: sim time ran ahead"
    # the first valid target releases the harness at sim time t0 and advances to t0 + 0.01.
    send_target()
    probe.spin_until(lambda: "running" in _states(diagnostics), 10.0, "diagnostics: running")
    t0 = next(float(kv.value) for d in diagnostics for st in d.status for kv in st.values
              if kv.key == "sim_time" and st.message.startswith("running"))
    for k in range(1, 6):
        expected = t0 + 0.01 * k  # exactly one policy period per target, never more
        probe.spin_until(lambda e=expected: bool(joints) and stamp(joints[-1]) > e - 1e-6, 10.0,
                         f"joint_states at sim time {expected:.3f}")
        assert stamp(joints[-1]) == pytest.approx(expected, abs=1e-6)
        if k < 5:
            send_target()
    probe.spin_until(
        lambda: bool(clocks) and ros_io.stamp_to_sec(clocks[-1].clock) >= stamp(joints[-1]), 10.0, "clock to advance"
    )
    assert list(joints[-1].name) == list(ROBOT.joint_names) and len(joints[-1].effort) == 10

    # a bad target is rejected with a warning, not a crash, and advances no physics
    before = stamp(joints[-1])
    targets.publish(JointState(name=["nope"], position=[0.0]))
    probe.spin_until(
        lambda: any("rejected" in s.message for d in diagnostics for s in d.status), 10.0, "a rejection warning"
    )
    probe.spin_for(0.2)  # well inside the 1 s lockstep_timeout
    assert stamp(joints[-1]) == pytest.approx(before, abs=1e-9), "a rejected target stepped physics"
    # targets stop: after the wall-clock timeout it carries on, and 100 ms of sim time later damps
    probe.spin_until(lambda: "damping" in _states(diagnostics), 15.0, "diagnostics: damping")

    # services: reset puts it back in the harness, release lets go, bridge/damp latches damping
    for service, state in (("sim/reset", "held"), ("sim/release", "running"), ("bridge/damp", "damping")):
        answer = probe.call(probe.node.create_client(Trigger, service), Trigger.Request())
        assert answer.success and f"state {state}" in answer.message, answer.message
        if service == "sim/reset":  # back in the harness, a target moves the joints but does not let go
            seen = len(diagnostics)
            send_target()
            probe.spin_for(0.3)
            assert "running" not in _states(diagnostics[seen:]), _states(diagnostics[seen:])
    push = ros_io.make_publisher(probe.node, "sim/push")
    probe.wait_for_subscribers("sim/push")
    push.publish(Vector3(x=float("nan")))  # rejected, no crash
    probe.spin_until(
        lambda: any("push rejected" in s.message for d in diagnostics for s in d.status), 10.0, "a push warning"
    )
    assert node.alive(), node.log()

