"""bag_record beside the real-time graph (config/graph.yaml, nodes under SCHED_FIFO) and a busy
process: the bag holds every command-path message the nodes published, and the sensors within
the documented best-effort budget (docs/rosbags.md, "What a bag holds")."""

from __future__ import annotations

import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from humanoid_common.bag_gaps import GapCount, array_stamp_ns, header_stamp_ns
from humanoid_common.bag_io import open_reader, read_messages
from humanoid_common.contract import SENSOR_RATE
from humanoid_common.publish_counts import Published
from humanoid_common.realtime_run import RunReport, run_graph
from humanoid_common.scheduling import RT_PRIORITY_ENV
from humanoid_common.testing import next_domain_id, ros_env

WALK_POLICY = Path(__file__).resolve().parents[2] / "src/rl_locomotion_policy/policies/walk/policy.pt"
COMMANDS = ("/joint_targets", "/desired_steps", "/gait_phase")  # reliable: every message must be in the bag
SENSORS = ("/joint_states", "/imu/data")  # best effort at 500 Hz
RECORDER_PRIORITY = 39  # SCHED_FIFO, just below the graph's nodes (config/graph.yaml: 40)
SENSOR_LOSS_BUDGET = 0.05  # share of sensor samples a bag may miss in the window (docs/rosbags.md)
WALK_S = 15.0
MIN_WINDOW_MESSAGES = 1000  # 10 s of the 100 Hz chain between the two reports compared


def stamps_by_topic(bag: Path) -> dict[str, list[int]]:
    """Each recorded topic's message stamps (ns) in the order the recorder received them."""
    out: dict[str, list[int]] = {}
    reader = open_reader(bag)
    try:
        for topic, _, data in read_messages(reader):
            stamp = array_stamp_ns(data) if topic == "/gait_phase" else header_stamp_ns(data)
            if stamp is not None:
                out.setdefault(topic, []).append(stamp)
    finally:
        reader.close()
    return out


def window(reports: list[dict[str, Published]], topic: str, first_recorded_ns: int) -> tuple[Published, Published]:
    """The first report whose last counted message the recorder already had (so it had matched
    and takes every later one) and the last report the probe received."""
    name = topic.lstrip("/")
    counts = [r[name] for r in reports if name in r]
    matched = [c for c in counts if c.last_stamp_ns >= first_recorded_ns]
    assert matched, f"no report of {name} after the recorder's first message: {counts[-3:]}"
    return matched[0], counts[-1]


def sensor_loss(stamps: list[int], start_ns: int, end_ns: int) -> tuple[int, int]:
    """(received, missing by their stamps) of a 500 Hz stream inside (start, end]."""
    gaps = GapCount()
    for stamp in stamps:
        if start_ns < stamp <= end_ns:
            gaps.add(stamp)
    summary = gaps.summary()
    return summary.received, summary.missing


def start_recorder(bag: Path, domain_id: int, log: Path) -> subprocess.Popen[bytes]:
    with open(log, "w", encoding="utf-8") as out:
        return subprocess.Popen([sys.executable, "-m", "humanoid_common.bag_record", "-o", str(bag),
                                 *COMMANDS, *SENSORS], stdout=out, stderr=subprocess.STDOUT,
                                env={**ros_env(domain_id), RT_PRIORITY_ENV: str(RECORDER_PRIORITY)})


def stop(proc: subprocess.Popen[bytes], how: signal.Signals, timeout: float) -> int:
    proc.send_signal(how)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait()


@dataclass(frozen=True)
class Walk:
    """One recorded walk: the probe's report (with the nodes' count reports) and the bag's stamps."""

    report: RunReport
    stamps: dict[str, list[int]]


@pytest.fixture(scope="module")
def walk(tmp_path_factory: pytest.TempPathFactory) -> Walk:
    """The window: the recorder is started before the graph, but a node may still publish
    before the recorder's subscription has matched its writer (discovery takes a variable
    time on a loaded machine), and those messages are rightly not in the bag. So the check
    is made between two of the node's own 1 Hz count reports (publish_counts): the first
    whose last counted message is already in the bag (the subscription had matched by then,
    and a reliable reader then receives every later message of that writer) and the last
    the probe received during the walk. Each report names the stamp of the last message it
    counts, taken under the node's lock, and the chain's stamps rise with each period, so
    the messages published between the two reports are exactly those stamped in
    (first.last_stamp, last.last_stamp]. One walk serves both tests (a minute of the machine)."""
    tmp_path = tmp_path_factory.mktemp("bag_under_load")
    domain = next_domain_id()
    bag = tmp_path / "walk"
    recorder = start_recorder(bag, domain, tmp_path / "bag_record.log")
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        report = run_graph(domain, WALK_S, log=tmp_path / "launch.log")
    finally:
        busy.kill()
        busy.wait()
        status = stop(recorder, signal.SIGINT, 30.0)
    print("\n".join(report.lines()))
    assert status == 0, (tmp_path / "bag_record.log").read_text()[-2000:]
    assert report.trips == [] and not report.fell, report.lines()
    return Walk(report, stamps_by_topic(bag))


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.realtime
@pytest.mark.skipif(not WALK_POLICY.is_file(), reason="no walking policy committed")
def test_every_command_path_message_published_in_the_window_is_in_the_bag(walk: Walk) -> None:
    """joint_targets, desired_steps, gait_phase: the bag's count in the window equals the
    publishing node's own counts' difference over it."""
    for topic in COMMANDS:
        stamps = walk.stamps[topic]
        first, last = window(walk.report.published, topic, stamps[0])
        recorded = [s for s in stamps if first.last_stamp_ns < s <= last.last_stamp_ns]
        published = last.count - first.count
        print(f"{topic}: published {published} in the window, recorded {len(recorded)}")
        assert published >= MIN_WINDOW_MESSAGES, (topic, first, last)
        assert stamps == sorted(stamps), f"{topic}: stamps not rising, the window is not exact"
        assert len(recorded) == published, f"{topic}: the bag lost {published - len(recorded)} of {published}"


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.realtime
@pytest.mark.skipif(not WALK_POLICY.is_file(), reason="no walking policy committed")
def test_sensor_samples_are_recorded_within_the_best_effort_budget(walk: Walk) -> None:
    """joint_states, imu/data (best effort, no publisher count): judged by their 2 ms stamp
    grid over the command window; missing samples are the recorder's loss plus any period
    the simulator itself skipped, an upper bound on the recorder's loss."""
    start_ns = window(walk.report.published, "/joint_targets", walk.stamps["/joint_targets"][0])[0].last_stamp_ns
    end_ns = max(window(walk.report.published, t, walk.stamps[t][0])[1].last_stamp_ns for t in COMMANDS)
    losses = {topic: sensor_loss(walk.stamps[topic], start_ns, end_ns) for topic in SENSORS}
    for topic, (received, missing) in losses.items():  # both figures printed before either is judged
        print(f"{topic}: {received} recorded, {missing} missing by their stamps "
              f"({100 * missing / max(received + missing, 1):.2f} %)")
    for topic, (received, missing) in losses.items():
        assert received + missing >= 0.95 * SENSOR_RATE * (end_ns - start_ns) * 1e-9, topic  # the whole window
        assert missing <= SENSOR_LOSS_BUDGET * (received + missing), f"{topic}: lost {missing} of {received + missing}"
