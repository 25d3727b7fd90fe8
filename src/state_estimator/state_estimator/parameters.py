"""The estimator's parameters without ROS: defaults, descriptions, validation and the
parameter file, shared by the node (which declares them) and the offline replay (which
must filter with exactly the node's values)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml

from humanoid_common.parameter_file import flatten, read_parameter_file
from state_estimator.estimator import EstimatorConfig
from state_estimator.kalman import KalmanConfig, kalman_config_from_dict

NODE_PARAMETERS: dict[str, float] = {
    "imu_timeout": 0.05,
    "joint_timeout": 0.05,
    "joint_wait": 0.005,
    "publish_rate": 100.0,
    "gait_phase_timeout": 0.2,
    "gait_phase_max_extrapolation": 0.05,
    "max_stamp_age": 0.5,
    "max_stamp_lead": 0.02,
    "warn_period": 1.0,
    "orientation_variance": 1e-4,
    "angular_velocity_variance": 1e-4,
    "trust_window": 0.2,
    "contact_height_threshold": 0.05,
    "ground_height": 0.0,
    "contact_blend_width": 0.003,
    "max_orientation_rate": 30.0,
    "max_joint_rate": 75.0,
}
DEFAULT_CONTACT_POINT = "rolling"
# name: (description, lower bound or None) of every parameter, for its ParameterDescriptor
# (config/state_estimator.yaml says why); no upper bounds: the validation sets none
DESCRIPTIONS: dict[str, tuple[str, float | None]] = {
    "imu_timeout": ("s without an IMU sample: stop publishing, diagnostics ERROR, re-initialise on return", 0.0),
    "joint_timeout": ("s: joint_states stamped further behind the IMU sample are not used (nothing published)", 0.0),
    "joint_wait": ("s of wall time an IMU sample waits for the joint sample of its stamp", 0.0),
    "publish_rate": ("Hz of odom, feet and estimator/joint_states (0: every IMU sample)", 0.0),
    "gait_phase_timeout": ("s: an older gait_phase is ignored and both feet are trusted (standing)", 0.0),
    "gait_phase_max_extrapolation": ("s the gait phase is extrapolated past the planner's message at most", 0.0),
    "max_stamp_age": ("s: a sample stamped further behind the node clock is rejected (0: no check)", 0.0),
    "max_stamp_lead": ("s: a sample stamped further ahead of the node clock is refused as future", 0.0),
    "warn_period": ("s, least period of the throttled warning about rejected input", 0.0),
    "orientation_variance": ("rad^2, odom orientation variance when the IMU message carries none", 0.0),
    "angular_velocity_variance": ("(rad/s)^2, odom angular velocity variance when the IMU message carries none", 0.0),
    "trust_window": ("fraction of the stance over which foot trust ramps at touchdown and lift-off", 0.0),
    "contact_height_threshold": ("m: a foot this far above the lower foot is not trusted (<= 0: no check)", None),
    "ground_height": ("m, terrain height under a stance foot (flat ground at the odom origin's height)", None),
    "contact_blend_width": ("m, width of the rolling contact point's toe/heel blend", 0.0),
    "max_orientation_rate": ("rad/s: an IMU orientation that moved faster (plus 0.05 rad) is one outlier", 0.0),
    "max_joint_rate": ("rad/s: a joint sample that moved faster (plus 0.05 rad) is one outlier", 0.0),
    "contact_point": ("point of a stance foot assumed still: rolling (toe/heel blend) | sole (mid-foot site)", None),
    "kalman.process_position": ("base position process noise: Q_p = dt / 20 * this, m^2 per step", 0.0),
    "kalman.process_velocity": ("base velocity process noise: Q_v = dt * 9.8 / 20 * this, (m/s)^2 per step", 0.0),
    "kalman.process_foot": ("trusted foot process noise: Q_foot = dt * this, m^2 per step", 0.0),
    "kalman.sensor_position": ("m^2 at reference_dt, noise R of base-minus-foot from leg kinematics", 0.0),
    "kalman.sensor_velocity": ("(m/s)^2 at reference_dt, noise R of the base velocity from a stance foot", 0.0),
    "kalman.sensor_height": ("m^2 at reference_dt, noise R of the stance foot height", 0.0),
    "kalman.reference_dt": ("s: the sample period the sensor_* noises were tuned for (R = R_ref * reference_dt / dt)",
                            0.0),
    "kalman.high_suspect": ("noise multiplier of an untrusted foot: 1 + (1 - trust) * high_suspect", 0.0),
    "kalman.initial_position_variance": ("m^2, initial base position variance", 0.0),
    "kalman.initial_velocity_variance": ("(m/s)^2, initial base velocity variance", 0.0),
    "kalman.min_eigenvalue": ("eigenvalue floor when a covariance that lost positive definiteness is repaired", 0.0),
}
POSITIVE = ("imu_timeout", "joint_timeout", "joint_wait", "gait_phase_timeout", "trust_window", "warn_period",
            "orientation_variance", "angular_velocity_variance", "contact_blend_width", "max_orientation_rate",
            "max_joint_rate")
# parameter: what its 0 means
NON_NEGATIVE = {"publish_rate": "every IMU sample", "max_stamp_age": "no stamp age check",
                "max_stamp_lead": "no sample ahead of the clock",
                "gait_phase_max_extrapolation": "no extrapolation"}


def parameter_defaults() -> dict[str, Any]:
    """Every parameter the node declares, at its default."""
    kalman = KalmanConfig()
    return {**NODE_PARAMETERS, "contact_point": DEFAULT_CONTACT_POINT,
            **{f"kalman.{name}": float(getattr(kalman, name)) for name in KalmanConfig.__dataclass_fields__}}


def validated(values: dict[str, Any]) -> tuple[dict[str, float], str]:
    """(the numeric parameters as floats, contact_point) after the node's checks; ValueError
    naming the first bad one. values: every parameter of parameter_defaults()."""
    numbers = {name: value for name, value in values.items() if name != "contact_point"}
    floats: dict[str, float] = {}
    for key, value in numbers.items():
        try:
            floats[key] = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"parameter {key} must be a number, got {value!r}") from None
        if not math.isfinite(floats[key]):
            raise ValueError(f"parameter {key} must be finite, got {value}")
    for key in POSITIVE:
        if not floats[key] > 0.0:
            raise ValueError(f"parameter {key} must be > 0, got {floats[key]}")
    for key, zero in NON_NEGATIVE.items():
        if not floats[key] >= 0.0:
            raise ValueError(f"parameter {key} must be >= 0 (0: {zero}), got {floats[key]}")
    return floats, str(values["contact_point"])


def below_lower_bound(values: dict[str, float]) -> list[str]:
    """The parameters below their descriptor's lower bound, as the node's range check names
    them (ros_io.check_ranges does this for the node from the declared descriptors)."""
    return [f"parameter {name} = {values[name]} is below its lower bound {lower}"
            for name, (_, lower) in DESCRIPTIONS.items() if lower is not None and name in values
            and values[name] < lower]


def estimator_config(values: dict[str, float]) -> EstimatorConfig:
    kalman = kalman_config_from_dict({k[len("kalman."):]: v for k, v in values.items() if k.startswith("kalman.")})
    return EstimatorConfig(kalman=kalman, contact_height_threshold=values["contact_height_threshold"],
                           ground_height=values["ground_height"])


def load_parameter_file(path: Path, node_name: str = "state_estimator") -> dict[str, Any]:
    """The parameters a ROS parameter file gives the node (flat names: 'kalman.x')."""
    return flatten(read_parameter_file(path, node_name))


def parse_override(text: str) -> tuple[str, Any]:
    """'NAME=VALUE' (or ROS's 'NAME:=VALUE') -> (name, value read as YAML, as ROS reads it)."""
    name, sep, value = text.partition(":=") if ":=" in text else text.partition("=")
    if not sep or not name:
        raise ValueError(f"parameter override {text!r}: expected NAME=VALUE")
    return name, yaml.safe_load(value)


def resolve_parameters(files: list[Path], overrides: list[str]) -> tuple[dict[str, float], str]:
    """Defaults, then each parameter file, then the overrides, validated as the node does."""
    values = parameter_defaults()
    given = {}
    for path in files:
        given.update(load_parameter_file(path))
    given.update(parse_override(text) for text in overrides)
    unknown = sorted(set(given) - set(values) - {"use_sim_time"})
    if unknown:
        raise ValueError(f"unknown parameter(s) {unknown}")
    values.update({k: v for k, v in given.items() if k in values})
    floats, contact_point = validated(values)
    problems = below_lower_bound(floats)
    if problems:
        raise ValueError("; ".join(problems))
    return floats, contact_point
