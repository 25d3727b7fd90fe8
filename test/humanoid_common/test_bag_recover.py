"""A bag whose recorder died before closing it: everything up to the last flush is read back,
by the project's reader (recovered into a complete bag) and by the `mcap` package."""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rosbags.typesys import Stores, get_typestore

from humanoid_common.bag_io import BagError, BagWriter, open_reader, read_messages
from humanoid_common.bag_recover import RECOVERED_SUFFIX, main, read_crashed
from humanoid_common.testing import next_domain_id, ros_env

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
STRING = "std_msgs/msg/String"


def _text(i: int) -> bytes:
    return TYPESTORE.serialize_cdr(TYPESTORE.types[STRING](data=f"message {i}"), STRING)


def _crash_copy(bag: Path, into: Path) -> Path:
    """The bag directory as a crash would leave it: what is on disk now, nothing closed."""
    shutil.copytree(bag, into)
    return into


def test_what_was_flushed_is_recovered_and_what_was_not_is_not(tmp_path: Path) -> None:
    writer = BagWriter(tmp_path / "live", "mcap")
    writer.add_topic("/chatter", STRING, ())
    for i in range(30):
        writer.write("/chatter", 1_000 + i, _text(i))
    assert writer.flush() == 30
    for i in range(30, 45):  # written, not flushed: still in the writer's memory
        writer.write("/chatter", 1_000 + i, _text(i))
    crashed = _crash_copy(tmp_path / "live", tmp_path / "crashed")
    writer.close()
    assert [(t, m, ts) for t, m, ts, _ in read_crashed(next(crashed.glob("*.mcap")))] == \
        [("/chatter", STRING, 1_000 + i) for i in range(30)]  # the mcap package's stream reader
    reader = open_reader(crashed)  # recovered beside it, then read as any bag
    try:
        messages = list(read_messages(reader))
    finally:
        reader.close()
    assert [(topic, ts, data) for topic, ts, data in messages] == [("/chatter", 1_000 + i, _text(i)) for i in range(30)]
    assert (tmp_path / f"crashed{RECOVERED_SUFFIX}" / "metadata.yaml").is_file()


def test_a_bag_killed_before_its_first_flush_or_a_closed_bag_is_not_recovered(tmp_path: Path,
                                                                            capsys: pytest.CaptureFixture[str]) -> None:
    writer = BagWriter(tmp_path / "live", "mcap")
    writer.add_topic("/chatter", STRING, ())
    writer.write("/chatter", 1, _text(0))
    crashed = _crash_copy(tmp_path / "live", tmp_path / "crashed")
    writer.close()
    assert main([str(crashed)]) == 2 and "before its first flush" in capsys.readouterr().err
    assert main([str(tmp_path / "live")]) == 2 and "not an unclosed MCAP bag" in capsys.readouterr().err
    with pytest.raises(BagError, match="before its first flush"):
        open_reader(crashed)


@pytest.mark.ros
@pytest.mark.slow
def test_a_sigkilled_recorder_leaves_every_message_up_to_its_last_flush(tmp_path: Path) -> None:
    """bag_record flushes once a second (FLUSH_PERIOD): a publisher counts 0, 1, 2, ... at
    50 Hz, the recorder is killed after 3.5 s; the recovered bag is an unbroken run 0..k
    covering at least all but the last 1.5 s of what was published."""
    import rclpy
    from rclpy.context import Context
    from std_msgs.msg import String

    domain = next_domain_id()
    bag = tmp_path / "bag"
    log = (tmp_path / "record.log").open("w")
    recorder = subprocess.Popen([sys.executable, "-m", "humanoid_common.bag_record", "-o", str(bag), "/chatter"],
                                stdout=log, stderr=subprocess.STDOUT, env=ros_env(domain))
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node("talker", context=context)
    pub = node.create_publisher(String, "chatter", 100)
    sent = 0
    try:
        deadline = time.monotonic() + 30.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert pub.get_subscription_count() == 1, "the recorder never subscribed"
        time.sleep(0.5)  # the match is seen from both sides
        end = time.monotonic() + 3.5
        while time.monotonic() < end:
            pub.publish(String(data=str(sent)))
            sent += 1
            time.sleep(0.02)
        recorder.send_signal(signal.SIGKILL)
        recorder.wait(timeout=10)
    finally:
        if recorder.poll() is None:
            recorder.kill()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        log.close()
    reader = open_reader(bag)
    try:
        numbers = [int(TYPESTORE.deserialize_cdr(data, STRING).data) for _, _, data in read_messages(reader)]
    finally:
        reader.close()
    assert numbers == list(range(len(numbers))), "a gap or a reorder in the recovered run"
    assert len(numbers) >= sent - 1.5 * 50, (len(numbers), sent)
