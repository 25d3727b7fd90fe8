"""ROS glue: run-time parameter changes are refused with a reason, not ignored; parameters are
declared with descriptors; a configuration error ends a node with status 2."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter

from humanoid_common.ros_io import check_ranges, declare, refuse_parameter_changes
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


def test_declare_describes_the_parameter_read_only_with_the_range_of_its_type() -> None:
    context = Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    try:
        node = Node("described", context=context, parameter_overrides=[Parameter("rate", value=250.0)])
        assert declare(node, "rate", 100.0, "Hz, how often", lo=0.0) == 250.0  # the override
        assert declare(node, "ticks", 50, "ticks before the start", lo=1, hi=100) == 50
        assert declare(node, "frame_id", "odom", "frame of the output") == "odom"
        assert declare(node, "offset", 0.0, "m, either sign") == 0.0
        rate, ticks, frame, offset = node.describe_parameters(["rate", "ticks", "frame_id", "offset"])
        assert rate.description == "Hz, how often" and rate.read_only and "start-up" in rate.additional_constraints
        assert (rate.floating_point_range[0].from_value, rate.floating_point_range[0].to_value) == (0.0, math.inf)
        assert not rate.integer_range
        assert (ticks.integer_range[0].from_value, ticks.integer_range[0].to_value) == (1, 100)
        assert frame.read_only and not frame.floating_point_range and not frame.integer_range
        assert offset.read_only and not offset.floating_point_range
        check_ranges(node)  # nothing out of range
        (result,) = node.set_parameters([Parameter("rate", value=5.0)])  # read only: refused with a reason
        assert not result.successful and "rate" in result.reason
        assert node.get_parameter("rate").value == 250.0
        with pytest.raises(TypeError, match="numeric default"):
            declare(node, "name", "x", "a string", lo=0.0)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_an_override_out_of_range_is_refused_naming_it_after_the_nodes_own_checks() -> None:
    """rclpy refuses it at declaration; declare() keeps it (so the node's own validation, whose
    message says why, sees it first) and check_ranges() refuses what the validation let through."""
    context = Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    try:
        overrides = [Parameter("rate", value=-1.0), Parameter("gain", value=math.nan), Parameter("ticks", value=0)]
        node = Node("out_of_range", context=context, parameter_overrides=overrides)
        assert declare(node, "rate", 100.0, "Hz", lo=0.0) == -1.0
        assert math.isnan(declare(node, "gain", 1.0, "1/s", lo=0.0, hi=10.0))
        assert declare(node, "ticks", 50, "ticks", lo=1) == 0
        assert declare(node, "fine", 2.0, "s", lo=0.0) == 2.0
        assert node.describe_parameter("rate").read_only and node.describe_parameter("rate").description == "Hz"
        with pytest.raises(ValueError) as refused:
            check_ranges(node)
        message = str(refused.value)
        assert "parameter rate must be in [0, inf], got -1.0" in message
        assert "parameter gain must be in [0, 10], got nan" in message
        assert "parameter ticks must be in [1, inf], got 0" in message and "fine" not in message
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


@pytest.mark.parametrize("error", [
    "InvalidParameterValueException('max_speed', -1.0, 'Parameter max_speed out of range')",
    "InvalidParameterTypeException(Parameter('max_speed', value='fast'), Parameter.Type.DOUBLE)",
    "ValueError('parameter max_speed must be positive')",
])
def test_run_node_ends_a_configuration_error_with_status_2_and_one_line_naming_it(error: str) -> None:
    script = ("from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException\n"
              "from rclpy.parameter import Parameter\n"
              "from humanoid_common.ros_io import run_node\n"
              "def make_node():\n"
              f"    raise {error}\n"
              "run_node(make_node, [])\n")
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60,
                            env={**os.environ, "ROS_DOMAIN_ID": str(next_domain_id())})
    assert result.returncode == 2, result.stdout + result.stderr
    assert "make_node: cannot start:" in result.stderr and "max_speed" in result.stderr
    assert "Traceback" not in result.stderr, result.stderr
