"""Train the step-tracking policy with PPO (rsl-rl-lib) in the MuJoCo environment.

    train [--iterations N] [--num-envs N] [--seed S] [--run-dir DIR] [--resume CHECKPOINT]

Progress (iteration, steps/s, reward terms, time left) is printed by rsl-rl's logger;
TensorBoard logs and resumable checkpoints (model_<it>.pt) go to the run directory.
"""

from __future__ import annotations

import os

# torch's OpenMP threads otherwise spin against MuJoCo's rollout threads on 2 cores; this
# must be set before torch is imported.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import argparse
import json
import pickle
import platform
import random
import subprocess
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch

from lip_footstep_planner.speed_feedback import SpeedFeedbackConfig
from rl_locomotion_policy.contract import contract_for
from rl_locomotion_policy.env import StepTrackingEnv
from rl_locomotion_policy.env_config import (
    PLANNER_COMS,
    PUSH_MODES,
    DomainRandomization,
    EnvConfig,
    push_problem,
    touchdown_tolerance_problem,
)
from rl_locomotion_policy.export import export_onnx, export_torchscript
from rl_locomotion_policy.rewards import RewardWeights
from rl_locomotion_policy.train_config import ppo_runner_config


def git_commit() -> str:
    try:
        root = Path(__file__).resolve().parents[3]
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def set_action_std(runner: object, std: float) -> None:
    """Reset the actor's exploration noise (a resumed run whose std had collapsed)."""
    distribution = runner.alg.get_policy().distribution  # type: ignore[attr-defined]
    with torch.no_grad():
        if hasattr(distribution, "std_param"):
            distribution.std_param.fill_(std)
        else:
            distribution.log_std_param.fill_(float(np.log(std)))


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--iterations", type=int, default=1500)
    p.add_argument("--num-envs", type=int, default=1024)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--physics-dt", type=float, default=0.002)
    p.add_argument("--run-dir", type=Path, default=Path("runs/train"))
    p.add_argument("--resume", type=Path, default=None, help="checkpoint (model_<it>.pt) to continue from")
    p.add_argument("--save-interval", type=int, default=25)
    p.add_argument("--epochs", type=int, default=5)
    p.add_argument("--mini-batches", type=int, default=4)
    p.add_argument("--init-std", type=float, default=1.0, help="initial action noise std (paper: 1.0)")
    p.add_argument("--threads", type=int, default=2, help="MuJoCo rollout threads")
    p.add_argument("--max-command", type=float, default=2.0, help="command speed bound, m/s (paper: 2)")
    p.add_argument("--command-sampling", choices=("box", "polar", "heading"), default="box",
                   help="box: U[-m, m]^2 (paper); heading: direction near the robot's yaw (curriculum)")
    p.add_argument("--max-command-turn", type=float, default=3.141592653589793,
                   help="rad: with heading sampling, how far the command direction may be from the yaw")
    p.add_argument("--velocity-sigma", type=float, default=EnvConfig.velocity_sigma, help="sigma of r_vt (paper: 0.25)")
    p.add_argument("--velocity-scale-gain", type=float, default=EnvConfig.velocity_scale_gain,
                   help="k in r_vt's error normalisation 1 + k |v_hat| (paper: 1; lower: errors at speed cost more)")
    p.add_argument("--step-sigma", type=float, default=EnvConfig.step_sigma, help="sigma of r_cs (paper: 0.25)")
    p.add_argument("--zero-command-fraction", type=float, default=EnvConfig.zero_command_fraction,
                   help="share of sampled commands set to zero (standing / stepping in place)")
    p.add_argument("--fast-command-fraction", type=float, default=EnvConfig.fast_command_fraction,
                   help="share of commands drawn as fast forward walking (0: none, the paper)")
    p.add_argument("--fast-command-min", type=float, default=EnvConfig.fast_command_min,
                   help="lowest speed of those commands, m/s (the highest is --max-command)")
    p.add_argument("--planner-com", choices=PLANNER_COMS, default=EnvConfig.planner_com,
                   help="the CoM the planner reads: base + offset (as the graph) or the true whole-body CoM")
    p.add_argument("--replan", action="store_true",
                   help="the planner re-plans every policy tick, as the graph's planner node (paper: step start)")
    p.add_argument("--speed-integral-gain", type=float, default=0.0, metavar="K",
                   help="the planner's integral speed feedback gain, 1/s (lip_footstep_planner.speed_feedback; "
                        "0: off, the paper's planner; the graph's planner uses 1.0; trained with it, the policy "
                        "leans on it and walks slower: docs/training.md)")
    p.add_argument("--mirror-loss", type=float, default=0.0,
                   help="coefficient of a left-right mirror loss on the actor (0: off; not in the paper)")
    p.add_argument("--push-mode", choices=PUSH_MODES, default=DomainRandomization.push_mode,
                   help="set: base xy velocity set to U[-v, v]^2 every push (code release); add: a velocity "
                        "change of v in a random direction (keeps a fast walk fast)")
    p.add_argument("--push-velocity", type=float, default=DomainRandomization.push_velocity,
                   help="v of --push-mode, m/s (code release: 0.5)")
    p.add_argument("--push-interval", type=float, default=DomainRandomization.push_interval_s,
                   help="seconds between pushes (code release: 2.5; the evaluation pushes every 5)")
    p.add_argument("--unscheduled-touchdown-weight", type=float, default=RewardWeights.unscheduled_touchdowns,
                   help="penalty per touchdown further than --touchdown-tolerance from the schedule "
                        "(our addition against toe-off chatter; 0 = the paper's reward)")
    p.add_argument("--touchdown-tolerance", type=float, default=EnvConfig.touchdown_tolerance_s,
                   help="s, see --unscheduled-touchdown-weight")
    p.add_argument("--action-std", type=float, default=None,
                   help="set the action noise std after loading --resume (to explore again)")
    args = p.parse_args(argv)
    if problem := push_problem(_pushes_from(args), EnvConfig.policy_dt):
        p.error(problem)
    if not 0.0 <= args.unscheduled_touchdown_weight < float("inf"):
        p.error(f"--unscheduled-touchdown-weight must be finite and >= 0, got {args.unscheduled_touchdown_weight}")
    if problem := touchdown_tolerance_problem(args.touchdown_tolerance):
        p.error(f"--touchdown-tolerance: {problem}")
    try:
        SpeedFeedbackConfig(gain=args.speed_integral_gain)
    except ValueError as err:
        p.error(f"--speed-integral-gain: {err}")
    return args


