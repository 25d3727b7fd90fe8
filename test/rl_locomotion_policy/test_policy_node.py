"""The policy node: configuration errors stop its start, clamped commands and stale inputs are reported."""

from __future__ import annotations

import time
from pathlib import Path

import pytest


@pytest.mark.ros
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


@pytest.mark.ros
def test_a_clamped_command_is_logged_with_its_original_value(start_node, probe) -> None:  # type: ignore[no-untyped-def]
    from geometry_msgs.msg import Twist

    from humanoid_common.ros_io import topic_qos

    node = start_node("rl_locomotion_policy", "policy", ros_args=["-p", "autostart:=none"])
    cmd = probe.node.create_publisher(Twist, "cmd_vel", topic_qos("cmd_vel"))
    probe.wait_for_subscribers("cmd_vel", timeout=60.0)
    msg = Twist()
    msg.linear.x = 1e9

    def logged() -> bool:
        cmd.publish(msg)
        return "clamped to max_speed 2 m/s" in node.log()

    probe.spin_until(logged, 30.0, "the clamp in the policy's log")
    assert "(1e+09, 0) m/s" in node.log(), node.log()
    assert node.alive()


def test_a_stale_input_trip_names_its_publisher_or_says_it_is_gone() -> None:
    from rl_locomotion_policy.policy_node import with_stale_source

    topics = {"gait_phase": "/gait_phase", "joint_states": "/estimator/joint_states"}
    graph = {"/gait_phase": [], "/estimator/joint_states": ["state_estimator"]}
    reason = "stale input gait_phase: 52 ms old (limit 50 ms; ages ms: ...)"
    assert with_stale_source(reason, topics, graph.__getitem__) == (
        f"{reason} [/gait_phase: no publisher left: its node is gone]")
    reason = "stale input joint_states: 60 ms old"
    assert with_stale_source(reason, topics, graph.__getitem__).endswith(
        "[/estimator/joint_states: published by state_estimator]")
    assert with_stale_source("fall: tilt", topics, graph.__getitem__) == "fall: tilt"


def test_a_gait_phase_of_another_step_duration_is_refused() -> None:
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    from humanoid_common import contract
    from humanoid_common.robot import load_robot_config
    from rl_locomotion_policy.messages import gait_phase_sample

    t_s = load_robot_config().step_duration
    values = {"stamp": 10.0, "phase": 0.25, "contact_schedule": 1.0, "swing_foot": 0.0, "step_index": 1.0,
              "remaining_time": 0.1, "step_duration": t_s, "right_stance": 1.0, "left_stance": 0.0}

    def message(step_duration: float) -> Float64MultiArray:
        msg = Float64MultiArray(data=contract.encode_gait_phase({**values, "step_duration": step_duration}))
        msg.layout.dim = [MultiArrayDimension(label=contract.GAIT_PHASE_LABEL, size=9, stride=9)]
        return msg

    assert gait_phase_sample(message(t_s), t_s) == (10.0, 0.25)
    with pytest.raises(ValueError, match=r"step duration 0\.4 s, the robot's T_s is"):
        gait_phase_sample(message(0.4), t_s)


@pytest.mark.ros
def test_an_input_stamped_ahead_of_the_clock_is_refused_and_the_last_valid_kept(domain_id: int) -> None:
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from humanoid_common.ros_io import make_publisher
    from rl_locomotion_policy.policy_node import PolicyNode

    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = PolicyNode(context=context, parameter_overrides=[Parameter("autostart", value="none")])
    node.close()  # no control thread: this test refreshes the input itself
    helper = Node("future_odom", context=context)
    pub = make_publisher(helper, "odom")
    try:
        end = time.monotonic() + 10.0
        while helper.count_subscribers("odom") < 1 and time.monotonic() < end:
            time.sleep(0.01)

        def publish_and_refresh(lead: float) -> float:
            msg = Odometry()
            msg.pose.pose.orientation.w = 1.0
            stamp = node._now() + lead
            msg.header.stamp.sec, msg.header.stamp.nanosec = int(stamp), int((stamp % 1.0) * 1e9)
            pub.publish(msg)
            end = time.monotonic() + 5.0
            while node._readers["odom"].wait(0.05) is False and time.monotonic() < end:
                pass
            node._refresh("odom")
            return stamp

        now_stamp = publish_and_refresh(0.0)
        assert node.inputs.received["odom"] == pytest.approx(now_stamp, abs=1e-6)
        publish_and_refresh(0.3)  # 0.3 s ahead: refused
        assert node.inputs.received["odom"] == pytest.approx(now_stamp, abs=1e-6)
        assert node._rejected == 1
    finally:
        helper.destroy_node()
        node.destroy_node()
        rclpy.shutdown(context=context)


def test_an_odom_with_an_implausible_twist_is_refused() -> None:
    from nav_msgs.msg import Odometry

    from rl_locomotion_policy.messages import odom_arrays

    odom = Odometry()
    odom.pose.pose.orientation.w = 1.0
    odom.twist.twist.linear.x = 0.8
    assert odom_arrays(odom)[2][0] == 0.8
    odom.twist.twist.linear.y = 60.0
    with pytest.raises(ValueError, match="implausible base speed"):
        odom_arrays(odom)


@pytest.mark.ros
def test_the_joint_targets_count_is_reported_once_a_second_and_logged_at_shutdown(start_node, probe) -> None:  # type: ignore[no-untyped-def]
    """Without inputs the policy publishes no targets: the count stays 0 on every report,
    and the reports come at about 1 Hz (the figure a bag of a run is checked against)."""
    from humanoid_common.publish_counts import REPORT_MESSAGE, Published, parse_published
    from humanoid_common.ros_io import make_subscription

    reports: list[tuple[float, dict[str, Published]]] = []

    def on_diagnostics(msg) -> None:  # type: ignore[no-untyped-def]
        for status in msg.status:
            if status.hardware_id == "policy" and status.message == REPORT_MESSAGE:
                reports.append((time.monotonic(), parse_published({kv.key: kv.value for kv in status.values})))

    make_subscription(probe.node, "diagnostics", on_diagnostics, depth=100)
    node = start_node("rl_locomotion_policy", "policy", ros_args=["-p", "autostart:=none"])
    probe.spin_until(lambda: len(reports) >= 3, 60.0, "three count reports from the policy")
    assert all(counts == {"joint_targets": Published(0, 0)} for _, counts in reports), reports
    assert 1.5 < reports[2][0] - reports[0][0] < 3.0  # two 1 s periods, with delivery jitter
    status = node.stop()
    assert status == 0, node.log_path.read_text()[-3000:]  # a shutdown that does not exit cleanly says why
    assert "policy: published in all: joint_targets 0" in node.log_path.read_text()
