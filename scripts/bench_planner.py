#!/usr/bin/env python3
"""Benchmark the LIP footstep planner: time per update (one robot) and batch throughput.

Prints figures; it is not a test. Usage (from the repository root, after scripts/env.sh):

    python scripts/bench_planner.py [--batch 4096] [--seconds 2.0]

Each "update" is what one 100 Hz control tick pays: the gait clock (gait_state) plus
FootstepPlanner.update, in re-plan mode (every tick plans, the worst case) and in
step-start mode (plans only when a step starts: the training mode), re-plan plus
terrain placement (place_on_terrain on a 10 m x 10 m, 2 cm map with gaps), and re-plan
with the integral speed feedback on (config/lip_footstep_planner.yaml's settings).
The budget ratio is time per update / 10 ms (the 100 Hz tick).
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src" / "lip_footstep_planner"))

from lip_footstep_planner.gait import gait_state  # noqa: E402
from lip_footstep_planner.planner import FootstepPlanner, PlannerConfig  # noqa: E402
from lip_footstep_planner.speed_feedback import SpeedFeedbackConfig  # noqa: E402
from lip_footstep_planner.terrain import HeightMap, Terrain, place_on_terrain  # noqa: E402

DT = 0.01  # s, the 100 Hz control tick
BUDGET = DT


GRAPH_FEEDBACK = SpeedFeedbackConfig(gain=1.0, settle_time=0.0)  # settle 0: it integrates from the first tick


def make_tick(batch: int, replan: bool, terrain: Terrain | None,
              feedback: SpeedFeedbackConfig | None = None) -> Callable[[], None]:
    """A closure doing one control tick for `batch` robots with random but plausible states."""
    rng = np.random.default_rng(0)
    planner = FootstepPlanner(PlannerConfig(replan=replan, speed_feedback=feedback or SpeedFeedbackConfig()), batch)
    com = rng.normal(0.0, 0.05, (batch, 3)) + [0.0, 0.0, 0.6]
    vel = rng.normal(0.0, 0.5, (batch, 3))
    feet = np.stack([np.zeros((batch, 3)) + [0.0, -0.12, 0.0], np.zeros((batch, 3)) + [0.0, 0.12, 0.0]], 1)
    cmd = rng.uniform(-2.0, 2.0, (batch, 2))
    offsets = rng.uniform(0.0, 0.35, batch)  # robots at different points of their gait
    clock = [0.0]

    def tick() -> None:
        clock[0] += DT
        gait = gait_state(offsets + clock[0], 0.35)
        plan = planner.update(gait, com, vel, feet, cmd)
        if terrain is not None:
            place_on_terrain(plan, gait.swing_foot, terrain)

    return tick


def time_per_call(fn: Callable[[], None], seconds: float) -> float:
    """Median seconds per call over repeated timed blocks totalling about `seconds`."""
    for _ in range(20):
        fn()
    start, calls = time.perf_counter(), 0
    while time.perf_counter() - start < 0.2:
        fn()
        calls += 1
    block = max(1, calls // 4)
    samples = []
    end = time.perf_counter() + seconds
    while time.perf_counter() < end or len(samples) < 5:
        t0 = time.perf_counter()
        for _ in range(block):
            fn()
        samples.append((time.perf_counter() - t0) / block)
    return float(np.median(samples))


def gap_terrain() -> Terrain:
    rng = np.random.default_rng(1)
    heights = rng.uniform(0.0, 0.03, (500, 500))
    heights[:, 250:265] = np.nan  # a 30 cm gap across the map
    return Terrain(HeightMap(heights, -5.0, -5.0, 0.02))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--batch", type=int, default=4096)
    parser.add_argument("--seconds", type=float, default=2.0, help="timing per case, s")
    args = parser.parse_args()
    terrain = gap_terrain()
    print(f"python {platform.python_version()}, numpy {np.__version__}, {platform.processor() or platform.machine()}")
    print(f"{'case':<28} {'batch':>6} {'us/update':>11} {'updates/s':>11} {'robot-upd/s':>13} {'budget':>8}")
    cases = (("re-plan every tick", True, None, None), ("step-start (training)", False, None, None),
             ("re-plan + terrain", True, terrain, None), ("re-plan + speed feedback", True, None, GRAPH_FEEDBACK))
    for label, replan, ter, feedback in cases:
        for batch in (1, args.batch):
            t = time_per_call(make_tick(batch, replan, ter, feedback), args.seconds)
            print(f"{label:<28} {batch:>6} {t * 1e6:>11.1f} {1.0 / t:>11.0f} {batch / t:>13.3g} {t / BUDGET:>7.1%}")


if __name__ == "__main__":
    main()
