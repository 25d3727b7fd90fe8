"""Evaluate an exported step-tracking policy in MuJoCo at 1 kHz; no ROS.

    evaluate [--policy PATH] [--out DIR] [--episodes N] [--scenarios NAME ...] [--seed S]
             [--duration S] [--threads N] [--replan | --step-start] [--speed-integral-gain K]

Runs every scenario (a fixed world-frame velocity command, or a command whose direction
changes) as N parallel episodes of StepTrackingEnv (physics 1 ms, no friction/mass
randomisation, no observation noise, a 0.3 m/s velocity change in a random horizontal
direction every 5 s, base facing +x at the start; the planner re-plans as the graph's
planner node is configured to, config/lip_footstep_planner.yaml replan_mode, unless
--replan or --step-start says otherwise, and with that file's integral speed feedback
(speed_* parameters) unless --speed-integral-gain says otherwise), writes summary.json and the figures
(velocity tracking, contact schedule, footsteps) to DIR and prints a pass/fail table.
Metric definitions and thresholds: docs/evaluation.md.

Exit status: 0 when the evaluation ran (whether or not it passes), 2 when the policy is
missing or refused, 1 on other errors.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import argparse
import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
import yaml

from humanoid_common.parameter_file import read_parameter_file
from humanoid_common.paths import config_file
from humanoid_common.robot import RobotConfig, load_robot_config
from lip_footstep_planner import speed_feedback
from lip_footstep_planner.planner import PlannerConfig, clamp_command
from lip_footstep_planner.speed_feedback import SpeedFeedbackConfig
from rl_locomotion_policy import eval_metrics as m
from rl_locomotion_policy.committed import committed_policy
from rl_locomotion_policy.contract import PolicyContractError
from rl_locomotion_policy.env import StepTrackingEnv
from rl_locomotion_policy.env_config import DomainRandomization, EnvConfig
from rl_locomotion_policy.export import LoadedPolicy, load_policy
from rl_locomotion_policy.observation import yaw_of

PLANNER = PlannerConfig()  # the env planner's command limits (PlannerConfig defaults), m/s
COMMITTED_POLICY = committed_policy()


@dataclass(frozen=True)
class Thresholds:
    """The evaluation bar (docs/evaluation.md, "Thresholds and pass flags")."""

    survival: float = 0.95  # share of episodes that reach the end without a termination
    velocity_mae: float = 0.15  # m/s
    touchdown_error: float = 0.05  # m, median
    timing_error: float = 0.02  # s, median
    heading_follow_s: float = 3.0  # s
    heading_tolerance: float = 0.3  # rad
    heading_hold_s: float = 1.0  # s the heading must stay within tolerance
    settle_s: float = 2.0  # s ignored at the start for (b), (c), (d)
    window_s: float = 1.0  # s, velocity averaging window


@dataclass(frozen=True)
class Scenario:
    """command (m/s, world frame; the base starts facing +x). A turn scenario switches to
    turn_command at turn_fraction of the episode."""

    name: str
    command: tuple[float, float]
    required: bool = True  # counts for the top-level pass (2.0 m/s is report-only)
    turn_command: tuple[float, float] | None = None
    turn_fraction: float = 0.3  # 6 s into a 20 s episode: clear of the pushes at 5 and 10 s


SCENARIOS: tuple[Scenario, ...] = (
    Scenario("forward_0.0", (0.0, 0.0)),
    Scenario("forward_0.5", (0.5, 0.0)),
    Scenario("forward_1.0", (1.0, 0.0)),
    Scenario("forward_1.5", (1.5, 0.0)),
    Scenario("backward_0.5", (-0.5, 0.0)),
    Scenario("lateral_left_0.5", (0.0, 0.5)),
    Scenario("lateral_right_0.5", (0.0, -0.5)),
    Scenario("forward_2.0", (2.0, 0.0), required=False),
    Scenario("turn_90", (0.5, 0.0), turn_command=(0.0, 0.5)),
    Scenario("turn_180", (0.5, 0.0), turn_command=(-0.5, 0.0)),
)
SCENARIO_NAMES = tuple(s.name for s in SCENARIOS)


def evaluation_env_config(episodes: int, duration_s: float, seed: int, threads: int = 2,
                          replan: bool = False, speed: SpeedFeedbackConfig | None = None) -> EnvConfig:
    """The evaluation environment: 1 kHz physics, nominal model, pushes that add 0.3 m/s in a
    random horizontal direction every 5 s, no observation noise, commands never resampled,
    base yaw 0 at the start, no time-out within the episode. replan: the planner re-plans
    every policy tick (as the graph's planner node) instead of at each step start; speed: the
    planner's integral speed feedback (None: off)."""
    dr = DomainRandomization(friction=(1.0, 1.0), torso_mass_delta=(0.0, 0.0), push_interval_s=5.0,
                             push_velocity=0.3, push_mode="add", model_variants=1, obs_noise=())
    return replace(EnvConfig(), num_envs=episodes, physics_dt=0.001, episode_length_s=duration_s + 1.0,
                   command_resample_s=1e9, zero_command_fraction=0.0, init_yaw_range=0.0, seed=seed,
                   nthread=threads, randomization=dr, planner_replan=replan,
                   planner_speed_feedback=speed or SpeedFeedbackConfig())


@dataclass
class Trace:
    """One scenario's recording. Policy rate (S samples, dt_policy): sample j at j dt_policy,
    j = 0 the reset state. Physics rate (T samples, dt_physics): sample i at i dt_physics."""

    scenario: Scenario
    dt_policy: float
    dt_physics: float
    step_duration: float
    duration_s: float
    base_xy: np.ndarray  # (E, S, 2) m
    base_vel: np.ndarray  # (E, S, 2) m/s, world
    com_xy: np.ndarray  # (E, S, 2) m, the CoM the planner reads (EnvConfig.planner_com)
    com_vel: np.ndarray  # (E, S, 2) m/s, world, the same
    omega: np.ndarray  # (E, S) 1/s, the planner's LIP frequency of the step in force
    heading: np.ndarray  # (E, S) rad, the planner's command heading theta
    yaw: np.ndarray  # (E, S) rad
    command: np.ndarray  # (E, S, 2) m/s
    targets_xy: np.ndarray  # (E, S, 2, 2) m, planner's desired steps [right, left]
    contact: np.ndarray  # (E, T, 2) bool
    feet_xy: np.ndarray  # (E, T, 2, 2) m
    fall_s: np.ndarray  # (E,) time of the first termination, inf if none
    step_width: float  # w_hat, m
    speed_correction: np.ndarray  # (E, S) m/s, c the planner adds to the planned speed (speed_feedback)
    turn_s: float | None = None


def run_scenario(policy: LoadedPolicy, scenario: Scenario, episodes: int, duration_s: float, seed: int,
                 robot: RobotConfig, threads: int = 2, replan: bool = False,
                 speed: SpeedFeedbackConfig | None = None) -> Trace:
    """Roll the policy out for `episodes` parallel episodes of duration_s (s)."""
    cfg = evaluation_env_config(episodes, duration_s, seed, threads, replan, speed)
    env = StepTrackingEnv(cfg, robot)
    try:
        steps = round(duration_s / cfg.policy_dt)
        sub = env.substeps
        e = episodes
        cmd0 = np.tile(np.asarray(scenario.command, float), (e, 1))
        env.set_commands(cmd0, restart_plan=True)
        turn_step = None if scenario.turn_command is None else round(scenario.turn_fraction * steps)
        base_xy, base_vel, com_xy, com_vel = (np.zeros((e, steps + 1, 2)) for _ in range(4))
        yaw, omega, heading, correction = (np.zeros((e, steps + 1)) for _ in range(4))
        command = np.zeros((e, steps + 1, 2))
        targets = np.zeros((e, steps + 1, 2, 2))
        contact = np.zeros((e, steps * sub, 2), bool)
        feet = np.zeros((e, steps * sub, 2, 2), np.float32)
        fall = np.full(e, np.inf)

        def record(j: int) -> None:
            s = env.robot_state()
            base_xy[:, j], base_vel[:, j] = s.base_pos[:, :2], s.base_lin_vel[:, :2]
            com, vel = env.planner_com(s)  # the CoM the planner reads
            com_xy[:, j], com_vel[:, j], yaw[:, j] = com[:, :2], vel[:, :2], yaw_of(s.base_quat)
            omega[:, j], heading[:, j] = env.planner.plan.omega, env.planner.plan.command_heading
            correction[:, j] = env.planner.plan.speed_correction
            command[:, j], targets[:, j] = env.command, env.planner.plan.targets[:, :, :2]

        record(0)
        obs = env.get_observations()["policy"].numpy()
        threshold = cfg.contact_force_threshold
        for k in range(steps):
            _, _, done, _ = env.step(torch.from_numpy(policy(obs)))
            rows = slice(k * sub, (k + 1) * sub)
            contact[:, rows, 0] = env.substep_sensor("right_touch")[:, :, 0] > threshold
            contact[:, rows, 1] = env.substep_sensor("left_touch")[:, :, 0] > threshold
            feet[:, rows, 0] = env.substep_sensor("right_sole_pos")[:, :, :2]
            feet[:, rows, 1] = env.substep_sensor("left_sole_pos")[:, :, :2]
            newly = done.numpy().astype(bool) & ~np.isfinite(fall)
            fall[newly] = round((k + 1) * cfg.policy_dt, 6)
            if turn_step is not None and k + 1 == turn_step:
                env.set_commands(np.tile(np.asarray(scenario.turn_command, float), (e, 1)))
            record(k + 1)
            obs = env.get_observations()["policy"].numpy()
    finally:
        env.close()
    return Trace(scenario, cfg.policy_dt, cfg.physics_dt, robot.step_duration, duration_s, base_xy, base_vel,
                 com_xy, com_vel, omega, heading, yaw, command, targets, contact, feet, fall, robot.step_width,
                 correction, None if turn_step is None else turn_step * cfg.policy_dt)


def _num(x: float) -> float | None:
    """JSON-safe number (NaN/inf -> None)."""
    return float(x) if math.isfinite(x) else None


def _x_displacement(trace: Trace) -> np.ndarray:
    """(E,) m: base x at the end (or at the fall) minus base x at the start."""
    last = np.where(np.isfinite(trace.fall_s), np.round(trace.fall_s / trace.dt_policy) - 1,
                    trace.base_xy.shape[1] - 1).astype(int)
    return trace.base_xy[np.arange(len(last)), last, 0] - trace.base_xy[:, 0, 0]


def _capture_offsets(trace: Trace, th: Thresholds) -> np.ndarray:
    """(k, 2) step-start capture offsets of all episodes, steps from settle_s to the fall/end."""
    rows = [m.step_start_capture_offsets(trace.com_xy[ep], trace.com_vel[ep], trace.omega[ep], trace.heading[ep],
                                         trace.feet_xy[ep], trace.dt_policy, trace.dt_physics, trace.step_duration,
                                         th.settle_s, min(trace.fall_s[ep], trace.duration_s))
            for ep in range(len(trace.fall_s))]
    return np.concatenate(rows) if rows else np.zeros((0, 2))


def _capture_offset_report(trace: Trace, offsets: np.ndarray) -> dict:
    """The diagnosis of touchdown errors: measured step-start capture offsets against the LIP
    fixed point, and the factor e^(omega T_s) that turns their difference into target shift."""
    if len(offsets) == 0:
        return {}
    command = np.asarray(trace.scenario.command, float)[None]
    speed = float(np.linalg.norm(clamp_command(command, PLANNER.max_speed, PLANNER.min_speed)))
    omega = float(np.median(trace.omega[:, 1:]))
    return {
        "capture_offset_median_m": [float(v) for v in np.median(offsets, 0)],
        "capture_offset_lip_m": [float(v) for v in m.lip_fixed_point_offset(speed, trace.step_width, omega,
                                                                            trace.step_duration)],
        "target_gain": float(np.exp(omega * trace.step_duration)),
    }


def _median_speed_correction(trace: Trace, th: Thresholds) -> float:
    """m/s: median over the policy ticks after settling (before any fall) of the planner's
    speed correction c (0 with the feedback off)."""
    start = round(th.settle_s / trace.dt_policy)
    values = [trace.speed_correction[ep, start:round(min(f, trace.duration_s) / trace.dt_policy)]
              for ep, f in enumerate(trace.fall_s)]
    return m.median_or_nan(np.concatenate(values))


def scenario_metrics(trace: Trace, th: Thresholds) -> dict:
    """Metrics (a)-(e) of one scenario and its pass flags (see docs/evaluation.md)."""
    sc = trace.scenario
    fall = trace.fall_s
    vel_err, td_err, timing_err = [], [], []
    touchdowns, scheduled_steps = 0, 0.0
    for ep in range(len(fall)):
        end = min(fall[ep], trace.duration_s)
        touchdowns += m.touchdown_count(trace.contact[ep], trace.dt_physics, th.settle_s, end)
        scheduled_steps += max(0.0, end - th.settle_s) / trace.step_duration
        vel_err.append(m.windowed_velocity_errors(trace.base_vel[ep], trace.command[ep], trace.dt_policy,
                                                  th.window_s, th.settle_s, fall[ep]))
        td_err.append(m.touchdown_errors(trace.contact[ep], trace.feet_xy[ep], trace.dt_physics,
                                         trace.targets_xy[ep], trace.dt_policy, trace.step_duration,
                                         th.settle_s, end)[0])
        timing_err.append(m.contact_timing_errors(trace.contact[ep], trace.dt_physics, trace.step_duration,
                                                  th.settle_s, end))
    vel, td, timing = (np.concatenate(x) if x else np.zeros(0) for x in (vel_err, td_err, timing_err))
    out: dict = {
        "command": list(sc.command), "required": sc.required, "episodes": len(fall),
        "survival": m.survival_share(fall), "fall_times_s": [_num(f) for f in fall],
        # mean base displacement along +x over the episode (fallen episodes: up to the reset)
        "mean_x_displacement_m": float(np.mean(_x_displacement(trace))),
        "velocity_mae": _num(float(np.mean(vel)) if len(vel) else float("nan")), "velocity_windows": len(vel),
        "touchdown_error_median": _num(m.median_or_nan(td)), "touchdowns": len(td),
        "timing_error_median": _num(m.median_or_nan(timing)), "contact_events": len(timing),
        "touchdowns_per_step": _num(touchdowns / scheduled_steps if scheduled_steps else float("nan")),
        "speed_correction_median": _num(_median_speed_correction(trace, th)),
    }
    if sc.turn_command is None:
        out.update(_capture_offset_report(trace, _capture_offsets(trace, th)))
    passes = {"survival": out["survival"] >= th.survival}
    if sc.turn_command is None:
        passes["velocity"] = out["velocity_mae"] is not None and out["velocity_mae"] <= th.velocity_mae
        passes["touchdown"] = (out["touchdown_error_median"] is not None
                               and out["touchdown_error_median"] <= th.touchdown_error)
        passes["timing"] = out["timing_error_median"] is not None and out["timing_error_median"] <= th.timing_error
    else:
        target = math.atan2(sc.turn_command[1], sc.turn_command[0])
        alive = [trace.yaw.shape[1] if not np.isfinite(f) else round(f / trace.dt_policy) for f in fall]
        follow = np.array([m.heading_follow_time(trace.yaw[ep, :alive[ep]], target, trace.dt_policy,
                                                 trace.turn_s or 0.0, th.heading_tolerance, th.heading_hold_s)
                           for ep in range(len(fall))])
        no_fall = ~np.isfinite(fall)
        ok = (follow <= th.heading_follow_s) & no_fall
        out.update({"turn_at_s": trace.turn_s, "heading_follow_s": [_num(f) for f in follow],
                    "heading_follow_median_s": _num(m.median_or_nan(follow[np.isfinite(follow)])),
                    "heading_follow_share": float(np.mean(ok))})
        passes["heading"] = out["heading_follow_share"] >= th.survival
    out["pass_flags"] = passes
    out["pass"] = all(passes.values())
    return out


DEFINITIONS = {
    "survival": "share of episodes without a termination over the whole episode",
    "velocity_mae": "mean over 1 s non-overlapping windows from 2 s (settling) to the fall/end of "
                    "|mean base planar velocity - mean command| (planar norm, world frame), m/s",
    "touchdown_error_median": "median horizontal distance, sole at touchdown vs the planner's desired step in "
                              "the last plan of the swing step scheduled to end nearest to it, touchdowns "
                              "after 2 s, m",
    "timing_error_median": "median |event time - nearest scheduled event of the same foot and kind| over "
                           "touchdowns and lift-offs after 2 s, 1 kHz contact traces (touch > 1 N), s",
    "touchdowns_per_step": "touchdowns of both feet after 2 s per scheduled step (T_s) to the fall/end: 1 for "
                           "a clean gait, more when a swing foot brushes the ground (each brush is a touchdown "
                           "and a lift-off far from the schedule, counted in timing_error_median); a diagnostic, "
                           "not a pass criterion",
    "capture_offset_median_m": "median over steps after 2 s of the capture point (eq. 2, of the CoM the "
                               "planner reads) minus the support foot at the step's start, (along the "
                               "heading, across towards the swing side), m; capture_offset_lip_m: the same "
                               "for a LIP walking the commanded gait, (b_x, b_y) of eq. 9; the planner "
                               "moves the target target_gain = e^(omega T_s) times their difference (eq. 7)",
    "speed_correction_median": "median after 2 s (to the fall/end) of the speed c the planner adds to the "
                               "commanded speed in eq. 5 (integral speed feedback, lip_footstep_planner."
                               "speed_feedback; settings.planner_speed_feedback; 0 when off), m/s",
    "heading_follow_share": "share of episodes whose yaw is within 0.3 rad of atan2(new command) for 1 s "
                            "starting at most 3 s after the change, without a fall",
}


@dataclass
class Summary:
    policy: str
    settings: dict
    thresholds: dict
    scenarios: dict = field(default_factory=dict)
    passed: bool = False

    def to_json(self) -> str:
        return json.dumps({"policy": self.policy, "settings": self.settings, "thresholds": self.thresholds,
                           "definitions": DEFINITIONS, "scenarios": self.scenarios, "pass": self.passed},
                          indent=2)


def format_table(scenarios: dict) -> str:
    """The pass/fail table printed by the command."""
    head = f"{'scenario':<18} {'surv':>5} {'v MAE':>7} {'td med':>7} {'t med':>6} {'td/st':>5} {'head':>5}  pass"
    lines = [head, "-" * len(head)]

    def f(x: float | None, fmt: str) -> str:
        return format(x, fmt) if x is not None else "-"

    for name, s in scenarios.items():
        flag = "PASS" if s["pass"] else "FAIL"
        lines.append(f"{name:<18} {s['survival']:>5.2f} {f(s['velocity_mae'], '7.3f'):>7} "
                     f"{f(s['touchdown_error_median'], '7.3f'):>7} {f(s['timing_error_median'], '6.3f'):>6} "
                     f"{f(s.get('touchdowns_per_step'), '5.2f'):>5} {f(s.get('heading_follow_share'), '5.2f'):>5}  "
                     f"{flag}{'' if s['required'] else ' (report)'}")
    return "\n".join(lines)


def graph_planner_parameters(path: Path | None = None) -> dict:
    """The graph's planner node parameters (default config/lip_footstep_planner.yaml)."""
    return read_parameter_file(path or config_file("lip_footstep_planner.yaml"), "footstep_planner")


def graph_planner_speed_feedback(path: Path | None = None, gain: float | None = None) -> SpeedFeedbackConfig:
    """The graph's planner node's integral speed feedback (the node's defaults, off, for
    parameters its file does not set), its gain replaced by `gain` if given (evaluate's
    --speed-integral-gain); ValueError naming a bad value."""
    parameters = graph_planner_parameters(path)
    if gain is not None:
        parameters["speed_integral_gain"] = gain
    return speed_feedback.config_from_parameters(parameters)


def graph_planner_replans(path: Path | None = None) -> bool:
    """Whether the graph's planner node re-plans every tick: replan_mode of its parameter file
    (default config/lip_footstep_planner.yaml; the node's default is every_tick)."""
    path = path or config_file("lip_footstep_planner.yaml")
    mode = graph_planner_parameters(path).get("replan_mode", "every_tick")
    if mode not in ("every_tick", "step_start"):
        raise ValueError(f"{path}: replan_mode {mode!r} is neither every_tick nor step_start")
    return bool(mode == "every_tick")


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", type=Path, default=COMMITTED_POLICY, help="exported TorchScript policy.pt")
    p.add_argument("--out", type=Path, default=None, help="output directory (default docs/evaluation/<policy dir>)")
    p.add_argument("--episodes", type=int, default=20, help="parallel episodes per scenario")
    p.add_argument("--scenarios", nargs="+", choices=SCENARIO_NAMES, default=list(SCENARIO_NAMES))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--duration", type=float, default=20.0, help="episode length, s")
    p.add_argument("--threads", type=int, default=2, help="MuJoCo rollout threads")
    p.add_argument("--no-plots", action="store_true")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--replan", dest="replan", action="store_const", const=True, default=None,
                      help="the planner re-plans every policy tick (default: as config/lip_footstep_planner.yaml "
                           "configures the graph's planner node, every_tick there)")
    mode.add_argument("--step-start", dest="replan", action="store_const", const=False,
                      help="the planner plans at each step's start only (the paper's training)")
    p.add_argument("--speed-integral-gain", type=float, default=None, metavar="K",
                   help="the planner's integral speed feedback gain, 1/s (0: off, the paper's planner; "
                        "default: speed_integral_gain of config/lip_footstep_planner.yaml)")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    robot = load_robot_config()
    if not args.policy.is_file():
        hint = " (no policy has been committed yet)" if args.policy == COMMITTED_POLICY else ""
        print(f"evaluate: policy file not found: {args.policy}{hint}; pass --policy PATH", file=sys.stderr)
        return 2
    try:
        policy = load_policy(args.policy, robot)
    except PolicyContractError as err:
        print(f"evaluate: {err}", file=sys.stderr)
        return 2
    if args.episodes < 1 or args.duration <= 0:
        print("evaluate: --episodes must be >= 1 and --duration > 0", file=sys.stderr)
        return 1
    try:
        replan = graph_planner_replans() if args.replan is None else args.replan
        speed = graph_planner_speed_feedback(gain=args.speed_integral_gain)
    except (OSError, ValueError, AttributeError, yaml.YAMLError) as err:
        print(f"evaluate: cannot read the planner's settings ({err}); pass --replan or --step-start and "
              "--speed-integral-gain K (K >= 0)", file=sys.stderr)
        return 1
    torch.set_num_threads(1)
    out = args.out or Path("docs/evaluation") / args.policy.resolve().parent.name
    out.mkdir(parents=True, exist_ok=True)
    th = Thresholds()
    by_name = {s.name: s for s in SCENARIOS}
    settings = {**asdict(evaluation_env_config(args.episodes, args.duration, args.seed, args.threads, replan,
                                               speed)),
                "duration_s": args.duration, "policy_training_commit": policy.contract.training_commit}
    summary = Summary(str(args.policy), settings, asdict(th))
    traces = {}
    for name in args.scenarios:
        start = time.time()
        seed = args.seed + SCENARIO_NAMES.index(name)  # per scenario, independent of the selection
        trace = run_scenario(policy, by_name[name], args.episodes, args.duration, seed, robot, args.threads,
                             replan, speed)
        traces[name] = trace
        summary.scenarios[name] = scenario_metrics(trace, th)
        print(f"evaluate: {name}: {time.time() - start:.1f} s", file=sys.stderr)
    summary.passed = all(s["pass"] for s in summary.scenarios.values() if s["required"])
    (out / "summary.json").write_text(summary.to_json())
    if not args.no_plots:
        from rl_locomotion_policy.eval_plots import write_figures

        write_figures(traces, summary.scenarios, out, th)
    print(format_table(summary.scenarios))
    print(f"overall: {'PASS' if summary.passed else 'FAIL'}  ->  {out / 'summary.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
