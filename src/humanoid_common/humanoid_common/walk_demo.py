"""The walk demo: the whole graph headless, a scripted cmd_vel sequence, a bag and a report.

    walk_demo [--out DIR] [--graph FILE] [--state-source estimator|ground_truth]
              [--set NODE.PARAM=VALUE ...] [--no-bag] [--render] [--segments S]
              [--restart-estimator]

Starts the graph with launch_graph (config/graph_demo.yaml: lockstep simulator) and
bag_record (MCAP, every topic, log time from /clock), waits until every node's topics are
matched and data flows, asks the policy to stand, then drives cmd_vel through the segments
on simulated time while watching ground_truth/odom for a fall. Stops everything with
SIGINT, then writes DIR/report.md and PNG plots (humanoid_common.demo_report).
--restart-estimator: once the recorder takes every input and diagnostics, and before the
policy stands, the estimator restarts (estimator/reset): the bag then holds its whole input
from the restart and its start report, so state_estimator_replay reproduces the recorded
odom exactly (docs/rosbags.md).

Exit status: 0 walked the script; 1 the robot fell, the policy went to damping, or the robot
walked less than half the commanded distance;
2 bad arguments or the graph failed (a node died, the clock stopped); 3 no policy loaded.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

from humanoid_common.bag_record import FIRST_MESSAGE
from humanoid_common.demo_monitor import DemoMonitor, fall_reason
from humanoid_common.graph import load_graph
from humanoid_common.paths import config_dir

EXIT_OK, EXIT_FELL, EXIT_GRAPH, EXIT_NO_POLICY = 0, 1, 2, 3
COMMAND_PERIOD = 0.05  # s of sim time between cmd_vel messages (the nodes' cmd_timeout is 0.5 s)
STALL_TIMEOUT = 20.0  # wall s without sim time advancing: the graph is stuck
STARTUP_TIMEOUT = 90.0  # wall s for discovery, policy load (torch import) and first data
MIN_TRACKING_SHARE = 0.5  # walked / commanded distance below which the script was not walked
NO_POLICY_HINT = ("No trained walking policy is committed yet (src/rl_locomotion_policy/policies/walk/policy.pt): "
                  "export a checkpoint (python -m rl_locomotion_policy.export runs/<run>/model_<it>.pt --out DIR) "
                  "and pass --set policy.policy_path=DIR/policy.pt")
# the source tree's policies: walk/ (the committed walking policy, the policy node's default)
# and in_training/ (the training run's latest export, below the evaluation bar)
# (topic, publisher expected) the driver waits for before it starts the policy
FLOWING = ("clock", "ground_truth/odom", "odom", "gait_phase", "desired_steps")
# recorded from before the release, so the bag replays the whole run (the estimator's inputs
# from the first moves: see test/state_estimator/test_bag_replay.py)
RECORDED_FROM_START = ("clock", "imu/data", "joint_states", "gait_phase", "desired_steps", "ground_truth/odom")
# the estimator's diagnostics message at each (re)start (state_estimator.pipeline)
ESTIMATOR_STARTED = "filter started at the IMU sample stamped"


@dataclass(frozen=True)
class Segment:
    """Command for duration s of sim time: speed (m/s) along a direction that turns from
    heading0 to heading1 (rad, linearly over the segment)."""

    name: str
    duration: float
    speed: float
    heading0: float = 0.0
    heading1: float = 0.0

    def command(self, t: float) -> tuple[float, float]:
        """(vx, vy) at t s into the segment."""
        a = min(max(t / self.duration, 0.0), 1.0)
        heading = self.heading0 + a * (self.heading1 - self.heading0)
        return self.speed * math.cos(heading), self.speed * math.sin(heading)


# The sequence: stand, 0.5 m/s, 1.0 m/s, a 90 degree turn of the command, stop.
DEMO_SEGMENTS: tuple[Segment, ...] = (
    Segment("stand", 2.0, 0.0),
    Segment("walk 0.5 m/s", 4.0, 0.5),
    Segment("walk 1.0 m/s", 4.0, 1.0),
    Segment("turn 90 deg", 4.0, 1.0, 0.0, math.pi / 2),
    Segment("stop", 2.0, 0.0, math.pi / 2, math.pi / 2),
)


@dataclass
class Outcome:
    code: int
    summary: str
    sim_time_start: float = math.nan  # sim time when the script started (policy asked to stand)


def parse_segments(text: str) -> tuple[Segment, ...]:
    """'2:0,10:0.5' -> segments of (duration s, speed m/s) straight ahead."""
    segments = []
    for i, item in enumerate(text.split(",")):
        duration, _, speed = item.partition(":")
        try:
            segments.append(Segment(f"segment {i}", float(duration), float(speed or 0.0)))
        except ValueError as err:
            raise argparse.ArgumentTypeError(f"segment {item!r}: expected DURATION:SPEED") from err
        if not segments[-1].duration > 0.0:
            raise argparse.ArgumentTypeError(f"segment {item!r}: duration must be positive")
    return tuple(segments)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="walk_demo", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=None, help="output folder (default out/demo/<timestamp>)")
    p.add_argument("--graph", type=Path, default=config_dir() / "graph_demo.yaml")
    p.add_argument("--state-source", choices=("estimator", "ground_truth"), default=None)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="NODE.PARAM=VALUE")
    p.add_argument("--no-bag", action="store_true", help="do not record a rosbag")
    p.add_argument("--render", action="store_true", help="also render video.gif of the run (slow)")
    p.add_argument("--segments", type=parse_segments, default=DEMO_SEGMENTS,
                   help="DURATION:SPEED,... instead of the demo sequence")
    p.add_argument("--restart-estimator", action="store_true",
                   help="restart the estimator once the bag records its inputs (an exactly replayable bag)")
    args = p.parse_args(argv)
    if args.out is None:
        args.out = Path("out") / "demo" / datetime.now().strftime("%Y%m%d-%H%M%S")
    return args


# --- processes ------------------------------------------------------------------------------
def start(cmd: list[str], log: Path, domain_id: int) -> subprocess.Popen:
    """A child in its own session (SIGINT reaches it alone) in the domain, on loopback, output into log."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    handle = open(log, "w", encoding="utf-8")  # the child owns it
    return subprocess.Popen(cmd, stdout=handle, stderr=subprocess.STDOUT, start_new_session=True, env=env)


