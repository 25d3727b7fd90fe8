"""The walk demo's in-process ROS node: publishes cmd_vel, records what the graph does.

Everything is kept in plain lists of floats (sim time first) so the report module needs no
ROS. Sim time comes from /clock messages directly (not from use_sim_time), so the driver
can tell "the clock stopped" from "no message yet".
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from geometry_msgs.msg import Twist
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_srvs.srv import Trigger

from humanoid_common import contract, publish_counts, ros_io
from humanoid_common.geometry import gravity_fall_reason, projected_gravity

# reader queue of every recorded topic: a loaded monitor falls behind the lockstep loop for
# a moment without losing targets or states (the contract keeps the newest 1)
RECORD_DEPTH = 200


@dataclass
class Recording:
    """Samples as rows of floats; t is sim time (s) from the message stamps."""

    ground_truth: list[tuple[float, ...]] = field(default_factory=list)  # t, x, y, z, vx, vy, gx, gy
    estimate: list[tuple[float, ...]] = field(default_factory=list)  # t, x, y, z, vx, vy
    command: list[tuple[float, float, float]] = field(default_factory=list)  # t, vx, vy (sent)
    gait: list[tuple[float, ...]] = field(default_factory=list)  # t, phase, contact, swing, step, r, l
    steps: list[tuple[float, ...]] = field(default_factory=list)  # t, rx, ry, lx, ly
    contacts: list[tuple[float, float, float]] = field(default_factory=list)  # t, right N, left N
    feet: list[tuple[float, ...]] = field(default_factory=list)  # t, rx, ry, lx, ly (ground truth)
    events: list[tuple[float, str, str]] = field(default_factory=list)  # t, node, message
    # the simulator's state changes: (its sim_time value, state, reason)
    sim_states: list[tuple[float, str, str]] = field(default_factory=list)
    targets: int = 0
    last_target_stamp: float = math.nan  # s, header stamp of the newest joint_targets
    target_stamps: list[float] = field(default_factory=list)  # s, header stamps of joint_targets


def projected_gravity_xy(w: float, x: float, y: float, z: float) -> tuple[float, float]:
    """x, y of gravity (0, 0, -1) rotated into the base frame."""
    gx, gy, _ = projected_gravity(np.array([w, x, y, z]))
    return float(gx), float(gy)


def fall_reason(row: tuple[float, ...]) -> str | None:
    """A ground-truth row -> 'height ...' / 'tilt ...' if the robot fell, else None."""
    _, _, _, z, _, _, gx, gy = row
    return gravity_fall_reason(gx, gy, z) or None


class DemoMonitor:
    """One node in its own context: subscriptions that fill a Recording, cmd_vel, services."""

    def __init__(self, domain_id: int) -> None:
        import rclpy

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node("walk_demo", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.rec = Recording()
        self.sim_time: float | None = None
        self.sim_state = "unknown"
        self.policy_state = "unknown"
        self.counts: dict[str, int] = {}
        self._cmd_pub = ros_io.make_publisher(self.node, "cmd_vel")
        handlers: dict[str, Callable[[Any], None]] = {
            "clock": self._on_clock, "ground_truth/odom": self._on_gt, "odom": self._on_odom,
            "gait_phase": self._on_gait, "desired_steps": self._on_steps, "ground_truth/contacts": self._on_contacts,
            "ground_truth/feet": self._on_feet, "diagnostics": self._on_diag, "joint_targets": self._on_targets,
        }
        for topic, handler in handlers.items():
            ros_io.make_subscription(self.node, topic, lambda msg, t=topic, h=handler: self._count(t, h, msg),
                                     depth=RECORD_DEPTH)
        self._clients: dict[str, Any] = {}

    # --- spinning -------------------------------------------------------------------------
    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.01, max(0.0, end - time.monotonic())))

    def spin_until(self, condition: Callable[[], bool], timeout: float) -> bool:
        """Spin until condition() or timeout (wall s); whether it held."""
        end = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > end:
                return False
            self.executor.spin_once(timeout_sec=0.01)
        return True

    def request(self, name: str, timeout: float = 10.0) -> tuple[bool, str]:
        """Call policy/<name>; (success, message), (False, why) if no answer."""
        return self.call(f"policy/{name}", timeout)

    def call(self, service: str, timeout: float = 10.0) -> tuple[bool, str]:
        """Call a std_srvs/Trigger service; (success, message), (False, why) if no answer."""
        if service not in self._clients:
            self._clients[service] = self.node.create_client(Trigger, service)
        client = self._clients[service]
        if not self.spin_until(client.service_is_ready, timeout):
            return False, f"service {service} not available after {timeout:.0f} s"
        future = client.call_async(Trigger.Request())
        if not self.spin_until(future.done, timeout):
            return False, f"no answer from {service} after {timeout:.0f} s"
        result = future.result()
        return bool(result.success), str(result.message)

    def send_command(self, vx: float, vy: float) -> None:
        msg = Twist()
        msg.linear.x, msg.linear.y = float(vx), float(vy)
        self._cmd_pub.publish(msg)
        if self.sim_time is not None:
            self.rec.command.append((self.sim_time, float(vx), float(vy)))

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    # --- callbacks ------------------------------------------------------------------------
    def _count(self, topic: str, handler: Callable[[Any], None], msg: Any) -> None:
        self.counts[topic] = self.counts.get(topic, 0) + 1
        handler(msg)

    def _on_clock(self, msg: Any) -> None:
        self.sim_time = ros_io.stamp_to_sec(msg.clock)

    def _on_gt(self, msg: Any) -> None:
        p, o, v = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear
        gx, gy = projected_gravity_xy(o.w, o.x, o.y, o.z)
        self.rec.ground_truth.append((ros_io.stamp_to_sec(msg.header.stamp), p.x, p.y, p.z, v.x, v.y, gx, gy))

    def _on_odom(self, msg: Any) -> None:
        p, v = msg.pose.pose.position, msg.twist.twist.linear
        self.rec.estimate.append((ros_io.stamp_to_sec(msg.header.stamp), p.x, p.y, p.z, v.x, v.y))

    def _on_gait(self, msg: Any) -> None:
        try:
            f = contract.decode_gait_phase(list(msg.data))
        except ValueError:
            return
        self.rec.gait.append((f["stamp"], f["phase"], f["contact_schedule"], f["swing_foot"], f["step_index"],
                              f["right_stance"], f["left_stance"]))

    def _on_steps(self, msg: Any) -> None:
        if len(msg.poses) == 2 and self.sim_time is not None:
            r, left = msg.poses[0].position, msg.poses[1].position
            self.rec.steps.append((ros_io.stamp_to_sec(msg.header.stamp), r.x, r.y, left.x, left.y))

    def _on_contacts(self, msg: Any) -> None:
        fields = contract.CONTACT_FIELDS
        if (msg.layout.dim and msg.layout.dim[0].label == contract.CONTACT_LABEL and len(msg.data) == len(fields)
                and self.sim_time is not None):
            self.rec.contacts.append((self.sim_time, float(msg.data[fields.index("right")]),
                                      float(msg.data[fields.index("left")])))

    def _on_feet(self, msg: Any) -> None:
        if len(msg.poses) == 2:
            r, left = msg.poses[0].position, msg.poses[1].position
            self.rec.feet.append((ros_io.stamp_to_sec(msg.header.stamp), r.x, r.y, left.x, left.y))

    def _on_targets(self, msg: Any) -> None:
        self.rec.targets += 1
        self.rec.last_target_stamp = ros_io.stamp_to_sec(msg.header.stamp)
        self.rec.target_stamps.append(self.rec.last_target_stamp)

    def _on_diag(self, msg: Any) -> None:
        for status in msg.status:
            if status.name.endswith(("summary", f": {publish_counts.COMPONENT}")):
                continue  # the 1 Hz summaries (estimator, publish counts): not events
            values = {kv.key: kv.value for kv in status.values}
            t = self.sim_time if self.sim_time is not None else math.nan
            self.rec.events.append((t, status.hardware_id, status.message))
            if status.hardware_id == "sim_bridge" and "state" in values:
                self.sim_state = values["state"]
                if "reason" in values:
                    self.rec.sim_states.append((float(values.get("sim_time", "nan")), values["state"],
                                                values["reason"]))
            if status.hardware_id == "policy" and "state" in values:
                self.policy_state = values["state"]
