"""How many messages a node has published on each of its chain topics, and the stamp of the last.

The planner (desired_steps, gait_phase) and the policy (joint_targets) report these once a
second on diagnostics, as KeyValues `published/<topic>` (count) and `last_stamp/<topic>`
(the stamp of the last message counted, integer ns), read together under the node's lock:
a reader of the report knows exactly which messages the count covers, so a bag can be
checked against the publisher's own count over any window between two reports. The
control path pays one integer increment and one assignment per message.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rclpy.node import Node

PUBLISHED = "published/"
LAST_STAMP = "last_stamp/"
REPORT_MESSAGE = "published messages"  # the periodic report's DiagnosticStatus.message
FINAL_LINE = "published in all:"  # the shutdown line: `<node>: published in all: <topic> <n>, ...`
COMPONENT = "published"  # its status name `<node>: published`, apart from the node's safety states


@dataclass(frozen=True)
class Published:
    """One topic's count at a report and the stamp (ns) of the last message it covers (0: none yet)."""

    count: int
    last_stamp_ns: int


class PublishCounts:
    """Per-topic counts of a node's publishers; add() on the control path, values() for diagnostics."""

    def __init__(self, topics: Iterable[str]) -> None:
        self._counts = dict.fromkeys(topics, 0)
        self._last = dict.fromkeys(self._counts, 0)

    def add(self, topic: str, stamp_ns: int) -> None:
        """One message on topic, stamped stamp_ns, was published."""
        self._counts[topic] += 1
        self._last[topic] = stamp_ns

    def count(self, topic: str) -> int:
        return self._counts[topic]

    def values(self) -> dict[str, str]:
        """The diagnostics KeyValues: `published/<topic>` and `last_stamp/<topic>` per topic."""
        out: dict[str, str] = {}
        for topic, count in self._counts.items():
            out[PUBLISHED + topic] = str(count)
            out[LAST_STAMP + topic] = str(self._last[topic])
        return out

    def line(self) -> str:
        """One log line of every count (the node's last word at shutdown)."""
        return ", ".join(f"{topic} {count}" for topic, count in self._counts.items())


def parse_published(values: Mapping[str, str]) -> dict[str, Published]:
    """The counts in a report's KeyValues by topic; {} for a status that carries none."""
    out: dict[str, Published] = {}
    for key, value in values.items():
        if key.startswith(PUBLISHED):
            topic = key[len(PUBLISHED):]
            out[topic] = Published(int(value), int(values.get(LAST_STAMP + topic, "0")))
    return out


class PublishReporter:
    """A node's counts on diagnostics at contract.DIAGNOSTICS_RATE, under the node's control
    lock (so a count and its last stamp belong together), and in its log once at shutdown,
    when the context is already down and diagnostics can no longer be published."""

    def __init__(self, node: Node, counts: PublishCounts, lock: threading.Lock) -> None:
        from humanoid_common.contract import DIAGNOSTICS_RATE
        from humanoid_common.control_path import locked
        from humanoid_common.ros_io import Diagnostics

        self.counts = counts
        self._node = node
        self._diagnostics = Diagnostics(node, COMPONENT)
        self._final_logged = False
        node.create_timer(1.0 / DIAGNOSTICS_RATE, locked(lock, self.report))

    def report(self) -> None:
        if not self._node.context.ok():
            return  # shutting down: a timer that fires now must not publish on a dying context
        self._diagnostics.publish("ok", REPORT_MESSAGE, self.counts.values())

    def log_final(self) -> None:
        """The counts on stdout once (idempotent: run_node closes and destroys the node)."""
        if not self._final_logged:
            self._final_logged = True
            print(f"{self._node.get_name()}: {FINAL_LINE} {self.counts.line()}", flush=True)
