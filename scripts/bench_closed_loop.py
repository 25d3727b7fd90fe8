#!/usr/bin/env python3
"""Benchmark of the closed loop in real-time mode (issue 7 item 8), printing figures.

  latency    from the probe's receipt of a joint_states message stamped s to its receipt of
             the joint_targets message stamped s (the policy stamps its targets with its
             clock, the latest /clock, which the simulator publishes with the sensors of the
             same instant); both receipts on one probe, so clocks cancel. Median and p99, ms.
  inference  the exported policy's forward pass per call (TorchScript, batch 1), in this
             process, median and p99, us.
  CPU        each node's share of one core over the window, from /proc/<pid>/stat
             (utime + stime), with the default graph (config/graph.yaml: real-time
             simulator at 500 Hz sensors, planner and policy at 100 Hz).

An untrained policy falls within about a second; each time the policy is in damping the
benchmark puts the robot back into the harness (sim/reset) and restarts the policy
(policy/reset, policy/walk), so targets keep flowing; figures cover only the flowing time.

Usage:  source scripts/env.sh && python scripts/bench_closed_loop.py --policy /tmp/pol/policy.pt [--seconds 20]
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from humanoid_common import ros_io
from humanoid_common.testing import RosProbe, ros_env

CLK_TCK = os.sysconf("SC_CLK_TCK")
RESTART_AFTER = 1.0  # wall s without joint_targets before the robot and the policy are restarted


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process, s (fields 14 and 15 of /proc/<pid>/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK  # fields after "(comm)" start at field 3


def node_pids(log: Path) -> dict[str, int]:
    """{node: pid} from the launcher's 'started NAME: ... (pid N)' lines."""
    text = log.read_text(encoding="utf-8", errors="replace")
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"started (\S+): .* \(pid (\d+)\)", text)}


def inference_us(policy_path: Path, calls: int) -> np.ndarray:
    from humanoid_common.robot import load_robot_config
    from rl_locomotion_policy.export import load_policy
    from rl_locomotion_policy.observation import OBSERVATION_SIZE

    policy = load_policy(policy_path, load_robot_config())
    obs = np.zeros((1, OBSERVATION_SIZE), np.float32)
    out = np.empty(calls)
    for i in range(calls):
        t0 = time.perf_counter()
        policy(obs)
        out[i] = (time.perf_counter() - t0) * 1e6
    return out


class LatencyProbe:
    """Receipt times of joint_states by stamp and the latency of each joint_targets."""

    def __init__(self, probe: RosProbe) -> None:
        self.probe = probe
        self.states: dict[int, float] = {}
        self.latencies: list[float] = []
        self.targets = 0
        self.restarts = 0
        self.last_target = time.monotonic()
        self.policy_state = "unknown"
        ros_io.make_subscription(probe.node, "joint_states", self._on_states)
        ros_io.make_subscription(probe.node, "joint_targets", self._on_targets)
        ros_io.make_subscription(probe.node, "diagnostics", self._on_diag)

    @staticmethod
    def _key(stamp: object) -> int:
        return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)  # type: ignore[attr-defined]

    def _on_states(self, msg: object) -> None:
        self.states[self._key(msg.header.stamp)] = time.monotonic()  # type: ignore[attr-defined]
        if len(self.states) > 5000:
            for key in sorted(self.states)[:2500]:
                del self.states[key]

    def _on_targets(self, msg: object) -> None:
        self.targets += 1
        self.last_target = time.monotonic()
        sent = self.states.get(self._key(msg.header.stamp))  # type: ignore[attr-defined]
        if sent is not None:
            self.latencies.append((time.monotonic() - sent) * 1e3)

    def _on_diag(self, msg: object) -> None:
        for status in msg.status:  # type: ignore[attr-defined]
            values = {kv.key: kv.value for kv in status.values}
            if status.hardware_id == "policy" and "state" in values:
                self.policy_state = values["state"]


def restart_if_stopped(lp: LatencyProbe, clients: dict[str, object]) -> None:
    """No targets for RESTART_AFTER s (a fall or a stale-input trip): harness, policy
    damp -> reset, estimator reset, then walk, so the benchmark keeps producing targets (answers ignored: a
    request that does not apply to the current state is refused, which is fine)."""
    from std_srvs.srv import Trigger

    if time.monotonic() - lp.last_target < RESTART_AFTER:
        return
    for name in ("sim/reset", "estimator/reset", "policy/damp", "policy/reset"):
        lp.probe.call(clients[name], Trigger.Request())
    # let the estimator re-initialise on the held robot: its odom of the fallen robot would
    # trip the policy's fall check at once
    lp.probe.spin_for(0.3)
    lp.probe.call(clients["policy/walk"], Trigger.Request())
    lp.restarts += 1
    lp.last_target = time.monotonic()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", type=Path, required=True, help="exported policy.pt")
    parser.add_argument("--seconds", type=float, default=20.0, help="measurement window, wall s")
    parser.add_argument("--domain", type=int, default=97)
    parser.add_argument("--log", type=Path, default=Path("/tmp/bench_closed_loop_launch.log"))
    args = parser.parse_args()
    from std_srvs.srv import Trigger

    inference = inference_us(args.policy, 2000)
    with open(args.log, "w", encoding="utf-8") as log:
        launcher = subprocess.Popen([sys.executable, "-m", "humanoid_common.launcher", "--set",
                                     f"policy.policy_path={args.policy}"], stdout=log, stderr=subprocess.STDOUT,
                                    env=ros_env(args.domain), start_new_session=True)
    probe = RosProbe(args.domain, "bench_closed_loop")
    try:
        lp = LatencyProbe(probe)
        clients = {name: probe.node.create_client(Trigger, name) for name in (
            "sim/reset", "estimator/reset", "policy/damp", "policy/reset", "policy/walk")}
        probe.wait_for_publishers("joint_targets", timeout=90.0)
        warm_end = time.monotonic() + 90.0
        while len(lp.latencies) < 10 and time.monotonic() < warm_end:
            probe.spin_for(0.1)
            restart_if_stopped(lp, clients)
        pids = node_pids(args.log)
        cpu0, wall0 = {n: cpu_seconds(p) for n, p in pids.items()}, time.monotonic()
        lp.latencies.clear()
        lp.targets = 0
        while time.monotonic() - wall0 < args.seconds:
            probe.spin_for(0.1)
            restart_if_stopped(lp, clients)
        wall = time.monotonic() - wall0
        cpu = {n: (cpu_seconds(p) - cpu0[n]) / wall for n, p in pids.items()}
    finally:
        probe.close()
        launcher.send_signal(signal.SIGINT)
        launcher.wait(timeout=20)
    lat = np.array(lp.latencies)
    print(f"joint_targets received in the window: {lp.targets}, matched to a joint_states stamp: {len(lat)}, "
          f"restarts {lp.restarts}")
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} (training runs beside it)")
    print(f"policy inference per call: median {np.median(inference):.0f} us, p99 {np.percentile(inference, 99):.0f} us")
    if len(lat):
        print(f"latency joint_states -> joint_targets (real-time mode, {len(lat)} targets in {wall:.0f} s): "
              f"median {np.median(lat):.1f} ms, p99 {np.percentile(lat, 99):.1f} ms")
    for name, share in cpu.items():
        print(f"CPU {name:<16} {100 * share:5.1f} % of one core")
    return 0 if len(lat) else 1


if __name__ == "__main__":
    sys.exit(main())
