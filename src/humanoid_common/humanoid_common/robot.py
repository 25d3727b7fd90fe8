"""The robot configuration (config/robot.yaml) as one frozen dataclass.

Training, simulation, the estimator, the policy node and the motor bridge all load
this; it is the single definition of the joint order, q_ref, limits, gains and the
knee-ankle transmission.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import numpy as np
import yaml

from humanoid_common import contract
from humanoid_common.paths import config_dir, config_file

TRANSMISSIONS = ("motor_space_pd",)
COM_OFFSET_TOLERANCE = 5e-4  # m: robot.yaml rounds the model's CoM offset to 0.1 mm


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
    com_offset: np.ndarray  # (3,) m, base frame: whole-body CoM - base origin at q_ref
    model_path: Path

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    def motor_from_joint(self) -> np.ndarray:
        """J with m = J q: the ankle motor angle is knee + ankle (shape (10, 10))."""
        jac = np.eye(self.num_joints)
        for side in contract.FEET:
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
    com_offset = np.asarray(raw.get("com_offset", ()), dtype=float)
    if com_offset.shape != (3,) or not np.all(np.isfinite(com_offset)):
        raise ValueError(f"{path}: com_offset must be 3 finite numbers (base frame, m), got {raw.get('com_offset')!r}")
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
        com_offset=com_offset,
        model_path=model,
    )


def check_model_actuators(model: Any, robot: RobotConfig, where: str) -> None:
    """The compiled MJCF's actuators must be robot.yaml's motor PD (paper Sec. IV-B: Kp, Kd
    per motor, torque bounded by the effort column): one position actuator per motor in
    joint order, named <joint>_motor, gain kp, bias (0, -kp, -kd), force range +/- effort,
    and the knee-ankle transmission J of motor_from_joint (model_motor_from_joint).
    ValueError naming the actuator and both values. `model`: a mujoco.MjModel."""
    if model.nu != robot.num_joints:
        raise ValueError(f"{where}: {model.nu} actuators for robot.yaml's {robot.num_joints} joints")
    for i, joint in enumerate(robot.joint_names):
        name = model.actuator(i).name
        if name != f"{joint}_motor":
            raise ValueError(f"{where}: actuator {i} is {name!r}, robot.yaml's joint order wants {joint}_motor")
        effort = float(robot.effort_limit[i])
        checks = (("kp", float(model.actuator_gainprm[i, 0]), robot.kp),
                  ("kp of the bias", -float(model.actuator_biasprm[i, 1]), robot.kp),
                  ("kd (kv)", -float(model.actuator_biasprm[i, 2]), robot.kd),
                  ("force range", float(model.actuator_forcerange[i, 1]), effort),
                  ("force range (lower)", -float(model.actuator_forcerange[i, 0]), effort))
        for what, ours, yaml_value in checks:
            if not math.isclose(ours, yaml_value, rel_tol=1e-9, abs_tol=1e-12):
                raise ValueError(f"{where}: actuator {name} {what} {ours:g} differs from robot.yaml's {yaml_value:g}")
        if not model.actuator_forcelimited[i]:
            raise ValueError(f"{where}: actuator {name} is not force limited (robot.yaml's effort {effort:g})")
    transmission = model_motor_from_joint(model, robot.joint_names)
    if not np.allclose(transmission, robot.motor_from_joint, atol=1e-12):
        rows = [robot.joint_names[i] for i in np.flatnonzero(np.any(transmission != robot.motor_from_joint, axis=1))]
        raise ValueError(f"{where}: the actuators' transmission differs from robot.yaml's {robot.transmission} "
                         f"for the motors of {rows}")


def model_motor_from_joint(model: Any, joint_names: tuple[str, ...]) -> np.ndarray:
    """J (motors x joints, robot.yaml's joint order) of the model's actuators: a joint
    actuator drives its joint with gear 1; a tendon actuator drives its fixed tendon's
    joints with their coefficients (the ankle motor: knee + ankle)."""
    import mujoco

    column = {model.joint(name).id: k for k, name in enumerate(joint_names)}
    jac = np.zeros((model.nu, len(joint_names)))
    for i in range(model.nu):
        kind, target = int(model.actuator_trntype[i]), int(model.actuator_trnid[i, 0])
        gear = float(model.actuator_gear[i, 0])
        if kind == mujoco.mjtTrn.mjTRN_JOINT:
            jac[i, column[target]] = gear
        elif kind == mujoco.mjtTrn.mjTRN_TENDON:
            start = int(model.tendon_adr[target])
            for w in range(start, start + int(model.tendon_num[target])):
                if int(model.wrap_type[w]) != mujoco.mjtWrap.mjWRAP_JOINT:
                    raise ValueError(f"actuator {model.actuator(i).name}: tendon is not a fixed joint tendon")
                jac[i, column[int(model.wrap_objid[w])]] += gear * float(model.wrap_prm[w])
        else:
            raise ValueError(f"actuator {model.actuator(i).name}: transmission type {kind} is neither joint nor tendon")
    return jac


def model_com_offset(model: Any) -> np.ndarray:
    """The whole-body CoM minus the base origin at the model's q_ref keyframe, in the base
    frame (m). `model`: a mujoco.MjModel with a keyframe named q_ref."""
    import mujoco

    from humanoid_common.geometry import rotate_inverse

    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("q_ref").id)
    mujoco.mj_forward(model, data)
    return rotate_inverse(data.qpos[None, 3:7], (data.subtree_com[0] - data.qpos[:3])[None])[0]


def check_model_com(model: Any, robot: RobotConfig, where: str) -> None:
    """robot.yaml's com_offset must be the model's (model_com_offset) within
    COM_OFFSET_TOLERANCE; ValueError naming both values."""
    ours = model_com_offset(model)
    if np.abs(ours - robot.com_offset).max() > COM_OFFSET_TOLERANCE:
        raise ValueError(f"{where}: the model's CoM offset at q_ref {np.round(ours, 4).tolist()} m differs from "
                         f"robot.yaml's com_offset {robot.com_offset.tolist()} m")
