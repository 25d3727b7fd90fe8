"""The policy's contract: what an exported policy assumes about the robot and its inputs.

Embedded in every exported file (TorchScript extra file / ONNX metadata) and checked
against the robot configuration at load time; a mismatch is refused with a message that
names it.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass

import numpy as np

from humanoid_common.robot import RobotConfig
from rl_locomotion_policy.observation import observation_layout

CONTRACT_VERSION = 1


class PolicyContractError(ValueError):
    """An exported policy whose contract is missing or does not match the robot."""


@dataclass(frozen=True)
class PolicyContract:
    joint_names: tuple[str, ...]
    observation: tuple[tuple[str, int], ...]  # (term name, size) in input order
    q_ref: tuple[float, ...]
    action_scale: float
    action_clip: float
    policy_dt: float
    kp: float
    kd: float
    transmission: str
    step_duration: float
    training_commit: str
    version: int = CONTRACT_VERSION

    @property
    def observation_size(self) -> int:
        return sum(size for _, size in self.observation)

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=1)

    @staticmethod
    def from_json(text: str) -> PolicyContract:
        try:
            raw = json.loads(text)
            raw["joint_names"] = tuple(raw["joint_names"])
            raw["observation"] = tuple((str(n), int(s)) for n, s in raw["observation"])
            raw["q_ref"] = tuple(float(v) for v in raw["q_ref"])
            return PolicyContract(**raw)
        except (json.JSONDecodeError, KeyError, TypeError, ValueError) as err:
            raise PolicyContractError(f"policy contract is malformed: {err}") from err


def contract_for(robot: RobotConfig, action_scale: float, action_clip: float, commit: str) -> PolicyContract:
    """The contract a policy trained now, on this robot configuration, satisfies."""
    return PolicyContract(
        joint_names=robot.joint_names,
        observation=tuple(observation_layout()),
        q_ref=tuple(float(v) for v in robot.q_ref),
        action_scale=action_scale,
        action_clip=action_clip,
        policy_dt=robot.policy_dt,
        kp=robot.kp,
        kd=robot.kd,
        transmission=robot.transmission,
        step_duration=robot.step_duration,
        training_commit=commit,
    )


def check_contract(contract: PolicyContract, robot: RobotConfig) -> None:
    """Raise PolicyContractError naming every field where the policy and the robot disagree."""
    problems = []
    if contract.version != CONTRACT_VERSION:
        problems.append(f"contract version {contract.version} (this code reads {CONTRACT_VERSION})")
    if contract.joint_names != robot.joint_names:
        problems.append(f"joint order {list(contract.joint_names)} != robot {list(robot.joint_names)}")
    if contract.observation != tuple(observation_layout()):
        problems.append(f"observation terms {list(contract.observation)} != this code's {observation_layout()}")
    if len(contract.q_ref) != robot.num_joints or not np.allclose(contract.q_ref, robot.q_ref, atol=1e-6):
        problems.append(f"q_ref {list(contract.q_ref)} != robot {robot.q_ref.tolist()}")
    for name, ours in (("policy_dt", robot.policy_dt), ("kp", robot.kp), ("kd", robot.kd),
                       ("step_duration", robot.step_duration)):
        if abs(getattr(contract, name) - ours) > 1e-9:
            problems.append(f"{name} {getattr(contract, name)} != robot {ours}")
    if contract.transmission != robot.transmission:
        problems.append(f"transmission {contract.transmission!r} != robot {robot.transmission!r}")
    if problems:
        raise PolicyContractError("policy does not match the robot configuration: " + "; ".join(problems))
