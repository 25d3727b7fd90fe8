"""3D Linear Inverted Pendulum and capture-point step placement (paper Sec. II-III).

Pure numpy, vectorised over a leading batch dimension: every function takes arrays of
shape (..., 2) for horizontal points and (...) for scalars, so one robot and 4096
training environments run the same code. Units: m, s, rad.
"""

from __future__ import annotations

import numpy as np

GRAVITY = 9.81  # m/s^2


def natural_frequency(z0: np.ndarray | float, gravity: float = GRAVITY) -> np.ndarray:
    """omega_0 = sqrt(g / z_0) (below eq. 1), z_0 the CoM height above the support foot."""
    return np.sqrt(gravity / np.asarray(z0, dtype=float))


def lip_acceleration(com: np.ndarray, foot: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Eq. 1: r_ddot = omega_0^2 (r - p). com, foot (..., 2); omega (...)."""
    return np.asarray(omega)[..., None] ** 2 * (com - foot)


def capture_point(com: np.ndarray, com_vel: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Eq. 2, the instantaneous capture point: xi = r + r_dot / omega_0."""
    return com + com_vel / np.asarray(omega)[..., None]


def capture_point_trajectory(xi0: np.ndarray, foot: np.ndarray, omega: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Eq. 4: xi(t) = e^(omega t) xi(0) + (1 - e^(omega t)) p."""
    growth = np.exp(np.asarray(omega) * np.asarray(t))[..., None]
    return growth * xi0 + (1.0 - growth) * foot


def step_length(speed: np.ndarray, remaining: np.ndarray) -> np.ndarray:
    """Eq. 5: s_d = |v_hat| * dT (speed = |v_hat|, remaining = dT)."""
    return np.asarray(speed) * np.asarray(remaining)


def step_width(width: np.ndarray | float, remaining: np.ndarray, step_duration: float) -> np.ndarray:
    """Eq. 6: w_d = |w_hat| * dT / T_s."""
    return np.abs(width) * np.asarray(remaining) / step_duration


def final_capture_point(xi0: np.ndarray, foot: np.ndarray, omega: np.ndarray, remaining: np.ndarray) -> np.ndarray:
    """Eq. 7: the capture point at the end of the step, eq. 4 evaluated at dT."""
    return capture_point_trajectory(xi0, foot, omega, remaining)


def step_offsets(
    length: np.ndarray, width: np.ndarray, omega: np.ndarray, remaining: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 9: b_x = s_d / (e^(omega dT) - 1), b_y = w_d / (e^(omega dT) + 1).

    For dT -> 0 the b_x expression tends to s_d / (omega dT) (finite for s_d = |v| dT);
    dT is floored at 1 ms so a step that is ending does not divide by zero.
    """
    growth = np.exp(np.asarray(omega) * np.maximum(np.asarray(remaining), 1e-3))
    return np.asarray(length) / (growth - 1.0), np.asarray(width) / (growth + 1.0)


def rotation(theta: np.ndarray) -> np.ndarray:
    """2D rotation matrices R(theta), shape (..., 2, 2)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def desired_step(
    final_icp: np.ndarray, b_x: np.ndarray, b_y: np.ndarray, theta: np.ndarray, step_index: np.ndarray
) -> np.ndarray:
    """Eq. 11 (eq. 10 for theta = 0): p_hat = xi_f + R(theta) (-b_x, (-1)^n b_y).

    Even n is a left step (+b_y, to the left of the heading), odd n a right step.
    """
    parity = np.where(np.asarray(step_index) % 2 == 0, 1.0, -1.0)
    offset = np.stack([-np.asarray(b_x) * np.ones_like(parity), parity * b_y], -1)
    return final_icp + np.einsum("...ij,...j->...i", rotation(theta), offset)


def command_heading(velocity: np.ndarray, previous: np.ndarray, min_speed: float) -> np.ndarray:
    """theta = atan2(v_y, v_x) (eq. 11 and Table I's base heading); commands slower than
    min_speed keep the previous heading, since atan2 of a near-zero vector is noise."""
    speed = np.linalg.norm(velocity, axis=-1)
    return np.where(speed >= min_speed, np.arctan2(velocity[..., 1], velocity[..., 0]), previous)