def stop(proc: subprocess.Popen | None, timeout: float = 15.0) -> None:
    """SIGINT (the launcher stops its nodes, the recorder finalises the bag), then SIGKILL."""
    if proc is None or proc.poll() is not None:
        return
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def launch_command(args: argparse.Namespace) -> list[str]:
    cmd = [sys.executable, "-m", "humanoid_common.launcher", "--graph", str(args.graph)]
    if args.state_source:
        cmd += ["--state-source", args.state_source]
    for item in args.overrides:
        cmd += ["--set", item]
    if args.render:
        cmd += ["--set", f"sim_bridge.record_path={(args.out / 'qpos.npz').resolve()}"]
    return cmd


def policy_problem(launch_log: Path) -> str | None:
    """The policy's 'no policy loaded' error from the launcher's log, if it said so."""
    text = launch_log.read_text(encoding="utf-8", errors="replace") if launch_log.exists() else ""
    match = re.search(r"no policy loaded[^\n]*", text)
    return match.group(0) if match else None


# --- the run --------------------------------------------------------------------------------
def wait_for_graph(mon: DemoMonitor, alive: Callable[[], bool], estimator: bool = True) -> str | None:
    """Wait for matching and flowing data (never a fixed sleep); None or what is missing.

    alive() is False once the graph's processes died (then waiting is pointless);
    estimator False: the graph runs on ground truth and nobody publishes odom.
    """
    node = mon.node
    flowing = FLOWING if estimator else tuple(t for t in FLOWING if t != "odom")
    # matched: the nodes' publishers and the policy's cmd_vel subscription exist
    publishers = ("clock", "gait_phase", "ground_truth/odom", *(("odom",) if estimator else ()))
    if not mon.spin_until(lambda: alive() and all(node.count_publishers(t) for t in publishers)
                          and node.count_subscribers("cmd_vel") > 0, STARTUP_TIMEOUT):
        return "graph exited" if not alive() else "publishers/subscribers not matched"
    # flowing: every topic the policy needs (estimator -> planner) is arriving
    if not mon.spin_until(lambda: alive() and all(mon.counts.get(t, 0) > 2 for t in flowing), STARTUP_TIMEOUT):
        missing = [t for t in flowing if mon.counts.get(t, 0) <= 2]
        return "graph exited" if not alive() else f"no data on {missing} (is the simulator stepping?)"
    return None


def recorder_has_data(log: Path, topics: tuple[str, ...], namespace: str = "") -> bool:
    """Whether bag_record's log says a first message arrived on every topic (a subscription
    that exists may not have matched its publisher yet; a written message has)."""
    try:
        text = log.read_text()
    except OSError:
        return False
    prefix = f"/{namespace.strip('/')}/" if namespace.strip("/") else "/"
    return all(f"{FIRST_MESSAGE} {prefix}{t}\n" in text for t in topics)


