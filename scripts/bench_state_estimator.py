#!/usr/bin/env python3
"""Benchmark of the state estimator's per-IMU-sample work, pinned to one core.

Times, per call, on recorded synthetic walking data (state_estimator.synthetic):
  kinematics   LegKinematics.feet (MuJoCo mj_kinematics + mj_comPos + 2 x mj_jacSite)
  update       BaseStateEstimator.update = validation + kinematics + trust check + KF step
  messages     building the node's Odometry + PoseArray from an estimate (no DDS)
and prints the median / mean / p99 / max in microseconds and the share of the 1 kHz budget.

Usage:  source scripts/env.sh && python scripts/bench_state_estimator.py [--samples 5000] [--core 0]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable

import numpy as np

from humanoid_common.geometry import quat_to_matrix
from humanoid_common.robot import load_robot_config
from state_estimator.estimator import BaseStateEstimator
from state_estimator.kinematics import LegKinematics
from state_estimator.synthetic import WalkSpec, generate_walk
from state_estimator.trust import foot_trust

BUDGET_US = 1000.0  # 1 kHz


def time_calls(fn: Callable[[int], object], n: int) -> np.ndarray:
    """Wall time (us) of fn(i) for i in range(n), one call at a time."""
    out = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        fn(i)
        out[i] = (time.perf_counter() - t0) * 1e6
    return out


def report(name: str, us: np.ndarray) -> str:
    median = float(np.median(us))
    return (f"{name:<11} median {median:7.1f} us  mean {us.mean():7.1f}  p99 {np.percentile(us, 99):7.1f}  "
            f"max {us.max():8.1f}  ->  {100 * median / BUDGET_US:5.1f} % of the 1 kHz budget (median)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=5000, help="timed calls per item")
    parser.add_argument("--core", type=int, default=0, help="CPU core to pin to")
    args = parser.parse_args()
    os.sched_setaffinity(0, {args.core})
    robot = load_robot_config()
    kin = LegKinematics(robot.model_path, robot.joint_names)
    walk = generate_walk(WalkSpec(duration=0.7), kin, robot.q_ref)  # one stride, replayed
    n_walk = len(walk.t)
    trust = [foot_trust(p, p < 0.5, p >= 0.5) for p in walk.phase]
    rotations = [quat_to_matrix(q) for q in walk.quat]
    est = BaseStateEstimator(kin)

    def kinematics(i: int) -> object:
        k = i % n_walk
        return kin.feet(walk.q[k], walk.qd[k], rotations[k], walk.gyro[k])

    def update(i: int) -> object:
        k = i % n_walk
        return est.update(0.001, walk.quat[k], walk.gyro[k], walk.accel[k], walk.q[k], walk.qd[k], trust[k])

    for i in range(500):  # warm-up (caches, first initialisation)
        update(i)
    results = {"kinematics": time_calls(kinematics, args.samples), "update": time_calls(update, args.samples)}
    try:
        from state_estimator.estimator_node import feet_poses, odometry

        sample = update(0)
        stamp = __import__("builtin_interfaces.msg", fromlist=["Time"]).Time()
        cov = 1e-4 * np.eye(3)
        results["messages"] = time_calls(lambda _: (odometry(sample, stamp, cov, cov), feet_poses(sample, stamp)),
                                         args.samples)
    except ImportError as err:  # ROS not importable: core figures only
        print(f"(messages not timed: {err})")
    print(f"state estimator benchmark: {args.samples} calls each, pinned to core {args.core}, "
          f"python {platform.python_version()}, load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    for name, us in results.items():
        print(report(name, us))
    total = float(np.median(results["update"]) + np.median(results.get("messages", np.zeros(1))))
    print(f"per IMU sample (update + messages, median): {total:.1f} us = {total / BUDGET_US:.2f} of the 1 kHz budget")


if __name__ == "__main__":
    main()
