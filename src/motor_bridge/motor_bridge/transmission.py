"""Knee-ankle transmission between joint space and motor space (pure numpy).

The project's convention (config/robot.yaml `transmission: motor_space_pd`,
humanoid_common.robot.RobotConfig.motor_from_joint, the MJCF's fixed tendon):
m = J q with J = I except J[ankle, knee] = 1, i.e. ankle motor = knee + ankle.
Velocities map the same way (J is constant); torques map by power balance:
tau_q = J^T tau_m, tau_m = J^-T tau_q. Arrays are in joint order, shape (n,).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Transmission:
    """Constant linear map m = J q between joint angles q and motor angles m (rad)."""

    motor_from_joint: np.ndarray  # J, (n, n)

    @property
    def joint_from_motor(self) -> np.ndarray:
        """J^-1 (n, n)."""
        return np.linalg.inv(self.motor_from_joint)

    def to_motor(self, q: np.ndarray) -> np.ndarray:
        """Joint angles or velocities (rad, rad/s) -> motor angles or velocities: m = J q."""
        return self.motor_from_joint @ np.asarray(q, dtype=float)

    def to_joint(self, m: np.ndarray) -> np.ndarray:
        """Motor angles or velocities -> joint ones: q = J^-1 m (solve, no explicit inverse)."""
        return np.linalg.solve(self.motor_from_joint, np.asarray(m, dtype=float))

    def joint_torque(self, tau_m: np.ndarray) -> np.ndarray:
        """Motor torques (N m) -> joint torques: tau_q = J^T tau_m (virtual work)."""
        return self.motor_from_joint.T @ np.asarray(tau_m, dtype=float)

    def motor_torque(self, tau_q: np.ndarray) -> np.ndarray:
        """Joint torques (N m) -> motor torques: tau_m = J^-T tau_q."""
        return np.linalg.solve(self.motor_from_joint.T, np.asarray(tau_q, dtype=float))

