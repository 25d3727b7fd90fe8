"""The default graph in real time (config/graph.yaml: separate processes, wall clock) walks
with the committed policy; and the command script's pure parts."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from humanoid_common.realtime_run import MAX_EVENTS_LISTED, RunReport, command_at, run_graph, walk_script
from humanoid_common.testing import next_domain_id

WALK_POLICY = Path(__file__).resolve().parents[2] / "src/rl_locomotion_policy/policies/walk/policy.pt"


def test_walk_script_stands_walks_turns_left_and_stops() -> None:
    script = walk_script(60.0)
    assert command_at(script, 0.0) == (0.0, 0.0)
    assert command_at(script, 10.0) == (0.5, 0.0)
    assert command_at(script, 30.0) == (1.0, 0.0)
    vx, vy = command_at(script, 50.9)  # the end of the turn: 90 degrees to the left at 0.5 m/s
    assert math.hypot(vx, vy) == pytest.approx(0.5) and math.atan2(vy, vx) == pytest.approx(math.pi / 2)
    assert command_at(script, 59.0) == (0.0, 0.0)
    assert [s.start for s in walk_script(20.0)] == pytest.approx([s.start / 3 for s in script])


def test_a_report_lists_the_windows_warnings_after_its_trips_and_counts_the_rest() -> None:
    events = [f"{k:6.2f} s state_estimator: no valid imu/data for 63 ms: not publishing" for k in range(25)]
    lines = RunReport(seconds=30.0, targets=2031, trips=["policy: walking -> damping: stale input"],
                      events=events).lines()
    assert lines[0].startswith("window 30.0 s: 2031 joint_targets = 67.7 Hz; trips 1: policy: walking -> damping")
    assert lines[1:MAX_EVENTS_LISTED + 1] == [f"  event {e}" for e in events[:MAX_EVENTS_LISTED]]
    assert lines[MAX_EVENTS_LISTED + 1] == f"  ... {25 - MAX_EVENTS_LISTED} more events"


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.realtime
@pytest.mark.skipif(not WALK_POLICY.is_file(), reason="no walking policy committed")
def test_the_default_graph_walks_20_s_in_real_time(tmp_path: Path) -> None:
    """Run with `python -m pytest -m realtime`; the default run leaves it out. The graph runs
    under SCHED_FIFO (config/graph.yaml's realtime_priority), so the test process beside it
    does not preempt a hop; without permission for FIFO (not root) it runs at nice -10 and
    measures the machine as much as the code. 2026-12-22: 7 of 8 runs passed (5 from a fresh
    clone, 2 inside the full suite); the eighth, inside the suite, fell after the release and
    before the window with no trip of the policy (its log was lost with the test's tmp dir,
    so a failure now prints the log's tail).

    No lockstep: the simulator runs on the wall clock and every node must keep up. The
    policy ticks once per control period (>= 95 Hz over the window), nothing trips to
    damping (the 50 ms input-age limit and the 100 ms target watchdog as configured), the
    robot does not fall, and it covers most of the commanded path (scaled script: 5 s at
    0.5 m/s, 5 s at 1.0 m/s, 5 s turning at 0.5 m/s: 10 m)."""
    log = tmp_path / "launch.log"
    report = run_graph(next_domain_id(), 20.0, log=log)
    print("\n".join(report.lines()))
    assert report.trips == [], f"{report.trips}\n{log.read_text()[-6000:]}"
    assert not report.fell
    assert report.tick_rate >= 95.0, report.lines()
    assert report.distance > 7.0, report.lines()