def restart_estimator(mon: DemoMonitor, log: Path, namespace: str) -> str | None:
    """Restart the estimator where the bag records it; None or what went wrong.

    Each reset reports on diagnostics, so resets are repeated until the recorder has taken
    a diagnostics message (its subscription has matched: the start report that follows is
    recorded); then one more, and the wait for its start report (the next IMU sample; the
    held robot's simulator advances one period per lockstep_timeout)."""
    end = time.monotonic() + STARTUP_TIMEOUT
    while not recorder_has_data(log, ("diagnostics",), namespace):
        ok, message = mon.call("estimator/reset")
        if not ok:
            return f"estimator/reset failed: {message}"
        if not mon.spin_until(lambda: recorder_has_data(log, ("diagnostics",), namespace), 1.0) \
                and time.monotonic() > end:
            return f"bag_record got no diagnostics in {STARTUP_TIMEOUT:.0f} s (see {log})"
    seen = len(mon.rec.events)
    ok, message = mon.call("estimator/reset")
    if not ok:
        return f"estimator/reset failed: {message}"

    def started() -> bool:
        return any(message.startswith(ESTIMATOR_STARTED) for _, _, message in mon.rec.events[seen:])

    if not mon.spin_until(started, STARTUP_TIMEOUT):
        return f"the estimator did not start again in {STARTUP_TIMEOUT:.0f} s after estimator/reset"
    return None


def drive(mon: DemoMonitor, launcher: subprocess.Popen, segments: tuple[Segment, ...]) -> Outcome:
    """Send the command script on sim time; stop at a fall, a damping policy or a stall."""
    t0 = mon.sim_time or 0.0
    total = sum(s.duration for s in segments)
    next_cmd, last_t, last_wall = t0, t0, time.monotonic()
    while True:
        mon.spin_for(0.005)
        now = mon.sim_time or t0
        if launcher.poll() is not None:
            return Outcome(EXIT_GRAPH, f"the graph stopped (launcher status {launcher.returncode})", t0)
        if now > last_t:
            last_t, last_wall = now, time.monotonic()
        elif time.monotonic() - last_wall > STALL_TIMEOUT:
            return Outcome(EXIT_GRAPH, f"sim time stopped at {now:.2f} s for {STALL_TIMEOUT:.0f} s wall", t0)
        fell = next((r for r in (fall_reason(row) for row in mon.rec.ground_truth[-5:]) if r), None)
        if fell:
            return Outcome(EXIT_FELL, f"the robot FELL at sim time {now - t0:.2f} s into the script: {fell}", t0)
        if mon.policy_state == "damping":
            return Outcome(EXIT_FELL, f"the policy went to damping at {now - t0:.2f} s: {last_policy_event(mon)}", t0)
        if now - t0 >= total:
            mon.send_command(0.0, 0.0)
            return judge_tracking(mon, total, t0)
        if now >= next_cmd:
            next_cmd = now + COMMAND_PERIOD
            mon.send_command(*command_at(segments, now - t0))


def judge_tracking(mon: DemoMonitor, total: float, t0: float) -> Outcome:
    """No fall: did the robot also go where it was told? Standing still through a walking
    script is not a walk (exit 1), so a policy that only balances cannot pass the demo."""
    from humanoid_common.demo_report import metrics

    m = metrics(mon.rec, t0)
    walked, commanded = m.get("distance_walked", 0.0), m.get("distance_commanded", 0.0)
    if commanded > 1.0 and walked < MIN_TRACKING_SHARE * commanded:
        return Outcome(EXIT_FELL, f"no fall in the {total:.0f} s script, but the robot did not follow the command: "
                                  f"{walked:.2f} m walked of {commanded:.2f} m commanded", t0)
    return Outcome(EXIT_OK, f"walked the {total:.0f} s script without a fall ({walked:.2f} m of {commanded:.2f} m "
                            "commanded)", t0)


def command_at(segments: tuple[Segment, ...], t: float) -> tuple[float, float]:
    for segment in segments:
        if t < segment.duration:
            return segment.command(t)
        t -= segment.duration
    return 0.0, 0.0


def last_policy_event(mon: DemoMonitor) -> str:
    events = [m for _, node, m in mon.rec.events if node == "policy"]
    return events[-1] if events else "(no diagnostics seen)"


