"""The whole graph in real time under a command script, timed hop by hop from outside.

Used by scripts/bench_closed_loop.py (figures) and the real-time test (assertions). The
graph is started with `launch_graph` (each node its own process); a probe drives cmd_vel
and reads, without joining the control chain, the chain's outputs. Every message of one
control period carries the stamp of the sensor sample it came from (odom, feet: the IMU
sample, which shares its stamp with the joint_states sample of the same instant;
desired_steps, gait_phase: the odom they were planned on; joint_targets: the gait_phase of
their tick), and the middleware reports when each was written (`source_timestamp`, system
clock), so each figure is the time from the sensor sample to a stage's output:

  sensor -> estimator out   odom written - its stamp
  sensor -> planner out     gait_phase written - its stamp
  sensor -> policy out      joint_targets written - their stamp (the loop's latency; the
                            policy takes the newest joint_states, which may be a sample newer)

On wall time (real time) stamps and source timestamps share the system clock. The probe
wakes every PROBE_PERIOD and takes what queued, so it costs the loop a reader per topic
and no executor pass per message. The bridge's own receipt of the targets is its
diagnostics' `target_age_*` (sim bridge) figure.
"""

from __future__ import annotations

import itertools
import math
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from humanoid_common.publish_counts import REPORT_MESSAGE, Published, parse_published

CLK_TCK = os.sysconf("SC_CLK_TCK")
PROBE_PERIOD = 0.05  # s between the probe's passes over its readers
READER_DEPTH = 400  # messages a probe reader keeps between passes (100 Hz x PROBE_PERIOD, with room)
START_TIMEOUT = 120.0  # s for the graph to start and the robot to be released
MAX_EVENTS_LISTED = 20  # warnings and errors a report lists (it counts the rest)


@dataclass(frozen=True)
class Segment:
    """From `start` s of the script on, cmd_vel (vx, vy) m/s in the odom frame."""

    start: float
    velocity: tuple[float, float]


def walk_script(duration: float) -> tuple[Segment, ...]:
    """Stand, 0.5 m/s, 1.0 m/s, a 90-degree turn to the left at 0.5 m/s, stop; the phases
    scale with duration (60 s: 6 s standing, 15 s at 0.5, 15 s at 1.0, 15 s turning, 9 s stop)."""
    d = duration / 60.0
    angles = [math.pi / 2 * k / 9 for k in range(10)]  # 10 degrees every 1.5 s
    turn = [Segment(d * (36 + 1.5 * k), (0.5 * math.cos(a), 0.5 * math.sin(a))) for k, a in enumerate(angles)]
    return (Segment(0.0, (0.0, 0.0)), Segment(6 * d, (0.5, 0.0)), Segment(21 * d, (1.0, 0.0)), *turn,
            Segment(51 * d, (0.0, 0.0)))


def command_at(script: Sequence[Segment], t: float) -> tuple[float, float]:
    """The command of the last segment started at or before t."""
    current = script[0].velocity
    for segment in script:
        if segment.start <= t + 1e-9:
            current = segment.velocity
    return current


@dataclass
class HopTimes:
    """Latencies (ms) of one hop and how many messages it covered."""

    values: list[float] = field(default_factory=list)

    def summary(self) -> str:
        if not self.values:
            return "no samples"
        v = np.array(self.values)
        return f"median {np.median(v):.2f} ms, p99 {np.percentile(v, 99):.2f} ms, max {v.max():.1f} ms ({len(v)})"


