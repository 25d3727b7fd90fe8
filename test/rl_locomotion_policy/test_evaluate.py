"""Evaluation: metric functions on hand-made traces, the env options it adds, an end-to-end
run of the command on an untrained export, and the committed policy's walk (skipped
while none is committed)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from humanoid_common.robot import load_robot_config
from lip_footstep_planner import lip
from rl_locomotion_policy import eval_metrics as m
from rl_locomotion_policy.env import StepTrackingEnv
from rl_locomotion_policy.evaluate import (
    COMMITTED_POLICY,
    SCENARIOS,
    Thresholds,
    evaluation_env_config,
    graph_planner_replans,
    graph_planner_speed_feedback,
    main,
    run_scenario,
    scenario_metrics,
)

ROBOT = load_robot_config()
TS = 0.35


# --- metrics on synthetic traces ----------------------------------------------------------------


def test_contact_events_are_the_transitions() -> None:
    c = np.array([1, 1, 0, 0, 0, 1, 1, 0, 1], bool)  # dt = 0.1, t0 = 1.0
    ev = m.contact_events(c, 0.1, t0=1.0)
    np.testing.assert_allclose(ev.liftoff, [1.2, 1.7])
    np.testing.assert_allclose(ev.touchdown, [1.5, 1.8])
    assert len(m.contact_events(np.ones(5, bool), 0.1).touchdown) == 0


def test_schedule_offsets_follow_the_gait_clock() -> None:
    # step 0 (t in [0, T_s)) is right stance: right touches down at 0, left lifts off at 0
    assert m.scheduled_phase_offset(m.RIGHT, "touchdown", TS) == 0.0
    assert m.scheduled_phase_offset(m.LEFT, "liftoff", TS) == 0.0
    assert m.scheduled_phase_offset(m.RIGHT, "liftoff", TS) == TS
    assert m.scheduled_phase_offset(m.LEFT, "touchdown", TS) == TS
    np.testing.assert_allclose(m.schedule_errors(np.array([0.72, 1.35, 0.0]), 0.0, 0.7), [0.02, 0.05, 0.0],
                               atol=1e-12)


def test_contact_timing_errors_of_a_late_gait() -> None:
    """A perfect alternating gait delayed by 15 ms: every event is 15 ms off."""
    dt = 0.001
    t = np.arange(int(3.0 / dt)) * dt
    n = np.floor((t - 0.015) / TS + 1e-9).astype(int)
    right = (n % 2 == 0) | (t < 0.015)
    left = (n % 2 == 1) | (t < 0.015)
    errors = m.contact_timing_errors(np.stack([right, left], -1), dt, TS, t_min=0.5)
    # events at k T_s + 15 ms for k = 2..8 (t >= 0.5), one touchdown and one lift-off each
    assert len(errors) == 2 * 7
    np.testing.assert_allclose(errors, 0.015, atol=1e-9)
    # early by 30 ms reads the same
    np.testing.assert_allclose(m.schedule_errors(np.array([0.67]), 0.0, 0.7), [0.03], atol=1e-12)


@pytest.mark.parametrize("delay", [0.02, 0.021])
def test_a_gait_exactly_at_the_timing_bound_meets_it(delay: float) -> None:
    """20 ms late on the 1 ms grid is 20 ms, not 20 ms plus float noise (which failed the
    evaluation's <= 0.02 s timing bound); 21 ms stays above it."""
    dt = 0.001
    t = np.arange(int(20.0 / dt)) * dt
    n = np.floor((t - delay) / TS + 1e-9).astype(int)
    right = (n % 2 == 0) | (t < delay)
    left = (n % 2 == 1) | (t < delay)
    errors = m.contact_timing_errors(np.stack([right, left], -1), dt, TS, t_min=0.5)
    assert len(errors) > 100
    assert np.all(errors <= Thresholds().timing_error) == (delay <= 0.02)
    np.testing.assert_allclose(errors, delay, atol=1e-9)


def test_touchdowns_per_step_count_the_scuffs_of_a_swing_foot() -> None:
    """A clean alternating gait touches down once per step; a swing foot that touches the
    ground for 20 ms, 30 ms after each lift-off, adds one touchdown per step."""
    dt = 0.001
    t = np.arange(int(6.0 / dt)) * dt
    n = np.floor(t / TS + 1e-9).astype(int)
    right, left = n % 2 == 0, n % 2 == 1
    contact = np.stack([right, left], -1)
    in_step = t - n * TS
    brush = (in_step >= 0.03) & (in_step < 0.05)
    scuffing = contact | np.stack([brush & ~right, brush & ~left], -1)
    steps = (6.0 - 2.0) / TS  # 11.43 scheduled steps in [2, 6)
    # touchdowns at k T_s for k = 6..17 (2.1 .. 5.95 s): 12 of them
    assert m.touchdown_count(contact, dt, 2.0, 6.0) == 12
    assert m.touchdown_count(scuffing, dt, 2.0, 6.0) == 24
    assert m.touchdown_count(contact, dt, 2.0, 6.0) / steps == pytest.approx(12 / 11.43, abs=1e-3)
    # the timing median sees them: none of the clean events is off, about half of the
    # scuffing gait's are (its brush lift-offs 50 ms, its brush touchdowns 320 ms), which
    # puts the median on the edge of the 20 ms bound with steps that are all on time
    assert np.all(m.contact_timing_errors(contact, dt, TS, 2.0, 6.0) == 0.0)
    off = m.contact_timing_errors(scuffing, dt, TS, 2.0, 6.0) > Thresholds().timing_error
    assert 0.45 <= off.mean() <= 0.5


def test_swing_step_of_touchdown_matches_the_nearest_scheduled_end() -> None:
    # left swings in even steps (ends at 0.35, 1.05, ...), right in odd ones (ends 0.70, 1.40, ...)
    assert m.swing_step_of_touchdown(0.36, m.LEFT, TS) == 0
    assert m.swing_step_of_touchdown(1.00, m.LEFT, TS) == 2
    assert m.swing_step_of_touchdown(0.68, m.RIGHT, TS) == 1
    assert m.swing_step_of_touchdown(1.45, m.RIGHT, TS) == 3
    assert m.swing_step_of_touchdown(0.02, m.RIGHT, TS) == -1


def test_touchdown_error_against_the_target_of_the_swing_step() -> None:
    """Left foot lands at 0.36 s, 3 cm and 4 cm from its step-0 target: error 5 cm; a later
    target (step 1: left is stance, target = its support) must not be used."""
    dt, pdt = 0.001, 0.01
    T = 800
    contact = np.ones((T, 2), bool)
    contact[10:360, m.LEFT] = False  # lift-off 0.01 s, touchdown 0.36 s
    feet = np.zeros((T, 2, 2))
    feet[360:, m.LEFT] = [0.33, 0.34]
    targets = np.zeros((T // 10, 2, 2))
    targets[:35, m.LEFT] = [0.30, 0.30]  # step 0 plan
    targets[35:, m.LEFT] = [0.33, 0.34]  # step 1: the support foot where it landed
    err, actual, desired = m.touchdown_errors(contact, feet, dt, targets, pdt, TS)
    np.testing.assert_allclose(err, [0.05], atol=1e-12)
    np.testing.assert_allclose(actual, [[0.33, 0.34]])
    np.testing.assert_allclose(desired, [[0.30, 0.30]])
    assert len(m.touchdown_errors(contact, feet, dt, targets, pdt, TS, t_min=0.5)[0]) == 0
    # re-planned every tick: the target moved during the swing; the last plan of step 0
    # (tick 34, 0.34 s) is the one the foot was sent to, not the one in the middle of it
    targets[:34, m.LEFT] = [0.10, 0.10]
    targets[34, m.LEFT] = [0.33, 0.30]
    err, _, desired = m.touchdown_errors(contact, feet, dt, targets, pdt, TS)
    np.testing.assert_allclose(err, [0.04], atol=1e-12)
    np.testing.assert_allclose(desired, [[0.33, 0.30]])


def test_windowed_velocity_errors() -> None:
    dt = 0.01
    s = 500  # 5 s
    cmd = np.tile([0.5, 0.0], (s, 1))
    vel = np.tile([0.6, 0.0], (s, 1))
    vel[300:400] = [0.5, 0.3]  # window [3, 4): mean (0.5, 0.3) -> error 0.3
    vel[200:300:2] = [0.8, 0.0]  # window [2, 3): mean 0.7 -> error 0.2
    err = m.windowed_velocity_errors(vel, cmd, dt, 1.0, 2.0)
    np.testing.assert_allclose(err, [0.2, 0.3, 0.1], atol=1e-12)
    # a fall at 3.5 s keeps only the window that ended before it
    np.testing.assert_allclose(m.windowed_velocity_errors(vel, cmd, dt, 1.0, 2.0, alive_s=3.5), [0.2],
                               atol=1e-12)
    assert len(m.windowed_velocity_errors(vel[:150], cmd[:150], dt)) == 0


def test_heading_follow_time() -> None:
    dt = 0.01
    t = np.arange(1000) * dt
    # yaw ramps from 0 to pi/2 between 6 s and 8 s, target pi/2, tolerance 0.3 rad:
    # inside from yaw >= pi/2 - 0.3, i.e. t = 6 + 2 (1 - 0.3 / (pi/2)) = 7.618 s
    yaw = np.clip((t - 6.0) / 2.0, 0.0, 1.0) * np.pi / 2
    follow = m.heading_follow_time(yaw, np.pi / 2, dt, 6.0, 0.3, 1.0)
    assert follow == pytest.approx(2.0 * (1 - 0.3 / (np.pi / 2)), abs=dt)
    # a brief excursion inside the band that does not last hold_s does not count
    wobble = np.zeros(1000)
    wobble[650:660] = np.pi / 2
    wobble[920:] = np.pi / 2
    assert m.heading_follow_time(wobble, np.pi / 2, dt, 6.0, 0.3, 1.0) == float("inf")  # 1 s hold does not fit
    assert m.heading_follow_time(wobble, np.pi / 2, dt, 6.0, 0.3, 0.5) == pytest.approx(3.2)
    # wrap-around: yaw near -pi follows a target of +pi
    assert m.heading_follow_time(np.full(300, -3.1), np.pi, dt, 0.0, 0.3, 1.0) == 0.0


def _lip_walk(om: float, steps: int, per: int, dtf: float, b: tuple[float, float], start_vel: np.ndarray,
              theta: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An exact LIP (eq. 1 in closed form: cosh/sinh) whose swing foot lands where eq. 7 and
    11 send it at every step start. Returns CoM xy, CoM velocity (physics rate) and feet."""
    c, cd, support = np.zeros(2), start_vel.astype(float), np.array([0.0, -0.15])
    com, vel, feet = np.zeros((steps * per, 2)), np.zeros((steps * per, 2)), np.zeros((steps * per, 2, 2))
    for n in range(steps):
        stance = m.RIGHT if n % 2 == 0 else m.LEFT
        xf = lip.final_capture_point(c + cd / om, support, om, TS)
        target = lip.desired_step(xf, b[0], b[1], theta, n)
        for k in range(per):
            i = n * per + k
            com[i], vel[i], feet[i, stance], feet[i, 1 - stance] = c, cd, support, target
            r = c - support
            c = support + r * np.cosh(om * dtf) + cd / om * np.sinh(om * dtf)
            cd = r * om * np.sinh(om * dtf) + cd * np.cosh(om * dtf)
        support = target
    return com, vel, feet


@pytest.mark.parametrize("theta", [0.0, 0.7])
def test_capture_offsets_of_a_lip_that_steps_where_the_planner_says(theta: float) -> None:
    """On an exact LIP the planner is deadbeat: from the second step on the step-start
    capture offset is (b_x, b_y) of eq. 9, whatever the first step's velocity was."""
    om, v, w, dtf, dtp = 4.0, 0.5, 0.3, 0.001, 0.01
    per = round(TS / dtf)
    b = m.lip_fixed_point_offset(v, w, om, TS)
    growth = np.exp(om * TS)
    np.testing.assert_allclose(b, [v * TS / (growth - 1), w / (growth + 1)])  # eq. 9 by hand
    com, vel, feet = _lip_walk(om, 6, per, dtf, (b[0], b[1]), np.array([0.2, -0.5]), theta)
    rate = round(dtp / dtf)
    args = (com[::rate], vel[::rate], np.full(len(com) // rate, om), np.full(len(com) // rate, theta), feet,
            dtp, dtf, TS)
    later = m.step_start_capture_offsets(*args, t_min=TS)
    assert later.shape == (5, 2)
    np.testing.assert_allclose(later, np.tile(b, (5, 1)), atol=2e-4)
    first = m.step_start_capture_offsets(*args, t_max=TS)
    assert first.shape == (1, 2) and np.abs(first[0] - b).max() > 0.02  # the arbitrary start is not the LIP gait


def test_survival_share() -> None:
    assert m.survival_share(np.array([np.inf, 3.0, np.inf, np.inf])) == 0.75


# --- the environment options the evaluation uses ------------------------------------------------


def test_added_pushes_change_velocity_by_exactly_v_and_training_default_is_unchanged() -> None:
    cfg = replace(evaluation_env_config(4, 1.0, seed=3, threads=1), physics_dt=0.002)
    env = StepTrackingEnv(cfg, ROBOT)
    assert np.allclose(env.qpos[:, 3:7], [1, 0, 0, 0])  # init_yaw_range 0: facing +x
    env.set_commands(np.tile([0.5, 0.0], (4, 1)), restart_plan=True)
    assert np.allclose(env.command, [0.5, 0.0])
    env.episode_length_buf[:] = round(5.0 / cfg.policy_dt)
    before = env.qvel[:, 0:2].copy()
    env._apply_pushes()
    np.testing.assert_allclose(np.linalg.norm(env.qvel[:, 0:2] - before, axis=1), 0.3)
    env.close()
    from rl_locomotion_policy.env_config import DomainRandomization, EnvConfig

    assert DomainRandomization().push_mode == "set" and EnvConfig().init_yaw_range == pytest.approx(np.pi)


# --- the command end to end ----------------------------------------------------------------------


@pytest.mark.slow
def test_evaluate_command_writes_summary_and_figures(smoke_policy: Path, tmp_path: Path) -> None:
    out = tmp_path / "eval"
    rc = main(["--policy", str(smoke_policy), "--out", str(out), "--episodes", "2", "--duration", "1.0",
               "--threads", "1", "--scenarios", "forward_0.5", "turn_90"])
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["scenarios"]) == {"forward_0.5", "turn_90"}
    s = summary["scenarios"]["forward_0.5"]
    assert s["episodes"] == 2 and 0.0 <= s["survival"] <= 1.0 and isinstance(s["pass"], bool)
    assert s["touchdowns_per_step"] is None or s["touchdowns_per_step"] >= 0.0  # None: no time after settling
    assert "touchdowns_per_step" in summary["definitions"]
    assert summary["settings"]["physics_dt"] == 0.001
    assert summary["settings"]["planner_replan"] is True  # as config/lip_footstep_planner.yaml has it
    assert summary["settings"]["randomization"]["push_mode"] == "add"
    assert "heading_follow_share" in summary["scenarios"]["turn_90"]
    assert summary["pass"] is False  # an untrained policy cannot pass
    for name in ("velocity_tracking.png", "contact_schedule.png", "footsteps.png", "heading.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name


def test_the_evaluation_plans_as_the_graph_planner_is_configured(tmp_path: Path) -> None:
    assert graph_planner_replans() is True  # the committed config: replan_mode every_tick
    params = tmp_path / "planner.yaml"
    params.write_text("/**:\n  ros__parameters:\n    replan_mode: step_start\n")
    assert graph_planner_replans(params) is False
    params.write_text("/**:\n  ros__parameters:\n    step_duration: 0.35\n")
    assert graph_planner_replans(params) is True  # the node's default
    params.write_text("/**:\n  ros__parameters:\n    replan_mode: sometimes\n")
    with pytest.raises(ValueError, match="replan_mode 'sometimes'"):
        graph_planner_replans(params)


def test_the_evaluation_uses_the_graph_planners_speed_feedback(tmp_path: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    committed = graph_planner_speed_feedback()  # config/lip_footstep_planner.yaml
    assert (committed.gain, committed.max_correction, committed.settle_time) == (1.0, 0.7, 2.0)
    params = tmp_path / "planner.yaml"
    params.write_text("/**:\n  ros__parameters:\n    replan_mode: every_tick\n")
    assert graph_planner_speed_feedback(params).gain == 0.0  # the node's default: off
    params.write_text("/**:\n  ros__parameters:\n    speed_integral_gain: -2.0\n")
    with pytest.raises(ValueError, match="speed_integral_gain must be finite and >= 0"):
        graph_planner_speed_feedback(params)
    assert main(["--speed-integral-gain", "-1", "--out", str(tmp_path)]) == 1
    assert "speed_integral_gain must be finite and >= 0" in capsys.readouterr().err


def test_missing_policy_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--policy", str(tmp_path / "nope.pt"), "--out", str(tmp_path)]) == 2
    assert "policy file not found" in capsys.readouterr().err


# --- the committed policy --------------------------------------------------------------------------


@pytest.mark.skipif(not COMMITTED_POLICY.is_file(),
                    reason=f"no committed policy at {COMMITTED_POLICY} yet")
def test_committed_policy_stands_and_walks() -> None:
    from rl_locomotion_policy.export import load_policy

    policy = load_policy(COMMITTED_POLICY, ROBOT)
    forward = next(s for s in SCENARIOS if s.name == "forward_0.5")
    stand = next(s for s in SCENARIOS if s.name == "forward_0.0")
    torch.set_num_threads(1)
    replan = graph_planner_replans()  # the planner as the graph runs it, as evaluate's default
    speed = graph_planner_speed_feedback()
    walk = run_scenario(policy, forward, episodes=2, duration_s=3.0, seed=0, robot=ROBOT, threads=1, replan=replan,
                        speed=speed)
    assert np.all(~np.isfinite(walk.fall_s)), f"fell at {walk.fall_s} s"
    assert np.all(walk.base_xy[:, -1, 0] - walk.base_xy[:, 0, 0] > 0.5)
    # one touchdown per step at 0.5 m/s (2-3 s: about 3 steps a foot, so 0.6-1.4 is clean)
    assert 0.6 <= scenario_metrics(walk, Thresholds())["touchdowns_per_step"] <= 1.4
    still = run_scenario(policy, stand, episodes=2, duration_s=3.0, seed=0, robot=ROBOT, threads=1, replan=replan,
                         speed=speed)
    assert scenario_metrics(still, Thresholds())["survival"] == 1.0


@pytest.mark.skipif(not COMMITTED_POLICY.is_file(), reason=f"no committed policy at {COMMITTED_POLICY} yet")
def test_the_speed_feedback_brings_the_committed_policy_up_to_a_fast_command() -> None:
    """At 1.5 m/s the committed policy walks ~1.26 m/s on the paper's planner (docs/training.md);
    the graph planner's feedback adds speed to the plan until it walks the command."""
    from rl_locomotion_policy.export import load_policy

    policy = load_policy(COMMITTED_POLICY, ROBOT)
    fast = next(s for s in SCENARIOS if s.name == "forward_1.5")
    torch.set_num_threads(1)
    speeds, corrections = {}, {}
    for name, speed in (("off", None), ("on", graph_planner_speed_feedback())):
        trace = run_scenario(policy, fast, episodes=2, duration_s=12.0, seed=0, robot=ROBOT, threads=1, replan=True,
                             speed=speed)
        assert np.all(~np.isfinite(trace.fall_s)), (name, trace.fall_s)
        speeds[name] = float(trace.base_vel[:, 800:, 0].mean())  # 8-12 s
        corrections[name] = float(np.median(trace.speed_correction[:, 800:]))
    assert speeds["off"] < 1.35 and corrections["off"] == 0.0
    assert abs(speeds["on"] - 1.5) < 0.1, (speeds, corrections)
    assert 0.2 < corrections["on"] <= 0.7
