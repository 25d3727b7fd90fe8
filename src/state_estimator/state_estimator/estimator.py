"""The base-state estimator (no ROS): leg kinematics + contact trust + the linear KF.

One filter step per IMU sample: update() (predict with the IMU, correct with the leg
kinematics) or, for the samples between two control periods, propagate() (predict only:
no kinematics, no correction). Correcting once per period keeps the information per
second of a correction every sample (measurement_noise scales R to the interval since the
last correction) for a fifth of the cost at 500 Hz samples and 100 Hz control; what the
prediction integrates is the same IMU. Inputs are validated here, at the boundary, with messages that
name the bad argument; the node only converts messages and counts rejections.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from humanoid_common.geometry import quat_to_matrix
from state_estimator.kalman import P_BASE, P_FOOT, V_BASE, KalmanConfig, LinearKalmanFilter, world_acceleration
from state_estimator.kinematics import FeetKinematics, LegKinematics
from state_estimator.trust import kinematic_contact


@dataclass(frozen=True)
class EstimatorConfig:
    """Everything the estimator core needs besides the robot model."""

    kalman: KalmanConfig = field(default_factory=KalmanConfig)
    contact_height_threshold: float = 0.05  # m; kinematic contact check, <= 0 disables
    ground_height: float = 0.0  # m; terrain height under a stance foot (flat ground)


@dataclass(frozen=True)
class Estimate:
    """The estimator's output at one IMU sample. World = odom frame; rows [right, left]."""

    position: np.ndarray  # (3,) m, base origin in the world
    velocity: np.ndarray  # (3,) m/s, base linear velocity in WORLD axes
    position_cov: np.ndarray  # (3, 3) m^2
    velocity_cov: np.ndarray  # (3, 3) (m/s)^2
    orientation: np.ndarray  # (4,) w, x, y, z: world_from_base, passed through from the IMU
    angular_velocity_world: np.ndarray  # (3,) rad/s, R w_body
    angular_velocity_body: np.ndarray  # (3,) rad/s, the gyro
    feet_position: np.ndarray  # (2, 3) m, the feet's contact points in the world (filter states)
    soles_position: np.ndarray  # (2, 3) m, the mid-sole sites in the world: contact point + kinematic offset
    feet_cov: np.ndarray  # (2, 3, 3) m^2
    feet_heading: np.ndarray  # (2,) rad, sole yaw in the world (from kinematics + IMU)
    base_height: float  # m, base z above the stance foot (trust-weighted; the lower foot if none)
    trust: np.ndarray  # (2,) contact trust used in this update
    status: str  # 'initialised', 'ok', 'repaired' or 'reset'


def _validated(n: int, **arrays: np.ndarray) -> list[np.ndarray]:
    """The arrays as float arrays, in order, after checking shape and finiteness; ValueError
    naming the first bad argument. Shapes: quat (4,), gyro/accel (3,), q/qd (n,), trust (2,)."""
    shapes = {"quat": (4,), "gyro": (3,), "accel": (3,), "q": (n,), "qd": (n,), "trust": (2,)}
    out = [np.asarray(v, dtype=float) for v in arrays.values()]
    # one sum is finite iff no entry is NaN/inf (finite overflow aside): cheaper than isfinite per array
    if all(a.shape == shapes[k] for k, a in zip(arrays, out, strict=True)) and math.isfinite(
        sum(sum(a.tolist()) for a in out)
    ):
        return out
    for (name, _), arr in zip(arrays.items(), out, strict=True):
        if arr.shape != shapes[name]:
            raise ValueError(f"{name} must have shape {shapes[name]}, got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} contains NaN or inf: {arr}")
    raise ValueError("inputs overflow to inf when summed")


def base_height_above_stance(z_base: float, feet_z: np.ndarray, trust: np.ndarray) -> float:
    """z_base - z_stance, z_stance = trust-weighted foot height, or the lower foot if no trust."""
    (z_r, z_l), (w_r, w_l) = feet_z.tolist(), trust.tolist()  # two feet: plain floats are cheaper
    if w_r + w_l > 0.0:
        return z_base - (w_r * z_r + w_l * z_l) / (w_r + w_l)
    return z_base - min(z_r, z_l)


