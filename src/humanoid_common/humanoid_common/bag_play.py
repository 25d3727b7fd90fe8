"""Replay a rosbag2 (MCAP or sqlite3) at the recorded timing, publishing /clock from it.

    bag_play BAG [--rate R] [--topics TOPIC ...] [--no-clock] [--clock-rate HZ]
             [--wait-for-subscribers] [--wait-timeout S] [--delay S] [--ros-args ...]

Each message is published as the recorded bytes, at  start + (log time - first log time) / R.
While playing, `clock` (rosgraph_msgs/Clock) carries the bag time at --clock-rate Hz, so
nodes started with use_sim_time:=true run on the recording's clock; a /clock topic recorded
in the bag is then not replayed (one clock source). Plays once (no loop). Publishers offer
the recorded QoS (reliability, durability). Ctrl-C stops early, exit 0.
Exit status 2: bad arguments, a missing or unreadable bag, an unknown topic.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from humanoid_common.bag_io import BagError, BagTopic, bag_topics, open_reader, read_messages
from humanoid_common.bag_schedule import Schedule, clock_period_ns, next_wakeup_ns, split_ns, validate_rate

CLOCK_TOPIC = "/clock"


def _rate(text: str) -> float:
    try:
        return validate_rate(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _delay(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"delay must be a number of seconds, got {text!r}") from None
    if not math.isfinite(value) or value < 0.0:
        raise argparse.ArgumentTypeError(f"delay must be finite and >= 0 s, got {text!r}")
    return value


def parse_args(argv: list[str]) -> argparse.Namespace:
    """Command-line arguments (ROS arguments already removed); SystemExit(2) if malformed."""
    parser = argparse.ArgumentParser(
        prog="bag_play", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("bag", type=Path, help="rosbag2 directory (with metadata.yaml)")
    parser.add_argument("-r", "--rate", type=_rate, default=1.0, help="playback speed factor (default 1.0)")
    parser.add_argument("--topics", nargs="+", default=None, metavar="TOPIC",
                        help="replay only these topics (default: all in the bag)")
    parser.add_argument("--no-clock", dest="clock", action="store_false", help="do not publish /clock")
    parser.add_argument("--clock-rate", type=_rate, default=100.0, metavar="HZ",
                        help="/clock messages per wall second (default 100)")
    parser.add_argument("--wait-for-subscribers", action="store_true",
                        help="start only when every replayed topic has a subscriber")
    parser.add_argument("--wait-timeout", type=_rate, default=30.0, metavar="S",
                        help="give up waiting for subscribers after S seconds (default 30)")
    parser.add_argument("-d", "--delay", type=_delay, default=0.0, metavar="S",
                        help="sleep S wall seconds before playing, after any wait for subscribers "
                             "(as ros2 bag play --delay; default 0)")
    return parser.parse_args(argv)


def choose_topics(available: dict[str, BagTopic], wanted: list[str] | None, clock: bool) -> list[str]:
    """The bag topics to replay; BagError naming unknown ones and listing what exists."""
    if wanted is not None:
        # Accept 'joint_states' for '/joint_states': bags store fully qualified names.
        names = [w if w.startswith("/") else "/" + w for w in wanted]
        unknown = [w for w, n in zip(wanted, names, strict=True) if n not in available]
        if unknown:
            raise BagError(f"topic(s) {unknown} not in the bag; it has {sorted(available)}")
    else:
        names = sorted(available)
    if clock:
        # The player is the clock source; a second, recorded /clock would make time jump.
        names = [n for n in names if n != CLOCK_TOPIC]
    return names


class Player:
    """Publishers for the replayed topics and /clock, and the timed publish loop."""

    def __init__(self, topics: dict[str, BagTopic], clock: bool) -> None:
        from rclpy.node import Node

        from humanoid_common import ros_io
        from humanoid_common.bag_qos import replay_qos

        self.node = Node("bag_play")
        self.publishers = {}
        for name, info in topics.items():
            try:
                cls = ros_io.message_class(info.msgtype)
            except (ImportError, AttributeError, ValueError):
                print(f"bag_play: warning: skipping {name}: type {info.msgtype} is not installed", file=sys.stderr)
                continue
            self.publishers[name] = self.node.create_publisher(cls, name, replay_qos(info.offered_qos))
        self.clock_pub = ros_io.make_publisher(self.node, "clock") if clock else None

    def wait_for_subscribers(self, timeout: float) -> bool:
        """Block until every replayed topic has a matched subscriber (True) or timeout (False)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if all(p.get_subscription_count() > 0 for p in self.publishers.values()):
                return True
            time.sleep(0.01)
        return False

    def publish_clock(self, bag_ns: int) -> None:
        from rosgraph_msgs.msg import Clock

        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = split_ns(bag_ns)
        self.clock_pub.publish(msg)  # type: ignore[union-attr]

    def play(self, messages, rate: float, clock_rate: float) -> int:  # type: ignore[no-untyped-def]
        """Publish (topic, log_ns, bytes) at their due wall times; return the count published."""
        period = clock_period_ns(clock_rate)
        schedule: Schedule | None = None
        next_clock: int | None = None
        count = 0
        for topic, log_ns, data in messages:
            if topic not in self.publishers:
                continue
            if schedule is None:
                schedule = Schedule(log_ns, time.monotonic_ns(), rate)
                next_clock = schedule.wall_start_ns if self.clock_pub else None
            next_clock = self._wait_until(schedule, schedule.wall_due(log_ns), next_clock, period)
            self.publishers[topic].publish(data)  # the recorded bytes, unchanged
            count += 1
        self._flush()
        return count

    def _flush(self, timeout_s: float = 2.0) -> None:
        """Let reliable subscribers acknowledge the last messages before the process exits."""
        from rclpy.duration import Duration

        for pub in self.publishers.values():
            pub.wait_for_all_acked(Duration(nanoseconds=int(timeout_s * 1e9)))

    def _wait_until(self, schedule: Schedule, due: int, next_clock: int | None, period: int) -> int | None:
        """Sleep until `due`, publishing /clock ticks that fall before it; the next tick time."""
        while True:
            now = time.monotonic_ns()
            if next_clock is not None and now >= next_clock:
                self.publish_clock(schedule.bag_time(now))
                next_clock += period * max(1, (now - next_clock) // period + 1)  # skip missed ticks
            if now >= due:
                return next_clock
            time.sleep(max(0, next_wakeup_ns(due, next_clock) - now) / 1e9)


def main(argv: list[str] | None = None) -> int:
    from rclpy.utilities import remove_ros_args

    full = sys.argv if argv is None else argv
    args = parse_args(remove_ros_args(full)[1:])
    try:
        reader = open_reader(args.bag)
        available = bag_topics(reader)
        names = choose_topics(available, args.topics, args.clock)
    except BagError as err:
        print(f"bag_play: error: {err}", file=sys.stderr)
        return 2
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=full)
    player = Player({n: available[n] for n in names}, args.clock)
    try:
        if args.wait_for_subscribers and not player.wait_for_subscribers(args.wait_timeout):
            print(f"bag_play: warning: not every topic has a subscriber after {args.wait_timeout} s; "
                  "playing anyway", file=sys.stderr)
        # A publisher that has matched a subscriber is not proof that the subscriber has
        # matched the publisher: best-effort samples sent before it has are dropped on arrival.
        time.sleep(args.delay)
        print(f"bag_play: playing {args.bag} ({len(player.publishers)} topics) at rate {args.rate}", flush=True)
        count = player.play(read_messages(reader, list(player.publishers)), args.rate, args.clock_rate)
        print(f"bag_play: published {count} messages", flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        print("bag_play: stopped", flush=True)
    finally:
        reader.close()
        player.node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
