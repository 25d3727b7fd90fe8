"""Synthetic walking data for tests and the benchmark (no ROS, no physics).

A PRESCRIBED base motion (analytic position, velocity, acceleration, ZYX Euler angles and
their rates) with alternating single-support stance feet fixed and level on the ground
(or sliding: a slip; or rolling onto the toe in late stance: heel_off), swing feet on
smooth arcs between footholds, and joint angles from numerical leg IK on the same MJCF
(toe and heel positions: foot position, yaw and pitch). The sensors are then exact: IMU
orientation and gyro from the analytic attitude, accelerometer = R^T (a - g), joint
velocities by second-order finite differences of q.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from state_estimator.kalman import GRAVITY
from state_estimator.kinematics import LegKinematics


@dataclass(frozen=True)
class WalkSpec:
    """Prescribed walk. Lengths m, times s, angles rad. Step k lasts [k T_s, (k+1) T_s);
    even steps are right stance (gait phase first half), odd steps left stance."""

    duration: float = 2.1
    dt: float = 0.001
    velocity: tuple[float, float] = (0.3, 0.05)  # world-frame mean base velocity, m/s
    base_height: float = 0.60
    height_amplitude: float = 0.01  # base bob, once per step
    sway_amplitude: float = 0.02  # lateral sway towards the stance foot, once per stride
    roll_amplitude: float = 0.03
    pitch_amplitude: float = 0.04
    yaw_offset: float = 0.3
    yaw_amplitude: float = 0.05
    step_duration: float = 0.35
    step_width: float = 0.25
    swing_height: float = 0.06
    slip_step: int = -1  # index of the step whose stance foot slides (-1: none)
    slip_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)  # world, m/s, during that stance
    # toe-down pitch (rad) a stance foot reaches at lift-off, rolling about its fixed toe over the
    # second half of the stance; the swing levels it out again (0: feet stay level)
    heel_off: float = 0.0


@dataclass(frozen=True)
class SyntheticWalk:
    """Sensor streams and truth, N samples. Feet rows [right, left]."""

    t: np.ndarray  # (N,) s
    quat: np.ndarray  # (N, 4) w, x, y, z, world_from_base
    gyro: np.ndarray  # (N, 3) rad/s, body
    accel: np.ndarray  # (N, 3) m/s^2, specific force, body
    q: np.ndarray  # (N, 10) rad
    qd: np.ndarray  # (N, 10) rad/s
    base_position: np.ndarray  # (N, 3) m, world
    base_velocity: np.ndarray  # (N, 3) m/s, world
    feet_position: np.ndarray  # (N, 2, 3) m, world
    phase: np.ndarray  # (N,) gait phase in [0, 1)
    right_stance: np.ndarray  # (N,) bool
    left_stance: np.ndarray  # (N,) bool


def base_motion(spec: WalkSpec, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Base position, velocity, acceleration (3,) each, world frame, at time t (analytic)."""
    ws, wh = np.pi / spec.step_duration, 2.0 * np.pi / spec.step_duration  # sway and bob frequencies
    a_s, a_h = spec.sway_amplitude, spec.height_amplitude
    vx, vy = spec.velocity
    p = np.array([vx * t, vy * t - a_s * np.sin(ws * t), spec.base_height + a_h * np.cos(wh * t)])
    v = np.array([vx, vy - a_s * ws * np.cos(ws * t), -a_h * wh * np.sin(wh * t)])
    a = np.array([0.0, a_s * ws**2 * np.sin(ws * t), -a_h * wh**2 * np.cos(wh * t)])
    return p, v, a