class BaseStateEstimator:
    """Kinematics + KF. update() initialises on its first call and after reset()."""

    def __init__(self, kinematics: LegKinematics, cfg: EstimatorConfig | None = None) -> None:
        self.kinematics = kinematics
        self.cfg = cfg or EstimatorConfig()
        self.filter = LinearKalmanFilter(self.cfg.kalman)
        self._reset_xy: np.ndarray | None = None
        self._last_xy = np.zeros(2)  # m, last good horizontal position (for a numerical reset)
        self._toe_weight: np.ndarray | None = None  # previous update's rolling-contact weights
        self._since_correction = 0.0  # s predicted by propagate() since the last correction
        self.updates = 0
        self.propagations = 0

    def reset(self, keep_position: bool = False) -> None:
        """Re-initialise at the next update: at the origin, or (keep_position) at the current
        horizontal position so odom does not jump (used when data returns after a gap)."""
        self._reset_xy = self.filter.x[0:2].copy() if keep_position and self.filter.initialised else None
        self.filter.initialised = False

    def propagate(self, dt: float, quat: np.ndarray, accel: np.ndarray, trust: np.ndarray) -> bool:
        """Predict only, with one IMU sample (the time update of the KF: x <- A x + B a,
        P <- A P A^T + Q); the next update() corrects for the whole interval. False (nothing
        done) before the filter is initialised: only update() initialises it.

        dt: s since the previous IMU sample; quat: (4,) w, x, y, z; accel: (3,) m/s^2
        specific force, body; trust: (2,) schedule trust (the foot process noise).
        """
        if not self.filter.initialised:
            return False
        quat, accel, trust = _validated(self.kinematics.num_joints, quat=quat, accel=accel, trust=trust)
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be finite and > 0, got {dt!r}")
        self.filter.predict(dt, world_acceleration(quat_to_matrix(quat), accel), np.clip(trust, 0.0, 1.0))
        self._since_correction += dt
        self.propagations += 1
        return True

    def update(
        self, dt: float, quat: np.ndarray, gyro: np.ndarray, accel: np.ndarray,
        q: np.ndarray, qd: np.ndarray, trust: np.ndarray,
    ) -> Estimate:
        """One estimator cycle.

        dt: s since the previous IMU sample (ignored when initialising); quat: (4,) w, x, y, z;
        gyro: (3,) rad/s body; accel: (3,) m/s^2 specific force, body; q, qd: (10,) rad, rad/s;
        trust: (2,) schedule trust in [0, 1] (before the kinematic contact check).
        """
        n = self.kinematics.num_joints
        quat, gyro, accel, q, qd, trust = _validated(n, quat=quat, gyro=gyro, accel=accel, q=q, qd=qd, trust=trust)
        rotation = quat_to_matrix(quat)
        feet = self.kinematics.feet(q, qd, rotation, gyro)
        plausible = kinematic_contact(feet.position[:, 2], self.cfg.contact_height_threshold)
        trust = np.array([min(max(w, 0.0), 1.0) if ok else 0.0
                          for w, ok in zip(trust.tolist(), plausible, strict=True)])
        ground = np.full(2, self.cfg.ground_height)
        if not self.filter.initialised:
            xy = self._reset_xy
            self.filter.initialise(feet.position, trust, ground, xy)
            status = "initialised"
        else:
            self._follow_contact_point(feet)
            status = self.filter.step(dt, world_acceleration(rotation, accel), feet.position, feet.velocity,
                                      trust, ground, correction_interval=self._since_correction + dt)
            if status == "reset":  # numerically lost: start again from the kinematics, here
                self.filter.initialise(feet.position, trust, ground, self._last_xy)
        self._since_correction = 0.0
        self._last_xy = self.filter.x[0:2].copy()
        self._toe_weight = feet.toe_weight
        self.updates += 1
        return self._estimate(quat, rotation, gyro, feet, trust, status)

    def _follow_contact_point(self, feet: FeetKinematics) -> None:
        """Move each foot state as its rolling contact point migrates along the sole,
        dw (p_toe - p_heel). Held still instead, a foot rolling heel to toe in stance would
        pull the base estimate back by the migration every step (a walk in MuJoCo read
        85 % of the distance walked; 99 % with this)."""
        if feet.toe_weight is None or feet.toe_minus_heel is None or self._toe_weight is None:
            return
        self.filter.shift_feet((feet.toe_weight - self._toe_weight)[:, None] * feet.toe_minus_heel)

    def _estimate(self, quat: np.ndarray, rotation: np.ndarray, gyro: np.ndarray, feet: FeetKinematics,
                  trust: np.ndarray, status: str) -> Estimate:
        x, p_mat = self.filter.x, self.filter.P
        feet_z = x[[P_FOOT[0].start + 2, P_FOOT[1].start + 2]]
        return Estimate(
            position=x[P_BASE].copy(),
            velocity=x[V_BASE].copy(),
            position_cov=p_mat[P_BASE, P_BASE].copy(),
            velocity_cov=p_mat[V_BASE, V_BASE].copy(),
            orientation=quat / np.linalg.norm(quat),
            angular_velocity_world=rotation @ gyro,  # w_world = R w_body
            angular_velocity_body=gyro.copy(),
            feet_position=x[P_FOOT[0].start :].reshape(2, 3).copy(),
            soles_position=x[P_FOOT[0].start :].reshape(2, 3) + feet.sole_minus_contact,
            feet_cov=np.array([p_mat[f, f] for f in P_FOOT]),
            feet_heading=feet.heading,
            base_height=base_height_above_stance(float(x[2]), feet_z, trust),
            trust=trust,
            status=status,
        )
