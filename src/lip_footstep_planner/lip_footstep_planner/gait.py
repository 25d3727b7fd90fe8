"""The gait clock: fixed step duration T_s, time-based alternation, phase and contact schedule.

Owned by the planner and published (contract.GAIT_PHASE_FIELDS) so the estimator and the
policy use the same clock. Vectorised over a leading batch dimension.

Convention (paper eq. 10 and r_cs): step n even = left foot swings, right foot stands;
phi = t' / (2 T_s) with t' from the start of the right-stance step, so phi in [0, 0.5)
is right stance and the contact schedule sin(2 pi phi)/sqrt(sin^2 + 0.04) is > 0 there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RIGHT, LEFT = 0, 1


def contact_schedule(phase: np.ndarray) -> np.ndarray:
    """phi_contact = sin(2 pi phi) / sqrt(sin^2(2 pi phi) + 0.04) (the r_cs schedule), in [-1, 1]."""
    s = np.sin(2.0 * np.pi * np.asarray(phase))
    return s / np.sqrt(s**2 + 0.04)


@dataclass(frozen=True)
class GaitState:
    """The clock at one instant; arrays of shape (batch,)."""

    step_index: np.ndarray  # n, int
    time_in_step: np.ndarray  # t in [0, T_s), s
    remaining: np.ndarray  # dT = T_s - t, s
    phase: np.ndarray  # phi in [0, 1)
    swing_foot: np.ndarray  # 0 right, 1 left
    step_duration: float

    @property
    def stance_foot(self) -> np.ndarray:
        return 1 - self.swing_foot

    @property
    def contact(self) -> np.ndarray:
        return contact_schedule(self.phase)

    @property
    def stance_mask(self) -> np.ndarray:
        """(batch, 2) [right, left]: 1 where the schedule puts the foot on the ground."""
        return np.stack([self.swing_foot == LEFT, self.swing_foot == RIGHT], -1).astype(float)

    def phase_clock(self) -> np.ndarray:
        """(batch, 2): [sin(2 pi phi), cos(2 pi phi)] (the policy's phase clock)."""
        angle = 2.0 * np.pi * self.phase
        return np.stack([np.sin(angle), np.cos(angle)], -1)


def gait_state(elapsed: np.ndarray, step_duration: float) -> GaitState:
    """The clock after `elapsed` seconds since walking started (t' = 0 at step 0)."""
    elapsed = np.maximum(np.asarray(elapsed, dtype=float), 0.0)
    # A tiny epsilon keeps an elapsed time that is an exact multiple of T_s in the new step.
    n = np.floor(elapsed / step_duration + 1e-9).astype(np.int64)
    t = np.clip(elapsed - n * step_duration, 0.0, step_duration)
    phase = np.mod(elapsed, 2.0 * step_duration) / (2.0 * step_duration)
    return GaitState(
        step_index=n,
        time_in_step=t,
        remaining=step_duration - t,
        phase=phase,
        swing_foot=np.where(n % 2 == 0, LEFT, RIGHT),
        step_duration=step_duration,
    )
