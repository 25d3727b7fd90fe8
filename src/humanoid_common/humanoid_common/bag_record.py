"""Record topics into a standard rosbag2 (MCAP or sqlite3) with the rosbags library.

    bag_record [-o OUTPUT] [-s mcap|sqlite3] [TOPIC ...] [--exclude REGEX]
               [--discovery-period S] [--ros-args -p use_sim_time:=true ...]

With no TOPIC, every topic in the graph is recorded, including ones that appear later
(the graph is polled every --discovery-period seconds). Messages are received serialized
(raw subscriptions) and written as-is, so the bag holds exactly the bytes on the wire.
Log time is the receive time on the recorder's clock: system time, or /clock when
use_sim_time is true (as `ros2 bag record --use-sim-time`; messages before the first /clock
are stamped 0). Ctrl-C (SIGINT) or SIGTERM stops, finalises the bag and exits 0. At the
end, per topic whose messages carry a stamp, the messages received and those missing by
their stamps (humanoid_common.bag_gaps: header stamps, and gait_phase's stamp field) go to
the log and to the bag's metadata.
Exit status 2: bad arguments or an output that cannot be created.
"""

from __future__ import annotations

import argparse
import re
import signal
import sys
import threading
import time
from datetime import datetime
from pathlib import Path

from humanoid_common.bag_gaps import GapCount, stamp_reader
from humanoid_common.bag_io import DEFAULT_STORAGE, STORAGES, BagError, BagWriter
from humanoid_common.scheduling import current_scheduling, raise_process_priority

FLUSH_PERIOD = 1.0  # s: what a killed recorder can lose at most (BagWriter.flush)
DRAIN_S = 0.3  # after a stop request, keep taking already-received messages this long
FIRST_MESSAGE = "bag_record: first message on"  # printed once per topic


def parse_args(argv: list[str]) -> argparse.Namespace:
    """Command-line arguments (ROS arguments already removed); SystemExit(2) if malformed."""
    parser = argparse.ArgumentParser(
        prog="bag_record", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("topics", nargs="*", metavar="TOPIC", help="topics to record (default: all)")
    parser.add_argument("-o", "--output", type=Path, default=None,
                        help="bag directory to create (default: rosbag2_YYYY_MM_DD-HH_MM_SS)")
    parser.add_argument("-s", "--storage", choices=sorted(STORAGES), default=DEFAULT_STORAGE,
                        help=f"storage format (default: {DEFAULT_STORAGE})")
    parser.add_argument("-e", "--exclude", type=_regex, default=None, metavar="REGEX",
                        help="do not record topics whose full name matches this regular expression")
    parser.add_argument("--discovery-period", type=_positive, default=0.2, metavar="S",
                        help="seconds between graph polls for new topics (default: 0.2)")
    args = parser.parse_args(argv)
    if args.output is None:
        args.output = Path(datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S"))
    return args


def _regex(text: str) -> re.Pattern[str]:
    try:
        return re.compile(text)
    except re.error as err:
        raise argparse.ArgumentTypeError(f"invalid regular expression {text!r}: {err}") from err


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0.0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
    return value


def selected(topic: str, wanted: set[str] | None, exclude: re.Pattern[str] | None) -> bool:
    """Whether a fully qualified topic is recorded; hidden topics only when asked for by name."""
    if wanted is not None:
        return topic in wanted
    if any(part.startswith("_") for part in topic.split("/")):
        return False  # hidden (e.g. action internals), as rosbag2 without --include-hidden-topics
    return exclude is None or not exclude.search(topic)


class Recorder:
    """The recording node: discovers topics, subscribes raw, writes with receive time."""

    def __init__(self, writer: BagWriter, topics: list[str], exclude: re.Pattern[str] | None,
                 discovery_period: float) -> None:
        from rclpy.node import Node

        self.node = Node("bag_record")
        self.writer = writer
        self.exclude = exclude
        # Names given relative resolve against the recorder's namespace, like rosbag2.
        self.wanted = {self.node.resolve_topic_name(t) for t in topics} if topics else None
        self._subscriptions: dict[str, object] = {}
        self.gaps: dict[str, GapCount] = {}  # topics whose messages carry a stamp
        self._refused: set[str] = set()
        self._seen: set[str] = set()  # topics with a message written
        self.node.create_timer(discovery_period, self.discover)
        self.discover()

    def discover(self) -> None:
        """Subscribe to each selected topic not yet recorded that has a publisher."""
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self._subscriptions or topic in self._refused:
                continue
            if not selected(topic, self.wanted, self.exclude):
                continue
            publishers = self.node.get_publishers_info_by_topic(topic)
            if publishers:
                self._subscribe(topic, types, publishers)

    def _subscribe(self, topic: str, types: list[str], publishers: list) -> None:  # type: ignore[type-arg]
        from humanoid_common.bag_qos import subscription_qos, to_bag_qos
        from humanoid_common.ros_io import message_class

        msgtype = types[0]
        if len(types) > 1:
            self._warn(f"{topic} has several types {types}; recording {msgtype}")
        offered = [p.qos_profile for p in publishers if p.topic_type == msgtype]
        try:
            cls = message_class(msgtype)
        except (ImportError, AttributeError, ValueError):
            return self._refuse(topic, f"type {msgtype} is not installed here")
        if not self.writer.add_topic(topic, msgtype, [to_bag_qos(q) for q in offered]):
            return self._refuse(topic, f"no message definition for {msgtype}")

        fields = list(cls.get_fields_and_field_types().items())
        stamp_of = stamp_reader(msgtype, bool(fields) and fields[0] == ("header", "std_msgs/Header"))

        def on_message(data: bytes, topic: str = topic) -> None:
            # Receive time on the node clock (system, or /clock with use_sim_time).
            self.writer.write(topic, self.node.get_clock().now().nanoseconds, data)
            if stamp_of is not None and (stamp := stamp_of(data)) is not None:
                self.gaps.setdefault(topic, GapCount()).add(stamp)  # judged once a stamp is read
            if topic not in self._seen:  # says the subscription has matched (walk_demo waits for it)
                self._seen.add(topic)
                print(f"{FIRST_MESSAGE} {topic}", flush=True)

        self._subscriptions[topic] = self.node.create_subscription(
            cls, topic, on_message, subscription_qos(offered), raw=True
        )
        print(f"bag_record: recording {topic} [{msgtype}]", flush=True)
        return None

    def _refuse(self, topic: str, why: str) -> None:
        self._refused.add(topic)
        self._warn(f"not recording {topic}: {why}")

    def _warn(self, text: str) -> None:
        print(f"bag_record: warning: {text}", file=sys.stderr, flush=True)


def _install_stop_handlers(stop: threading.Event) -> None:
    def on_signal(_signum: int, _frame: object) -> None:
        stop.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)


def record(recorder: Recorder, stop: threading.Event) -> None:
    """Spin until stop is set, then take what already arrived (DDS queues) before closing."""
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=recorder.node.context)
    executor.add_node(recorder.node)
    next_flush = time.monotonic() + FLUSH_PERIOD
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.1)
        if time.monotonic() >= next_flush:  # a crash loses at most the last FLUSH_PERIOD (bag_recover)
            recorder.writer.flush()
            next_flush += FLUSH_PERIOD
    end = time.monotonic() + DRAIN_S
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)
    executor.shutdown()


