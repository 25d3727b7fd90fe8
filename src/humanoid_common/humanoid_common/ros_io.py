"""ROS side of the contract: QoS profiles, message classes, name-mapped conversions, diagnostics.

Nodes import this; pure cores never do.
"""

from __future__ import annotations

import gc
import importlib
import math
import sys
import weakref
from collections.abc import Callable
from typing import Any, ClassVar

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from humanoid_common import contract
from humanoid_common.contract import joint_vector  # noqa: F401 (re-exported for the nodes)
from humanoid_common.scheduling import current_scheduling, raise_process_priority
from humanoid_common.wire import stamp_to_sec  # noqa: F401 (re-exported: the nodes' stamps)

QOS_PROFILES: dict[str, QoSProfile] = {
    contract.QOS_SENSOR: QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT
    ),
    contract.QOS_COMMAND: QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE
    ),
    contract.QOS_LATCHED: QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    ),
    contract.QOS_EVENTS: QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.RELIABLE
    ),
}


def message_class(type_name: str) -> type:
    """'sensor_msgs/msg/JointState' -> the class."""
    package, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def topic_type(name: str) -> type:
    return message_class(contract.TOPICS[name].type)


def topic_qos(name: str) -> QoSProfile:
    return QOS_PROFILES[contract.TOPICS[name].qos]


