"""Per-foot contact trust from the gait phase, and the optional kinematic contact check.

Gait phase (humanoid_common.contract.GAIT_PHASE_FIELDS): phi in [0, 1) over two steps;
the first half is right stance / left swing, the second half left stance / right swing.
Trust ramps 0 -> 1 over the first `window` of a stance and back to 0 over its last
`window`, and is 0 in swing (Cheetah-Software, trust window 0.2).
"""

from __future__ import annotations

import numpy as np

BOTH_TRUSTED = np.array([1.0, 1.0])  # fallback: no gait phase yet (robot assumed standing)


def trust_ramp(progress: float, window: float = 0.2) -> float:
    """Trust (0..1) at a stance progress in [0, 1]: min(progress, 1 - progress) / window, clipped;
    0 outside [0, 1] (the foot is not in stance)."""
    if not 0.0 <= progress <= 1.0:
        return 0.0
    return float(min(1.0, progress / window, (1.0 - progress) / window))


def stance_progress(phase: float) -> tuple[float, float]:
    """Stance progress (right, left) at a gait phase; -1 marks swing.
    Right stance: phi in [0, 0.5) -> 2 phi; left stance: phi in [0.5, 1) -> 2 phi - 1."""
    phase = phase % 1.0
    if phase < 0.5:
        return 2.0 * phase, -1.0
    return -1.0, 2.0 * phase - 1.0


def foot_trust(phase: float, right_stance: bool, left_stance: bool, window: float = 0.2) -> np.ndarray:
    """Trust (2,) [right, left] from the gait phase and the schedule's stance flags.

    Both flags set (standing / double support): both feet fully trusted. Otherwise each
    foot's ramp from stance_progress, gated by its flag (a foot the flags put in swing is
    never trusted, even if the phase and the flags disagree).
    """
    if right_stance and left_stance:
        return BOTH_TRUSTED.copy()
    right, left = stance_progress(phase)
    return np.array([
        trust_ramp(right, window) if right_stance else 0.0,
        trust_ramp(left, window) if left_stance else 0.0,
    ])


def kinematic_contact(feet_rel_z: np.ndarray, threshold: float) -> tuple[bool, bool]:
    """Contact plausibility (right, left) from leg kinematics alone: a foot more than
    `threshold` (m) above the lower foot (heights relative to the base, world z) cannot be on
    flat ground. threshold <= 0 disables the check (both True), e.g. for stairs."""
    if threshold <= 0.0:
        return True, True
    z_r, z_l = float(feet_rel_z[0]), float(feet_rel_z[1])
    lowest = min(z_r, z_l)
    return z_r - lowest <= threshold, z_l - lowest <= threshold


def extrapolate_phase(phase: float, elapsed: float, step_duration: float, max_elapsed: float) -> float:
    """Gait phase advanced by `elapsed` s since its message (phi grows by 1 per 2 T_s),
    with elapsed clipped to [0, max_elapsed] so a late planner cannot run the clock away."""
    elapsed = min(max(elapsed, 0.0), max_elapsed)
    return (phase + elapsed / (2.0 * step_duration)) % 1.0


def schedule_trust(gait: dict[str, float] | None, imu_stamp: float, timeout: float, max_extrapolation: float,
                   window: float, default_step: float) -> np.ndarray | None:
    """Trust (2,) at an IMU sample from the latest gait phase message's fields, or None when
    there is none or it is older than `timeout` (the caller trusts both feet then).

    The phase is advanced from the planner's stamp to the IMU stamp (message times, not
    receive times), so the same messages give the same trust live and replayed from a bag.
    """
    if gait is None or imu_stamp - gait["stamp"] > timeout:
        return None
    step = gait["step_duration"] if gait["step_duration"] > 0.0 else default_step
    phase = extrapolate_phase(gait["phase"], imu_stamp - gait["stamp"], step, max_extrapolation)
    return foot_trust(phase, gait["right_stance"] > 0.5, gait["left_stance"] > 0.5, window)