@dataclass
class RunReport:
    seconds: float = 0.0  # measured window, wall s
    targets: int = 0  # joint_targets written in the window
    trips: list[str] = field(default_factory=list)  # damping, falls, stale-input trips (diagnostics)
    # the other warnings and errors on diagnostics in the window, with their time into it (s):
    # which node saw what first, when a trip's cause is upstream of the node that tripped
    events: list[str] = field(default_factory=list)
    fell: bool = False
    distance: float = 0.0  # m, odom x-y path length in the window
    hops: dict[str, HopTimes] = field(default_factory=dict)
    cpu: dict[str, float] = field(default_factory=dict)  # node -> share of one core
    bridge: dict[str, str] = field(default_factory=dict)  # the bridge's last timing diagnostics
    load_average: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # every publish-count report (publish_counts) the probe received, in arrival order, from
    # the start on: a bag of the run is checked against the publishers' own counts
    published: list[dict[str, Published]] = field(default_factory=list)

    @property
    def tick_rate(self) -> float:
        return self.targets / self.seconds if self.seconds > 0 else 0.0

    def lines(self) -> list[str]:
        out = [f"window {self.seconds:.1f} s: {self.targets} joint_targets = {self.tick_rate:.1f} Hz; "
               f"trips {len(self.trips)}{': ' + '; '.join(self.trips) if self.trips else ''}; "
               f"fell {self.fell}; odom path {self.distance:.2f} m"]
        out += [f"  event {e}" for e in self.events[:MAX_EVENTS_LISTED]]
        if len(self.events) > MAX_EVENTS_LISTED:
            out.append(f"  ... {len(self.events) - MAX_EVENTS_LISTED} more events")
        for name, hop in self.hops.items():
            out.append(f"{name:<44} {hop.summary()}")
        for name, share in self.cpu.items():
            out.append(f"CPU {name:<16} {100 * share:5.1f} % of one core")
        out.append(f"CPU {'all nodes':<16} {100 * sum(self.cpu.values()):5.1f} % of one core")
        for key, value in self.bridge.items():
            out.append(f"bridge {key}: {value}")
        la = self.load_average
        out.append(f"load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f} ({os.cpu_count()} cores)")
        return out


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process, s (fields 14 and 15 of /proc/<pid>/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK  # fields after "(comm)" start at field 3


def node_pids(log: Path) -> dict[str, int]:
    """{node: pid} from the launcher's 'started NAME: ... (pid N)' lines."""
    text = log.read_text(encoding="utf-8", errors="replace")
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"started (\S+): .* \(pid (\d+)\)", text)}


def _stamp(msg: object) -> float:
    stamp = msg.header.stamp  # type: ignore[attr-defined]
    return stamp.sec + 1e-9 * stamp.nanosec


