"""Collection speed of the training environment against raw MuJoCo.

    python -m rl_locomotion_policy.bench_env [--num-envs 1024] [--steps 30] [--threads 2]
                                             [--physics-dt 0.002] [--raw-seconds 3] [--replan]

In one process, on the same model (the environment's nominal model at the training's
physics step): (1) raw `mj_step` in a Python loop on one MjData, before and after the rest;
(2) the environment's own batched call, `mujoco.rollout` over every environment and thread
with the same controls, nothing else; (3) `StepTrackingEnv.step` with zero actions (its
planner, observation, rewards, resets and pushes included). It prints physics steps per
second of each and the ratios (3)/(1) and (3)/(2): how much of MuJoCo's speed the
environment keeps, and what its Python around the physics costs. Figures, not asserts:
this machine is shared, so compare ratios from one run. Results and their command:
docs/benchmarks/training_env.md.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, replace

import mujoco
import numpy as np
import torch

from rl_locomotion_policy.env import STATE_SPEC, StepTrackingEnv
from rl_locomotion_policy.env_config import EnvConfig

RESET_EVERY = 500  # raw loop: back to the keyframe this often (a robot held at q_ref sags, then lies)


@dataclass(frozen=True)
class BenchResult:
    num_envs: int
    threads: int
    physics_dt: float
    substeps: int
    raw_before: float  # physics steps/s, mj_step loop, one MjData
    raw_after: float
    rollout: float  # physics steps/s, the env's rollout call alone
    env: float  # physics steps/s through StepTrackingEnv.step
    env_steps: float  # policy steps (environment transitions) per second

    @property
    def raw(self) -> float:
        return 0.5 * (self.raw_before + self.raw_after)

    def table(self) -> str:
        rows = [
            ("raw mj_step (1 MjData, Python loop), before / after", f"{self.raw_before:,.0f} / {self.raw_after:,.0f}"),
            (f"rollout alone ({self.num_envs} envs, {self.threads} threads)", f"{self.rollout:,.0f}"),
            ("StepTrackingEnv.step", f"{self.env:,.0f} ({self.env_steps:,.0f} env steps/s)"),
            ("env / raw mj_step", f"{self.env / self.raw:.2f}"),
            ("env / rollout alone", f"{self.env / self.rollout:.2f}"),
        ]
        return "\n".join(f"{name:<58} {value}" for name, value in rows)


def standing_ctrl(env: StepTrackingEnv) -> np.ndarray:
    """The actuator controls that hold q_ref (the env's zero action), shape (nu,)."""
    return env.robot.q_ref @ env.jac.T


def raw_step_rate(env: StepTrackingEnv, seconds: float) -> float:
    """Physics steps/s of mj_step on one MjData of the env's nominal model."""
    model = env.base_model
    data = mujoco.MjData(model)
    ctrl = standing_ctrl(env)
    start_state = env._init_state  # the keyframe the env resets to
    steps, begin = 0, time.perf_counter()
    while True:
        mujoco.mj_setState(model, data, start_state, STATE_SPEC)
        data.ctrl[:] = ctrl
        for _ in range(RESET_EVERY):
            mujoco.mj_step(model, data)
        steps += RESET_EVERY
        elapsed = time.perf_counter() - begin
        if elapsed >= seconds:
            return steps / elapsed


def rollout_rate(env: StepTrackingEnv, calls: int) -> float:
    """Physics steps/s of the env's batched rollout call (same models, threads, states,
    substeps) without anything else the env does."""
    ctrl = np.repeat(np.tile(standing_ctrl(env), (env.num_envs, 1))[:, None, :], env.substeps, axis=1)
    models = [env.models[v] for v in env.variant]
    state0 = np.ascontiguousarray(env.state)
    begin = time.perf_counter()
    for _ in range(calls):
        env._pool.rollout(models, env._datas, state0, np.ascontiguousarray(ctrl), nstep=env.substeps,
                          skip_checks=True, state=env._state_buf, sensordata=env._sensor_buf)
    return calls * env.num_envs * env.substeps / (time.perf_counter() - begin)


def env_step_rate(env: StepTrackingEnv, steps: int) -> tuple[float, float]:
    """(physics steps/s, env steps/s) of StepTrackingEnv.step with zero actions."""
    actions = torch.zeros(env.num_envs, env.num_actions)
    begin = time.perf_counter()
    for _ in range(steps):
        env.step(actions)
    env_steps = steps * env.num_envs / (time.perf_counter() - begin)
    return env_steps * env.substeps, env_steps


def run(num_envs: int, steps: int, threads: int, physics_dt: float, raw_seconds: float, replan: bool) -> BenchResult:
    config = replace(EnvConfig(), num_envs=num_envs, nthread=threads, physics_dt=physics_dt, planner_replan=replan)
    env = StepTrackingEnv(config)
    try:
        env.get_observations()
        env_step_rate(env, 2)  # warm-up: first calls allocate
        raw_before = raw_step_rate(env, raw_seconds)
        rollout = rollout_rate(env, steps)
        env_physics, env_steps = env_step_rate(env, steps)
        raw_after = raw_step_rate(env, raw_seconds)
    finally:
        env.close()
    return BenchResult(num_envs, threads, physics_dt, env.substeps, raw_before, raw_after, rollout, env_physics,
                       env_steps)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--num-envs", type=int, default=1024, help="as the shipped training run")
    p.add_argument("--steps", type=int, default=30, help="env steps (and rollout calls) timed")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--physics-dt", type=float, default=EnvConfig.physics_dt, help="s (training: 2 ms)")
    p.add_argument("--raw-seconds", type=float, default=3.0, help="each raw mj_step measurement, s")
    p.add_argument("--replan", action="store_true", help="the planner re-plans every tick (the shipped run's mode)")
    args = p.parse_args(argv)
    if min(args.num_envs, args.steps, args.threads) < 1 or not (args.physics_dt > 0 and args.raw_seconds > 0):
        p.error("--num-envs, --steps, --threads must be >= 1, --physics-dt and --raw-seconds > 0")
    torch.set_num_threads(1)
    result = run(args.num_envs, args.steps, args.threads, args.physics_dt, args.raw_seconds, args.replan)
    print(f"physics {result.physics_dt * 1e3:g} ms, {result.substeps} physics steps per env step; "
          "physics steps per second:")
    print(result.table())
    return 0


if __name__ == "__main__":
    sys.exit(main())