def run(args: argparse.Namespace, domain_id: int) -> tuple[Outcome, DemoMonitor | None]:
    """Bring up, drive, tear down; the outcome and the monitor with its recording."""
    args.out.mkdir(parents=True, exist_ok=True)
    launcher = start(launch_command(args), args.out / "launch.log", domain_id)
    recorder = None
    if not args.no_bag:
        recorder = start([sys.executable, "-m", "humanoid_common.bag_record", "-o", str(args.out / "bag"),
                          "--ros-args", "-p", "use_sim_time:=true"], args.out / "bag_record.log", domain_id)
    mon = DemoMonitor(domain_id)
    try:
        graph = load_graph(args.graph, state_source=args.state_source)
        estimator = any(n.name == "state_estimator" for n in graph.nodes)
        problem = wait_for_graph(mon, lambda: launcher.poll() is None, estimator)
        if problem:
            why = policy_problem(args.out / "launch.log")  # the policy node refuses to start without one
            if why:
                return Outcome(EXIT_NO_POLICY, f"the policy did not start: {why}. {NO_POLICY_HINT}"), mon
            return Outcome(EXIT_GRAPH, f"the graph did not come up: {problem} (see {args.out / 'launch.log'})"), mon
        recorded = RECORDED_FROM_START + (("odom", "feet") if estimator else ())
        log = args.out / "bag_record.log"
        if recorder is not None and not mon.spin_until(lambda: recorder_has_data(log, recorded, graph.namespace),
                                                         STARTUP_TIMEOUT):
            return Outcome(EXIT_GRAPH, f"bag_record got no data on some of {list(recorded)} (see {log})"), mon
        if args.restart_estimator and estimator and recorder is not None:
            problem = restart_estimator(mon, log, graph.namespace)
            if problem:
                return Outcome(EXIT_GRAPH, problem), mon
        ok, message = mon.request("stand")
        if not ok:
            why = policy_problem(args.out / "launch.log") or message
            if "no policy" in why:
                return Outcome(EXIT_NO_POLICY, f"the policy did not start: {why}. {NO_POLICY_HINT}"), mon
            return Outcome(EXIT_GRAPH, f"the policy did not start: {why}"), mon
        ok, message = mon.request("walk")
        if not ok:
            return Outcome(EXIT_GRAPH, f"the policy did not start walking: {message}"), mon
        # the script starts at the release, not at the request: the policy's first
        # TorchScript calls are slow and lockstep carries on (held) meanwhile
        if not mon.spin_until(lambda: mon.sim_state in ("running", "damping", "fallen") or mon.policy_state == "damping"
                              or launcher.poll() is not None, STARTUP_TIMEOUT):
            return Outcome(EXIT_GRAPH, f"no joint_targets released the harness in {STARTUP_TIMEOUT:.0f} s"), mon
        return drive(mon, launcher, args.segments), mon
    finally:
        mon.spin_for(0.2)  # take what is in flight before the graph goes
        stop(launcher)
        stop(recorder)
        mon.close()


def policy_fallback(overrides: list[str], policies: Path | None = None) -> Path | None:
    """The in-training policy, when no walking policy is committed and none was named
    (policies: the committed policies' folder, rl_locomotion_policy.committed's by default)."""
    # the demo runs the whole graph, the policy package included; humanoid_common does not
    # declare it (rl_locomotion_policy depends on humanoid_common)
    from rl_locomotion_policy import committed

    policies = policies or committed.policies_dir()
    named = any(o.startswith("policy.policy_path=") for o in overrides)
    candidate = policies / committed.IN_TRAINING / "policy.pt"
    if named or (policies / committed.WALK / "policy.pt").is_file() or not candidate.is_file():
        return None
    return candidate


def main(argv: list[str] | None = None) -> int:
    from humanoid_common.demo_report import render_video, write_report

    args = parse_args(argv)
    domain_id = int(os.environ.get("ROS_DOMAIN_ID", "7"))
    print(f"[walk_demo] output {args.out}, ROS_DOMAIN_ID {domain_id}", flush=True)
    note = ""
    fallback = policy_fallback(args.overrides)
    if fallback is not None:
        args.overrides.append(f"policy.policy_path={fallback}")
        note = (f" [policy: {fallback}, the in-training policy: no walking policy is committed yet; it walks"
                " slower than commanded, see docs/training.md]")
        print(f"[walk_demo] no walking policy committed: running the in-training one ({fallback})", flush=True)
    outcome, mon = run(args, domain_id)
    print(f"[walk_demo] {outcome.summary}{note}", flush=True)
    if mon is not None:
        video = render_video(args.out) if args.render and outcome.code != EXIT_GRAPH else None
        report = write_report(args.out, mon.rec, outcome.summary + note, outcome.code, outcome.sim_time_start,
                              [s.name for s in args.segments], video)
        print(f"[walk_demo] report {report}", flush=True)
    return outcome.code


if __name__ == "__main__":
    sys.exit(main())