def with_depth(qos: QoSProfile, depth: int) -> QoSProfile:
    """The same profile keeping the last `depth` samples."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=qos.reliability,
                      durability=qos.durability)


def reader_qos(name: str, depth: int | None = None) -> QoSProfile:
    """The QoS a subscription of a contract topic asks for: the contract's, keeping `depth`
    samples when given (deeper than the contract's for recorders and probes)."""
    qos = topic_qos(name)
    return qos if depth is None else with_depth(qos, depth)


def best_effort(qos: QoSProfile) -> QoSProfile:
    """The same profile, best effort: a reader of the control chain that wants the newest
    sample. It matches reliable writers too, and spares each sample the acknowledgement
    round trip (a heartbeat out, an acknack back, each a wake-up of a middleware thread)."""
    return QoSProfile(history=qos.history, depth=qos.depth, reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=qos.durability)


def writer_qos(name: str) -> QoSProfile:
    """The QoS a publisher of a contract topic offers: the contract's, with a reliable
    volatile topic's history deepened to contract.RELIABLE_WRITER_DEPTH (resends, see
    there). Latched topics keep 1: a late joiner gets the newest map, not the last ten."""
    qos = topic_qos(name)
    if (qos.reliability != ReliabilityPolicy.RELIABLE or qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
            or qos.depth >= contract.RELIABLE_WRITER_DEPTH):
        return qos
    return with_depth(qos, contract.RELIABLE_WRITER_DEPTH)


def make_publisher(node: Node, name: str) -> Any:
    """A publisher for a contract topic, with the contract's type and writer QoS."""
    return node.create_publisher(topic_type(name), name, writer_qos(name))


def make_subscription(node: Node, name: str, callback: Any, raw: bool = False, depth: int | None = None) -> Any:
    """A subscription for a contract topic, with the contract's type and QoS.

    depth: a deeper reader queue than the contract's (recorders and test probes, which must
    not lose messages when their process falls behind; a control node wants the newest).
    """
    return node.create_subscription(topic_type(name), name, callback, reader_qos(name, depth), raw=raw)


class Diagnostics:
    """Publishes one DiagnosticStatus per state change or error, and logs it."""

    LEVELS: ClassVar[dict[str, bytes]] = {
        "ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN, "error": DiagnosticStatus.ERROR,
    }

    def __init__(self, node: Node, component: str) -> None:
        self._node = node
        self._name = f"{node.get_name()}: {component}"
        self._pub = make_publisher(node, "diagnostics")

    def report(self, level: str, message: str, **values: Any) -> None:
        self.publish(level, message, values)
        # one call site per severity: rclpy raises if a call site's severity changes
        logger = self._node.get_logger()
        if level == "ok":
            logger.info(message)
        elif level == "warn":
            logger.warning(message)
        else:
            logger.error(message)

    def publish(self, level: str, message: str, values: dict[str, Any]) -> None:
        """The status on diagnostics only, not in the log: for periodic reports, which would
        fill the log with a line a second."""
        status = DiagnosticStatus(
            level=self.LEVELS[level],
            name=self._name,
            message=message,
            hardware_id=self._node.get_name(),
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
        )
        array = DiagnosticArray(status=[status])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(array)


def refuse_parameter_changes(node: Node) -> None:
    """Every node reads its parameters once, at start-up: a change at run time (`ros2 param
    set`) is refused with that reason instead of being accepted and ignored. Call it once the
    node has declared all its parameters."""
    from rcl_interfaces.msg import SetParametersResult

    def refuse(params: list[Any]) -> SetParametersResult:
        names = ", ".join(p.name for p in params)
        node.get_logger().warning(f"refused a run-time change of {names}: parameters are read at start-up; "
                                  "restart the node with the new value")
        return SetParametersResult(successful=False,
                                   reason=f"{node.get_name()} reads its parameters at start-up only: restart it "
                                          "with the new value")

    node.add_on_set_parameters_callback(refuse)


# What a node's constructor raises for a bad configuration (a value its validation refuses,
# a missing file, an override of the wrong type or outside its descriptor's range): the
# node ends with status 2 and one line, no traceback (run_node, the simulator's main, the
# single-process graph).
CONFIGURATION_ERRORS: tuple[type[Exception], ...] = (ValueError, FileNotFoundError, InvalidParameterTypeException,
                                                     InvalidParameterValueException)
READ_AT_START_UP = "read at start-up only: a run-time change is refused; restart the node with the new value"
_INT64 = (-(2**63), 2**63 - 1)
# per node: "parameter NAME must be in [lo, hi], got VALUE" of each value declare() found out of range
_OUT_OF_RANGE: weakref.WeakKeyDictionary[Node, list[str]] = weakref.WeakKeyDictionary()


def declare(node: Node, name: str, default: Any, description: str, *, lo: float | None = None,
            hi: float | None = None, dynamic_typing: bool = False) -> Any:
    """Declare a node parameter with its ParameterDescriptor; its value (the override or the default).

    description: one line, what it does and its units; lo, hi: the range of a number (an
    IntegerRange for an int default, a FloatingPointRange for a float; None: unbounded that
    side), no narrower than what the node's own validation accepts; read_only, since every node
    reads its parameters once (refuse_parameter_changes). A value outside the range (NaN too) is
    declared without the range and noted: the node's own validation, which says why, refuses it
    first, and check_ranges(node), called after that validation, refuses whatever it let through.
    """
    descriptor = ParameterDescriptor(description=description, read_only=True, dynamic_typing=dynamic_typing,
                                     additional_constraints=READ_AT_START_UP)
    if lo is not None or hi is not None:
        if isinstance(default, bool) or not isinstance(default, (int, float)):
            raise TypeError(f"parameter {name}: a range needs a numeric default, got {default!r}")
        if isinstance(default, int):
            descriptor.integer_range = [IntegerRange(from_value=_INT64[0] if lo is None else math.ceil(lo),
                                                     to_value=_INT64[1] if hi is None else math.floor(hi))]
        else:
            descriptor.floating_point_range = [FloatingPointRange(from_value=-math.inf if lo is None else float(lo),
                                                                  to_value=math.inf if hi is None else float(hi))]
    try:
        return node.declare_parameter(name, default, descriptor).value
    except InvalidParameterValueException:  # out of range: rclpy refused it before declaring it
        descriptor.integer_range, descriptor.floating_point_range = [], []
        value = node.declare_parameter(name, default, descriptor).value
        bounds = f"[{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"
        _OUT_OF_RANGE.setdefault(node, []).append(f"parameter {name} must be in {bounds}, got {value!r}")
        return value


def declare_table(node: Node, defaults: dict[str, Any], descriptions: dict[str, tuple[str, float | None]],
                  dynamic_typing: bool = False) -> dict[str, Any]:
    """declare() every parameter of `defaults` with its (description, lower bound) from
    `descriptions`; their values by name."""
    return {name: declare(node, name, default, descriptions[name][0], lo=descriptions[name][1],
                          dynamic_typing=dynamic_typing) for name, default in defaults.items()}


def check_ranges(node: Node) -> None:
    """ValueError naming every parameter that declare() found outside its range; call it
    after the node's own validation (whose messages say why)."""
    problems = _OUT_OF_RANGE.pop(node, [])
    if problems:
        raise ValueError("; ".join(problems))


def log_scheduling(node: Node, problem: str | None) -> None:
    """One line at start-up: the scheduling the node runs under, or why not the one asked for."""
    if problem:
        node.get_logger().warning(problem)
    else:
        node.get_logger().info(f"scheduling: {current_scheduling()}")


def run_node(make_node: Callable[[], Node], args: list[str] | None = None) -> None:
    """The main() of every node: init, spin on an explicit executor, clean shutdown.

    Ctrl-C and SIGTERM (ExternalShutdownException) end the spin quietly; a node with a
    close() method (threads, CAN buses) gets it called before it is destroyed. A configuration
    error in the constructor (a ValueError or FileNotFoundError naming it, a parameter override
    of the wrong type or outside its descriptor's range) ends it with status 2 and one line.
    """
    rclpy.init(args=args)
    node = None
    try:
        try:
            node = make_node()
            priority_problem = raise_process_priority()  # every thread the node started; later ones inherit it
        except CONFIGURATION_ERRORS as err:  # say which, exit non-zero
            print(f"{getattr(make_node, '__name__', 'node')}: cannot start: {err}", file=sys.stderr, flush=True)
            raise SystemExit(2) from None
        refuse_parameter_changes(node)
        log_scheduling(node, priority_problem)
        # Everything built at start-up (torch, MuJoCo models, message classes) moves out of
        # the collector's view: a full collection over it stalls a control thread for tens
        # of ms, longer than a control period.
        gc.freeze()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