class _Probe:
    """cmd_vel out; chain outputs and diagnostics in, taken in passes."""

    HOPS = ("sensor -> estimator out (odom written)", "sensor -> planner out (gait_phase written)",
            "sensor -> policy out (joint_targets written)")

    def __init__(self, domain_id: int, release_on_targets: bool = True) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus
        from geometry_msgs.msg import Twist

        from humanoid_common import ros_io
        from humanoid_common.control_path import SampleReader
        from humanoid_common.testing import RosProbe

        self.ros = RosProbe(domain_id, "realtime_probe")
        node = self.ros.node
        self.cmd = node.create_publisher(Twist, "cmd_vel", ros_io.writer_qos("cmd_vel"))
        self.twist = Twist
        self._error_level = DiagnosticStatus.ERROR  # a motor_bridge error while starting (a fault) ends the run
        self._event_levels = (DiagnosticStatus.WARN, DiagnosticStatus.ERROR)
        self.window_start = 0.0  # time.monotonic() at the window's start
        # reliable: the probe counts every message, so it must not lose one the writers would resend
        self.readers = {t: SampleReader(node, t, depth=READER_DEPTH, reliable=True)
                        for t in ("odom", "gait_phase", "joint_targets")}
        ros_io.make_subscription(node, "diagnostics", self._on_diag, depth=100)
        self.counting = False
        self._bus_first: tuple[int, int] | None = None  # motor_bridge's cycle totals at the window's first report
        self.report = RunReport(hops={h: HopTimes() for h in self.HOPS})
        self._last_xy: np.ndarray | None = None
        # the release reported or (sim bridge: the first target lets the harness go) joint_targets
        # seen: either may be missed while the probe's subscriptions match
        self.released = False
        self.release_on_targets = release_on_targets
        self.targets_seen = False
        self.bridge_active = False  # motor_bridge reported 'active' (the can path's enable ramp is done)
        self.start_trips: list[str] = []  # damping or falls before the measured window

    def _on_diag(self, msg: object) -> None:
        for status in msg.status:  # type: ignore[attr-defined]
            values = {kv.key: kv.value for kv in status.values}
            text = f"{status.hardware_id}: {status.message}"
            if status.message == REPORT_MESSAGE:
                self.report.published.append(parse_published(values))
                continue
            if status.message.startswith("running: released"):
                self.released = True
            if status.hardware_id == "motor_bridge" and status.message.startswith("active"):
                self.bridge_active = True
            if "cycles_complete_share" in values and self.counting:  # motor_bridge's timing report, 1 Hz
                self._bus_timing(values)
            if not self.counting:
                bus_fault = status.hardware_id == "motor_bridge" and status.level == self._error_level
                if "-> damping" in status.message or status.message.startswith("fallen") or bus_fault:
                    self.start_trips.append(text)
                continue
            if "real-time factor" in status.message or "cycles_complete_share" in values:
                pass  # the periodic rate and bus timing reports, not events
            elif "-> damping" in status.message or status.message.startswith(("fallen", "damping")):
                self.report.trips.append(text)
            elif status.level in self._event_levels:
                self.report.events.append(f"{time.monotonic() - self.window_start:6.2f} s {text}")
            if status.message.startswith("fallen"):
                self.report.fell = True
            if "target_age_median_ms" in values:
                self.report.bridge = {k: v for k, v in values.items() if k.startswith(("target_age", "real_time"))}

    def _bus_timing(self, values: dict[str, str]) -> None:
        """The window's share of complete bus cycles (from the totals), its worst second and
        the last second's reply latency."""
        totals = (int(values["cycles_total"]), int(values["cycles_complete_total"]))
        self._bus_first = self._bus_first or totals
        cycles, complete = totals[0] - self._bus_first[0], totals[1] - self._bus_first[1]
        share = float(values["cycles_complete_share"])
        worst = min(share, float(self.report.bridge.get("cycles_complete_share_worst_second", "1")))
        self.report.bridge.update(
            cycles_in_window=str(cycles),
            cycles_complete_share_window=f"{complete / cycles:.4f}" if cycles else "n/a",
            cycles_complete_share_worst_second=f"{worst:.4f}",
            reply_latency_median_ms_last_second=values["reply_latency_median_ms"],
            reply_latency_p99_ms_last_second=values["reply_latency_p99_ms"])

    def trigger(self, service: str) -> bool:
        """Call a std_srvs/Trigger service; True if it answered success (False: not up or refused)."""
        from std_srvs.srv import Trigger

        client = self.ros.node.create_client(Trigger, service)
        try:
            if not client.service_is_ready():
                return False
            answer = self.ros.call(client, Trigger.Request())
            return bool(answer.success)
        finally:
            self.ros.node.destroy_client(client)

    def send(self, velocity: tuple[float, float]) -> None:
        msg = self.twist()
        msg.linear.x, msg.linear.y = velocity
        self.cmd.publish(msg)

    def drain(self) -> None:
        """Take everything queued since the last pass; record hops while counting."""
        from humanoid_common.contract import decode_gait_phase

        for msg, info in self.readers["odom"].take_all_info():
            stamp = _stamp(msg)
            p = msg.pose.pose.position  # type: ignore[attr-defined]
            xy = np.array([p.x, p.y])
            if self.counting:
                self.report.hops[self.HOPS[0]].values.append(1e3 * (info["source_timestamp"] * 1e-9 - stamp))
                if self._last_xy is not None:
                    self.report.distance += float(np.linalg.norm(xy - self._last_xy))
            self._last_xy = xy
        for msg, info in self.readers["gait_phase"].take_all_info():
            stamp = decode_gait_phase(list(msg.data))["stamp"]  # type: ignore[attr-defined]
            if self.counting:
                self.report.hops[self.HOPS[1]].values.append(1e3 * (info["source_timestamp"] * 1e-9 - stamp))
        for msg, info in self.readers["joint_targets"].take_all_info():
            self.targets_seen = True
            self.released = self.released or self.release_on_targets
            if self.counting:
                self.report.targets += 1
                self.report.hops[self.HOPS[2]].values.append(1e3 * (info["source_timestamp"] * 1e-9 - _stamp(msg)))

    def close(self) -> None:
        self.ros.close()