def base_attitude(spec: WalkSpec, t: float) -> tuple[np.ndarray, np.ndarray]:
    """world_from_base rotation (3, 3) = Rz(yaw) Ry(pitch) Rx(roll) and body angular velocity (3,)."""
    ws, wh = np.pi / spec.step_duration, 2.0 * np.pi / spec.step_duration
    roll, droll = spec.roll_amplitude * np.sin(ws * t), spec.roll_amplitude * ws * np.cos(ws * t)
    pitch, dpitch = spec.pitch_amplitude * np.sin(wh * t + 0.5), spec.pitch_amplitude * wh * np.cos(wh * t + 0.5)
    yaw = spec.yaw_offset + spec.yaw_amplitude * np.sin(ws * t + 1.0)
    dyaw = spec.yaw_amplitude * ws * np.cos(ws * t + 1.0)
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    # body rates of ZYX Euler angles: w_b = [dr - dy sp, dp cr + dy sr cp, -dp sr + dy cr cp]
    omega = np.array([droll - dyaw * sp, dpitch * cr + dyaw * sr * cp, -dpitch * sr + dyaw * cr * cp])
    return rz @ ry @ rx, omega


def _foothold(spec: WalkSpec, k: int) -> tuple[np.ndarray, float]:
    """Ground point (3,) and yaw (rad) of the stance foot of step k: under the base at
    mid-step, half the step width to the side (right for even k), along the base heading."""
    t_mid = (k + 0.5) * spec.step_duration
    p, _, _ = base_motion(spec, t_mid)
    yaw = spec.yaw_offset + spec.yaw_amplitude * np.sin(np.pi / spec.step_duration * t_mid + 1.0)
    side = -0.5 if k % 2 == 0 else 0.5
    lateral = side * spec.step_width * np.array([-np.sin(yaw), np.cos(yaw)])
    return np.array([p[0] + lateral[0], p[1] + lateral[1], 0.0]), float(yaw)


def _slip(spec: WalkSpec, k: int, u: float) -> np.ndarray:
    """Slide (3,) m of the stance foot of step k after the fraction u of that stance."""
    if k != spec.slip_step:
        return np.zeros(3)
    return np.asarray(spec.slip_velocity) * u * spec.step_duration


def smoothstep(u: float) -> float:
    """0 -> 1 on [0, 1] with zero end slopes (clipped outside)."""
    u = min(max(u, 0.0), 1.0)
    return 3 * u**2 - 2 * u**3


def stance_pitch(spec: WalkSpec, u: float) -> float:
    """Toe-down foot pitch (rad) at the stance fraction u: level, then rolling onto the toe."""
    return spec.heel_off * smoothstep(2.0 * u - 1.0)


def _rolled_sole(toe: np.ndarray, yaw: float, pitch: float, half_length: float) -> np.ndarray:
    """Mid-sole point (3,) of a foot pitched toe-down by `pitch` about its toe point."""
    return toe - half_length * np.array([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), -np.sin(pitch)])


def foot_pose(spec: WalkSpec, foot: int, t: float, half_length: float = 0.075) -> tuple[np.ndarray, float, float]:
    """World mid-sole position (3,), yaw and toe-down pitch (rad) of foot 0 (right) or 1 (left)
    at time t: flat on the foothold in stance (plus any slip), rolling about the toe at the
    end of stance if spec.heel_off, on a smooth arc (levelling out) in swing."""
    k = int(np.floor(t / spec.step_duration))
    u = t / spec.step_duration - k
    if k % 2 == foot:  # stance: on the foothold (plus any slip)
        point, yaw = _foothold(spec, k)
        point = point + _slip(spec, k, u)
        pitch = stance_pitch(spec, u)
        if pitch == 0.0:
            return point, yaw, 0.0
        toe = point + half_length * np.array([np.cos(yaw), np.sin(yaw), 0.0])
        return _rolled_sole(toe, yaw, pitch, half_length), yaw, pitch
    start, yaw0 = _foothold(spec, k - 1)
    start = start + _slip(spec, k - 1, 1.0)
    if spec.heel_off:
        toe = start + half_length * np.array([np.cos(yaw0), np.sin(yaw0), 0.0])
        start = _rolled_sole(toe, yaw0, spec.heel_off, half_length)
    target, yaw1 = _foothold(spec, k + 1)
    s = smoothstep(u)
    lift = 16.0 * spec.swing_height * u**2 * (1 - u) ** 2  # 0 at both ends, swing_height mid-swing
    pose = start + s * (target - start) + np.array([0.0, 0.0, lift])
    return pose, yaw0 + s * (yaw1 - yaw0), spec.heel_off * (1.0 - s)


