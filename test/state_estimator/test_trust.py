"""Contact trust from the gait phase: hand-computed ramp values, flags, contact check."""

from __future__ import annotations

import numpy as np
import pytest

from state_estimator.kalman import noise_scale
from state_estimator.trust import (
    extrapolate_phase,
    foot_trust,
    kinematic_contact,
    schedule_trust,
    stance_progress,
    trust_ramp,
)


@pytest.mark.parametrize(
    ("progress", "expected"),
    [(0.0, 0.0), (0.05, 0.25), (0.1, 0.5), (0.2, 1.0), (0.5, 1.0), (0.8, 1.0), (0.9, 0.5), (0.95, 0.25),
     (1.0, 0.0), (-0.1, 0.0), (1.1, 0.0)],
)
def test_trust_ramp_hand_computed(progress: float, expected: float) -> None:
    # window 0.2: trust = min(1, progress / 0.2, (1 - progress) / 0.2), 0 outside the stance
    assert trust_ramp(progress, 0.2) == pytest.approx(expected)


def test_stance_progress_first_half_is_right_stance() -> None:
    assert stance_progress(0.1) == pytest.approx((0.2, -1.0))
    assert stance_progress(0.75) == pytest.approx((-1.0, 0.5))
    assert stance_progress(1.1) == pytest.approx((0.2, -1.0))  # wraps


@pytest.mark.parametrize(
    ("phase", "right", "left", "expected"),
    [
        (0.02, True, False, (0.2, 0.0)),  # right stance progress 0.04 -> 0.04 / 0.2
        (0.25, True, False, (1.0, 0.0)),  # mid right stance
        (0.47, True, False, (0.3, 0.0)),  # progress 0.94 -> (1 - 0.94) / 0.2
        (0.55, False, True, (0.0, 0.5)),  # left progress 0.1 -> 0.5
        (0.99, False, True, (0.0, 0.1)),  # left progress 0.98 -> 0.1
        (0.3, True, True, (1.0, 1.0)),  # both flags: standing / double support
        (0.3, False, True, (0.0, 0.0)),  # flags and phase disagree: nobody trusted
    ],
)
def test_foot_trust_hand_computed(phase: float, right: bool, left: bool, expected: tuple[float, float]) -> None:
    np.testing.assert_allclose(foot_trust(phase, right, left, 0.2), expected, atol=1e-12)


def test_noise_scale_is_one_when_trusted_and_101_in_swing() -> None:
    assert noise_scale(1.0, 100.0) == 1.0
    assert noise_scale(0.0, 100.0) == 101.0
    assert noise_scale(0.3, 100.0) == pytest.approx(71.0)


def test_kinematic_contact_rejects_a_lifted_foot_and_can_be_disabled() -> None:
    assert kinematic_contact(np.array([-0.60, -0.52]), 0.05) == (True, False)
    assert kinematic_contact(np.array([-0.60, -0.58]), 0.05) == (True, True)
    assert kinematic_contact(np.array([-0.60, -0.30]), 0.0) == (True, True)


def test_phase_extrapolation_is_bounded() -> None:
    # phi grows by 1 per 2 T_s: 0.035 s at T_s = 0.35 -> +0.05
    assert extrapolate_phase(0.1, 0.035, 0.35, 0.05) == pytest.approx(0.15)
    assert extrapolate_phase(0.98, 0.035, 0.35, 0.05) == pytest.approx(0.03)  # wraps
    assert extrapolate_phase(0.1, 1.0, 0.35, 0.05) == pytest.approx(0.1 + 0.05 / 0.7)  # clipped
    assert extrapolate_phase(0.1, -1.0, 0.35, 0.05) == pytest.approx(0.1)


def _gait(stamp: float, phase: float, right: float = 1.0, left: float = 0.0) -> dict[str, float]:
    return {"stamp": stamp, "phase": phase, "step_duration": 0.35, "right_stance": right, "left_stance": left}


def test_schedule_trust_advances_the_phase_by_message_stamps() -> None:
    # right stance, phase 0.0 stamped at 10.0 s; an IMU sample 0.035 s later sits at phase
    # 0.05, stance progress 0.1: half way up the 0.2 ramp. Receive times play no part.
    trust = schedule_trust(_gait(10.0, 0.0), 10.035, 0.2, 0.05, 0.2, 0.35)
    np.testing.assert_allclose(trust, [0.5, 0.0])
    # mid-stance at the stamp itself: fully trusted
    np.testing.assert_allclose(schedule_trust(_gait(10.0, 0.25), 10.0, 0.2, 0.05, 0.2, 0.35), [1.0, 0.0])
    # an IMU stamp before the planner's (planner clock ahead): no extrapolation backwards
    np.testing.assert_allclose(schedule_trust(_gait(10.0, 0.0), 9.99, 0.2, 0.05, 0.2, 0.35), [0.0, 0.0])


def test_schedule_trust_is_none_without_a_recent_gait_phase() -> None:
    assert schedule_trust(None, 1.0, 0.2, 0.05, 0.2, 0.35) is None
    assert schedule_trust(_gait(10.0, 0.25), 10.21, 0.2, 0.05, 0.2, 0.35) is None
    assert schedule_trust(_gait(10.0, 0.25), 10.19, 0.2, 0.05, 0.2, 0.35) is not None
