"""ROS glue: run-time parameter changes are refused with a reason, not ignored."""

from __future__ import annotations

import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter

from humanoid_common.ros_io import refuse_parameter_changes
from humanoid_common.testing import next_domain_id


def test_a_run_time_parameter_change_is_refused_with_a_reason() -> None:
    context = Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    try:
        node = Node("refusing", context=context)
        node.declare_parameter("max_speed", 2.0)
        refuse_parameter_changes(node)
        (result,) = node.set_parameters([Parameter("max_speed", value=5.0)])
        assert not result.successful
        assert "start-up" in result.reason and "refusing" in result.reason
        assert node.get_parameter("max_speed").value == 2.0
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_writers_of_reliable_topics_keep_samples_for_resends_and_readers_keep_the_newest() -> None:
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    from humanoid_common import contract
    from humanoid_common.ros_io import topic_qos, writer_qos

    for name in ("joint_targets", "gait_phase", "desired_steps", "cmd_vel"):
        assert writer_qos(name).depth == contract.RELIABLE_WRITER_DEPTH
        assert writer_qos(name).reliability == ReliabilityPolicy.RELIABLE
        assert topic_qos(name).depth == 1  # the control path's readers: the newest wins
    assert writer_qos("imu/data").depth == 1  # best effort: nothing to resend
    latched = writer_qos("height_map")
    assert latched.depth == 1 and latched.durability == DurabilityPolicy.TRANSIENT_LOCAL
