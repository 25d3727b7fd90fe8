"""A point-mass 3D-LIP walked by the planner's steps (instantaneous foot switch), for tests."""

from __future__ import annotations

import numpy as np

from lip_footstep_planner import lip
from lip_footstep_planner.gait import gait_state
from lip_footstep_planner.planner import FootstepPlanner, PlannerConfig


def simulate_lip(
    command: np.ndarray, steps: int, config: PlannerConfig | None = None, z0: float = 0.588, dt: float = 0.01,
    command_after: np.ndarray | None = None, switch_step: int = 10**9, placement_bias: float = 0.0,
) -> dict[str, np.ndarray]:
    """Walk a LIP (eq. 1, exact integration) for `steps` steps; return per-step records.

    placement_bias (m): every foot lands this far from its target along the command (a
    walker that oversteps, as a policy may). Returns the CoM, CoM velocity and support foot
    at each foot switch, the mean velocity of each step and the planner's speed correction.
    """
    config = config or PlannerConfig(measured_height=False, nominal_com_height=z0)
    planner = FootstepPlanner(config, batch=1)
    omega = float(lip.natural_frequency(z0))
    com = np.array([[0.0, 0.0, z0]])
    vel = np.zeros((1, 3))
    feet = np.array([[[0.0, -0.15, 0.0], [0.0, 0.15, 0.0]]])
    per_step = round(config.step_duration / dt)
    records: dict[str, list] = {"com": [], "vel": [], "support": [], "mean_vel": [], "targets": [], "feet": [],
                                "correction": []}
    for k in range(steps):
        cmd = command if k < switch_step or command_after is None else command_after
        start = com[0, :2].copy()
        plan = None
        for i in range(per_step):
            gait = gait_state(np.array([(k * per_step + i) * dt]), config.step_duration)
            plan = planner.update(gait, com, vel, feet, cmd[None, :])
            support = feet[0, gait.stance_foot[0], :2]
            # exact LIP solution over dt (eq. 1): cosh/sinh of omega t
            c, s = np.cosh(omega * dt), np.sinh(omega * dt)
            rel = com[0, :2] - support
            com[0, :2] = support + rel * c + vel[0, :2] * s / omega
            vel[0, :2] = rel * omega * s + vel[0, :2] * c
        swing = gait.swing_foot[0]
        direction = cmd / max(float(np.linalg.norm(cmd)), 1e-12)
        feet[0, swing] = plan.targets[0, swing]  # instantaneous foot switch onto the target
        feet[0, swing, :2] += placement_bias * direction
        records["correction"].append(float(plan.speed_correction[0]))
        records["targets"].append(plan.targets[0].copy())
        records["feet"].append(feet[0].copy())
        records["com"].append(com[0].copy())
        records["vel"].append(vel[0].copy())
        records["support"].append(feet[0, 1 - swing].copy())
        records["mean_vel"].append((com[0, :2] - start) / config.step_duration)
    return {k: np.array(v) for k, v in records.items()}