def foot_position(spec: WalkSpec, foot: int, t: float) -> np.ndarray:
    """World sole position (3,) of foot 0 (right) or 1 (left) at time t."""
    return foot_pose(spec, foot, t)[0]


def toe_heel_targets(sole: np.ndarray, yaw: float, half_length: float, pitch: float = 0.0) -> np.ndarray:
    """Toe and heel points (2, 3) of a foot whose mid-sole is at `sole`, heading yaw, pitched
    toe-down by `pitch`."""
    along = half_length * np.array([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), -np.sin(pitch)])
    return np.stack([sole + along, sole - along])


def solve_leg_ik(kin: LegKinematics, targets: np.ndarray, q0: np.ndarray,
                 tol: float = 1e-10, max_iter: int = 30) -> np.ndarray:
    """Joint angles (10,) putting [right toe, right heel, left toe, left heel] at targets
    (4, 3) m in the base frame: position, yaw and pitch of each foot (5 constraints for 5
    joints; the roll about the toe-heel line is free, as for the line-contact foot).
    Gauss-Newton per leg: dq = (J^T J + 1e-9 I)^-1 J^T e with J (6, 5)."""
    q = np.array(q0, dtype=float)
    for _ in range(max_iter):
        pos, _, jac = kin.toe_heel_frame(q)
        err = targets - pos
        if np.max(np.abs(err)) < tol:
            return q
        for leg in range(2):
            cols = slice(5 * leg, 5 * leg + 5)
            j = jac[2 * leg : 2 * leg + 2, :, cols].reshape(6, 5)
            e = err[2 * leg : 2 * leg + 2].reshape(6)
            q[cols] += np.linalg.solve(j.T @ j + 1e-9 * np.eye(5), j.T @ e)
    raise RuntimeError(f"leg IK did not converge: residual {np.max(np.abs(err)):.2e} m")


def generate_walk(spec: WalkSpec, kin: LegKinematics, q_ref: np.ndarray) -> SyntheticWalk:
    """Sample the prescribed walk every spec.dt and synthesise exact sensor data."""
    t = np.arange(round(spec.duration / spec.dt)) * spec.dt
    n = len(t)
    quat, gyro, accel = np.empty((n, 4)), np.empty((n, 3)), np.empty((n, 3))
    q, pos, vel, feet = np.empty((n, 10)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 2, 3))
    q_prev = np.array(q_ref, dtype=float)
    half = kin.foot_half_length
    for i, ti in enumerate(t):
        p, v, a = base_motion(spec, ti)
        rot, omega = base_attitude(spec, ti)
        mujoco.mju_mat2Quat(quat[i], rot.ravel())
        gyro[i] = omega
        accel[i] = rot.T @ (a - GRAVITY)  # accelerometer: specific force in the body frame
        poses = [foot_pose(spec, f, ti, half) for f in range(2)]
        feet[i] = [pose[0] for pose in poses]
        targets = np.concatenate([toe_heel_targets(point, yaw, half, pitch) for point, yaw, pitch in poses])
        q_prev = solve_leg_ik(kin, (targets - p) @ rot, q_prev)  # targets R^T (p - p_b), base frame
        q[i], pos[i], vel[i] = q_prev, p, v
    qd = np.gradient(q, spec.dt, axis=0, edge_order=2)
    phase = (t / (2.0 * spec.step_duration)) % 1.0
    return SyntheticWalk(t=t, quat=quat, gyro=gyro, accel=accel, q=q, qd=qd, base_position=pos,
                         base_velocity=vel, feet_position=feet, phase=phase,
                         right_stance=phase < 0.5, left_stance=phase >= 0.5)