def report_gaps(gaps: dict[str, GapCount], writer: BagWriter) -> None:
    """Per topic with stamps (bag_gaps.stamp_reader): received and missing (by the stamps) in the log, and
    the same in the bag's metadata (custom_data 'gaps', one line per topic)."""
    summaries = {topic: gaps[topic].summary() for topic in sorted(gaps)}
    lines = [summary.line(topic) for topic, summary in summaries.items()]
    for line in lines:
        print(f"bag_record: {line}", flush=True)
    missing = sum(summary.missing for summary in summaries.values())
    print(f"bag_record: {missing} messages missing by their stamps on {len(gaps)} stamped topics", flush=True)
    writer.set_custom_data("gaps", "\n".join(lines))


def main(argv: list[str] | None = None) -> int:
    from rclpy.utilities import remove_ros_args

    full = sys.argv if argv is None else argv
    args = parse_args(remove_ros_args(full)[1:])
    try:
        writer = BagWriter(args.output, args.storage)
    except BagError as err:
        print(f"bag_record: error: {err}", file=sys.stderr)
        return 2
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    # Our own handlers: the default one would shut the context down before we drain.
    stop = threading.Event()
    rclpy.init(args=full, signal_handler_options=SignalHandlerOptions.NO)
    _install_stop_handlers(stop)
    recorder = None
    try:
        print(f"bag_record: writing {args.storage} bag {args.output}; Ctrl-C to stop", flush=True)
        recorder = Recorder(writer, args.topics, args.exclude, args.discovery_period)
        # beside a real-time graph the recorder needs a priority too, or the FIFO nodes leave it
        # too little CPU to take the sensor samples before the next replace them (best effort):
        # HUMANOID_RT_PRIORITY below the graph's (docs/rosbags.md); nice -10 without one
        problem = raise_process_priority()
        print(f"bag_record: {problem or 'scheduling: ' + current_scheduling()}", flush=True)
        record(recorder, stop)
    finally:
        if recorder is not None:
            report_gaps(recorder.gaps, writer)
        writer.close()  # always finalise: a bag without metadata.yaml is unreadable
        if recorder is not None:
            recorder.node.destroy_node()
        rclpy.try_shutdown()
    total = sum(writer.counts.values())
    print(f"bag_record: wrote {total} messages on {len(writer.counts)} topics to {args.output}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
