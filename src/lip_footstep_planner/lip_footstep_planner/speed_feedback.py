"""Integral feedback on walking speed for the step planner (our addition to paper Sec. III).

Eq. 5 and 9 place each step for a pendulum that walks at the commanded speed, and they do
on an exact LIP. The trained policy is no exact LIP at speed: landing on targets planned for
1.5 m/s it walks ~1.26 m/s (docs/training.md), where moving every target back
along the command speeds it up. So the planner may add an integral of the speed error to
the speed it plans with (the |v_hat| of eq. 5): s_d = (|v_hat| + c) dT with

    c_dot = k_i * clip(|v_hat| - v_along, -e_max, e_max),   |c| <= c_max,

v_along the CoM velocity along the command. The correction changes only where steps go;
the heading (eq. 11) and the policy's command input stay the user's. It corrects the
steady state of a steady command: it restarts at zero when the command stops (below
min_speed) or moves more than a set amount away from the command it was accumulated for
(a new command is a new operating point: a 180 degree turn would otherwise wind it up with
the whole reversal), when the clock jumps back or stalls (MAX_TICK) and on a non-finite
velocity; and it integrates only once the command has
been held for a settling time, since the policy takes seconds to speed up from a stand and
an integral wound up meanwhile overshoots (0.75 m/s at a 0.5 m/s command in the walk demo
with no settling time).

Pure numpy, batched over a leading dimension like lip.py.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

MAX_TICK = 0.1  # s: a longer gap between updates (stalled inputs) restarts the integral

# the planner node's parameter for each SpeedFeedbackConfig field (config/lip_footstep_planner.yaml)
FIELDS = {"speed_integral_gain": "gain", "speed_max_error": "max_error", "speed_max_correction": "max_correction",
          "speed_reset_change": "reset_change", "speed_settle_time": "settle_time"}


@dataclass(frozen=True)
class SpeedFeedbackConfig:
    gain: float = 0.0  # k_i, 1/s; 0 = off (the paper's planner)
    max_error: float = 0.5  # e_max, m/s: a push or a fall winds the integral no faster than this
    max_correction: float = 0.7  # c_max, m/s
    reset_change: float = 0.1  # m/s: a command this far from the one accumulated for restarts it
    settle_time: float = 2.0  # s a command is held before its error is integrated

    def __post_init__(self) -> None:
        """ValueError naming the node parameter of the first value that is not finite and >= 0."""
        for parameter, name in FIELDS.items():
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"{parameter} must be finite and >= 0, got {value}")


# the node's parameter defaults: SpeedFeedbackConfig's (gain 0: off; the evaluation reads the file)
PARAMETERS: dict[str, float] = {parameter: getattr(SpeedFeedbackConfig(), name) for parameter, name in FIELDS.items()}


def config_from_parameters(parameters: Mapping[str, object]) -> SpeedFeedbackConfig:
    """The config from node parameters (missing names take PARAMETERS' defaults); ValueError
    naming a bad value."""
    values = {}
    for name, default in PARAMETERS.items():
        value = parameters.get(name, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"parameter {name} must be a number, got {value!r}")
        values[FIELDS[name]] = float(value)
    return SpeedFeedbackConfig(**values)


def speed_along_command(command: np.ndarray, com_vel: np.ndarray) -> np.ndarray:
    """v_along = v . v_hat / |v_hat| (0 where the command is zero). command, com_vel (..., 2)."""
    speed = np.linalg.norm(command, axis=-1)
    along = np.sum(command * com_vel, axis=-1) / np.maximum(speed, 1e-12)
    return np.where(speed > 0.0, along, 0.0)


def integrate_correction(
    correction: np.ndarray, command: np.ndarray, com_vel: np.ndarray, dt: np.ndarray, config: SpeedFeedbackConfig
) -> np.ndarray:
    """One explicit Euler step of c_dot = k_i clip(|v_hat| - v_along), clamped to +/- c_max."""
    error = np.linalg.norm(command, axis=-1) - speed_along_command(command, com_vel)
    step = config.gain * np.clip(error, -config.max_error, config.max_error) * dt
    return np.clip(correction + step, -config.max_correction, config.max_correction)


def planning_command(command: np.ndarray, correction: np.ndarray) -> np.ndarray:
    """The command with its speed changed by c (direction kept, speed floored at 0)."""
    speed = np.linalg.norm(command, axis=-1, keepdims=True)
    scale = np.maximum(speed + correction[..., None], 0.0) / np.maximum(speed, 1e-12)
    return np.where(speed > 0.0, command * scale, command)


class SpeedIntegrator:
    """The correction c per row, with the restart rules of the module docstring."""

    def __init__(self, config: SpeedFeedbackConfig, batch: int) -> None:
        self.config = config
        self.correction = np.zeros(batch)
        self.reference = np.zeros((batch, 2))  # the command c was accumulated for
        self.held = np.zeros(batch)  # s since the reference was set
        self.last_time = np.full(batch, np.nan)  # gait clock of the last update, s

    def reset(self, rows: np.ndarray) -> None:
        self.correction[rows] = 0.0
        self.last_time[rows] = np.nan

    def update(self, command: np.ndarray, com_vel: np.ndarray, time: np.ndarray) -> np.ndarray:
        """Advance to `time` (the gait clock, s) and return the planning command (batch, 2).

        command (batch, 2) the clamped user command (zero below min_speed); com_vel (batch, 2).
        """
        if self.config.gain == 0.0:
            return command
        dt = time - self.last_time
        restart = (
            ~np.isfinite(dt) | (dt < 0.0) | (dt > MAX_TICK) | ~np.all(np.isfinite(com_vel), axis=-1)
            | (np.linalg.norm(command, axis=-1) == 0.0)
            | (np.linalg.norm(command - self.reference, axis=-1) > self.config.reset_change)
        )
        dt = np.where(restart, 0.0, dt)
        self.held = np.where(restart, 0.0, self.held + dt)
        settled = self.held > self.config.settle_time
        stepped = integrate_correction(self.correction, command, com_vel, np.where(settled, dt, 0.0), self.config)
        self.correction = np.where(restart, 0.0, stepped)
        self.reference = np.where(restart[:, None], command, self.reference)
        self.last_time = np.asarray(time, dtype=float).copy()
        return planning_command(command, self.correction)
