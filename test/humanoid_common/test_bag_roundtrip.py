"""bag_record and bag_play as separate processes: byte-identical round trip, timing, /clock."""

from __future__ import annotations

import itertools
import statistics
import time
from pathlib import Path

import pytest
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.rosbag2 import Reader

from humanoid_common import bag_play, bag_record
from humanoid_common.bag_io import BagWriter

# Reliable with room for the whole burst: this test is about bytes, not about lossy QoS.
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
N = 12  # messages per topic
PERIOD_S = 0.05
# On 2 shared cores a single message can be scheduled late by tens of ms (measured up to
# 80 ms once under load), so the typical error is held tight and the worst one loosely.
MEDIAN_TOLERANCE_S = 0.02
MAX_TOLERANCE_S = 0.25
DELAY_S = 1.0  # bag_play --delay in the sqlite3 test


def twist(i: int) -> object:
    from geometry_msgs.msg import Twist

    msg = Twist()
    msg.linear.x, msg.linear.y = 0.1 * i, -0.02 * i
    return msg


def joint_state(i: int) -> object:
    from sensor_msgs.msg import JointState

    msg = JointState(name=["right_knee", "left_knee"], position=[0.01 * i, -0.01 * i], velocity=[0.0, 1.0])
    msg.header.stamp.sec, msg.header.frame_id = i, "base_link"
    return msg


