"""Parameters of the simulation bridge: one flat table of defaults, validated into frozen dataclasses.

PARAMETER_DEFAULTS is the single definition: the node declares exactly these names
(dotted names are nested keys in config/mujoco_sim_bridge.yaml), the YAML repeats the
defaults for people to edit, and a test checks that the two agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from humanoid_common.parameter_file import flatten, read_parameter_file
from mujoco_sim_bridge.terrain import TerrainConfig

TIMING_MODES = ("realtime", "fast", "lockstep")
# internal_pd: the MJCF's position actuators run the joint PD from joint_targets;
# can_emulator: hardware in the loop, emulated motor controllers on the CAN buses of
# motor_config_file compute the torques (motor_coupling.py) and motor_bridge owns
# joint_targets and joint_states.
ACTUATIONS = ("internal_pd", "can_emulator")

PARAMETER_DEFAULTS: dict[str, Any] = {
    "timing_mode": "realtime",  # realtime | fast | lockstep
    "sensor_rate": 500.0,  # Hz, joint_states / imu / clock (realtime, fast)
    "ground_truth_rate": 100.0,  # Hz, ground_truth/* topics
    "target_timeout": 0.1,  # s of sim time without joint_targets before damping
    "lockstep_timeout": 0.5,  # s of wall time a lockstep period waits for joint_targets
    "model_path": "",  # MJCF override; empty: robot.yaml's model
    "viewer": False,  # open mujoco.viewer when a DISPLAY exists
    "record_path": "",  # .npz of qpos at 30 Hz written at shutdown (for `render --qpos`)
    "actuation": "internal_pd",  # internal_pd | can_emulator (hardware in the loop, realtime or lockstep)
    "motor_config_file": "",  # can_emulator: the motor map; empty: config/motor_bridge.yaml
    "imu.seed": 0,
    "imu.gyro_noise_std": 0.0,  # rad/s, white noise per axis
    "imu.gyro_bias": [0.0, 0.0, 0.0],  # rad/s
    "imu.accel_noise_std": 0.0,  # m/s^2
    "imu.accel_bias": [0.0, 0.0, 0.0],  # m/s^2
    **{f"terrain.{f.name}": f.default for f in fields(TerrainConfig)},
}
# name: (description, lower bound or None) of each of PARAMETER_DEFAULTS, for its
# ParameterDescriptor (config/mujoco_sim_bridge.yaml); no upper bounds: the validation sets none
PARAMETER_DESCRIPTIONS: dict[str, tuple[str, float | None]] = {
    "timing_mode": ("realtime: the wall clock | fast: as fast as it can | lockstep: one policy period per "
                    "joint_targets", None),
    "sensor_rate": ("Hz of joint_states, imu/data and clock (realtime and fast modes)", 0.0),
    "ground_truth_rate": ("Hz of ground_truth/odom, ground_truth/feet and ground_truth/contacts", 0.0),
    "target_timeout": ("s of sim time without joint_targets before joint damping", 0.0),
    "lockstep_timeout": ("s of wall time lockstep waits for joint_targets before carrying on", 0.0),
    "model_path": ("MJCF file overriding the model named in robot.yaml (empty: that model)", None),
    "viewer": ("open a mujoco.viewer window (only when a DISPLAY exists)", None),
    "record_path": (".npz file of qpos at 30 Hz written at shutdown, for `render --qpos` (empty: none)", None),
    "actuation": ("internal_pd: the MJCF's joint PD | can_emulator: emulated motor controllers on the CAN buses "
                  "(hardware in the loop)", None),
    "motor_config_file": ("can_emulator: the motor map file (empty: config/motor_bridge.yaml)", None),
    "imu.seed": ("seed of the IMU noise generator", 0.0),
    "imu.gyro_noise_std": ("rad/s, standard deviation of the gyro's white noise per axis", 0.0),
    "imu.gyro_bias": ("rad/s, constant gyro bias (3 values)", None),
    "imu.accel_noise_std": ("m/s^2, standard deviation of the accelerometer's white noise per axis", 0.0),
    "imu.accel_bias": ("m/s^2, constant accelerometer bias (3 values)", None),
    "terrain.kind": ("flat | rough | gaps", None),
    "terrain.origin_x": ("m, x of the centre of the grid's first column", None),
    "terrain.origin_y": ("m, y of the centre of the grid's first row", None),
    "terrain.length": ("m, grid length along x", 0.0),
    "terrain.width": ("m, grid width along y", 0.0),
    "terrain.resolution": ("m per grid cell", 0.0),
    "terrain.seed": ("seed of the rough terrain's random heights", 0.0),
    "terrain.rough_height": ("m, rough: heights uniform in [0, rough_height]", 0.0),
    "terrain.flat_radius": ("m, radius of the level disc around the start", 0.0),
    "terrain.gap_start": ("m, x of the first gap's near edge", None),
    "terrain.gap_width": ("m, width of each gap along x", 0.0),
    "terrain.gap_spacing": ("m, from one gap's start to the next one's", 0.0),
    "terrain.gap_depth": ("m, depth of the gaps", 0.0),
}


@dataclass(frozen=True)
class ImuNoise:
    """Additive IMU errors: white noise (std per axis) plus a constant bias, shape (3,)."""

    seed: int = 0
    gyro_noise_std: float = 0.0  # rad/s
    gyro_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)  # rad/s
    accel_noise_std: float = 0.0  # m/s^2
    accel_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s^2


@dataclass(frozen=True)
class SimConfig:
    """What the pure simulator needs (timing modes and publishing rates belong to the node)."""

    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    imu: ImuNoise = field(default_factory=ImuNoise)
    target_timeout: float = 0.1  # s sim time
    model_path: Path | None = None


@dataclass(frozen=True)
class NodeConfig:
    """The node's own parameters plus the simulator's."""

    sim: SimConfig
    timing_mode: str
    sensor_rate: float
    ground_truth_rate: float
    lockstep_timeout: float
    viewer: bool
    record_path: str
    actuation: str = "internal_pd"
    motor_config_file: str = ""


def _vector3(name: str, value: Any) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be 3 finite numbers (got {value!r})")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _positive(name: str, value: Any) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be a positive number (got {value!r})")
    return v


def _non_negative(name: str, value: Any) -> float:
    v = float(value)
    if not (math.isfinite(v) and v >= 0.0):
        raise ValueError(f"{name} must be >= 0 (got {value!r})")
    return v


def _typed(name: str, value: Any, kind: type) -> Any:
    try:
        return kind(value)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a {kind.__name__} (got {value!r})") from err


def node_config_from_params(params: dict[str, Any]) -> NodeConfig:
    """Validate a flat parameter dict (names as PARAMETER_DEFAULTS); ValueError names the bad one."""
    unknown = sorted(set(params) - set(PARAMETER_DEFAULTS))
    if unknown:
        raise ValueError(f"unknown parameter(s) {unknown}")
    p = {**PARAMETER_DEFAULTS, **params}
    if p["timing_mode"] not in TIMING_MODES:
        raise ValueError(f"timing_mode {p['timing_mode']!r} not in {TIMING_MODES}")
    if p["actuation"] not in ACTUATIONS:
        raise ValueError(f"actuation {p['actuation']!r} not in {ACTUATIONS}")
    if p["actuation"] == "can_emulator" and p["timing_mode"] == "fast":
        # the bus paces the physics: on the wall clock (realtime) or per command cycle (lockstep)
        raise ValueError("actuation can_emulator needs timing_mode realtime or lockstep (got 'fast')")
    terrain_kwargs = {
        f.name: _typed(f"terrain.{f.name}", p[f"terrain.{f.name}"], type(f.default)) for f in fields(TerrainConfig)
    }
    imu = ImuNoise(
        seed=int(p["imu.seed"]),
        gyro_noise_std=_non_negative("imu.gyro_noise_std", p["imu.gyro_noise_std"]),
        gyro_bias=_vector3("imu.gyro_bias", p["imu.gyro_bias"]),
        accel_noise_std=_non_negative("imu.accel_noise_std", p["imu.accel_noise_std"]),
        accel_bias=_vector3("imu.accel_bias", p["imu.accel_bias"]),
    )
    sim = SimConfig(
        terrain=TerrainConfig(**terrain_kwargs),
        imu=imu,
        target_timeout=_positive("target_timeout", p["target_timeout"]),
        model_path=Path(p["model_path"]) if p["model_path"] else None,
    )
    return NodeConfig(
        sim=sim,
        timing_mode=str(p["timing_mode"]),
        sensor_rate=_positive("sensor_rate", p["sensor_rate"]),
        ground_truth_rate=_positive("ground_truth_rate", p["ground_truth_rate"]),
        lockstep_timeout=_positive("lockstep_timeout", p["lockstep_timeout"]),
        viewer=bool(p["viewer"]),
        record_path=str(p["record_path"]),
        actuation=str(p["actuation"]),
        motor_config_file=str(p["motor_config_file"]),
    )


def load_params_file(path: Path) -> dict[str, Any]:
    """Flat parameters the simulator node gets from a ROS parameter file."""
    return flatten(read_parameter_file(path, "sim_bridge"))


def load_sim_config(path: Path | None = None) -> SimConfig:
    """SimConfig from a parameter file (default config/mujoco_sim_bridge.yaml), e.g. for training."""
    from humanoid_common.paths import config_file

    return node_config_from_params(load_params_file(path or config_file("mujoco_sim_bridge.yaml"))).sim
