"""LIP and capture-point functions against the paper's worked numbers and hand calculations."""

from __future__ import annotations

import numpy as np
import pytest

from lip_footstep_planner import lip


def test_worked_numbers_of_the_paper_parameters() -> None:
    omega = lip.natural_frequency(0.588)
    assert omega == pytest.approx(4.085, abs=5e-4)  # sqrt(9.81 / 0.588)
    assert np.exp(omega * 0.35) == pytest.approx(4.177, abs=5e-4)
    # w = 0.3 m at the step start (dT = T_s): w_d = 0.3, b_y = 0.3 / (4.177 + 1)
    b_x, b_y = lip.step_offsets(lip.step_length(1.0, 0.35), lip.step_width(0.3, 0.35, 0.35), omega, 0.35)
    assert b_y == pytest.approx(0.058, abs=5e-4)
    # 1 m/s: s_d = 0.35, b_x = 0.35 / (4.177 - 1)
    assert b_x == pytest.approx(0.110, abs=5e-4)


def test_step_length_and_width_scale_with_remaining_time() -> None:
    assert lip.step_length(np.array([1.0, 2.0]), np.array([0.35, 0.1])) == pytest.approx([0.35, 0.2])
    assert lip.step_width(-0.3, np.array([0.35, 0.175]), 0.35) == pytest.approx([0.3, 0.15])


def test_capture_point_and_its_trajectory_match_the_lip() -> None:
    omega = 3.0
    com, vel, foot = np.array([0.1, -0.05]), np.array([0.6, 0.2]), np.array([0.0, -0.1])
    xi = lip.capture_point(com, vel, omega)
    np.testing.assert_allclose(xi, [0.1 + 0.2, -0.05 + 0.2 / 3.0])
    # integrate eq. 1 finely and compare the ICP at t with eq. 4
    r, v, dt = com.copy(), vel.copy(), 1e-5
    for _ in range(20000):
        v += lip.lip_acceleration(r, foot, omega) * dt
        r += v * dt
    np.testing.assert_allclose(lip.capture_point(r, v, omega), lip.capture_point_trajectory(xi, foot, omega, 0.2),
                               atol=2e-4)


def test_desired_step_parity_and_rotation() -> None:
    xi_f = np.array([1.0, 0.0])
    # n even = left step: +b_y; heading 0
    np.testing.assert_allclose(lip.desired_step(xi_f, 0.1, 0.05, 0.0, 0), [0.9, 0.05])
    np.testing.assert_allclose(lip.desired_step(xi_f, 0.1, 0.05, 0.0, 1), [0.9, -0.05])
    # heading 90 degrees: "behind" is -y, "left" is -x
    np.testing.assert_allclose(lip.desired_step(xi_f, 0.1, 0.05, np.pi / 2, 0), [0.95, -0.1], atol=1e-12)


def test_command_heading_holds_for_tiny_commands() -> None:
    heading = lip.command_heading(np.array([[0.0, 1.0], [0.05, 0.05]]), np.array([0.3, 0.3]), 0.2)
    np.testing.assert_allclose(heading, [np.pi / 2, 0.3])