def bag_contents(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    out: dict[str, list[tuple[int, bytes]]] = {}
    with Reader(path) as reader:
        for conn, t, data in reader.messages():
            out.setdefault(conn.topic, []).append((t, bytes(data)))
    return out


class RawSink:
    """Raw subscriptions on the probe: bytes and receive time (s) per topic, plus /clock values."""

    def __init__(self, probe, topics: dict[str, type]) -> None:  # type: ignore[no-untyped-def]
        from rosgraph_msgs.msg import Clock

        from humanoid_common import ros_io

        self.got: dict[str, list[tuple[float, bytes]]] = {t: [] for t in topics}
        # arrival = the middleware's receive time (ns, system clock), not the callback's: the
        # pytest process holding the probe can stall for a few hundred ms (garbage collection
        # with torch and MuJoCo loaded) and would then see a burst of late "arrivals"
        for topic, cls in topics.items():
            probe.node.create_subscription(
                cls, topic, lambda data, info, t=topic: self.got[t].append((1e-9 * info["received_timestamp"], data)),
                RELIABLE, raw=True,
            )
        self.clock: list[int] = []
        probe.node.create_subscription(
            Clock, "clock", lambda m: self.clock.append(m.clock.sec * 10**9 + m.clock.nanosec),
            ros_io.topic_qos("clock"),
        )

    def complete(self, counts: dict[str, int]) -> bool:
        return all(len(self.got[t]) >= n for t, n in counts.items())


def assert_timing(arrivals: list[float], log_times: list[int], rate: float) -> None:
    """Each gap between consecutive messages matches the recorded gap / rate (median), none
    is far off (max). Gaps rather than offsets from the first message: one stall of a loaded
    machine then costs one gap, instead of shifting every later message."""
    gaps = zip(itertools.pairwise(arrivals), itertools.pairwise(log_times), strict=True)
    errors = [abs((a1 - a0) - (t1 - t0) / 1e9 / rate) for (a0, a1), (t0, t1) in gaps]
    shown = [round(e, 3) for e in errors]
    assert statistics.median(errors) < MEDIAN_TOLERANCE_S, f"replay timing errors (s): {shown}"
    assert max(errors) < MAX_TOLERANCE_S, f"replay timing errors (s): {shown}"


def test_record_then_play_is_byte_identical_and_timed(start_node, probe, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from geometry_msgs.msg import Twist
    from sensor_msgs.msg import JointState

    bag = tmp_path / "walk"
    recorder = start_node("humanoid_common", "bag_record", args=["-o", str(bag), "cmd_vel", "joint_states"])
    pubs = {"/cmd_vel": probe.node.create_publisher(Twist, "cmd_vel", RELIABLE),
            "/joint_states": probe.node.create_publisher(JointState, "joint_states", RELIABLE)}
    for topic in pubs:
        probe.wait_for_subscribers(topic, timeout=20.0)
    sent: dict[str, list[object]] = {t: [] for t in pubs}
    for i in range(N):
        for topic, make in (("/cmd_vel", twist), ("/joint_states", joint_state)):
            msg = make(i)
            sent[topic].append(msg)
            pubs[topic].publish(msg)
        time.sleep(PERIOD_S)  # the recorded timing the replay must reproduce
    for topic, pub in pubs.items():
        assert pub.wait_for_all_acked(Duration(seconds=5)), f"recorder did not acknowledge {topic}"
    assert recorder.stop() == 0, recorder.log()
    assert "wrote" in recorder.log_path.read_text()
    # the stamped stream (1 s apart) arrived whole; cmd_vel has no header to judge
    assert f"/joint_states: {N} received, 0 missing by their stamps" in recorder.log_path.read_text()
    assert "0 messages missing by their stamps on 1 stamped topics" in recorder.log_path.read_text()
    assert f"/joint_states: {N} received, 0 missing" in (bag / "metadata.yaml").read_text()  # custom_data: gaps

    recorded = bag_contents(bag)
    # The bag holds what came over the wire. Compare it to what was published as messages:
    # rclpy leaves CDR alignment padding uninitialised, so two serialisations of one message
    # can differ in padding bytes (seen after JointState's frame_id) while being equal.
    types = {"/cmd_vel": Twist, "/joint_states": JointState}
    for topic in pubs:
        got = [deserialize_message(d, types[topic]) for _, d in recorded[topic]]
        assert got == sent[topic], f"{topic}: recorded messages differ"
    for pub in pubs.values():
        probe.node.destroy_publisher(pub)  # only the player publishes from here on

    sink = RawSink(probe, {"/cmd_vel": Twist, "/joint_states": JointState})
    player = start_node("humanoid_common", "bag_play", args=[str(bag), "--wait-for-subscribers"])
    probe.spin_until(lambda: sink.complete({t: N for t in pubs}), 30.0, "every replayed message")
    for topic in pubs:
        # Through the bag, byte for byte: the player publishes the recorded bytes as they are.
        assert [d for _, d in sink.got[topic]] == [d for _, d in recorded[topic]], f"{topic}: replayed bytes differ"
        assert_timing([a for a, _ in sink.got[topic]], [t for t, _ in recorded[topic]], rate=1.0)
    probe.spin_until(lambda: not player.alive(), 10.0, "the player to finish")
    assert player.stop() == 0, player.log()
    # /clock ran over the bag's time span, never backwards.
    first = min(t for v in recorded.values() for t, _ in v)
    last = max(t for v in recorded.values() for t, _ in v)
    assert len(sink.clock) >= 10
    assert sink.clock == sorted(sink.clock)
    assert first <= sink.clock[0] and sink.clock[-1] <= last + 20_000_000


def test_sqlite3_bag_plays_at_double_rate_without_clock_after_its_delay(start_node, probe, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from geometry_msgs.msg import Twist

    from humanoid_common.bag_qos import to_bag_qos

    bag = tmp_path / "sq"
    writer = BagWriter(bag, "sqlite3")
    writer.add_topic("/cmd_vel", "geometry_msgs/msg/Twist", [to_bag_qos(RELIABLE)])
    writer.add_topic("/other", "geometry_msgs/msg/Twist", [to_bag_qos(RELIABLE)])
    sent = [serialize_message(twist(i)) for i in range(10)]
    times = [5_000_000_000 + i * 100_000_000 for i in range(10)]  # 0.9 s of bag time
    for t, data in zip(times, sent, strict=True):
        writer.write("/cmd_vel", t, data)
        writer.write("/other", t, data)
    writer.close()

    sink = RawSink(probe, {"/cmd_vel": Twist})
    player = start_node("humanoid_common", "bag_play",
                        args=[str(bag), "--rate", "2.0", "--no-clock", "--topics", "cmd_vel", "--wait-for-subscribers",
                              "--delay", str(DELAY_S)])
    probe.spin_until(lambda: probe.node.count_publishers("/cmd_vel") > 0, 30.0, "the player's publisher")
    matched = time.time()
    probe.spin_until(lambda: sink.complete({"/cmd_vel": 10}), 30.0, "the replayed sqlite3 messages")
    # the player saw the match no earlier than the probe did, then slept --delay: without
    # the sleep the first message follows the match within milliseconds
    assert sink.got["/cmd_vel"][0][0] - matched > 0.5 * DELAY_S, (matched, sink.got["/cmd_vel"][0][0])
    assert [d for _, d in sink.got["/cmd_vel"]] == sent
    assert_timing([a for a, _ in sink.got["/cmd_vel"]], times, rate=2.0)
    probe.spin_until(lambda: not player.alive(), 10.0, "the player to finish")
    assert player.stop() == 0, player.log()
    assert "published 10 messages" in player.log_path.read_text()  # the topic filter left /other out
    assert sink.clock == []


@pytest.mark.parametrize(
    ("main", "argv", "expected"),
    [
        (bag_record.main, ["bag_record", "-s", "zip"], "invalid choice: 'zip'"),
        (bag_record.main, ["bag_record", "--discovery-period", "0"], "must be a finite number > 0"),
        (bag_record.main, ["bag_record", "--exclude", "(["], "invalid regular expression"),
        (bag_play.main, ["bag_play"], "the following arguments are required: bag"),
        (bag_play.main, ["bag_play", "x", "--rate", "-2"], "rate must be finite and > 0"),
        (bag_play.main, ["bag_play", "x", "--clock-rate", "nan"], "must be finite and > 0"),
        (bag_play.main, ["bag_play", "x", "--delay", "-1"], "delay must be finite and >= 0 s"),
        (bag_play.main, ["bag_play", "x", "--delay", "soon"], "delay must be a number of seconds"),
    ],
)
def test_malformed_arguments_are_usage_errors(main, argv: list[str], expected: str, capsys) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    assert expected in capsys.readouterr().err


def test_bad_bag_and_output_paths_give_a_clear_error(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert bag_play.main(["bag_play", str(tmp_path / "missing")]) == 2
    assert "bag_play: error: bag" in capsys.readouterr().err
    (tmp_path / "taken").mkdir()
    assert bag_record.main(["bag_record", "-o", str(tmp_path / "taken")]) == 2
    assert "exists already" in capsys.readouterr().err
    writer = BagWriter(tmp_path / "b", "mcap")
    writer.add_topic("/cmd_vel", "geometry_msgs/msg/Twist", [])
    writer.close()
    assert bag_play.main(["bag_play", str(tmp_path / "b"), "--topics", "odom"]) == 2
    assert "['odom'] not in the bag" in capsys.readouterr().err
