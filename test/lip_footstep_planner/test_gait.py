"""The gait clock: alternation, phase, contact schedule."""

from __future__ import annotations

import numpy as np
import pytest

from lip_footstep_planner.gait import LEFT, RIGHT, contact_schedule, gait_state


def test_alternation_phase_and_remaining_time() -> None:
    g = gait_state(np.array([0.0, 0.1, 0.35, 0.5, 0.7, 0.8]), 0.35)
    np.testing.assert_array_equal(g.step_index, [0, 0, 1, 1, 2, 2])
    np.testing.assert_array_equal(g.swing_foot, [LEFT, LEFT, RIGHT, RIGHT, LEFT, LEFT])
    np.testing.assert_allclose(g.remaining, [0.35, 0.25, 0.35, 0.2, 0.35, 0.25])
    np.testing.assert_allclose(g.phase, [0.0, 0.1 / 0.7, 0.5, 0.5 / 0.7, 0.0, 0.1 / 0.7], atol=1e-12)
    np.testing.assert_array_equal(g.stance_mask[0], [1.0, 0.0])  # right stands while the left swings


def test_contact_schedule_values() -> None:
    # phi = 0.25: sin = 1 -> 1/sqrt(1.04); phi = 0.75 -> negative; phi = 0 -> 0
    peak = 1 / np.sqrt(1.04)
    np.testing.assert_allclose(contact_schedule(np.array([0.25, 0.75, 0.0])), [peak, -peak, 0], atol=1e-12)
    g = gait_state(np.array([0.1, 0.45]), 0.35)
    assert g.contact[0] > 0 and g.stance_foot[0] == RIGHT
    assert g.contact[1] < 0 and g.stance_foot[1] == LEFT
    assert g.phase_clock()[0] == pytest.approx([np.sin(2 * np.pi * g.phase[0]), np.cos(2 * np.pi * g.phase[0])])