def _pushes_from(args: argparse.Namespace) -> DomainRandomization:
    return replace(DomainRandomization(), push_mode=args.push_mode, push_velocity=args.push_velocity,
                   push_interval_s=args.push_interval)


def env_config_from(args: argparse.Namespace) -> EnvConfig:
    """The training environment the command line asks for (defaults: EnvConfig's)."""
    pushes = _pushes_from(args)
    return replace(EnvConfig(), num_envs=args.num_envs, seed=args.seed, physics_dt=args.physics_dt,
                   nthread=args.threads, max_command=args.max_command, command_sampling=args.command_sampling,
                   max_command_turn=args.max_command_turn, velocity_sigma=args.velocity_sigma,
                   velocity_scale_gain=args.velocity_scale_gain, step_sigma=args.step_sigma,
                   planner_com=args.planner_com,
                   zero_command_fraction=args.zero_command_fraction, planner_replan=args.replan,
                   fast_command_fraction=args.fast_command_fraction, fast_command_min=args.fast_command_min,
                   touchdown_tolerance_s=args.touchdown_tolerance,
                   planner_speed_feedback=SpeedFeedbackConfig(gain=args.speed_integral_gain),
                   rewards=replace(RewardWeights(), unscheduled_touchdowns=args.unscheduled_touchdown_weight),
                   randomization=pushes)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    torch.set_num_threads(max(1, args.threads))
    seed_everything(args.seed)
    from rsl_rl.runners import OnPolicyRunner

    env_cfg = env_config_from(args)
    env = StepTrackingEnv(env_cfg)
    cfg = ppo_runner_config(args.run_dir.name, args.save_interval, args.epochs, args.mini_batches, args.init_std,
                            args.mirror_loss)
    args.run_dir.mkdir(parents=True, exist_ok=True)
    record = {
        "command": " ".join(sys.argv), "commit": git_commit(), "machine": f"{platform.node()} {platform.processor()}",
        "cpus": os.cpu_count(), "env": asdict(env_cfg), "ppo": cfg, "started": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }
    (args.run_dir / "train_record.json").write_text(json.dumps(record, indent=2, default=str))
    runner = OnPolicyRunner(env, cfg, log_dir=str(args.run_dir), device="cpu")
    if args.resume:
        if not args.resume.is_file():
            print(f"train: checkpoint {args.resume} not found", file=sys.stderr)
            return 2
        try:
            runner.load(str(args.resume))
        except (RuntimeError, KeyError, EOFError, pickle.UnpicklingError) as err:
            print(f"train: checkpoint {args.resume} is corrupt or incompatible: {err}", file=sys.stderr)
            return 2
    if args.action_std is not None:
        set_action_std(runner, args.action_std)
    start = time.time()
    # random episode phases on resume too: otherwise every environment resets in the same
    # iteration (10 s episodes) and the batches see one episode phase at a time
    runner.learn(num_learning_iterations=args.iterations, init_at_random_ep_len=True)
    record["wall_time_s"] = time.time() - start
    record["iterations_done"] = runner.current_learning_iteration + 1
    record["nan_resets"] = env.nan_resets
    contract = contract_for(env.robot, env_cfg.action_scale, env_cfg.action_clip, record["commit"])
    actor = runner.alg.get_policy()
    export_torchscript(actor, contract, args.run_dir / "exported" / "policy.pt")
    export_onnx(actor, contract, args.run_dir / "exported" / "policy.onnx")
    (args.run_dir / "train_record.json").write_text(json.dumps(record, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