def run_graph(domain_id: int, seconds: float, launch_args: Sequence[str] = (), log: Path | None = None,
              settle: float = 2.0) -> RunReport:
    """Start the graph, wait for the release, drive walk_script(seconds) and measure it."""
    from humanoid_common.testing import ros_env

    log = log or Path(f"/tmp/realtime_run_{domain_id}.log")
    with open(log, "w", encoding="utf-8") as out:
        launcher = subprocess.Popen([sys.executable, "-m", "humanoid_common.launcher", *launch_args], stdout=out,
                                    stderr=subprocess.STDOUT, env=ros_env(domain_id), start_new_session=True)
    can = "can" in [b for a, b in itertools.pairwise(launch_args) if a == "--bridge"]
    probe = _Probe(domain_id, release_on_targets=not can)
    script = walk_script(seconds)
    try:
        end = time.monotonic() + START_TIMEOUT

        def wait(condition: Callable[[], bool], what: str) -> None:
            # a trip first: after a bridge fault the next step (sim/release) must not be taken
            while not probe.start_trips and not condition():
                if launcher.poll() is not None:
                    tail = log.read_text(encoding="utf-8", errors="replace").splitlines()[-5:]
                    raise RuntimeError(f"the graph stopped (status {launcher.returncode}) while starting: {what}; "
                                       f"log {log} ends: " + " | ".join(tail))
                if time.monotonic() > end:
                    raise RuntimeError(f"{what} within {START_TIMEOUT:.0f} s of the start (log: {log})")
                probe.ros.spin_for(PROBE_PERIOD)
                probe.drain()

        if can:  # as on the robot: enable the motors, let the policy take over, then let go
            wait(lambda: probe.trigger("bridge/enable"), "motor_bridge did not accept bridge/enable")
            wait(lambda: probe.bridge_active, "motor_bridge did not become active")
            wait(lambda: probe.targets_seen, "the policy sent no joint_targets")
            wait(lambda: probe.trigger("sim/release"), "the simulator did not accept sim/release")
        wait(lambda: probe.released, "the graph did not release the robot")
        probe.ros.spin_for(settle)
        probe.drain()
        if probe.start_trips:  # tripped or fell while starting: that is the run's result
            probe.report.trips = list(probe.start_trips)
            probe.report.fell = any("fallen" in t for t in probe.start_trips)
            return probe.report
        pids = node_pids(log)
        cpu0 = {n: cpu_seconds(p) for n, p in pids.items()}
        probe.counting = True
        start = probe.window_start = time.monotonic()
        while (t := time.monotonic() - start) < seconds:
            probe.send(command_at(script, t))
            probe.ros.spin_for(PROBE_PERIOD)
            probe.drain()
            if launcher.poll() is not None:
                raise RuntimeError(f"the graph stopped during the run (log: {log})")
        probe.report.seconds = time.monotonic() - start
        probe.report.cpu = {n: (cpu_seconds(p) - cpu0[n]) / probe.report.seconds for n, p in pids.items()}
        probe.report.load_average = os.getloadavg()
        probe.counting = False
        return probe.report
    finally:
        probe.close()
        launcher.send_signal(signal.SIGINT)
        try:
            launcher.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(launcher.pid, signal.SIGKILL)
            launcher.wait()
