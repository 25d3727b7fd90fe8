"""The robot configuration (config/robot.yaml) as one frozen dataclass.

Training, simulation, the estimator, the policy node and the motor bridge all load
this; it is the single definition of the joint order, q_ref, limits, gains and the
knee-ankle transmission.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import yaml

from humanoid_common.paths import config_dir, config_file

TRANSMISSIONS = ("motor_space_pd",)


@dataclass(frozen=True)
class RobotConfig:
    """Joint table and gains. Arrays are in joint order (right leg, then left), shape (10,)."""

    joint_names: tuple[str, ...]
    lower: np.ndarray  # rad
    upper: np.ndarray  # rad
    velocity_limit: np.ndarray  # rad/s
    effort_limit: np.ndarray  # N m (motor torque limit)
    q_ref: np.ndarray  # rad, nominal crouched stance
    kp: float  # N m / rad, per motor
    kd: float  # N m s / rad, per motor
    transmission: str
    policy_dt: float  # s
    physics_dt: float  # s
    step_duration: float  # s, T_s
    step_width: float  # m, w hat
    base_height: float  # m, p_base_z hat
    model_path: Path

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    def motor_from_joint(self) -> np.ndarray:
        """J with m = J q: the ankle motor angle is knee + ankle (shape (10, 10))."""
        jac = np.eye(self.num_joints)
        for side in ("right", "left"):
            knee = self.joint_names.index(f"{side}_knee")
            ankle = self.joint_names.index(f"{side}_ankle")
            jac[ankle, knee] = 1.0
        return jac

    @property
    def joint_from_motor(self) -> np.ndarray:
        """J^-1 with q = J^-1 m."""
        return np.linalg.inv(self.motor_from_joint)

    def joint_stiffness(self) -> np.ndarray:
        """Effective joint-space stiffness J^T Kp J of motor-space PD (10, 10)."""
        jac = self.motor_from_joint
        return self.kp * jac.T @ jac

    def index_of(self, names: list[str] | tuple[str, ...]) -> np.ndarray:
        """Indices into the joint order for the given names; KeyError names the unknown joint."""
        lookup = {name: i for i, name in enumerate(self.joint_names)}
        missing = [n for n in names if n not in lookup]
        if missing:
            raise KeyError(f"unknown joint name(s): {missing}")
        return np.array([lookup[n] for n in names], dtype=int)

    def clamp_to_limits(self, q: np.ndarray) -> np.ndarray:
        return np.clip(q, self.lower, self.upper)


def model_joint_names(model: Path) -> list[str]:
    """Names of the MJCF's body joints (hinges and slides, not the floating base), in file order."""
    root = ElementTree.parse(model).getroot()
    worldbody = root.find("worldbody")
    if worldbody is None:
        raise ValueError(f"{model}: no <worldbody>")
    return [j.get("name", "") for j in worldbody.iter("joint") if j.get("type", "hinge") in ("hinge", "slide")]


def _check_joints_against_model(path: Path, names: tuple[str, ...], model: Path) -> None:
    """robot.yaml's joint table must name each joint of the MJCF once: a missing, extra or
    misspelt row would shift every joint vector of the graph."""
    if not model.is_file():
        raise ValueError(f"{path}: model {model} not found")
    in_model = model_joint_names(model)
    if len(set(names)) != len(names):
        raise ValueError(f"{path}: duplicate joint names in {list(names)}")
    if set(names) != set(in_model):
        raise ValueError(f"{path}: the joint table ({len(names)} joints) does not match {model.name} "
                         f"({len(in_model)}): missing {sorted(set(in_model) - set(names))}, "
                         f"unknown {sorted(set(names) - set(in_model))}")


def load_robot_config(path: Path | None = None) -> RobotConfig:
    """Read robot.yaml (default: config_dir()/robot.yaml) and validate it."""
    path = path or config_file("robot.yaml")
    with open(path, encoding="utf-8") as f:
        raw = yaml.safe_load(f)
    rows = raw["joints"]
    if any(len(r) != 6 for r in rows):
        raise ValueError(f"{path}: each joint row needs [name, lower, upper, vel, effort, q_ref]")
    names = tuple(str(r[0]) for r in rows)
    table = np.array([[float(v) for v in r[1:]] for r in rows])
    if raw["transmission"] not in TRANSMISSIONS:
        raise ValueError(f"{path}: transmission {raw['transmission']!r} not in {TRANSMISSIONS}")
    if not np.all(np.isfinite(table)):
        raise ValueError(f"{path}: a joint row holds a NaN or infinite value")
    lower, upper, q_ref = table[:, 0], table[:, 1], table[:, 4]
    if np.any(lower >= upper) or np.any(q_ref < lower) or np.any(q_ref > upper):
        raise ValueError(f"{path}: joint limits must satisfy lower < q_ref < upper")
    for key in ("kp", "kd", "policy_dt", "physics_dt", "step_duration", "step_width", "base_height"):
        if not (math.isfinite(float(raw[key])) and float(raw[key]) > 0.0):
            raise ValueError(f"{path}: {key} must be finite and > 0, got {raw[key]!r}")
    model = Path(raw["model"])
    if not model.is_absolute():
        model = path.parent / model if (path.parent / model).is_file() else config_dir() / model
    _check_joints_against_model(path, names, model)
    return RobotConfig(
        joint_names=names,
        lower=lower,
        upper=upper,
        velocity_limit=table[:, 2],
        effort_limit=table[:, 3],
        q_ref=q_ref,
        kp=float(raw["kp"]),
        kd=float(raw["kd"]),
        transmission=str(raw["transmission"]),
        policy_dt=float(raw["policy_dt"]),
        physics_dt=float(raw["physics_dt"]),
        step_duration=float(raw["step_duration"]),
        step_width=float(raw["step_width"]),
        base_height=float(raw["base_height"]),
        model_path=model,
    )
