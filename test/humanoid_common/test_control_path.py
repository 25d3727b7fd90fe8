"""Readers no executor serves, the trigger thread, and the scheduling helpers, in one process."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from humanoid_common.control_path import SampleReader, TriggerLoop
from humanoid_common.ros_io import make_publisher

pytestmark = pytest.mark.ros


@pytest.fixture
def node(domain_id: int) -> Iterator[Node]:
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    n = Node("control_path_test", context=context)
    yield n
    n.destroy_node()
    rclpy.shutdown(context=context)


def _message(value: float) -> Float64MultiArray:
    return Float64MultiArray(data=[value])


def _wait_matched(node: Node, topic: str) -> None:
    end = time.monotonic() + 10.0
    while node.count_subscribers(topic) < 1 and time.monotonic() < end:
        time.sleep(0.01)


def test_a_reader_is_left_to_its_consumer_and_keeps_the_newest(node: Node) -> None:
    reader = SampleReader(node, "gait_phase", depth=5)
    pub = make_publisher(node, "gait_phase")
    _wait_matched(node, "gait_phase")
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    for k in range(3):
        pub.publish(_message(float(k)))
    assert reader.wait(5.0)
    time.sleep(0.1)
    executor.spin_once(timeout_sec=0.05)  # the executor must not take them (its callback raises)
    taken = reader.take_all_info()
    assert [m.data[0] for m, _ in taken] == [0.0, 1.0, 2.0]
    assert all(info["source_timestamp"] > 0 for _, info in taken)
    assert reader.take() is None and reader.latest().data[0] == 2.0  # the newest is remembered
    assert not reader.wait(0.01)
    executor.shutdown()


def test_a_reader_skips_and_counts_bytes_that_are_not_a_message_of_its_topic(node: Node) -> None:
    reader = SampleReader(node, "gait_phase", depth=5)
    pub = make_publisher(node, "gait_phase")
    _wait_matched(node, "gait_phase")
    pub.publish(b"\x00\x01\x00\x00\xff\xff\xff\x7f")  # a sequence claiming 2^31 dimensions
    pub.publish(_message(7.0))
    assert reader.wait(5.0)
    time.sleep(0.1)
    assert [m.data[0] for m in reader.take_all()] == [7.0]
    assert reader.malformed == 1


def test_the_trigger_loop_calls_the_handler_per_message_under_the_lock_and_idles(node: Node) -> None:
    reader = SampleReader(node, "gait_phase", depth=10)
    pub = make_publisher(node, "gait_phase")
    _wait_matched(node, "gait_phase")
    lock = threading.Lock()
    seen: list[float] = []
    idle = threading.Event()
    held: list[bool] = []

    def handler(msg: Any) -> None:
        held.append(lock.locked())
        seen.append(msg.data[0])

    loop = TriggerLoop(node, [(reader, handler)], lock, "test", on_idle=idle.set, idle_period=0.05)
    loop.start()
    try:
        for k in range(4):
            pub.publish(_message(float(k)))
        end = time.monotonic() + 5.0
        while len(seen) < 4 and time.monotonic() < end:
            time.sleep(0.01)
        assert seen == [0.0, 1.0, 2.0, 3.0] and all(held)
        assert idle.wait(1.0)  # nothing for 50 ms: the idle handler ran
    finally:
        loop.stop()
    assert loop.error is None
    with pytest.raises(ValueError, match="idle_period"):
        TriggerLoop(node, [(reader, handler)], lock, "bad", idle_period=0.0)
