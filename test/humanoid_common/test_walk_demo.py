"""The closed loop through separate processes (graph_demo.yaml, lockstep) and the walk demo.

One scenario (module fixture) with an untrained smoke-exported policy: the graph comes up,
data flows, the policy stands, the first target releases the harness, then the policy
process is killed and the simulator must go to damping within 100 ms of simulated time.
An untrained policy falls within about a second, so the kill comes 0.3 s after release.
The 10 s walk needs the committed trained policy and is skipped without it.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from humanoid_common.demo_monitor import DemoMonitor, Recording, fall_reason, projected_gravity_xy
from humanoid_common.graph import load_graph
from humanoid_common.paths import config_dir
from humanoid_common.testing import NodeProcess, next_domain_id
from humanoid_common.walk_demo import (
    DEMO_SEGMENTS,
    Segment,
    command_at,
    parse_segments,
    policy_fallback,
    wait_for_graph,
)

COMMITTED_POLICY = Path(__file__).resolve().parents[2] / "src/rl_locomotion_policy/policies/walk/policy.pt"
# WALK_TEST_POLICY=/path/policy.pt runs the walk test on an exported checkpoint instead
WALK_POLICY = Path(os.environ.get("WALK_TEST_POLICY", str(COMMITTED_POLICY)))
KILL_AFTER_RELEASE = 0.3  # s of sim time: before an untrained policy tips over (about 0.8 s)


# --- pure parts ---------------------------------------------------------------------------
def test_demo_graph_has_the_default_graphs_nodes_and_lockstep_parameters() -> None:
    for bridge in ("sim", "can"):
        default, demo = load_graph(bridge=bridge), load_graph(config_dir() / "graph_demo.yaml", bridge=bridge)
        assert [(n.name, n.package, n.executable, n.remaps) for n in default.nodes] == \
            [(n.name, n.package, n.executable, n.remaps) for n in demo.nodes]
        assert not default.use_sim_time  # real time runs on the wall clock, as the robot does
        assert demo.use_sim_time  # lockstep: the can graph too runs on the simulator's /clock
    can = {n.name: n for n in load_graph(config_dir() / "graph_demo.yaml", bridge="can").nodes}
    assert can["hil_sim"].parameters["timing_mode"] == "lockstep"
    assert "use_sim_time:=true" not in can["hil_sim"].ros_args(use_sim_time=True)
    nodes = {n.name: n for n in load_graph(config_dir() / "graph_demo.yaml").nodes}
    assert nodes["sim_bridge"].parameters == {"timing_mode": "lockstep", "lockstep_timeout": 2.0}
    # lockstep: a sample may reach a node a period or two before its /clock
    assert nodes["footstep_planner"].parameters == {"trigger": "odom", "max_stamp_lead": 0.1}
    assert nodes["policy"].parameters == {"autostart": "none", "trigger": "gait_phase", "confirm_ticks": 1,
                                          "max_stamp_lead": 0.1}
    # the clock source must not wait for its own /clock
    assert "use_sim_time:=true" not in nodes["sim_bridge"].ros_args(use_sim_time=True)
    assert "use_sim_time:=true" in nodes["policy"].ros_args(use_sim_time=True)


def test_command_script_turns_the_direction_and_ends_at_zero() -> None:
    assert command_at(DEMO_SEGMENTS, 1.0) == (0.0, 0.0)
    assert command_at(DEMO_SEGMENTS, 3.0) == pytest.approx((0.5, 0.0))
    vx, vy = command_at(DEMO_SEGMENTS, 12.0)  # halfway through the turn: 45 degrees
    assert math.atan2(vy, vx) == pytest.approx(math.pi / 4) and math.hypot(vx, vy) == pytest.approx(1.0)
    assert command_at(DEMO_SEGMENTS, 100.0) == (0.0, 0.0)
    assert parse_segments("2:0,10:0.5") == (Segment("segment 0", 2.0, 0.0), Segment("segment 1", 10.0, 0.5))


def test_the_demo_falls_back_to_the_in_training_policy_only_without_a_walking_one(tmp_path: Path) -> None:
    (tmp_path / "in_training").mkdir()
    (tmp_path / "in_training" / "policy.pt").write_bytes(b"x")
    assert policy_fallback([], tmp_path) == tmp_path / "in_training" / "policy.pt"
    assert policy_fallback(["policy.policy_path=/my/policy.pt"], tmp_path) is None  # the user's choice wins
    (tmp_path / "walk").mkdir()
    (tmp_path / "walk" / "policy.pt").write_bytes(b"x")
    assert policy_fallback([], tmp_path) is None  # the committed walking policy is the node's default
    assert policy_fallback([], tmp_path / "nowhere") is None


def test_fall_check_uses_height_and_tilt() -> None:
    upright = projected_gravity_xy(1.0, 0.0, 0.0, 0.0)
    assert upright == pytest.approx((0.0, 0.0))
    assert fall_reason((0.0, 0, 0, 0.6, 0, 0, *upright)) is None
    assert "height" in fall_reason((0.0, 0, 0, 0.2, 0, 0, *upright))
    half = math.sqrt(0.5)  # 90 degrees about x: gravity along the body y axis
    assert "tilt" in fall_reason((0.0, 0, 0, 0.6, 0, 0, *projected_gravity_xy(half, half, 0.0, 0.0)))


# --- the closed loop ----------------------------------------------------------------------
@dataclass
class LoopRun:
    rec: Recording
    release_time: float  # sim s, from the simulator's diagnostics
    at_kill: Recording  # copy of the counters when the policy was killed
    logs: str


def _start_graph(policy: Path, domain: int, log_dir: Path) -> dict[str, NodeProcess]:
    # graph_demo.yaml's lockstep_timeout (2 s) keeps a starved policy process (2 loaded cores)
    # apart from a dead one, whose carry-on the kill test exercises.
    graph = load_graph(config_dir() / "graph_demo.yaml", overrides={"policy": {"policy_path": str(policy)}})
    return {n.name: NodeProcess(n.package, n.executable, domain, log_dir, args=n.ros_args(graph.namespace,
                                                                                          graph.use_sim_time))
            for n in graph.nodes}


@pytest.fixture(scope="module")
def loop_run(smoke_policy: Path, tmp_path_factory: pytest.TempPathFactory) -> LoopRun:
    domain = next_domain_id()
    procs = _start_graph(smoke_policy, domain, tmp_path_factory.mktemp("loop_logs"))
    mon = DemoMonitor(domain)
    try:
        problem = wait_for_graph(mon, lambda: all(p.alive() for p in procs.values()))
        assert problem is None, problem
        assert mon.request("stand") == (True, "idle -> standing")
        assert mon.spin_until(lambda: any(s == "running" for _, s, _ in mon.rec.sim_states), 30.0), \
            "the first joint_targets did not release the harness"
        release = next(t for t, s, _ in mon.rec.sim_states if s == "running")
        assert mon.spin_until(lambda: (mon.sim_time or 0.0) >= release + KILL_AFTER_RELEASE, 30.0), \
            f"sim time stuck at {mon.sim_time} after the release at {release}"
        at_kill = Recording(targets=mon.rec.targets, target_stamps=list(mon.rec.target_stamps),
                            ground_truth=list(mon.rec.ground_truth),
                            estimate=list(mon.rec.estimate), sim_states=list(mon.rec.sim_states))
        procs["policy"].kill()  # SIGKILL, as a crash
        mon.spin_until(lambda: mon.rec.sim_states[-1][1] in ("damping", "fallen"), 30.0)
        mon.spin_for(0.2)
        return LoopRun(mon.rec, release, at_kill, "\n".join(p.log()[-3000:] for p in procs.values()))
    finally:
        mon.close()
        for proc in procs.values():
            proc.stop()


@pytest.mark.slow
def test_closed_loop_data_flows_in_lockstep(loop_run: LoopRun) -> None:
    rec = loop_run.at_kill
    gt, est = np.array(rec.ground_truth), np.array(rec.estimate)
    assert gt[-1, 0] - gt[0, 0] > 0.3, "sim time did not advance"
    assert np.all(np.diff(gt[:, 0]) > 0.0), "ground truth stamps must increase"
    # lockstep: after the release every target advances one 10 ms period, so the targets
    # received cover the sim time since the release (a few in flight at either end)
    periods = round((gt[-1, 0] - loop_run.release_time) / 0.01)
    assert rec.targets >= periods - 2, (rec.targets, periods, loop_run.logs)
    # the policy stamps each target with its /clock time: one period after the previous
    # target's on average, never more than a few periods apart. Single steps of 0 then 20 ms
    # happen when the policy takes gait_phase before the /clock of the same period (two
    # topics, no order between them); 20 ms alone is a target this probe missed (keep last 1)
    steps = np.round(np.diff(rec.target_stamps[5:]), 6)
    assert len(steps) > 5 and np.all(steps <= 0.03) and abs(np.mean(steps) - 0.01) < 0.0025, steps
    # the estimator's height tracks the simulator's while the robot stands (paired by stamp)
    truth = {round(row[0], 3): row[3] for row in gt}
    errors = [abs(row[3] - truth[round(row[0], 3)]) for row in est if round(row[0], 3) in truth]
    assert len(errors) > 20
    assert max(errors) < 0.03, f"odom z differs from ground truth by up to {max(errors):.3f} m"


@pytest.mark.slow
def test_killing_the_policy_puts_the_simulator_into_damping_within_100_ms(loop_run: LoopRun) -> None:
    states = [(t, s, r) for t, s, r in loop_run.rec.sim_states if t > loop_run.release_time]
    assert states, f"no simulator state change after the kill\n{loop_run.logs}"
    t_damp, state, reason = states[0]
    assert state == "damping", f"expected damping after the kill, got {state}: {reason}"
    # from the simulator's own record of its last target (the probe may not have received
    # the last one: SIGKILL can cut a reliable delivery to one subscriber but not another)
    last = re.search(r"last target at sim time ([0-9.]+) s", reason)
    assert last, reason
    waited = t_damp - float(last.group(1))
    assert 0.1 - 1e-6 <= waited <= 0.1 + 0.011, f"damping {1e3 * waited:.0f} ms of sim time after the last target"


@pytest.mark.slow
@pytest.mark.skipif(not WALK_POLICY.is_file(),
                    reason="no trained walking policy committed yet (src/rl_locomotion_policy/policies/walk/policy.pt)")
def test_ten_second_walk_with_the_committed_policy(tmp_path: Path) -> None:
    """10 s of sim time at 0.5 m/s, no fall, distance within 20 % of commanded."""
    from humanoid_common import walk_demo

    args = walk_demo.parse_args(["--out", str(tmp_path / "walk"), "--no-bag", "--segments", "1:0,10:0.5",
                                 "--set", f"policy.policy_path={WALK_POLICY}"])
    outcome, mon = walk_demo.run(args, next_domain_id())
    assert outcome.code == walk_demo.EXIT_OK, outcome.summary
    assert mon is not None
    from humanoid_common.demo_report import metrics

    m = metrics(mon.rec, outcome.sim_time_start)
    assert m["distance_walked"] == pytest.approx(m["distance_commanded"], rel=0.2), m


# --- the demo driver ----------------------------------------------------------------------
@pytest.mark.slow
def test_demo_with_an_untrained_policy_reports_the_fall_and_exits_1(smoke_policy: Path, tmp_path: Path) -> None:
    from humanoid_common import walk_demo

    out = tmp_path / "demo"
    code = _run_demo(["--out", str(out), "--segments", "2:0,2:0.5", "--set", f"policy.policy_path={smoke_policy}"])
    assert code == walk_demo.EXIT_FELL
    report = (out / "report.md").read_text()
    assert "FAILED" in report and "FELL" in report
    for name in ("velocity.png", "steps.png", "contacts.png", "bag/metadata.yaml"):
        assert (out / name).is_file(), name


@pytest.mark.slow
def test_demo_without_a_policy_says_so_and_exits_3(tmp_path: Path) -> None:
    from humanoid_common import walk_demo

    out = tmp_path / "demo"
    code = _run_demo(["--out", str(out), "--no-bag", "--set", f"policy.policy_path={tmp_path / 'missing.pt'}"])
    assert code == walk_demo.EXIT_NO_POLICY
    assert "no policy loaded" in (out / "report.md").read_text()


def _run_demo(argv: list[str]) -> int:
    """walk_demo.main in this process, in a private domain."""
    from humanoid_common import walk_demo

    old = os.environ.get("ROS_DOMAIN_ID")
    os.environ["ROS_DOMAIN_ID"] = str(next_domain_id())
    try:
        return walk_demo.main(argv)
    finally:
        if old is None:
            del os.environ["ROS_DOMAIN_ID"]
        else:
            os.environ["ROS_DOMAIN_ID"] = old
