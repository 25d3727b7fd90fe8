"""Writing rosbag2 in both storage formats and reading it back with rosbags' own reader."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosbags.interfaces import QosDurability, QosReliability
from rosbags.rosbag2 import Reader

from humanoid_common import bag_qos
from humanoid_common.bag_io import BagError, BagWriter, bag_topics, open_reader, read_messages, storage_plugin


def twist_bytes(i: int) -> bytes:
    from geometry_msgs.msg import Twist

    msg = Twist()
    msg.linear.x = 0.1 * i
    msg.linear.y = -0.05 * i
    return serialize_message(msg)


def write_bag(path: Path, storage: str, n: int = 5) -> list[bytes]:
    reliable = bag_qos.to_bag_qos(QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
    writer = BagWriter(path, storage)
    assert writer.add_topic("/cmd_vel", "geometry_msgs/msg/Twist", [reliable])
    sent = [twist_bytes(i) for i in range(n)]
    for i, data in enumerate(sent):
        writer.write("/cmd_vel", 1_000_000_000 + i * 50_000_000, data)
    writer.close()
    return sent


@pytest.mark.parametrize(("storage", "suffix"), [("mcap", ".mcap"), ("sqlite3", ".db3")])
def test_both_storages_read_back_byte_identical(tmp_path: Path, storage: str, suffix: str) -> None:
    path = tmp_path / f"bag_{storage}"
    sent = write_bag(path, storage)
    assert (path / "metadata.yaml").is_file()
    assert any(p.suffix == suffix for p in path.iterdir())
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert (info["version"], info["storage_identifier"], info["message_count"]) == (9, storage, 5)
    topic = info["topics_with_message_count"][0]["topic_metadata"]
    assert topic["offered_qos_profiles"][0]["reliability"] == "reliable"
    with Reader(path) as reader:  # rosbags' reader, independent of our helpers
        (conn,) = reader.connections
        assert (conn.topic, conn.msgtype, conn.msgcount) == ("/cmd_vel", "geometry_msgs/msg/Twist", 5)
        assert conn.digest.startswith("RIHS01_")
        assert conn.ext.offered_qos_profiles[0].reliability == QosReliability.RELIABLE
        got = [(t, bytes(d)) for _, t, d in reader.messages()]
    assert [d for _, d in got] == sent
    assert [t for t, _ in got] == [1_000_000_000 + i * 50_000_000 for i in range(5)]


def test_our_reader_helpers(tmp_path: Path) -> None:
    sent = write_bag(tmp_path / "b", "sqlite3")
    reader = open_reader(tmp_path / "b")
    topics = bag_topics(reader)
    assert topics["/cmd_vel"].count == 5
    assert [d for _, _, d in read_messages(reader, ["/cmd_vel"])] == sent
    assert list(read_messages(reader, ["/other"])) == []
    reader.close()


def test_writer_refuses_bad_storage_and_existing_output(tmp_path: Path) -> None:
    with pytest.raises(BagError, match=r"storage 'bag' is not one of \['mcap', 'sqlite3'\]"):
        storage_plugin("bag")
    (tmp_path / "exists").mkdir()
    with pytest.raises(BagError, match="exists already"):
        BagWriter(tmp_path / "exists", "mcap")
    with pytest.raises(BagError, match="does not exist"):
        BagWriter(tmp_path / "no" / "such" / "dir", "mcap")


def test_reader_explains_a_bad_path(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="does not exist"):
        open_reader(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match=r"no metadata\.yaml"):
        open_reader(tmp_path / "empty")


def test_qos_conversion_and_adaptation() -> None:
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL, deadline=Duration(seconds=2**31))
    best_effort = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    q = bag_qos.to_bag_qos(latched)
    assert (q.reliability, q.durability, q.depth) == (QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, 1)
    # rmw's "infinite" is written the way Jazzy's rosbag2 writes it; "default" (0) stays 0.
    assert q.deadline.sec * 10**9 + q.deadline.nsec == bag_qos.INFINITE_NS
    assert (q.lifespan.sec, q.lifespan.nsec) == (0, 0)
    # One best-effort publisher makes the recorder subscribe best effort (else it would not match).
    assert bag_qos.subscription_qos([latched, best_effort]).reliability == ReliabilityPolicy.BEST_EFFORT
    sub = bag_qos.subscription_qos([latched])
    assert (sub.reliability, sub.durability) == (ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL)
    replay = bag_qos.replay_qos([q])
    assert (replay.reliability, replay.durability) == (ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL)
    assert bag_qos.replay_qos([bag_qos.to_bag_qos(best_effort)]).reliability == ReliabilityPolicy.BEST_EFFORT
