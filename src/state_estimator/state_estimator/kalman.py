"""Contact-aware linear Kalman filter for a biped's base (Cheetah-Software style, no ROS).

State x (12,): [p_base (3), v_base (3), p_right (3), p_left (3)], world (odom) frame, m, m/s.
Input: world acceleration a = R a_imu + g (m/s^2).
Measurements y (14,), per foot i in [right, left] (rows 0-5 positions, 6-11 velocities,
12-13 heights):
  - p_base - p_foot_i = -p_rel_i                 (leg kinematics, world axes)
  - v_base = -v_rel_i                            (stance foot fixed: 0 = v_base + v_rel_i)
  - p_foot_i,z = ground height                   (a stance foot stands on the ground)
Trust per foot (from the gait phase, see trust.py) weights them: the foot process noise and
the velocity / height measurement noise are multiplied by 1 + (1 - trust) * high_suspect,
and, as in Cheetah-Software, the velocity / height measurements of an untrusted foot are
blended towards the prediction so that a swinging foot says nothing about them.
Source: shared/reference/motor_and_estimator_facts.md (Mini Cheetah reference values).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import mujoco
import numpy as np

NX = 12  # state size
NY = 14  # measurement size
P_BASE = slice(0, 3)
V_BASE = slice(3, 6)
P_FOOT = (slice(6, 9), slice(9, 12))
GRAVITY = np.array([0.0, 0.0, -9.81])  # m/s^2, world frame (z up, REP-103)


@dataclass(frozen=True)
class KalmanConfig:
    """Noise scales (variances) of the filter. See config/state_estimator.yaml for reasons."""

    process_position: float = 0.02  # Q_p = dt / 20 * this (m^2 per step)
    process_velocity: float = 0.02  # Q_v = dt * 9.8 / 20 * this ((m/s)^2 per step)
    process_foot: float = 0.002  # Q_foot = dt * this (m^2 per step), trusted foot
    sensor_position: float = 0.001  # R_p (m^2) at reference_dt
    sensor_velocity: float = 0.1  # R_v ((m/s)^2) at reference_dt
    sensor_height: float = 0.001  # R_z (m^2) at reference_dt
    reference_dt: float = 0.002  # s: the rate the sensor_* values were tuned for (Mini Cheetah)
    high_suspect: float = 100.0  # noise multiplier 1 + (1 - trust) * high_suspect
    initial_position_variance: float = 1e-4  # m^2: the origin is defined at initialisation
    initial_velocity_variance: float = 1.0  # (m/s)^2: unknown velocity at (re)initialisation
    min_eigenvalue: float = 1e-12  # floor used when repairing a non-positive-definite P

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"KalmanConfig.{f.name} must be finite and > 0, got {value!r}")


def kalman_config_from_dict(values: dict[str, float]) -> KalmanConfig:
    """KalmanConfig from a parameter mapping; ValueError names an unknown key."""
    known = {f.name for f in fields(KalmanConfig)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"unknown Kalman parameter(s) {unknown}; known: {sorted(known)}")
    return KalmanConfig(**{k: float(v) for k, v in values.items()})


def noise_scale(trust: float, high_suspect: float) -> float:
    """Noise multiplier of a foot: 1 when fully trusted, 1 + high_suspect in swing."""
    return 1.0 + (1.0 - trust) * high_suspect


def world_acceleration(rotation: np.ndarray, accel_imu: np.ndarray) -> np.ndarray:
    """Filter input a = R a_imu + g (3,) m/s^2: the accelerometer measures specific force."""
    return rotation @ accel_imu + GRAVITY


def transition(dt: float) -> tuple[np.ndarray, np.ndarray]:
    """A (12, 12), B (12, 3) of x+ = A x + B a: p += dt v + dt^2/2 a; v += dt a; feet constant."""
    a_mat = np.eye(NX)
    a_mat[P_BASE, V_BASE] = dt * np.eye(3)
    b_mat = np.zeros((NX, 3))
    b_mat[P_BASE] = 0.5 * dt * dt * np.eye(3)
    b_mat[V_BASE] = dt * np.eye(3)
    return a_mat, b_mat


def measurement_matrix() -> np.ndarray:
    """H (14, 12): rows [p_b - p_r, p_b - p_l, v_b, v_b, p_r,z, p_l,z]."""
    h = np.zeros((NY, NX))
    for i, foot in enumerate(P_FOOT):
        h[3 * i : 3 * i + 3, P_BASE] = np.eye(3)  # p_base
        h[3 * i : 3 * i + 3, foot] = -np.eye(3)  # - p_foot
        h[6 + 3 * i : 9 + 3 * i, V_BASE] = np.eye(3)  # v_base
        h[12 + i, foot.start + 2] = 1.0  # p_foot,z
    return h


def process_noise(dt: float, trust: np.ndarray, cfg: KalmanConfig) -> np.ndarray:
    """Diagonal of Q (12,): Cheetah's Q0 (dt/20, dt*9.8/20, dt) times the noise scales;
    the foot random walk is inflated by noise_scale(trust) so a swinging foot may move."""
    q = np.empty(NX)
    q[P_BASE] = dt / 20.0 * cfg.process_position
    q[V_BASE] = dt * 9.8 / 20.0 * cfg.process_velocity
    for i, foot in enumerate(P_FOOT):
        q[foot] = dt * cfg.process_foot * noise_scale(float(trust[i]), cfg.high_suspect)
    return q


def measurement_noise(dt: float, trust: np.ndarray, cfg: KalmanConfig) -> np.ndarray:
    """Diagonal of R (14,). Discrete R = R_ref * reference_dt / dt keeps the information per
    second (R_c = R dt) of the reference tuning whatever the update rate; the velocity and
    height rows are inflated by noise_scale(trust), the position rows are not (leg
    kinematics are valid in swing too)."""
    rate = cfg.reference_dt / dt
    r = np.empty(NY)
    for i in range(2):
        scale = noise_scale(float(trust[i]), cfg.high_suspect)
        r[3 * i : 3 * i + 3] = cfg.sensor_position * rate
        r[6 + 3 * i : 9 + 3 * i] = cfg.sensor_velocity * rate * scale
        r[12 + i] = cfg.sensor_height * rate * scale
    return r


def repair_covariance(p_mat: np.ndarray, min_eigenvalue: float) -> tuple[np.ndarray, str]:
    """Symmetrise P and make it positive definite. Returns (P, status) with status
    'ok' (Cholesky succeeds), 'repaired' (eigenvalues floored at min_eigenvalue) or
    'invalid' (non-finite: the caller must reset)."""
    if not np.isfinite(p_mat).all():
        return p_mat, "invalid"
    sym = 0.5 * (p_mat + p_mat.T)  # P <- (P + P^T) / 2, every step
    factor = sym.copy()
    # MuJoCo's in-place Cholesky (a C call, ~10x cheaper than numpy's here) returns the rank;
    # a pivot below min_eigenvalue lowers it: full rank <=> positive definite (to that floor)
    if mujoco.mju_cholFactor(factor, min_eigenvalue) == sym.shape[0]:
        return sym, "ok"
    eigenvalues, vectors = np.linalg.eigh(sym)
    floored = np.maximum(eigenvalues, min_eigenvalue)  # nearest PD matrix with eigenvalues >= the floor
    return (vectors * floored) @ vectors.T, "repaired"


@dataclass
class FilterHealth:
    """Counters of the covariance checks since construction."""

    asymmetry_repairs: int = 0  # P was noticeably non-symmetric before symmetrisation
    definiteness_repairs: int = 0  # P had a non-positive eigenvalue and was floored
    resets: int = 0  # P or x became non-finite: the filter asked for re-initialisation
    last_status: str = "ok"


class LinearKalmanFilter:
    """The 12-state filter. Call initialise(), then step() once per IMU sample."""

    ASYMMETRY_TOLERANCE = 1e-9  # relative |P - P^T| that counts as lost symmetry (round-off is ~1e-16)

    def __init__(self, cfg: KalmanConfig | None = None) -> None:
        self.cfg = cfg or KalmanConfig()
        self.x = np.zeros(NX)
        self.P = np.eye(NX)
        self.health = FilterHealth()
        self.initialised = False
        self._h = measurement_matrix()
        self._diag = np.diag_indices(NX)
        self._diag_y = np.diag_indices(NY)
        self._dt = -1.0
        self._a, self._b = transition(0.0)

    def initialise(
        self, feet_rel: np.ndarray, trust: np.ndarray, ground: np.ndarray, xy: np.ndarray | None = None
    ) -> None:
        """Put the base above the ground under the trusted feet (the lowest foot if none is
        trusted), at horizontal position xy (default the origin), at rest.

        feet_rel: (2, 3) m, p_foot - p_base in world axes; trust: (2,); ground: (2,) m.
        """
        weights = np.asarray(trust, dtype=float).copy()
        if weights.sum() <= 0.0:
            weights = np.zeros(2)
            weights[int(np.argmin(feet_rel[:, 2]))] = 1.0
        # each weighted foot on its ground: z_base = ground_i - z_rel_i
        z_base = float(np.dot(weights, np.asarray(ground) - feet_rel[:, 2]) / weights.sum())
        self.x = np.zeros(NX)
        self.x[P_BASE] = [*(xy if xy is not None else (0.0, 0.0)), z_base]
        for i, foot in enumerate(P_FOOT):
            self.x[foot] = self.x[P_BASE] + feet_rel[i]
        variances = np.full(NX, self.cfg.initial_position_variance)
        variances[V_BASE] = self.cfg.initial_velocity_variance
        self.P = np.diag(variances)
        self.initialised = True

    def predict(self, dt: float, accel_world: np.ndarray, trust: np.ndarray) -> None:
        """x <- A x + B a (written out); P <- A P A^T + Q (A cached per dt)."""
        if dt != self._dt:
            self._a, self._b = transition(dt)
            self._dt = dt
        x = self.x.copy()
        x[P_BASE] += dt * x[V_BASE] + (0.5 * dt * dt) * accel_world  # p += dt v + dt^2/2 a  (= A x + B a)
        x[V_BASE] += dt * accel_world  # v += dt a; feet unchanged (random walk)
        self.x = x
        self.P = self._a @ self.P @ self._a.T
        self.P[self._diag] += process_noise(dt, trust, self.cfg)

    def measurements(self, feet_rel: np.ndarray, feet_vel: np.ndarray, trust: np.ndarray,
                     ground: np.ndarray) -> np.ndarray:
        """y (14,) from the leg kinematics; untrusted velocity/height rows lean on the prediction
        (Cheetah-Software: y_v = (1 - trust) v_pred - trust v_rel, y_z = (1 - trust) z_kin + trust ground)."""
        w = trust[:, None]  # (2, 1)
        y = np.empty(NY)
        y[0:6] = -feet_rel.ravel()  # p_base - p_foot
        y[6:12] = ((1.0 - w) * self.x[V_BASE] - w * feet_vel).ravel()  # v_base from the stance foot
        z_kin = self.x[2] + feet_rel[:, 2]  # foot heights by kinematics from the base estimate
        y[12:14] = (1.0 - trust) * z_kin + trust * ground  # stance foot pulled to the ground
        return y

    def correct(self, y: np.ndarray, r_diag: np.ndarray) -> None:
        """Standard update (as Cheetah-Software): S = H P H^T + R; K = P H^T S^-1;
        x += K (y - H x); P = (I - K H) P. check() then restores symmetry and definiteness."""
        h = self._h
        hp = h @ self.P
        s_mat = hp @ h.T
        s_mat[self._diag_y] += r_diag
        gain = np.linalg.solve(s_mat, hp).T  # S symmetric: K^T = S^-1 H P
        self.x = self.x + gain @ (y - h @ self.x)
        self.P = self.P - gain @ hp  # (I - K H) P

    def check(self) -> str:
        """Symmetrise P and repair it; returns 'ok', 'repaired' or 'reset' (the caller must
        re-initialise: x or P non-finite). Counted in self.health."""
        p_mat = self.P
        if math.isfinite(float(p_mat.sum()) + float(self.x.sum())):  # no NaN/inf anywhere
            asymmetry = float(np.abs(p_mat - p_mat.T).max())
            asymmetric = asymmetry > self.ASYMMETRY_TOLERANCE * float(np.abs(p_mat).max())
            self.P, status = repair_covariance(p_mat, self.cfg.min_eigenvalue)
        else:
            asymmetric, status = False, "invalid"
        if status == "invalid":
            self.health.resets += 1
            self.initialised = False
            status = "reset"
        elif status == "repaired":
            self.health.definiteness_repairs += 1
        if asymmetric:
            self.health.asymmetry_repairs += 1
            status = "repaired"
        self.health.last_status = status
        return status

    def shift_feet(self, shift: np.ndarray) -> None:
        """Move the foot states by a known displacement (2, 3) m, world axes: the contact point
        migrating along the sole (kinematics.py, rolling). A known input: P is unchanged."""
        for i, foot in enumerate(P_FOOT):
            self.x[foot] += shift[i]

    def step(self, dt: float, accel_world: np.ndarray, feet_rel: np.ndarray, feet_vel: np.ndarray,
             trust: np.ndarray, ground: np.ndarray, correction_interval: float | None = None) -> str:
        """One filter cycle: predict with a, correct with the leg kinematics, check P.

        dt: s (> 0); accel_world: (3,) m/s^2; feet_rel, feet_vel: (2, 3) m, m/s world axes;
        trust: (2,) in [0, 1]; ground: (2,) m; correction_interval: s since the previous
        correction (default dt; longer when IMU samples in between were only predicted), the
        interval measurement_noise scales R to. Returns the check() status.
        """
        if not self.initialised:
            raise RuntimeError("LinearKalmanFilter.step before initialise()")
        interval = dt if correction_interval is None else correction_interval
        if not (np.isfinite(dt) and dt > 0.0 and np.isfinite(interval) and interval >= dt):
            raise ValueError(f"dt must be finite and > 0 and at most the correction interval, got {dt!r}, {interval!r}")
        trust = np.clip(np.asarray(trust, dtype=float), 0.0, 1.0)
        self.predict(dt, accel_world, trust)
        self.correct(self.measurements(feet_rel, feet_vel, trust, ground),
                     measurement_noise(interval, trust, self.cfg))
        return self.check()
