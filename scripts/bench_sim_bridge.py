#!/usr/bin/env python3
"""Benchmark of the MuJoCo simulation bridge; prints figures (see docs/benchmarks/mujoco_sim_bridge.md).

1. raw mj_step throughput of the bridge's model (Python loop, one call per step), measured
   before and after the node runs, in this process;
2. the sim_bridge node as its own process in fast mode publishing at 1 kHz: physics
   steps/s from the /clock it publishes, as a ratio to (1);
3. the node in realtime mode at the default 500 Hz: joint_states inter-arrival period at
   a subscriber (median, p99) and the real-time factor from the message stamps.

Usage: source scripts/env.sh && python scripts/bench_sim_bridge.py [--seconds 5]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("humanoid_common", "mujoco_sim_bridge"):
    sys.path.insert(0, str(ROOT / "src" / pkg))

from humanoid_common import ros_io  # noqa: E402
from humanoid_common.paths import config_file  # noqa: E402
from humanoid_common.robot import load_robot_config  # noqa: E402
from humanoid_common.testing import NodeProcess, RosProbe  # noqa: E402
from mujoco_sim_bridge.harness import harness_qpos  # noqa: E402
from mujoco_sim_bridge.simulator import build_model  # noqa: E402
from mujoco_sim_bridge.terrain import TerrainConfig, generate_terrain  # noqa: E402

DOMAIN = 77


def raw_steps_per_second(seconds: float) -> float:
    """mj_step calls per second on the bridge's model, robot released at q_ref with PD on."""
    robot = load_robot_config()
    model = build_model(robot, generate_terrain(TerrainConfig()))
    data = mujoco.MjData(model)
    data.qpos[:] = harness_qpos(model, robot)
    data.ctrl[:] = robot.motor_from_joint @ robot.q_ref
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(1000):
            mujoco.mj_step(model, data)
        steps += 1000
        if steps % 200_000 == 0:  # the PD alone lets it fold; start again from the stance
            mujoco.mj_resetData(model, data)
            data.qpos[:] = harness_qpos(model, robot)
    return steps / (time.perf_counter() - start)


def start_bridge(log_dir: Path, domain: int, *params: str) -> NodeProcess:
    args = ["--params-file", str(config_file("mujoco_sim_bridge.yaml"))]
    for p in params:
        args += ["-p", p]
    return NodeProcess("mujoco_sim_bridge", "sim_bridge", domain, log_dir, args)


def fast_mode_steps_per_second(seconds: float, log_dir: Path) -> float:
    node = start_bridge(log_dir, DOMAIN, "timing_mode:=fast", "sensor_rate:=1000.0")
    probe = RosProbe(DOMAIN, "bench_fast")
    try:
        samples: list[tuple[float, float]] = []
        ros_io.make_subscription(
            probe.node, "clock", lambda m: samples.append((time.monotonic(), ros_io.stamp_to_sec(m.clock)))
        )
        probe.wait_for_publishers("clock", timeout=30.0)
        probe.spin_until(lambda: len(samples) > 10, 30.0, "clock messages")
        samples.clear()
        probe.spin_for(seconds)
        (w0, s0), (w1, s1) = samples[0], samples[-1]
        return (s1 - s0) / (w1 - w0) / load_robot_config().physics_dt
    finally:
        probe.close()
        node.stop()


def realtime_jitter(seconds: float, log_dir: Path) -> tuple[np.ndarray, float]:
    """joint_states inter-arrival periods (s) at a subscriber, and the real-time factor."""
    node = start_bridge(log_dir, DOMAIN + 1, "timing_mode:=realtime")
    probe = RosProbe(DOMAIN + 1, "bench_realtime")
    try:
        arrivals: list[tuple[float, float]] = []
        ros_io.make_subscription(
            probe.node, "joint_states",
            lambda m: arrivals.append((time.monotonic(), ros_io.stamp_to_sec(m.header.stamp))),
        )
        probe.wait_for_publishers("joint_states", timeout=30.0)
        probe.spin_until(lambda: len(arrivals) > 50, 30.0, "joint_states")
        arrivals.clear()
        probe.spin_for(seconds)
        wall = np.array([a[0] for a in arrivals])
        stamps = np.array([a[1] for a in arrivals])
        return np.diff(wall), (stamps[-1] - stamps[0]) / (wall[-1] - wall[0])
    finally:
        probe.close()
        node.stop()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="measuring time per figure (s)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        log_dir = Path(tmp)
        raw_before = raw_steps_per_second(args.seconds / 2)
        fast = fast_mode_steps_per_second(args.seconds, log_dir)
        raw_after = raw_steps_per_second(args.seconds / 2)
        periods, rtf = realtime_jitter(args.seconds, log_dir)
    raw = 0.5 * (raw_before + raw_after)
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} (1 min) at the end")
    ms = 1e3 * periods
    print(f"raw mj_step (Python loop):       {raw:9.0f} steps/s (before {raw_before:.0f}, after {raw_after:.0f})")
    print(f"fast mode, publishing at 1 kHz:  {fast:9.0f} steps/s = {fast / raw:.3f} x raw mj_step")
    print(f"realtime joint_states period:    median {np.median(ms):.3f} ms, p99 {np.percentile(ms, 99):.3f} ms, "
          f"max {ms.max():.3f} ms over {ms.size} periods (nominal 2.000 ms)")
    print(f"realtime |period - 2 ms|:        median {np.median(np.abs(ms - 2.0)):.3f} ms, "
          f"p99 {np.percentile(np.abs(ms - 2.0), 99):.3f} ms; real-time factor {rtf:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
