"""Control-path input without the executor: readers that hand over the newest sample when
the consumer needs it, and a thread that waits on a node's trigger topics.

Why: on a 2-core machine one pass of rclpy's SingleThreadedExecutor costs 0.3-0.6 ms of
CPU per delivered message (it rebuilds its wait set from every entity of the node in
Python), several times the work most of our callbacks do. A node of the control chain
therefore wakes once per control event on a wait set of its own (`TriggerLoop`, about half
the cost per message) and takes its other inputs when it needs them (`SampleReader.take`,
no wake-up at all: the middleware fills the reader's queue). The node's services, timers
and parameters stay on the executor; the node serialises the two threads with one lock.

The subscriptions live in a callback group that no executor serves (`NOT_SERVED`), so
the executor leaves them out of its wait set. Taking a message returns the middleware's
`message_info` too (`source_timestamp`: when the publisher wrote it, system time, ns),
which the benchmarks use to time each hop without a probe in the loop.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rclpy.callback_groups import CallbackGroup
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node

from humanoid_common import contract, wire
from humanoid_common.ros_io import best_effort, reader_qos, topic_type

POLL_PERIOD = 0.1  # s: default idle period of a TriggerLoop (it checks it should still run)
MALFORMED_LOG_PERIOD = 1.0  # s: at most one log line per reader per period for malformed messages


class _NotServed(CallbackGroup):
    """A callback group no executor executes: its entities are left out of every wait set."""

    def can_execute(self, entity: Any) -> bool:
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False

    def ending_execution(self, entity: Any) -> None:
        pass


def _never_called(_msg: Any) -> None:
    raise AssertionError("a SampleReader's subscription is never served by an executor")


class SampleReader:
    """A contract topic's subscription read on demand.

    depth: reader queue length (the contract's keep-last depth when None); a consumer that
    needs every sample (the estimator's joint samples) keeps more, one that needs the
    newest keeps 1. `newest` remembers the last message taken, so a consumer can ask for
    the latest value whether or not a new one came. A control-path reader is best effort
    whatever the writer offers (`ros_io.best_effort`): a sample the middleware drops is a
    missed period, which the consumers' input-age checks already catch; resending it late
    would not help a control loop. `reliable`: the contract's reliability instead, for a
    probe that counts every message (a reliable writer resends what a starved reader lost).
    """

    def __init__(self, node: Node, topic: str, depth: int | None = None, reliable: bool = False) -> None:
        qos = reader_qos(topic, depth)
        self.subscription = node.create_subscription(topic_type(topic), topic, _never_called,
                                                     qos if reliable else best_effort(qos), callback_group=NOT_SERVED)
        self._handle = self.subscription.handle
        self._type = self.subscription.msg_type
        self._type_name = contract.TOPICS[topic].type
        self._topic = topic
        self._logger = node.get_logger()
        self.malformed = 0
        self._context = node.context
        self.newest: Any = None
        self.newest_info: dict[str, Any] | None = None

    def take(self) -> Any:
        """The oldest queued message, or None when the queue is empty. Messages arrive as
        bytes and are decoded by `wire` (a rosbags dataclass, numbers as numpy arrays);
        bytes that are not a message of the topic's type are counted in `malformed`,
        logged (throttled) and skipped."""
        while (taken := self._handle.take_message(self._type, True)) is not None:
            raw, info = taken
            try:
                self.newest = wire.decode(raw, self._type_name)
            except wire.MalformedMessageError as err:
                self.malformed += 1
                self._logger.warning(f"{self._topic}: malformed message skipped ({self.malformed} so far): {err}",
                                     throttle_duration_sec=MALFORMED_LOG_PERIOD)
                continue
            self.newest_info = info
            return self.newest
        return None

    def take_all(self) -> list[Any]:
        """Every queued message, oldest first."""
        return [msg for msg, _ in self.take_all_info()]

    def take_all_info(self) -> list[tuple[Any, dict[str, Any]]]:
        """Every queued message with its middleware message_info, oldest first."""
        out = []
        while self.take() is not None:
            out.append((self.newest, self.newest_info or {}))
        return out

    def latest(self) -> Any:
        """Drain the queue; the newest message ever taken (None before the first)."""
        while self.take() is not None:
            pass
        return self.newest

    def wait(self, timeout: float) -> bool:
        """Block up to timeout s until a message is queued; True if one is."""
        with self._handle:  # a handle in use is not destroyed under the wait
            wait_set = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, self._context.handle)
            wait_set.clear_entities()
            wait_set.add_subscription(self._handle)
            wait_set.wait(max(0, int(timeout * 1e9)))
            return bool(wait_set.get_ready_entities("subscription"))


NOT_SERVED = _NotServed()


def locked(lock: threading.Lock, callback: Callable[..., Any]) -> Callable[..., Any]:
    """An executor callback (service, timer) that runs under the control thread's lock."""

    def run(*args: Any) -> Any:
        with lock:
            return callback(*args)

    return run


class TriggerLoop:
    """A thread that waits on trigger readers and calls each one's handler per message.

    handlers run under `lock` (shared with the node's executor callbacks), in the order the
    triggers are listed; messages of one reader in arrival order. `on_idle` (under the
    lock) runs when no trigger came for idle_period s. The thread stops at `stop()` or when
    the node's context shuts down; the node stops it before it is destroyed (its
    destroy_node), since the thread waits on the node's subscriptions.
    """

    def __init__(self, node: Node, triggers: Sequence[tuple[SampleReader, Callable[[Any], None]]],
                 lock: threading.Lock, name: str, on_idle: Callable[[], None] | None = None,
                 idle_period: float = POLL_PERIOD) -> None:
        if not idle_period > 0.0:
            raise ValueError(f"idle_period must be > 0, got {idle_period}")
        self._node = node
        self._idle_ns = int(idle_period * 1e9)
        self._triggers = list(triggers)
        self._lock = lock
        self._on_idle = on_idle
        self._stop = GuardCondition(None, None, context=node.context)  # a handle only: no executor sees it
        self._running = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self.error: BaseException | None = None
        # a handler may set this (time.monotonic s) to batch: the thread sleeps until then and
        # takes what queued meanwhile in one pass, instead of waking per message
        self.hold_until = 0.0

    def start(self) -> None:
        self._running = True
        self._node.context.on_shutdown(self._wake_to_stop)
        self._thread.start()

    def _wake_to_stop(self) -> None:
        self._running = False
        with contextlib.suppress(Exception):  # the guard condition may already be gone
            self._stop.trigger()

    def stop(self) -> None:
        """Stop and join the thread (idempotent); call it before destroying the node."""
        self._wake_to_stop()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)

    def _run(self) -> None:
        context = self._node.context
        try:
            wait_set = _rclpy.WaitSet(len(self._triggers), 1, 0, 0, 0, 0, context.handle)
            handles = [reader.subscription.handle for reader, _ in self._triggers]
            while self._running and context.ok():
                hold = self.hold_until - time.monotonic()
                if hold > 0.0:
                    time.sleep(min(hold, POLL_PERIOD))
                    continue
                with contextlib.ExitStack() as in_use:  # as rclpy's executor: not destroyed mid-wait
                    for handle in (*handles, self._stop.handle):
                        in_use.enter_context(handle)
                    wait_set.clear_entities()
                    for handle in handles:
                        wait_set.add_subscription(handle)
                    wait_set.add_guard_condition(self._stop.handle)
                    wait_set.wait(self._idle_ns)
                    ready = wait_set.get_ready_entities("subscription")
                if not self._running:
                    return
                if not ready:
                    if self._on_idle is not None:
                        with self._lock:
                            self._on_idle()
                    continue
                for reader, handler in self._triggers:
                    if reader.subscription.handle.pointer in ready:
                        while self._running and (msg := reader.take()) is not None:
                            with self._lock:
                                handler(msg)
        except Exception as err:
            if rclpy.ok(context=context) and self._running:
                self.error = err
                self._node.get_logger().error(f"control thread {self._thread.name} stopped: {err!r}")
                raise


class ControlPathNode(Node):
    """A node whose control path runs in a TriggerLoop (`self.control_loop`, or None): the
    thread is stopped before the node is destroyed, since it waits on the node's
    subscriptions; run_node calls close() first."""

    control_loop: TriggerLoop | None = None

    def close(self) -> None:
        """Stop the control thread (idempotent)."""
        if self.control_loop is not None:
            self.control_loop.stop()

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()
