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
