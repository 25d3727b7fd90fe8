"""A placeholder node: starts, logs that it is a stub, spins until shut down.

Used by packages whose real node has not landed yet (see README, "Status").
"""

from __future__ import annotations

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


def run_stub(node_name: str, what: str, args: list[str] | None = None) -> None:
    rclpy.init(args=args)
    node = Node(node_name)
    node.get_logger().warning(f"{node_name} is a stub: {what} is not implemented yet")
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
